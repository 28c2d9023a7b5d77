"""OpenXR poses and views as lightamp's: XrPosef ↔ pose, the XrFovf projection against the
OpenXR specification's formula, per-eye views from a located stereo pose, the head."""

import math

import numpy as np
import pytest
import xr
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from lightamp.core.transforms import quat_from_axis_angle, quat_from_ypr_deg, quat_to_matrix
from lightamp.outputs.openxr.views import (
    Anchor,
    Fov,
    eye_views,
    fov_from_xr,
    gaze_in_head,
    head_from_eyes,
    head_pose,
    pose_from_posef,
    posef_from_pose,
)


def spec_projection(fov, near, far):
    """``XrMatrix4x4f_CreateProjectionFov`` of the OpenXR SDK's ``xr_linear.h`` for
    GRAPHICS_OPENGL, written out as there: 16 floats, column-major."""
    tan_left, tan_right = math.tan(fov.angle_left), math.tan(fov.angle_right)
    tan_down, tan_up = math.tan(fov.angle_down), math.tan(fov.angle_up)
    tan_width = tan_right - tan_left
    tan_height = tan_up - tan_down
    offset_z = near                                # OpenGL: z in [-w, w]
    m = [0.0] * 16
    m[0] = 2.0 / tan_width
    m[4] = 0.0
    m[8] = (tan_right + tan_left) / tan_width
    m[12] = 0.0
    m[1] = 0.0
    m[5] = 2.0 / tan_height
    m[9] = (tan_up + tan_down) / tan_height
    m[13] = 0.0
    m[2] = 0.0
    m[6] = 0.0
    m[10] = -(far + offset_z) / (far - near)
    m[14] = -(far * (near + offset_z)) / (far - near)
    m[3] = 0.0
    m[7] = 0.0
    m[11] = -1.0
    m[15] = 0.0
    return np.array(m).reshape(4, 4).T                # column-major → rows


angles = st.floats(0.05, 1.3)


@settings(max_examples=200, deadline=None)
@given(angles, angles, angles, angles, st.floats(0.01, 1.0), st.floats(2.0, 1e4))
def test_projection_is_the_specifications(left, right, up, down, near, far):
    xf = xr.Fovf(angle_left=-left, angle_right=right, angle_up=up, angle_down=-down)
    fov = fov_from_xr(xf)
    view = eye_views([((0, 0, 0), (0, 0, 0, 1), fov)], Anchor(), near=near, far=far,
                     sizes=[(320, 240)])[0]
    assert_allclose(view.projection(), spec_projection(xf, near, far), rtol=1e-6, atol=1e-9)


def test_projection_maps_the_frustum_edges_to_the_clip_cube():
    fov = Fov(left=-0.7, right=0.5, up=0.6, down=-0.8)     # asymmetric, like a real eye
    view = eye_views([((0, 0, 0), (0, 0, 0, 1), fov)], Anchor(), near=0.1, far=100.0,
                     sizes=[(320, 240)])[0]
    p = view.projection()
    for x, y, nx, ny in ((math.tan(-0.7), 0, -1, None), (math.tan(0.5), 0, 1, None),
                         (0, math.tan(0.6), None, 1), (0, math.tan(-0.8), None, -1)):
        for depth, nz in ((0.1, -1.0), (100.0, 1.0)):
            clip = p @ np.array([x * depth, y * depth, -depth, 1.0])
            ndc = clip[:3] / clip[3]
            if nx is not None:
                assert ndc[0] == pytest.approx(nx)
            if ny is not None:
                assert ndc[1] == pytest.approx(ny)
            assert ndc[2] == pytest.approx(nz)


def test_symmetric_fov_is_the_usual_frustum():
    from lightamp.core.transforms import frustum

    t = math.tan(math.radians(42.5))
    fov = Fov(left=-math.radians(42.5), right=math.radians(42.5),
              up=math.radians(44.6), down=-math.radians(44.6))
    view = eye_views([((0, 0, 0), (0, 0, 0, 1), fov)], Anchor(), near=0.05, far=500.0,
                     sizes=[(1, 1)])[0]
    tv = math.tan(math.radians(44.6))
    assert_allclose(view.projection(), frustum(-0.05 * t, 0.05 * t, -0.05 * tv, 0.05 * tv,
                                               0.05, 500.0), atol=1e-12)


def test_posef_round_trip_and_axes():
    q = quat_from_ypr_deg(30.0, -10.0, 5.0)
    posef = posef_from_pose((0.1, 1.6, -0.3), q)
    assert isinstance(posef, xr.Posef)
    p, q2 = pose_from_posef(posef)
    assert_allclose(p, (0.1, 1.6, -0.3), atol=1e-6)          # float32 in the struct
    assert_allclose(q2, q, atol=1e-6)
    # OpenXR: a pose with yaw +90° (turned left about +Y) looks down world −X, as ours does
    turned = xr.Posef(orientation=xr.Quaternionf(0, math.sin(math.pi / 4), 0,
                                                 math.cos(math.pi / 4)))
    _, qt = pose_from_posef(turned)
    assert_allclose(quat_to_matrix(qt) @ (0, 0, -1), (-1, 0, 0), atol=1e-6)
    assert_allclose(qt, quat_from_ypr_deg(90, 0, 0), atol=1e-6)


def test_anchor_places_the_reference_space():
    yaw180 = tuple(quat_from_ypr_deg(180.0, 0.0, 0.0))
    anchor = Anchor(position=(5.0, 1.7, 2.0), orientation=yaw180)
    p, q = anchor.apply((0.1, 0.0, -1.0), (0, 0, 0, 1))
    assert_allclose(p, (4.9, 1.7, 3.0), atol=1e-12)             # ahead of the space is +Z
    assert_allclose(quat_to_matrix(q) @ (0, 0, -1), (0, 0, 1), atol=1e-12)
    assert_allclose(anchor.direction((1, 0, 0)), (-1, 0, 0), atol=1e-12)
    ident = Anchor()
    p, q = ident.apply((1, 2, 3), quat_from_ypr_deg(10, 20, 30))
    assert_allclose(p, (1, 2, 3))
    assert_allclose(q, quat_from_ypr_deg(10, 20, 30), atol=1e-12)


def stereo(head_p, head_q, ipd, fovs):
    r = quat_to_matrix(head_q)
    return [(np.asarray(head_p) + s * ipd / 2 * r[:, 0], head_q, f)
            for s, f in zip((-1.0, 1.0), fovs, strict=True)]


def test_eye_views_from_a_stereo_pose():
    head_q = quat_from_ypr_deg(20.0, 10.0, 0.0)
    fov_l = Fov(left=-0.80, right=0.70, up=0.75, down=-0.78)
    fov_r = Fov(left=-0.70, right=0.80, up=0.75, down=-0.78)
    eyes = stereo((0.0, 0.0, 0.0), head_q, 0.064, (fov_l, fov_r))
    anchor = Anchor(position=(1.0, 1.7, 0.0), orientation=tuple(quat_from_ypr_deg(90, 0, 0)))
    left, right = eye_views(eyes, anchor, near=0.05, far=500.0, sizes=[(320, 240)] * 2)
    assert left.viewport == (0, 0, 320, 240) and left.fov == fov_l and right.fov == fov_r
    # the eyes are an IPD apart along the head's right axis, in the world
    wq = quat_to_matrix(anchor.orientation) @ quat_to_matrix(head_q)
    assert_allclose(np.asarray(right.position) - np.asarray(left.position), 0.064 * wq[:, 0],
                    atol=1e-12)
    assert_allclose((np.asarray(left.position) + np.asarray(right.position)) / 2,
                    (1.0, 1.7, 0.0), atol=1e-12)
    # a point 10 m ahead of the head lands where each eye's asymmetric frustum puts it
    target = np.array([1.0, 1.7, 0.0]) + 10.0 * (wq @ (0, 0, -1))
    for view, sign, fov in ((left, -1, fov_l), (right, 1, fov_r)):
        eye_pt = view.view_matrix() @ np.append(target, 1.0)
        assert_allclose(eye_pt[:3], (-sign * 0.032, 0.0, -10.0), atol=1e-9)
        clip = view.projection() @ eye_pt
        tl, tr = math.tan(fov.left), math.tan(fov.right)
        x_expected = (2 * (-sign * 0.0032) - (tr + tl)) / (tr - tl)
        assert clip[0] / clip[3] == pytest.approx(x_expected, abs=1e-9)


def test_head_from_the_view_space_and_from_the_eyes():
    q = quat_from_ypr_deg(-35.0, 5.0, 2.0)
    anchor = Anchor(position=(0.0, 1.7, 0.0))
    pose = head_pose(0.25, (0.01, 0.02, 0.03), q, anchor, gaze=(0, 0.1, -1))
    assert pose.t == 0.25
    assert_allclose(pose.position, (0.01, 1.72, 0.03))
    assert_allclose(pose.orientation, q, atol=1e-12)
    assert_allclose(np.linalg.norm(pose.gaze), 1.0)
    eyes = stereo((0.2, 0.0, -0.1), q, 0.064, (None, None))
    p, q2 = head_from_eyes([(e[0], e[1]) for e in eyes])
    assert_allclose(p, (0.2, 0.0, -0.1), atol=1e-12)
    assert_allclose(q2, q, atol=1e-12)
    with pytest.raises(ValueError, match="position"):
        head_pose(0.0, (math.nan, 0, 0), q, anchor)


def test_gaze_direction_in_head_coordinates():
    assert_allclose(gaze_in_head((0, 0, 0, 1)), (0, 0, -1))
    down = quat_from_axis_angle((1, 0, 0), -math.radians(30))   # eyes look 30° down
    assert_allclose(gaze_in_head(down), (0, -0.5, -math.sqrt(3) / 2), atol=1e-12)


def test_bad_fov_is_refused():
    with pytest.raises(ValueError):
        fov_from_xr(xr.Fovf(angle_left=0.5, angle_right=-0.5, angle_up=0.5, angle_down=-0.5))
    with pytest.raises(ValueError):
        fov_from_xr(xr.Fovf(angle_left=math.nan, angle_right=0.5, angle_up=0.5,
                            angle_down=-0.5))
