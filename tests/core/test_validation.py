"""Bad input: a ValueError naming the light and the field."""

import math

import numpy as np
import pytest

import lightamp as la

HEAD = la.Head()


@pytest.mark.parametrize(
    ("make", "field"),
    [
        (lambda: la.DirectionalLight(direction=(0, 0, 0)), "direction"),
        (lambda: la.DirectionalLight(direction=(math.nan, 0, 1)), "direction"),
        (lambda: la.SpotLight(direction=(0, math.inf, 1)), "direction"),
        (lambda: la.PointLight(intensity=-1), "intensity"),
        (lambda: la.PointLight(intensity=math.nan), "intensity"),
        (lambda: la.PointLight(position=(0, math.nan, 0)), "position"),
        (lambda: la.PointLight(gain_d=-0.5), "gain_d"),
        (lambda: la.PointLight(gain_a=math.inf), "gain_a"),
        (lambda: la.PointLight(attenuation=(0, 0, 0)), "attenuation"),
        (lambda: la.SpotLight(cutoff=0), "cutoff"),
        (lambda: la.SpotLight(cutoff=91), "cutoff"),
        (lambda: la.SpotLight(exponent=-1), "exponent"),
        (lambda: la.SpotLight(beam=la.Beam(d_min=5, d_max=5)), "beam.d_min"),
        (lambda: la.PointLight(color=(1, "x", 0)), "color"),
    ],
)
def test_constructor_names_field(make, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        make()


def test_update_names_index_and_name_of_mutated_light():
    lights = [la.PointLight(), la.SpotLight(name="lamp")]
    lights[1].direction = (0, 0, 0)
    with pytest.raises(ValueError, match=r"light 1 \('lamp'\): direction"):
        la.Amplifier().update(lights, HEAD)


def test_not_a_light():
    with pytest.raises(ValueError, match="light 0"):
        la.Amplifier().update([object()], HEAD)


@pytest.mark.parametrize("field", ["position", "forward", "up", "gaze"])
def test_head_rejects_non_finite(field):
    kwargs = {"position": (0, 0, 0), "forward": (0, 0, -1), **{field: (0, math.nan, -1)}}
    with pytest.raises(ValueError, match=f"head: {field}"):
        la.Head.looking(**kwargs)


def test_head_changed_to_nan_is_caught_at_update():
    v = la.Head()
    object.__setattr__(v, "position", np.array([0, math.nan, 0]))   # past its checks
    with pytest.raises(ValueError, match="head: position"):
        la.Amplifier().update([la.PointLight()], v)


@pytest.mark.parametrize("kw", [{"gain_d": -1}, {"gain_a": math.nan}, {"fovea_deg": 0},
                                {"max_gain": 0}, {"rise_s": -1}, {"rule": "nope"},
                                {"gain_d": "x"}, {"max_gain": "big"}])
def test_amplifier_options_validated(kw):
    with pytest.raises(ValueError, match=next(iter(kw)).replace("fovea_deg", "fovea")):
        la.Amplifier(**kw)


@pytest.mark.parametrize("dt", [-0.1, math.nan, math.inf])
def test_bad_dt(dt):
    with pytest.raises(ValueError, match="dt"):
        la.Amplifier().update([la.PointLight()], HEAD, dt=dt)


def test_lightset_validation_names_index():
    with pytest.raises(ValueError, match="light 2: direction"):
        la.AmplifierLights(kind=[1, 1, 2], position=np.zeros((3, 3)),
                    direction=[[0, 0, 1], [0, 0, 1], [0, 0, 2]], intensity=[1, 1, 1])
    ls = la.AmplifierLights(kind=[1, 1], position=[[0, 0, -1], [0, 0, -2]],
                     direction=[[0, 0, 1]] * 2, intensity=[1, 1])
    ls.position[1, 1] = math.nan              # changed in place after validation
    with pytest.raises(ValueError, match="light 1: position"):
        la.Amplifier().update(ls, HEAD)
    ls.position[1, 1] = 0.0
    ls.intensity[0] = -2.0
    with pytest.raises(ValueError, match="light 0: intensity"):
        la.Amplifier().update(ls, HEAD)


def test_unknown_hmd():
    with pytest.raises(ValueError, match="unknown HMD profile 'rift9'"):
        la.core.get_profile("rift9")


def test_garbage_in_fields_a_kind_ignores_never_reaches_a_light():
    ls = la.AmplifierLights(kind=[0, 1], position=[[0, 0, 0], [0, 0, -3]],
                     direction=[[0, 0, 1], [0, 0, 1]], intensity=[1, 1])
    ls.position[0] = math.nan            # a directional light's position: not used
    ls.direction[1] = math.inf           # a point light's direction: not used
    eff = la.Amplifier().update(ls, HEAD)
    assert np.all(np.isfinite(eff)) and eff[1] == 2.0


def test_absurdly_far_lights_still_give_finite_results():
    ls = la.AmplifierLights(kind=[1, 2], position=[[1e308, 1e308, -1e308], [-1e308, 0, 1e308]],
                     direction=[[0, 0, 1]] * 2, intensity=[1, 1])
    eff = la.Amplifier().update(ls, HEAD)
    assert np.all(np.isfinite(eff)) and np.all(eff >= 1.0)


def test_lightset_per_light_arrays_are_read_only_views():
    """Gains and beam ranges are replaced, not written in place (their derived values are
    cached), so an in-place write fails loudly instead of being ignored."""
    d_max = np.array([10.0, 12.0])
    ls = la.AmplifierLights(kind=[2, 2], position=[[0, 0, -1], [0, 0, -2]],
                     direction=[[0, 0, 1]] * 2, intensity=[1, 1], gain_d=[1.0, 2.0],
                     beam=[True, True], d_min=1.0, d_max=d_max)
    for name in ("gain_d", "d_min", "d_max", "beam"):
        with pytest.raises(ValueError, match="read-only"):
            getattr(ls, name)[0] = 0
    assert ls.gain_d.tolist() == [1.0, 2.0] and d_max.flags.writeable
