"""Huge and tiny magnitudes normalise instead of overflowing into wrong values; wrong
types raise ValueError naming the field (the cases the reliability issue found)."""

import logging

import numpy as np
import pytest

import lightamp as la
from lightamp.core import PROFILES, Fov, Head, Pose, View, presets
from lightamp.core.transforms import compose, look_rotation, normalize, quat_to_matrix
from lightamp.core.view import stereo_views
from lightamp.scene import FrameLoop, LightNode, Scene

R2 = 2 ** -0.5


@pytest.mark.parametrize("scale", [1e300, 1e170, 1e-3])
def test_head_and_view_orientation_of_any_magnitude_is_the_same_rotation(scale):
    h = Head(orientation=(scale, 0, 0, scale))         # 90° about +X: looks up
    np.testing.assert_allclose(h.forward, (0, 1, 0), atol=1e-12)
    v = View((0, 0, 0), (scale, 0, 0, scale), Fov.symmetric(1.0, 0.8))
    np.testing.assert_allclose(v.orientation, (R2, 0, 0, R2), rtol=1e-12)
    h = Head.looking((0, 0, 0), (0, scale, 0), up=(0, 0, scale))
    np.testing.assert_allclose(h.forward, (0, 1, 0), atol=1e-12)


@pytest.mark.parametrize("scale", [1e300, 1e200, 1e-5])
def test_head_and_pose_normalise_huge_quaternions(scale):
    h = Head(position=(0, 1.7, 0), orientation=(scale, 0, 0, scale))
    np.testing.assert_allclose(h.orientation, (R2, 0, 0, R2), rtol=1e-15)
    p = Pose.make(0.0, (0, 0, 0), (scale, 0, 0, scale), gaze=(0, 0, -scale))
    np.testing.assert_allclose(p.orientation, (R2, 0, 0, R2), rtol=1e-15)
    np.testing.assert_allclose(p.gaze, (0, 0, -1))


@pytest.mark.parametrize("make", [
    lambda: Head(orientation=(1e-300, 0, 0, 1e-300)),
    lambda: View((0, 0, 0), (1e-300, 0, 0, 1e-300), Fov.symmetric(1.0, 0.8)),
    lambda: Pose.make(0.0, (0, 0, 0), (1e-300, 0, 0, 1e-300)),
])
def test_vanishing_quaternions_are_refused_naming_the_field(make):
    """Below 1e-9 a quaternion is taken for a zero (the documented rule), not guessed."""
    with pytest.raises(ValueError, match="orientation must be a .*non-zero"):
        make()


def test_normalize_compose_and_look_rotation_do_not_overflow():
    np.testing.assert_allclose(normalize([1e300, 0, 1e300]), (R2, 0, R2))
    np.testing.assert_allclose(normalize([1e-6, 0, -1e-6]), (R2, 0, -R2))
    np.testing.assert_array_equal(normalize([1e-320, 0, 0]), (0, 0, 0))   # below 1e-12
    np.testing.assert_array_equal(normalize([0.0, 0, 0]), (0, 0, 0))
    np.testing.assert_allclose(quat_to_matrix([1e300, 0, 0, 1e300]),
                               quat_to_matrix([1, 0, 0, 1]), atol=1e-15)
    np.testing.assert_allclose(compose(rotation=(1e300, 0, 0, 1e300)),
                               compose(rotation=(1, 0, 0, 1)), atol=1e-15)
    np.testing.assert_allclose(look_rotation((0, 0, -1e300), (0, 1e300, 0)), np.eye(3),
                               atol=1e-15)


def test_directional_light_with_a_huge_direction_keeps_it():
    light = la.DirectionalLight(direction=(1e300, 0, 0))
    assert light.direction == (1.0, 0.0, 0.0)
    light = la.SpotLight(position=(0, 0, 0), direction=(0, -1e200, 1e200), cutoff=30)
    np.testing.assert_allclose(light.direction, (0.0, -R2, R2))
    for tiny in ((0, 0, 0), (0, 1e-300, 0)):
        with pytest.raises(ValueError, match="direction must be a non-zero vector"):
            la.DirectionalLight(direction=tiny)


@pytest.mark.parametrize("field, value", [("ipd_m", "x"), ("convergence_m", "x"),
                                          ("ipd_m", [1, 2]), ("convergence_m", "")])
def test_stereo_numbers_of_the_wrong_type_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        stereo_views(Head(), Fov.symmetric(1.0, 0.8), **{field: value})
    with pytest.raises(ValueError, match=field):
        PROFILES["v8"].views(Head(), **{field: value})


@pytest.mark.parametrize("field, value", [("near", "x"), ("far", None), ("near", [1])])
def test_view_numbers_of_the_wrong_type_name_the_field(field, value):
    with pytest.raises(ValueError, match=f"view: {field} must be a number"):
        View((0, 0, 0), (0, 0, 0, 1), Fov.symmetric(1.0, 0.8), **{field: value})


@pytest.mark.parametrize("lights", [None, 5, "lights", {"a": 1}])
def test_amplifier_update_with_no_lights_names_them(lights):
    with pytest.raises(ValueError, match="Amplifier: lights must be"):
        presets.helicopter().update(lights, Head(), 1 / 60)


@pytest.mark.parametrize("dt", [None, "x", [1]])
def test_amplifier_update_dt_of_the_wrong_type_names_it(dt):
    with pytest.raises(ValueError, match="dt must be a number"):
        presets.helicopter().update([la.PointLight()], Head(), dt)


@pytest.mark.parametrize("head", [None, 3, "head"])
def test_amplifier_update_without_a_head_names_it(head):
    with pytest.raises(ValueError, match="head must be a lightamp Head"):
        presets.helicopter().update([la.PointLight()], head, 1 / 60)


class _Fixed:
    def __init__(self, pose):
        self.pose = pose

    def sample(self, t):
        return self.pose


@pytest.mark.parametrize("pose", [
    Pose(0.0, np.array([np.nan, 0, 0]), np.array([0, 0, 0, 1.0])),
    Pose(0.0, np.zeros(3), np.array([np.nan, 0, 0, 1.0])),
    Pose(0.0, np.zeros(3), np.array([0, 0, 0, 1.0]), np.array([np.inf, 0, 0])),
    Pose(float("nan"), np.zeros(3), np.array([0, 0, 0, 1.0])),
    Pose(0.0, np.full(3, 1e300), np.array([0, 0, 0, 1.0])),
    Pose(0.0, np.zeros(2), np.array([0, 0, 0, 1.0])),
    "not a pose",
])
def test_a_bad_pose_from_an_unguarded_source_never_passes_the_frame_loop(pose, caplog):
    scene = Scene()
    scene.add(LightNode(la.PointLight(position=(0, 1.7, -3))))
    loop = FrameLoop(scene, Head(position=(0, 1.7, 0)), presets.helicopter(),
                     pose_source=_Fixed(pose))
    with caplog.at_level(logging.WARNING, logger="lightamp.scene"):
        state = loop.step(0.0, 1 / 60)
        loop.step(1 / 60, 1 / 60)
    assert state.pose is None and loop.dropped_poses == 2
    np.testing.assert_array_equal(loop.head.position, (0, 1.7, 0))
    assert np.isfinite(state.effective).all()
    warnings = [r for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "dropped a pose" in warnings[0].getMessage()
