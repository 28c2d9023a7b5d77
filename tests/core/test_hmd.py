"""Head pose, HMD profiles and per-eye matrices."""

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

import lightamp as la
from lightamp.core import transforms as tf


@pytest.mark.parametrize(("name", "h", "v"), [("v8", 49.6, 38.2), ("5dt800", 32.5, 24.6)])
def test_paper_hmds_fov_from_diagonal(name, h, v):
    p = la.PROFILES[name]
    assert p.h_fov_deg == pytest.approx(h, abs=0.05)
    assert p.v_fov_deg == pytest.approx(v, abs=0.05)
    assert p.diag_fov_deg == pytest.approx(p.diagonal_fov_deg)


def test_current_headsets_present():
    assert {"quest2", "quest3", "index", "vivepro2"} <= set(la.PROFILES)
    assert la.PROFILES["quest3"].h_fov_deg == pytest.approx(110.0)


def test_orientation_inputs_agree():
    q = tf.quat_from_ypr_deg(30, -10, 5)
    a = la.Head(orientation=q)
    m = np.eye(4)
    m[:3, :3] = tf.quat_to_matrix(q)
    b = la.Head.from_matrix(m)
    c = la.Head.looking((0, 0, 0), a.forward, a.up)
    for v in (b, c):
        assert_allclose(v.rotation, a.rotation, atol=1e-12)


def test_ypr_round_trip_and_signs():
    q = tf.quat_from_ypr_deg(90, 0, 0)
    assert_allclose(tf.quat_to_matrix(q) @ [0, 0, -1], [-1, 0, 0], atol=1e-12)  # yaw left
    q = tf.quat_from_ypr_deg(0, 30, 0)
    assert tf.quat_to_matrix(q)[1, 2] < 0 and (tf.quat_to_matrix(q) @ [0, 0, -1])[1] > 0
    assert_allclose(tf.ypr_deg_from_quat(tf.quat_from_ypr_deg(20, -35, 12)), [20, -35, 12])


def test_view_matrix_puts_eye_at_origin_looking_down_minus_z():
    v = la.PROFILES["v8"].view(la.Head.looking((1, 2, 3), (1, 0, 0)))
    m = v.view_matrix()
    assert_allclose(tf.transform_points(m, [1, 2, 3]), [0, 0, 0], atol=1e-12)
    assert_allclose(tf.transform_points(m, [5, 2, 3]), [0, 0, -4], atol=1e-12)


def test_eyes_offset_by_ipd_along_right():
    left, right = la.PROFILES["v8"].views(la.Head.looking((0, 0, 0), (0, 0, -1)), ipd_m=0.064)
    assert_allclose(left.position, [-0.032, 0, 0])
    assert_allclose(right.position, [0.032, 0, 0])


def test_projection_matches_profile_fov():
    profile = la.PROFILES["v8"]
    proj = profile.view(la.Head()).projection()
    th, tv = profile.tan_half_fov
    corner = proj @ np.array([th, tv, -1.0, 1.0])
    assert_allclose(corner[:2] / corner[3], [1.0, 1.0])


def test_off_axis_zero_disparity_at_convergence():
    views = la.PROFILES["v8"].views(la.Head(), ipd_m=0.064, convergence_m=2.0)
    p = np.array([0.0, 0.0, -2.0, 1.0])
    xs = []
    for view in views:
        clip = view.projection() @ view.view_matrix() @ p
        xs.append(clip[0] / clip[3])
    assert_allclose(xs[0], xs[1], atol=1e-12)


def test_near_point_disparity_sign_with_parallel_axes():
    views = la.PROFILES["v8"].views(la.Head(), ipd_m=0.064)
    p = np.array([0.0, 0.0, -0.5, 1.0])
    x = {}
    for eye, view in zip(("left", "right"), views, strict=True):
        clip = view.projection() @ view.view_matrix() @ p
        x[eye] = clip[0] / clip[3]
    assert x["left"] > 0 > x["right"]          # seen right of centre by the left eye


def test_apply_pose_turns_head_gaze_to_world():
    pose = la.Pose.make(0.0, (0, 1.7, 0), tf.quat_from_ypr_deg(90, 0, 0), gaze=(1, 0, -1))
    v = la.Head.from_pose(pose)
    assert_allclose(v.gaze, [-1 / math.sqrt(2), 0, -1 / math.sqrt(2)], atol=1e-12)


def test_pose_make_rejects_nan():
    with pytest.raises(ValueError, match="position"):
        la.Pose.make(0.0, (0, math.nan, 0))


def test_slerp_endpoints_and_midpoint():
    q0 = tf.quat_from_ypr_deg(0, 0, 0)
    q1 = tf.quat_from_ypr_deg(90, 0, 0)
    assert_allclose(tf.quat_slerp(q0, q1, 0.0), q0, atol=1e-12)
    assert_allclose(tf.quat_slerp(q0, q1, 1.0), q1, atol=1e-12)
    assert_allclose(tf.ypr_deg_from_quat(tf.quat_slerp(q0, q1, 0.5)), [45, 0, 0], atol=1e-9)


def test_quat_matrix_round_trip():
    rng = np.random.default_rng(0)
    for q in rng.normal(size=(50, 4)):
        q /= np.linalg.norm(q)
        q = q if q[3] >= 0 else -q
        assert_allclose(tf.quat_from_matrix(tf.quat_to_matrix(q)), q, atol=1e-9)
