"""LightTable: arrays kept in step with light objects; every assigned field is picked up."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

import lightamp as la
from lightamp.core.light_table import TABLE_COLUMNS, LightTable

HEAD = la.Head.looking((0, 1.7, 0), (0.2, -0.1, -1))


def _lights():
    return [
        la.SpotLight(name="lamp", position=(1, 3, -8), direction=(0, -0.3, 1), intensity=5,
                     cutoff=12, exponent=20, beam=la.Beam(d_min=1, d_max=10)),
        la.PointLight(name="bulb", position=(0.5, 1.7, -4), gain_d=2.0, color=(1, 0.5, 0.2)),
        la.DirectionalLight(name="moon", direction=(0.2, -1, 0.1), intensity=0.1),
        la.SpotLight(name="street", position=(-3, 4, -6), direction=(0, -1, 0), cutoff=35,
                     attenuation=(1, 0.1, 0.05)),
        la.PointLight(name="lantern", position=(2, 1, -10), ambient=(0.1, 0.1, 0.1)),
    ]


def _same_as_fresh(table, lights, amp):
    """The table (kept in step) equals a table and a AmplifierLights built from scratch now."""
    fresh = LightTable(lights)
    assert_array_equal(table.fields, fresh.fields)
    ls = table.amplifier_lights(amp.gain_d, amp.gain_a)
    ref = la.AmplifierLights.from_lights(lights, gain_d=amp.gain_d, gain_a=amp.gain_a)
    for name in ("kind", "intensity", "enabled", "beam", "d_min", "d_max"):
        assert_array_equal(getattr(ls, name), getattr(ref, name), err_msg=name)
    assert_array_equal(ls.beam_indices, ref.beam_indices)
    assert_allclose(ls.geometry, ref.geometry, rtol=0, atol=1e-15)
    # The amplifier on the kept set equals the amplifier on the objects, packed afresh.
    assert_allclose(amp.update(ls, HEAD), amp.update(lights, HEAD), rtol=1e-12)


EDITS = [
    ("intensity", lambda ls: setattr(ls[1], "intensity", 3.5)),
    ("color", lambda ls: setattr(ls[4], "color", (0.2, 0.3, 0.4))),
    ("ambient", lambda ls: setattr(ls[2], "ambient", (0.3, 0.3, 0.3))),
    ("attenuation", lambda ls: setattr(ls[3], "attenuation", (1, 0, 0.5))),
    ("cutoff", lambda ls: setattr(ls[3], "cutoff", 60.0)),
    ("exponent", lambda ls: setattr(ls[0], "exponent", 2.0)),
    ("enabled", lambda ls: setattr(ls[0], "enabled", False)),
    ("gain_d", lambda ls: setattr(ls[1], "gain_d", None)),
    ("gain_a", lambda ls: setattr(ls[0], "gain_a", 4.0)),
    ("beam.d_max", lambda ls: setattr(ls[0].beam, "d_max", 3.0)),
    ("beam removed", lambda ls: setattr(ls[0], "beam", None)),
    ("beam added", lambda ls: setattr(ls[3], "beam", la.Beam(0.5, 20.0))),
    ("position", lambda ls: setattr(ls[4], "position", (0.0, 1.7, -6.0))),
    ("direction", lambda ls: setattr(ls[3], "direction", (0, 0, 2))),   # normalised
    ("update", lambda ls: setattr(ls[4], "update", lambda light, v, dt: 7.0)),
]


@pytest.mark.parametrize(("what", "edit"), EDITS, ids=[e[0] for e in EDITS])
def test_an_assigned_field_is_picked_up(what, edit):
    lights = _lights()
    amp = la.Amplifier(gain_d=1.5, gain_a=0.7)
    table = LightTable(lights)
    table.amplifier_lights(amp.gain_d, amp.gain_a)
    before = amp.update(table.amplifier_lights(amp.gain_d, amp.gain_a), HEAD).copy()
    assert table.sync(lights) is False                   # nothing changed: nothing repacked
    edit(lights)
    assert table.sync(lights) is True
    _same_as_fresh(table, lights, amp)
    assert not np.array_equal(amp.update(table.amplifier_lights(amp.gain_d, amp.gain_a), HEAD),
                              before) or what in ("color", "ambient", "attenuation",
                                                  "cutoff", "exponent")
    assert table.sync(lights) is False


def test_views_handed_out_are_snapshots_and_read_only():
    lights = _lights()
    table = LightTable(lights)
    old = table.intensity
    lights[1].intensity = 9.0
    table.sync(lights)
    assert old[1] == 1.0 and table.intensity[1] == 9.0
    with pytest.raises(ValueError, match="read-only"):
        table.color[0, 0] = 2.0


def test_other_objects_or_order_rebuild():
    lights = _lights()
    amp = la.presets.helicopter()
    table = LightTable(lights)
    for new in (lights[::-1], lights[:3], [*lights, la.PointLight(position=(0, 1.7, -3))]):
        assert table.sync(new) is True
        assert table.lights == tuple(new)
        _same_as_fresh(table, new, amp)


@pytest.mark.parametrize(
    ("index", "field", "value"),
    [(3, "cutoff", 95.0), (1, "intensity", -1.0), (4, "intensity", math.nan),
     (0, "direction", (0, 0, 0)), (1, "position", (0, math.inf, 0)),
     (2, "color", (1, -1, 0)), (1, "gain_d", -2.0), (4, "attenuation", (0, 0, 0))],
)
def test_an_invalid_assignment_is_rejected_naming_light_and_field(index, field, value):
    lights = _lights()
    table = LightTable(lights)
    setattr(lights[index], field, value)
    name = lights[index].name
    with pytest.raises(ValueError, match=rf"light {index} \('{name}'\): {field}"):
        table.sync(lights)
    with pytest.raises(ValueError, match=rf"light {index} \('{name}'\): {field}"):
        table.sync(lights)                              # still bad: still rejected


def test_invalid_beam_assignment_is_rejected():
    lights = _lights()
    table = LightTable(lights)
    lights[0].beam.d_min = 20.0                         # beyond d_max
    with pytest.raises(ValueError, match=r"light 0 \('lamp'\): beam\.d_min"):
        table.sync(lights)


def test_stamp_grows_on_every_assignment_including_the_beam():
    lamp = _lights()[0]
    s0 = lamp.stamp
    lamp.intensity = 2.0
    s1 = lamp.stamp
    lamp.beam.length = 12.0
    assert s0 < s1 < lamp.stamp
    assert "_stamp" not in vars(lamp)                   # fields only in the instance dict


def test_place_writes_geometry_without_marking_changes():
    lights = _lights()
    table = LightTable(lights)
    rng = np.random.default_rng(3)
    p, d = rng.normal(size=(5, 3)) * 10, rng.normal(size=(5, 3)) * 3
    table.place(p, d)
    assert table.sync(lights) is False                  # placing is not editing
    unit = d / np.linalg.norm(d, axis=1, keepdims=True)
    assert_allclose(lights[0].position, p[0]) and assert_allclose(lights[0].direction, unit[0])
    assert_allclose(lights[1].position, p[1]) and assert_allclose(lights[2].direction, unit[2])
    assert not hasattr(lights[1], "direction") and not hasattr(lights[2], "position")
    amp = la.presets.helicopter()
    _same_as_fresh(table, lights, amp)                  # objects and arrays agree
    bad = p.copy()
    bad[2] = np.nan                                     # a directional light's position:
    table.place(bad, d)                                 # not used, so not checked
    bad[4] = np.nan
    with pytest.raises(ValueError, match=r"light 4 \('lantern'\): position"):
        table.place(bad, d)
    d[0] = 0.0
    with pytest.raises(ValueError, match=r"light 0 \('lamp'\): direction"):
        table.place(p, d)


def test_gains_resolved_per_amplifier():
    lights = _lights()
    table = LightTable(lights)
    ls = table.amplifier_lights(3.0, 0.5)
    assert ls.gain_d.tolist() == [3.0, 2.0, 3.0, 3.0, 3.0]    # bulb keeps its own 2.0
    assert ls.gain_a is None                                     # none has its own
    lights[1].gain_d = None
    table.sync(lights)
    ls = table.amplifier_lights(3.0, 0.5)
    assert ls.gain_d is None                                     # folded by the amplifier
    assert not table.fields[:, TABLE_COLUMNS["has_gain_d"]].any()


def test_adaptation_state_survives_a_rebuild():
    lights = _lights()
    amp = la.Amplifier(gain_d=4.0, rise_s=1.0, fall_s=1.0)
    table = LightTable(lights)
    first = amp.update(table.amplifier_lights(amp.gain_d, amp.gain_a), HEAD).copy()
    table.sync(lights[::-1])                            # another order: a new set
    again = amp.update(table.amplifier_lights(amp.gain_d, amp.gain_a), HEAD, dt=0.0)
    assert_allclose(again, first[::-1])                 # each light kept its own state


def test_a_change_elsewhere_repacks_nothing_here():
    lights = _lights()
    table = LightTable(lights)
    fields = table.fields
    other = la.PointLight()
    other.intensity = 2.0                               # the clock moves, not these lights
    lights[2].validate()                                # normalising is not a change
    assert table.sync(lights) is False and table.fields is fields


def test_columns_come_from_the_field_lists_and_absent_fields_are_zero():
    """Every checked field of every kind has its columns (geometry aside); a field a kind
    lacks is 0 and kinds are told by flags, never by special values."""
    from lightamp.core.lights import KINDS, all_specs, kind_has, specs
    for name, spec in all_specs().items():
        if not spec.place:
            at = TABLE_COLUMNS[name]
            assert (1 if isinstance(at, int) else at.stop - at.start) == spec.size, name
            assert (f"has_{name}" in TABLE_COLUMNS) == spec.optional, name
    assert kind_has("cutoff").tolist() == [False, False, True]
    assert kind_has("position").tolist() == [False, True, True]
    assert [sorted(specs(k)) for k in KINDS][0] == sorted(
        ["color", "ambient", "intensity", "gain_d", "gain_a", "enabled", "direction"])
    lights = _lights()
    table = LightTable(lights)
    row = {k: table.fields[:, v] for k, v in TABLE_COLUMNS.items()}
    moon, bulb, street = 2, 1, 3
    assert row["cutoff"][moon] == row["cutoff"][bulb] == row["exponent"][bulb] == 0
    assert not row["attenuation"][moon].any()
    assert row["beam"][street] == row["d_min"][street] == row["d_max"][street] == 0
    assert row["has_gain_d"].tolist() == [0, 1, 0, 0, 0] and row["gain_d"][0] == 0
    assert table.has("cutoff").tolist() == [True, False, False, True, False]
    assert np.isfinite(table.fields).all()
