"""Head, Fov and View: profiles and the stereo rig make views; an asymmetric
field of view projects as OpenXR does."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import lightamp as la
from lightamp.core import Fov, Head, View, stereo_views
from lightamp.core import transforms as tf

HEADS = [
    Head(),
    Head((0.3, 1.7, -2.0), tf.quat_from_ypr_deg(30, -10, 5)),
    Head((-4.0, 12.0, 7.5), tf.quat_from_ypr_deg(-135, 40, -20)),
]
_SIGN = {"center": 0.0, "left": -1.0, "right": 1.0}


def viewer_matrices(profile, head, eye, ipd_m, convergence_m):
    """What the former ``Viewer`` computed for ``eye``, by its formulas: the eye ± IPD/2
    along the head's right axis with the head's rotation, and ``glFrustum`` with the
    profile's tangents, shifted by ``∓ IPD/2 / convergence`` (the old ``frustum`` call)."""
    rotation = tf.quat_to_matrix(head.orientation)
    m = np.eye(4)
    m[:3, :3] = rotation
    m[:3, 3] = head.position + _SIGN[eye] * 0.5 * ipd_m * rotation[:, 0]
    view = tf.invert_rigid(m)
    n, f = profile.near_m, profile.far_m
    tx, ty = profile.tan_half_fov
    shift = 0.0 if convergence_m is None else -_SIGN[eye] * 0.5 * ipd_m / convergence_m
    projection = tf.frustum(n * (-tx + shift), n * (tx + shift), -n * ty, n * ty, n, f)
    return view, projection


@pytest.mark.parametrize("name", sorted(la.PROFILES))
@pytest.mark.parametrize("convergence_m", [None, 2.0, 0.7])
def test_symmetric_profiles_give_the_viewers_matrices(name, convergence_m):
    profile = la.PROFILES[name]
    for head in HEADS:
        views = {"center": profile.view(head)}
        views["left"], views["right"] = profile.views(head, convergence_m=convergence_m)
        for eye, view in views.items():
            old_view, old_projection = viewer_matrices(
                profile, head, eye, profile.ipd_m, None if eye == "center" else convergence_m)
            assert_allclose(view.view_matrix(), old_view, rtol=1e-12, atol=1e-13)
            assert_allclose(view.projection(), old_projection, rtol=1e-12, atol=1e-15)
            assert view.viewport is None


def test_ipd_override_moves_the_eyes_along_the_heads_right_axis():
    head = HEADS[1]
    left, right = la.PROFILES["quest3"].views(head, ipd_m=0.07)
    assert_allclose(left.position, head.position - 0.035 * head.right, atol=1e-15)
    assert_allclose(right.position, head.position + 0.035 * head.right, atol=1e-15)
    assert_allclose(left.orientation, head.orientation)
    assert_allclose(right.orientation, head.orientation)


def openxr_projection_fov(fov, near, far):
    """OpenXR SDK ``XrMatrix4x4f_CreateProjectionFov`` for ``GRAPHICS_OPENGL``, written
    out: ``m`` is column-major, ``offsetZ = nearZ``."""
    tan_left, tan_right = math.tan(fov.left), math.tan(fov.right)
    tan_up, tan_down = math.tan(fov.up), math.tan(fov.down)
    width, height = tan_right - tan_left, tan_up - tan_down
    offset_z = near
    m = [0.0] * 16
    m[0] = 2.0 / width
    m[8] = (tan_right + tan_left) / width
    m[5] = 2.0 / height
    m[9] = (tan_up + tan_down) / height
    m[10] = -(far + offset_z) / (far - near)
    m[14] = -(far * (near + offset_z)) / (far - near)
    m[11] = -1.0
    return np.array(m).reshape(4, 4).T            # column-major → rows


@pytest.mark.parametrize("angles", [
    (-0.942478, 0.698132, 0.802851, -0.942478),   # a Quest-like left eye (XrFovf)
    (-0.698132, 0.942478, 0.802851, -0.942478),   # its right eye
    (0.1, 0.6, -0.05, -0.5),                      # a frustum wholly right of and below the axis
])
def test_asymmetric_fov_gives_openxrs_projection(angles):
    fov = Fov(*angles)
    view = View((0, 0, 0), (0, 0, 0, 1), fov, near=0.1, far=250.0)
    assert_allclose(view.projection(), openxr_projection_fov(fov, 0.1, 250.0),
                    rtol=1e-14, atol=1e-15)
    # The image edges are where the angles say, near and far map to −1 and +1.
    p = view.projection()
    for (ax, ay), ndc in [((fov.left, 0.0), (-1, None)), ((fov.right, 0.0), (1, None)),
                          ((0.0, fov.up), (None, 1)), ((0.0, fov.down), (None, -1))]:
        clip = p @ [math.tan(ax) * 3.0, math.tan(ay) * 3.0, -3.0, 1.0]
        for k, want in enumerate(ndc):
            if want is not None:
                assert clip[k] / clip[3] == pytest.approx(want, abs=1e-12)
    for depth, want in [(0.1, -1.0), (250.0, 1.0)]:
        clip = p @ [0.0, 0.0, -depth, 1.0]
        assert clip[2] / clip[3] == pytest.approx(want, abs=1e-12)


def test_convergence_gives_zero_disparity_there_and_parallel_axes_do_not():
    head = HEADS[1]
    point = np.append(head.position + 2.0 * head.forward + 0.1 * head.up, 1.0)
    for convergence_m, same in [(2.0, True), (None, False)]:
        xs = [(v.clip_from_world() @ point) for v in
              la.PROFILES["v8"].views(head, convergence_m=convergence_m)]
        x_left, x_right = (c[0] / c[3] for c in xs)
        assert bool(abs(x_left - x_right) < 1e-12) is same
        if not same:
            assert x_left > x_right                # nearer than infinity: crossed


def test_stereo_rig_from_an_asymmetric_fov_keeps_it_per_eye():
    fov = Fov(-0.9, 0.7, 0.8, -0.95)
    left, right = stereo_views(Head(), fov, ipd_m=0.064, near=0.1, far=100.0)
    assert left.fov == fov and right.fov == fov
    assert_allclose(left.position, [-0.032, 0, 0])
    assert_allclose(right.position, [0.032, 0, 0])


def test_head_looking_and_its_axes():
    head = Head.looking((1, 2, 3), forward=(1, 0, 0))
    assert_allclose(head.forward, [1, 0, 0], atol=1e-12)
    assert_allclose(head.up, [0, 1, 0], atol=1e-12)
    assert_allclose(head.right, [0, 0, 1], atol=1e-12)
    assert_allclose(head.gaze_direction, head.forward)
    m = la.PROFILES["v8"].view(head).view_matrix()
    assert_allclose(tf.transform_points(m, [5, 2, 3]), [0, 0, -4], atol=1e-12)
    gazing = Head.looking((0, 0, 0), (0, 0, -1), gaze=(0, 0, 2))
    assert_allclose(gazing.gaze_direction, [0, 0, 1])
    again = Head.from_matrix(head.matrix())
    assert_allclose(again.rotation, head.rotation, atol=1e-12)
    assert_allclose(again.position, head.position)


def test_the_amplifier_reads_a_head_and_its_gaze():
    bulb = la.PointLight(position=(0, 0, -5), intensity=1.0, gain_d=2.0)
    amp = la.presets.paper()
    facing = Head.looking((0, 0, 0), (0, 0, -1))
    away = Head.looking((0, 0, 0), (1, 0, 0))
    gazing = Head.looking((0, 0, 0), (1, 0, 0), gaze=(0, 0, -1))
    assert amp.update([bulb], facing)[0] == pytest.approx(3.0)
    assert amp.update([bulb], away)[0] == pytest.approx(1.0)
    assert amp.update([bulb], gazing)[0] == pytest.approx(3.0)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"position": (0, math.nan, 0)}, "position"),
    ({"position": "here"}, "position"),
    ({"position": (1, 2)}, "position"),
    ({"orientation": (0, 0, 0, 0)}, "orientation"),
    ({"orientation": (0, 0, math.inf, 1)}, "orientation"),
    ({"orientation": None}, "orientation"),
    ({"gaze": (0, 0, 0)}, "gaze"),
    ({"gaze": (math.nan, 0, -1)}, "gaze"),
])
def test_bad_head_fields_raise_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=f"head: {field}"):
        Head(**kwargs)


def test_bad_head_looking_raises_naming_the_field():
    with pytest.raises(ValueError, match="head: forward"):
        Head.looking((0, 0, 0), (0, 0, 0))
    with pytest.raises(ValueError, match="head: up"):
        Head.looking((0, 0, 0), (0, 0, -1), up=(0, math.nan, 1))


@pytest.mark.parametrize(("angles", "field"), [
    ((math.nan, 0.5, 0.5, -0.5), "left"),
    ((-0.5, "wide", 0.5, -0.5), "right"),
    ((-0.5, 0.5, math.pi / 2, -0.5), "up"),
    ((-0.5, 0.5, 0.5, -2.0), "down"),
    ((0.5, -0.5, 0.5, -0.5), "left"),
    ((-0.5, 0.5, -0.5, 0.5), "down"),
])
def test_bad_fov_raises_naming_the_field(angles, field):
    with pytest.raises(ValueError, match=f"fov: {field}"):
        Fov(*angles)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"near": 0.0}, "near"),
    ({"near": 2.0, "far": 1.0}, "far"),
    ({"far": math.inf}, "far"),
    ({"near": "close"}, "near"),
    ({"viewport": (0, 0, 0, 10)}, "viewport"),
    ({"viewport": (0, 0, 10.5, 10)}, "viewport"),
    ({"viewport": (0, 0, 10)}, "viewport"),
    ({"fov": (-0.5, 0.5, 0.5, -0.5)}, "fov"),
    ({"position": (0, 0, math.inf)}, "position"),
    ({"orientation": (0, 0, 0, 0)}, "orientation"),
])
def test_bad_view_fields_raise_naming_the_field(kwargs, field):
    args = {"position": (0, 0, 0), "orientation": (0, 0, 0, 1),
            "fov": Fov(-0.5, 0.5, 0.4, -0.4), **kwargs}
    with pytest.raises(ValueError, match=f"view: {field}"):
        View(**args)


@pytest.mark.parametrize(("kwargs", "field"), [
    ({"ipd_m": -0.01}, "ipd_m"), ({"ipd_m": math.nan}, "ipd_m"),
    ({"convergence_m": 0.0}, "convergence_m"), ({"convergence_m": "far"}, "convergence_m"),
])
def test_bad_stereo_rig_raises_naming_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        la.PROFILES["v8"].views(Head(), **kwargs)


def test_a_views_matrix_rows_follow_its_own_pose():
    """view_rows (the renderer's, from the floats a view keeps) is the inverse of the
    view's own matrix for each eye of a rig and for a copy in another viewport: the kept
    floats are the view's, not another eye's."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = rng.normal(size=4)
        head = Head(rng.uniform(-5, 5, 3), q / np.linalg.norm(q))
        left, right = stereo_views(head, Fov.symmetric(1.5, 1.2), ipd_m=0.063)
        for view in (left, right, right.with_viewport((64, 0, 64, 64))):
            assert_allclose(view.view_matrix(), tf.invert_rigid(view.matrix()), atol=1e-12)
            assert not (view.position.flags.writeable or view.rotation.flags.writeable
                        or view.orientation.flags.writeable)
        assert_allclose(right.position - left.position, 0.063 * head.rotation[:, 0],
                        atol=1e-12)
