"""Amplification rules (docs/method.md), presets, custom updates, adaptation."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import lightamp as la
from lightamp.core import terms
from lightamp.core.light_arrays import W_ROW

HEAD = la.Head.looking((0, 1.7, 0), (0, 0, -1))


@pytest.mark.parametrize(
    ("d_beam", "a_term", "expected"),
    [(1.0, 1.0, 16.0), (0.5, 0.0, 7.5), (0.0, 0.0, 5.0), (1.0, 0.5, 13.0)],
)
def test_helicopter_examples_of_spec(d_beam, a_term, expected):
    """The helicopter lamp: 5 + 5·D + 6·A, reproduced through real geometry, to 1e-9."""
    amp = la.presets.helicopter()
    dist = 10.0 - 9.0 * d_beam          # D = (d_max − dist)/(d_max − d_min)
    ang = math.acos(a_term)             # A = −d·g = cos(ang)
    # Lamp 20 m up-beam of the eye, beam tilted by ang from +Z, offset sideways by dist.
    r = 20.0
    dirv = np.array([math.sin(ang), 0.0, math.cos(ang)])
    normal = np.array([math.cos(ang), 0.0, -math.sin(ang)])
    pos = np.array([0, 1.7, 0]) - r * dirv + dist * normal
    lamp = la.presets.helicopter_lamp(position=pos, direction=dirv)
    got = amp.update([lamp], HEAD)
    assert abs(got[0] - expected) < 1e-9


def test_gain_rule_kinds():
    amp = la.Amplifier(gain_d=2.0, gain_a=3.0)
    moon = la.DirectionalLight(direction=(0, 0, 1), intensity=0.5)      # into the eyes: A=1
    bulb = la.PointLight(position=(0, 1.7, -4), intensity=2.0)           # on axis: D=1
    spot = la.SpotLight(position=(0, 1.7, -4), direction=(0, 0, 1), intensity=1.0)
    away = la.SpotLight(position=(0, 1.7, -4), direction=(0, 0, -1), intensity=1.0)
    got = amp.update([moon, bulb, spot, away], HEAD)
    assert_allclose(got, [0.5 * 4, 2.0 * 3, 1 + 2 + 3, 1 + 2])


def test_per_light_gains_override():
    amp = la.Amplifier(gain_d=1.0)
    a = la.PointLight(position=(0, 1.7, -4), gain_d=5.0)
    b = la.PointLight(position=(0, 1.7, -4))
    assert_allclose(amp.update([a, b], HEAD), [6.0, 2.0])


def test_paper_literal_rule():
    amp = la.presets.paper_literal()
    s_f = terms.fovea_radius()
    moon = la.DirectionalLight(direction=(0, 0, 1), intensity=1.0)
    side = la.PointLight(position=(1.0, 1.7, -1.0))       # s = 1 ⇒ factor 1
    axis = la.SpotLight(position=(0, 1.7, -3), direction=(0, 0, 1))
    behind = la.PointLight(position=(0, 1.7, 3.0))
    got = amp.update([moon, side, axis, behind], HEAD)
    assert_allclose(got, [1.0, 1.0, 1 / s_f + 1, 0.0])


def test_max_gain_caps_ratio():
    amp = la.Amplifier(gain_d=10.0, max_gain=3.0)
    assert_allclose(amp.update([la.PointLight(position=(0, 1.7, -2), intensity=2.0)], HEAD),
                    [6.0])


def test_never_compounds():
    amp = la.presets.helicopter()
    lamp = la.presets.helicopter_lamp(position=(0, 1.7, -20), direction=(0, 0, 1))
    first = amp.update([lamp], HEAD)
    for _ in range(1000):
        last = amp.update([lamp], HEAD)
    assert_allclose(first, last, rtol=0, atol=0)
    assert lamp.intensity == 5.0


def test_custom_update_called_with_light_head_dt():
    seen = []

    def update(light, head, dt):
        seen.append((light.name, head is HEAD, dt))
        return 42.0

    lights = [la.PointLight(name="a", update=update), la.PointLight(name="b")]
    got = la.Amplifier().update(lights, HEAD, dt=0.25)
    assert got[0] == 42.0 and seen == [("a", True, 0.25)]


@pytest.mark.parametrize("bad", [float("nan"), -1.0, "x", float("inf")])
def test_custom_update_bad_result_names_light(bad):
    light = la.PointLight(name="flare", update=lambda *_: bad)
    with pytest.raises(ValueError, match="light 0 \\('flare'\\)"):
        la.Amplifier().update([light], HEAD)


def test_disabled_light_is_dark():
    got = la.Amplifier().update([la.PointLight(position=(0, 1.7, -2), enabled=False)], HEAD)
    assert got[0] == 0.0


def test_gaze_overrides_head_direction():
    light = la.PointLight(position=(5.0, 1.7, 0.0))        # 90° to the right of the head
    facing = la.Amplifier().update([light], HEAD)
    eyes = la.Head.looking((0, 1.7, 0), (0, 0, -1), gaze=(1, 0, 0))
    assert facing[0] == 1.0 and la.Amplifier().update([light], eyes)[0] == 2.0


def test_lightset_matches_list():
    rng = np.random.default_rng(1)
    lights = []
    for i in range(300):
        pos = rng.normal(size=3) * 10
        d = rng.normal(size=3)
        k = i % 4
        if k == 0:
            lights.append(la.DirectionalLight(direction=d, intensity=rng.random()))
        elif k == 1:
            lights.append(la.PointLight(position=pos, intensity=rng.random(), gain_d=2.0))
        elif k == 2:
            lights.append(la.SpotLight(position=pos, direction=d, intensity=rng.random()))
        else:
            lights.append(la.SpotLight(position=pos, direction=d, beam=la.Beam(0.5, 8.0)))
    amp = la.Amplifier(gain_d=1.5, gain_a=0.7)
    ls = la.AmplifierLights.from_lights(lights, gain_d=amp.gain_d, gain_a=amp.gain_a)
    assert_allclose(amp.update(lights, HEAD), amp.update(ls, HEAD), rtol=1e-15)


def test_adaptation_frame_rate_independent():
    def run(fps: int) -> float:
        amp = la.Amplifier(gain_d=4.0, rise_s=0.2, fall_s=1.0)
        light = la.PointLight(position=(10.0, 1.7, 0.0))     # off-gaze: D small
        amp.update([light], HEAD, dt=1 / fps)
        light.position = (0.0, 1.7, -10.0)                    # now on the gaze axis: target 5
        for _ in range(fps // 2):                             # half a second
            out = amp.update([light], HEAD, dt=1 / fps)
        return float(out[0])

    a, b = run(30), run(240)
    target = 5.0
    start = 1.0                                      # light at 90° to the gaze: D = 0
    expected = target + (start - target) * math.exp(-0.5 / 0.2)
    assert_allclose([a, b], [expected, expected], rtol=1e-6)


def test_adaptation_separate_rise_and_fall():
    amp = la.Amplifier(gain_d=4.0, rise_s=0.1, fall_s=10.0)
    light = la.PointLight(position=(0.0, 1.7, -10.0))
    amp.update([light], HEAD)                                   # starts at target 5
    light.position = (10.0, 1.7, 0.0)                             # target 1: slow fall
    fell = amp.update([light], HEAD, dt=0.1)[0]
    assert_allclose(fell, 1 + 4 * math.exp(-0.1 / 10.0))
    light.position = (0.0, 1.7, -10.0)                            # target 5: fast rise
    rose = amp.update([light], HEAD, dt=0.1)[0]
    assert_allclose(rose, 5 + (fell - 5) * math.exp(-1.0))


def test_adaptation_dt_zero_holds():
    amp = la.Amplifier(gain_d=4.0, rise_s=0.5)
    light = la.PointLight(position=(10.0, 1.7, 0.0))
    first = amp.update([light], HEAD)
    light.position = (0.0, 1.7, -10.0)
    assert_allclose(amp.update([light], HEAD, dt=0.0), first)


def test_large_set_matches_per_light():
    """A large set gives each light the value it gets alone."""
    rng = np.random.default_rng(7)
    n = 32_891
    kind = rng.integers(0, 3, n)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ls = la.AmplifierLights(kind, rng.normal(size=(n, 3)) * 30, d, rng.random(n) * 4,
                     beam=(kind == 2) & (rng.random(n) < 0.1), d_min=1.0, d_max=10.0)
    amp = la.Amplifier()
    whole = amp.update(ls, HEAD)
    picks = rng.choice(n, 300, replace=False)
    for i in picks:
        one = la.AmplifierLights(ls.kind[i:i + 1], ls.position[i:i + 1], ls.direction[i:i + 1],
                          ls.intensity[i:i + 1], beam=ls.beam[i:i + 1], d_min=1.0, d_max=10.0)
        assert whole[i] == pytest.approx(amp.update(one, HEAD)[0], rel=1e-12)


def test_terms_agree_with_update():
    rng = np.random.default_rng(3)
    n = 40_000                                # several blocks
    kind = rng.integers(0, 3, n)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    ls = la.AmplifierLights(kind, rng.normal(size=(n, 3)) * 10, d, rng.random(n),
                     beam=(kind == 2) & (rng.random(n) < 0.2), d_min=0.5, d_max=4.0)
    amp = la.Amplifier(gain_d=0.8, gain_a=1.9)
    t = amp.terms(ls, HEAD)
    # update folds constant gains into the gaze-frame matrix: equal to the last bits
    assert_allclose(t.effective, amp.update(ls, HEAD), rtol=1e-14, atol=0)
    assert_allclose(t.factor, 1 + 0.8 * t.D + 1.9 * t.A, rtol=1e-15)
    assert np.all(t.D[kind == 0] == 0) and np.all(t.A[kind == 1] == 0)
    assert np.all((t.A >= 0) & (t.A <= 1) & (t.D >= 0) & (t.D <= 1))


def test_adaptation_state_follows_lights_not_positions():
    amp = la.Amplifier(gain_d=4.0, rise_s=1.0, fall_s=1.0)
    near = la.PointLight(position=(0.0, 1.7, -10.0))         # on the axis: target 5
    side = la.PointLight(position=(10.0, 1.7, 0.0))          # at 90°: target 1
    amp.update([near, side], HEAD)
    # The list reordered: each light keeps its own state (no jump toward the other's).
    assert_allclose(amp.update([side, near], HEAD, dt=0.0), [1.0, 5.0])
    # Another AmplifierLights of the same size starts afresh at its own targets.
    ls = la.AmplifierLights.from_lights([side, near], gain_d=4.0)
    ls2 = la.AmplifierLights.from_lights([near, side], gain_d=4.0)
    amp.update(ls, HEAD)
    assert_allclose(amp.update(ls2, HEAD, dt=0.0), [5.0, 1.0])


def test_lightset_arrays_replaced_or_written_in_place_are_used():
    """``position``/``direction`` view ``AmplifierLights.geometry``; replacing them repacks it."""
    ls = la.AmplifierLights([1, 2], [[0, 1.7, -5], [3, 1.7, -5]], [[0, 0, 1], [0, 0, 1]], [1, 1])
    amp = la.Amplifier()
    moved = [[0, 1.7, -5], [0, 1.7, -8]]
    ls.position = np.array(moved)             # a new array
    fresh = la.AmplifierLights([1, 2], moved, [[0, 0, 1], [0, 0, 1]], [1, 1])
    assert_allclose(amp.update(ls, HEAD), amp.update(fresh, HEAD), rtol=1e-15)
    ls.direction[1] = (1.0, 0.0, 0.0)         # in place: the spot no longer faces the eye
    fresh.direction[1] = (1.0, 0.0, 0.0)
    assert_allclose(amp.update(ls, HEAD), amp.update(fresh, HEAD), rtol=1e-15)
    assert amp.terms(ls, HEAD).A[1] == 0.0
    assert ls.geometry[W_ROW].tolist() == [1.0, 1.0]


def test_constant_and_per_light_gains_agree():
    """Scalar gains (folded into the gaze-frame matrix) equal the same gains per light."""
    rng = np.random.default_rng(11)
    n = 5000
    kind = rng.integers(0, 3, n)
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    args = (kind, rng.normal(size=(n, 3)) * 10, d, rng.random(n))
    beam = dict(beam=(kind == 2) & (rng.random(n) < 0.3), d_min=0.5, d_max=6.0)
    for rule, gd, ga in (("gain", 0.7, 2.5), ("gain", 0.0, 0.0), ("paper", 1.0, 1.0)):
        amp = la.Amplifier(rule, gain_d=gd, gain_a=ga, max_gain=3.0)
        shared = amp.update(la.AmplifierLights(*args, **beam), HEAD)
        own = amp.update(la.AmplifierLights(*args, gain_d=np.full(n, gd), gain_a=np.full(n, ga),
                                     **beam), HEAD)
        assert_allclose(shared, own, rtol=1e-13)
        assert_allclose(shared, amp.terms(la.AmplifierLights(*args, **beam), HEAD).effective,
                        rtol=1e-13)


def test_replaced_beam_range_is_used():
    """The beam lamps' cached ``d_max``/span follow a replaced ``d_max`` array."""
    lamp = [[4.0, 1.7, -10.0]]                # 4 m beside the eye, beam along +z
    ls = la.AmplifierLights([2], lamp, [[0, 0, 1]], [1.0], beam=[True], d_min=1.0, d_max=10.0)
    amp = la.Amplifier(gain_a=0.0)
    assert amp.update(ls, HEAD)[0] == pytest.approx(1 + 6 / 9)
    ls.d_max = np.array([5.0])
    assert amp.update(ls, HEAD)[0] == pytest.approx(1 + 1 / 4)


def test_beam_lamps_match_the_reference_beam_term():
    """The amplifier's ``D`` of beam lamps (one at the eye, some far, some near) is
    :func:`terms.beam_line_term`, for one lamp alone and for several in a set."""
    rng = np.random.default_rng(8)
    n = 40
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = rng.normal(size=(n, 3)) * rng.choice([0.5, 5, 50], size=(n, 1))
    p[0] = HEAD.position                                # a lamp at the eye
    kind = np.full(n, 2)
    for count in (1, 3, 8, 9, n):
        beam = np.zeros(n, bool)
        beam[rng.choice(n, count, replace=False)] = True
        beam[0] = True
        ls = la.AmplifierLights(kind, p, d, rng.random(n) + 0.5, beam=beam,
                                d_min=rng.uniform(0, 2, n), d_max=rng.uniform(3, 12, n))
        idx = ls.beam_indices
        reference = terms.beam_line_term(p[idx], d[idx], HEAD.position, ls.d_min[idx],
                                         ls.d_max[idx])
        got = la.Amplifier(gain_a=0.0).terms(ls, HEAD).D[idx]
        assert_allclose(got, reference, rtol=1e-12, atol=1e-12)
        assert got.min() >= 0 and got.max() <= 1 and got.max() > 0
        one_by_one = [la.Amplifier(gain_a=0.0).update(
            la.AmplifierLights([2], p[i:i + 1], d[i:i + 1], [1.0], beam=[True],
                               d_min=ls.d_min[i:i + 1], d_max=ls.d_max[i:i + 1]), HEAD)[0] - 1
            for i in idx]
        assert_allclose(got, one_by_one, rtol=1e-12, atol=1e-12)
