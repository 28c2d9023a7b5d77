"""Properties over random poses and lights (hypothesis): finite, bounded, invariant."""

import os

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

import lightamp as la
from lightamp.core import terms
from lightamp.core.transforms import quat_from_matrix, quat_to_matrix

#: LIGHTAMP_HYPOTHESIS_SCALE=20 for a long hunt; the default keeps the suite quick.
SCALE = float(os.environ.get("LIGHTAMP_HYPOTHESIS_SCALE", "1"))

coord = st.floats(-1e3, 1e3, allow_nan=False)
vec = st.tuples(coord, coord, coord)
nonzero = vec.filter(lambda v: np.linalg.norm(v) > 1e-3)
unit_q = st.tuples(*[st.floats(-1, 1)] * 4).filter(lambda q: np.linalg.norm(q) > 0.1)
gain = st.floats(0, 10)


@st.composite
def light(draw):
    kind = draw(st.sampled_from(["dir", "point", "spot", "beam"]))
    base = draw(st.floats(0, 100))
    if kind == "dir":
        return la.DirectionalLight(direction=draw(nonzero), intensity=base)
    if kind == "point":
        return la.PointLight(position=draw(vec), intensity=base)
    beam = None
    if kind == "beam":
        lo = draw(st.floats(0, 50))
        beam = la.Beam(d_min=lo, d_max=lo + draw(st.floats(0.01, 50)))
    return la.SpotLight(position=draw(vec), direction=draw(nonzero), intensity=base,
                        cutoff=draw(st.floats(0.1, 90)), beam=beam)


@st.composite
def head(draw):
    gaze = draw(st.none() | nonzero)
    return la.Head(position=draw(vec), orientation=draw(unit_q), gaze=gaze)


def upper_bound(rule: str, gd: float, ga: float) -> float:
    if rule == "gain":
        return 1 + gd + ga
    return 1 / terms.fovea_radius() + 1


@settings(max_examples=int(300 * SCALE), deadline=None)
@given(st.lists(light(), min_size=1, max_size=8), head(), st.sampled_from(["gain", "paper"]),
       gain, gain)
def test_finite_and_within_rule_bounds(lights, v, rule, gd, ga):
    amp = la.Amplifier(rule, gain_d=gd, gain_a=ga)
    eff = amp.update(lights, v)
    base = np.array([light.intensity for light in lights])
    assert np.all(np.isfinite(eff))
    lo = base if rule == "gain" else 0.0
    assert np.all(eff >= lo * (1 - 1e-12))
    assert np.all(eff <= base * upper_bound(rule, gd, ga) * (1 + 1e-12))


def _moved(light, rot, shift):
    kw = {}
    if hasattr(light, "position"):
        kw["position"] = rot @ np.asarray(light.position) + shift
    if hasattr(light, "direction"):
        kw["direction"] = rot @ np.asarray(light.direction)
    return type(light)(**{**light.__dict__, **kw})


@settings(max_examples=int(200 * SCALE), deadline=None)
@given(st.lists(light(), min_size=1, max_size=6), head(), unit_q, vec)
def test_invariant_under_rigid_motion_of_the_world(lights, v, q, shift):
    rot, shift = quat_to_matrix(q), np.asarray(shift)
    amp = la.Amplifier(gain_d=1.3, gain_a=0.9)
    before = amp.update(lights, v)
    gaze = None if v.gaze is None else rot @ v.gaze
    moved_head = la.Head(position=rot @ v.position + shift,
                         orientation=quat_from_matrix(rot @ v.rotation), gaze=gaze)
    after = amp.update([_moved(light, rot, shift) for light in lights], moved_head)
    assert_allclose(after, before, rtol=1e-6, atol=1e-6 * (1 + np.max(before)))


@settings(max_examples=int(300 * SCALE), deadline=None)
@given(vec, vec, nonzero, st.floats(0.01, 1.0))
def test_turning_gaze_toward_light_never_lowers_screen_term(eye, p, g, t):
    eye, p = np.asarray(eye), np.asarray(p)
    to_light = p - eye
    if np.linalg.norm(to_light) < 1e-3:
        return
    g = np.asarray(g) / np.linalg.norm(g)
    to_light = to_light / np.linalg.norm(to_light)
    g2 = (1 - t) * g + t * to_light          # rotated toward the light (same plane)
    if np.linalg.norm(g2) < 1e-6:
        return
    g2 /= np.linalg.norm(g2)
    before = terms.screen_center_term(p[None], eye, g)[0]
    after = terms.screen_center_term(p[None], eye, g2)[0]
    assert after >= before - 1e-12


@settings(max_examples=int(200 * SCALE), deadline=None)
@given(st.lists(light(), min_size=1, max_size=6), head())
def test_light_at_eye_and_on_axis_are_finite(lights, v):
    # Put every positional light exactly at the eye, then exactly on the gaze axis.
    for where in (v.position, v.position + 3.0 * v.gaze_direction):
        moved = [_moved(light, np.eye(3), np.zeros(3)) for light in lights]
        for light in moved:
            if hasattr(light, "position"):
                light.position = tuple(where)
        eff = la.presets.helicopter().update(moved, v)
        assert np.all(np.isfinite(eff))


@settings(max_examples=int(500 * SCALE), deadline=None)
@given(vec, st.tuples(*[st.floats(-1e6, 1e6)] * 4).filter(lambda q: max(map(abs, q)) > 1e-6))
def test_trusted_head_is_the_checked_one_bit_for_bit(p, q):
    """The integrations' unchecked constructor gives the public ``Head``'s every bit."""
    checked, trusted = la.Head(p, q), la.Head._trusted(*p, *q)
    assert trusted._eye_gaze[0] == checked._eye_gaze[0]      # before its arrays are made
    lights = [la.PointLight(position=(0.0, 0.0, -3.0)), la.SpotLight(
        position=(1.0, 0.0, -5.0), direction=(0.0, 0.0, 1.0), cutoff=30.0)]
    assert (la.Amplifier().update(lights, trusted).tobytes()
            == la.Amplifier().update(lights, checked).tobytes())
    for name in ("position", "orientation", "rotation"):
        assert getattr(checked, name).tobytes() == getattr(trusted, name).tobytes(), name
        assert not getattr(trusted, name).flags.writeable
    assert trusted.gaze is None and trusted._eye_gaze[0] == checked._eye_gaze[0]
    assert trusted.position is trusted.position and trusted.rotation is trusted._eye_gaze[2]
