"""Hypothesis over the core's public API with hostile values: any magnitude a float can
hold (huge, tiny, subnormal), NaN, infinities, and wrong types. Each call either
succeeds with finite, unit-length or in-range results, or raises ``ValueError`` whose
message names the field; nothing non-finite ever comes out of the amplifier."""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import lightamp as la
from lightamp import core
from lightamp.core import PROFILES, Amplifier, Fov, Head, Pose, View, presets
from lightamp.core.view import stereo_views

from .conftest import size

EXAMPLES = size(150, 5000)
SETTINGS = settings(max_examples=EXAMPLES, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much])

any_float = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 1e300, 1e-300, 5e-324, 1e154, 1e-154]),
)
#: What a user might pass where a number belongs.
wrong = st.one_of(st.none(), st.text(max_size=3), st.just([1.0, 2.0]), st.just({"x": 1}),
                  st.just(object()), st.booleans())
number = st.one_of(any_float, st.integers(-10**30, 10**30), wrong)
vec3 = st.one_of(st.tuples(any_float, any_float, any_float), wrong,
                 st.lists(any_float, min_size=0, max_size=5))
vec4 = st.one_of(st.tuples(any_float, any_float, any_float, any_float), wrong,
                 st.lists(any_float, min_size=0, max_size=6))


def names_a_field(exc: ValueError, *fields: str) -> bool:
    msg = str(exc)
    return any(f in msg for f in fields)


def unit(v) -> bool:
    v = np.asarray(v, dtype=np.float64)
    return bool(np.isfinite(v).all() and abs(np.linalg.norm(v) - 1.0) < 1e-9)


@SETTINGS
@given(position=vec3, orientation=vec4, gaze=st.one_of(st.none(), vec3))
def test_head(position, orientation, gaze):
    try:
        h = Head(position=position, orientation=orientation, gaze=gaze)
    except ValueError as exc:
        assert names_a_field(exc, "position", "orientation", "gaze"), exc
        return
    assert np.isfinite(h.position).all() and unit(h.orientation)
    assert unit(h.forward) and unit(h.up)
    assert h.gaze is None or unit(h.gaze)


@SETTINGS
@given(position=vec3, forward=vec3, up=vec3, gaze=st.one_of(st.none(), vec3))
def test_head_looking(position, forward, up, gaze):
    try:
        h = Head.looking(position, forward, up=up, gaze=gaze)
    except ValueError as exc:
        assert names_a_field(exc, "position", "forward", "up", "gaze"), exc
        return
    assert unit(h.forward) and unit(h.up) and unit(h.orientation)


angle = st.one_of(st.floats(-1.6, 1.6), any_float, wrong)


@SETTINGS
@given(position=vec3, orientation=vec4, fov=st.tuples(angle, angle, angle, angle),
       near=number, far=number, ipd=st.one_of(st.none(), number),
       conv=st.one_of(st.none(), number))
def test_views(position, orientation, fov, near, far, ipd, conv):
    try:
        f = Fov(*fov)
        v = View(position, orientation, f, near=near, far=far)
    except ValueError as exc:
        assert names_a_field(exc, "position", "orientation", "fov", "left", "right", "up",
                             "down", "near", "far"), exc
        return
    assert np.isfinite(v.view_matrix()).all() and np.isfinite(v.projection()).all()
    try:
        left, right = stereo_views(Head(position=(0, 1.7, 0)), f,
                                   ipd_m=0.064 if ipd is None else ipd, convergence_m=conv)
    except ValueError as exc:
        assert names_a_field(exc, "ipd_m", "convergence_m"), exc
        return
    for eye in (left, right):
        assert np.isfinite(eye.view_matrix()).all() and np.isfinite(eye.projection()).all()
    assert PROFILES["v8"].views(Head())[0].fov == PROFILES["v8"].fov


@SETTINGS
@given(t=number, position=vec3, orientation=vec4, gaze=st.one_of(st.none(), vec3))
def test_pose_make(t, position, orientation, gaze):
    try:
        p = Pose.make(t, position, orientation, gaze)
    except ValueError as exc:
        assert names_a_field(exc, "t", "position", "orientation", "gaze"), exc
        return
    assert math.isfinite(p.t) and np.isfinite(p.position).all() and unit(p.orientation)
    assert p.gaze is None or unit(p.gaze)
    assert p.problem() is None


@st.composite
def hostile_light(draw):
    kind = draw(st.sampled_from(["dir", "point", "spot"]))
    kw = {"intensity": draw(number)}
    if kind != "point":
        kw["direction"] = draw(vec3)
    if kind != "dir":
        kw["position"] = draw(vec3)
    if kind == "spot":
        kw["cutoff"] = draw(number)
        kw["exponent"] = draw(number)
    if draw(st.booleans()):
        kw["gain_d" if kind != "dir" else "gain_a"] = draw(number)
    cls = {"dir": la.DirectionalLight, "point": la.PointLight, "spot": la.SpotLight}[kind]
    return cls, kw


LIGHT_FIELDS = ("intensity", "direction", "position", "cutoff", "exponent", "gain_d",
                "gain_a")


@SETTINGS
@given(spec=hostile_light())
def test_lights(spec):
    cls, kw = spec
    try:
        light = cls(**kw)
    except ValueError as exc:
        assert names_a_field(exc, *LIGHT_FIELDS), exc
        return
    if hasattr(light, "direction"):
        assert unit(light.direction)
    assert math.isfinite(light.intensity) and light.intensity >= 0


@st.composite
def sane_light(draw):
    """Valid lights anywhere a float can put them: the amplifier must stay finite."""
    big = st.floats(-1e150, 1e150, allow_nan=False)
    p = (draw(big), draw(big), draw(big))
    d = draw(st.tuples(big, big, big).filter(lambda v: max(map(abs, v)) > 1e-6))
    base = draw(st.floats(0, 1e6))
    kind = draw(st.sampled_from(["dir", "point", "spot", "beam"]))
    if kind == "dir":
        return la.DirectionalLight(direction=d, intensity=base)
    if kind == "point":
        return la.PointLight(position=p, intensity=base, gain_d=draw(st.floats(0, 1e3)))
    beam = la.Beam(d_min=0.0, d_max=draw(st.floats(1e-3, 1e6))) if kind == "beam" else None
    return la.SpotLight(position=p, direction=d, intensity=base, beam=beam,
                        cutoff=draw(st.floats(0.01, 90)))


@SETTINGS
@given(lights=st.lists(sane_light(), min_size=1, max_size=6),
       position=st.tuples(*[st.floats(-1e150, 1e150, allow_nan=False)] * 3),
       orientation=st.tuples(*[st.floats(-1e300, 1e300, allow_nan=False)] * 4),
       dt=number, rule=st.sampled_from(["gain", "paper"]),
       adapt=st.booleans())
def test_amplifier_never_emits_a_non_finite_intensity(lights, position, orientation, dt,
                                                      rule, adapt):
    try:
        head = Head(position=position, orientation=orientation)
    except ValueError as exc:
        assert names_a_field(exc, "orientation"), exc
        return
    amp = Amplifier(rule=rule, rise_s=0.1 if adapt else None, fall_s=0.3 if adapt else None,
                    max_gain=None if rule == "paper" else 50.0)
    for packed in (False, True):
        arg = la.AmplifierLights.from_lights(lights) if packed else lights
        try:
            eff = amp.update(arg, head, dt)
        except ValueError as exc:
            assert names_a_field(exc, "dt", "position", "head"), exc
            return
        assert np.isfinite(eff).all() and (eff >= 0).all(), eff


@SETTINGS
@given(lights=st.one_of(wrong, st.lists(wrong, min_size=1, max_size=2)),
       head=st.one_of(wrong, st.just(Head())), dt=st.one_of(number, wrong))
def test_amplifier_wrong_types_are_value_errors(lights, head, dt):
    try:
        presets.helicopter().update(lights, head, dt)
    except ValueError as exc:
        assert names_a_field(exc, "lights", "light", "head", "dt"), exc


finite = st.one_of(st.floats(-1e300, 1e300, allow_nan=False),
                   st.sampled_from([0.0, -0.0, 1e300, -1e300, 1e-300, 5e-324, 1e154]))
finite3 = st.tuples(finite, finite, finite)
direction3 = finite3.filter(lambda v: max(map(abs, v)) > 1e-12)


def unit3(v):
    """``v`` as a unit vector (scaled first: no overflow), as the amplifier passes it."""
    a = np.asarray(v, dtype=np.float64)
    a = a / np.abs(a).max()
    return a / np.linalg.norm(a)


@SETTINGS
@given(positions=st.lists(finite3, min_size=1, max_size=4),
       directions=st.lists(direction3, min_size=1, max_size=4), eye=finite3,
       gaze=direction3, fovea=st.floats(0.1, 90.0), d_min=st.floats(0, 1e6),
       width=st.floats(1e-6, 1e6))
def test_the_terms_stay_in_range_for_any_finite_geometry(positions, directions, eye, gaze,
                                                         fovea, d_min, width):
    """The paper's terms on finite but huge or tiny geometry: each in its range, finite."""
    n = min(len(positions), len(directions))
    p = np.array(positions[:n])
    d = np.array([unit3(v) for v in directions[:n]])
    g = unit3(gaze)
    with np.errstate(over="ignore", invalid="ignore"):   # overflow beyond 1e154 m: redone
        terms = ((core.orientation_term(d, g), 1.0),
                 (core.screen_center_term(p, eye, g, fovea), 1.0),
                 (core.beam_line_term(p, d, eye, d_min, d_min + width), 1.0),
                 (core.inverse_screen_distance(p, eye, g, 0.1), 10.0))
    for value, top in terms:
        assert value.shape == (n,)
        assert np.isfinite(value).all() and (value >= 0).all() and (value <= top).all(), value


@SETTINGS
@given(d_min=number, d_max=number, name=st.one_of(wrong, st.text(max_size=8),
                                                   st.sampled_from(sorted(PROFILES))),
       width=st.one_of(st.integers(-3, 10**6), wrong),
       height=st.one_of(st.integers(-3, 10**6), wrong))
def test_beams_profiles_and_layouts_refuse_bad_values_by_name(d_min, d_max, name, width,
                                                              height):
    try:                      # a beam is checked with the spot that carries it
        beam = la.SpotLight(position=(0, 0, 0), direction=(0, 0, -1),
                            beam=la.Beam(d_min=d_min, d_max=d_max)).beam
    except ValueError as exc:
        assert names_a_field(exc, "d_min", "d_max"), exc
    else:
        assert 0 <= beam.d_min < beam.d_max and math.isfinite(beam.d_max)
    try:
        profile = core.get_profile(name)
    except ValueError as exc:
        assert "HMD profile" in str(exc), exc
        return
    views = profile.views(Head())
    assert all(np.isfinite(v.view_matrix()).all() for v in views)
    try:
        laid = core.side_by_side(views, width, height)
    except ValueError as exc:
        assert names_a_field(exc, "viewport", "width", "height"), exc
        return
    assert [v.viewport[0] for v in laid] == [i * width for i in range(len(views))]
