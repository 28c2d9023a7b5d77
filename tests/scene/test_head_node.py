"""The head node: a core Head riding on the scene graph (tracking space = node frame)."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lightamp.core import PROFILES, Amplifier, Head, PointLight, Pose
from lightamp.core.transforms import quat_from_axis_angle
from lightamp.scene import FrameLoop, HeadNode, LightNode, Node, Scene

Y = (0.0, 1.0, 0.0)


def _yaw(deg):
    return quat_from_axis_angle(Y, np.radians(deg))


def _rot_y(deg):
    """Rotation about +Y written out by hand (independent of the quaternion code)."""
    c, s = np.cos(np.radians(deg)), np.sin(np.radians(deg))
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _forward_at_yaw(deg):
    # local −Z turned by a right-handed yaw about +Y
    return np.array([-np.sin(np.radians(deg)), 0.0, -np.cos(np.radians(deg))])


class Script:
    """A pose source returning given poses by frame time."""

    def __init__(self, poses):
        self.poses = poses

    def sample(self, t):
        return self.poses(t)


def test_head_under_a_translated_rotated_parent_gets_the_composed_world_pose():
    scene = Scene()
    platform = scene.add(Node("platform", translation=(5, 0, -2), rotation=_yaw(90)))
    node = platform.add(HeadNode(Head(), name="head", translation=(0, 1.7, -1)))
    scene.update(0.0, 0.0)
    v = node.head
    # +90° about +Y maps (0, 1.7, -1) to (-1, 1.7, 0) and local −Z to world −X.
    assert_allclose(v.position, [4, 1.7, -2], atol=1e-12)
    assert_allclose(v.forward, [-1, 0, 0], atol=1e-12)
    assert_allclose(v.up, [0, 1, 0], atol=1e-12)
    assert v.gaze is None and np.array_equal(v.gaze_direction, v.forward)
    # the view matrix puts a point 3 m ahead of the head straight down eye −Z
    ahead = np.append(v.position + 3 * np.array([-1.0, 0, 0]), 1.0)
    assert_allclose(PROFILES["v8"].view(v).view_matrix() @ ahead, [0, 0, -3, 1], atol=1e-12)

    # moving the platform moves the head at the next update
    platform.translation = (0, 0, 0)
    platform.rotation = _yaw(180)
    scene.update(1.0, 1.0)
    v = node.head
    assert_allclose(v.position, [0, 1.7, 1], atol=1e-12)
    assert_allclose(v.forward, [0, 0, 1], atol=1e-12)


def test_scaled_parent_scales_the_offset_but_the_head_stays_a_rotation():
    scene = Scene()
    platform = scene.add(Node("platform", scale=(2, 1, 3), rotation=_yaw(30)))
    node = platform.add(HeadNode(translation=(1, 1, 1)))
    scene.update(0.0, 0.0)
    r = node.head.rotation
    assert_allclose(node.head.position, _rot_y(30) @ [2, 1, 3], atol=1e-12)
    assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    assert_allclose(node.head.forward, _forward_at_yaw(30), atol=1e-12)


def test_tracked_pose_applies_relative_to_the_node():
    scene = Scene()
    platform = scene.add(Node("platform", translation=(5, 0, -2), rotation=_yaw(90)))
    node = platform.add(HeadNode(name="head"))
    gaze_head = _forward_at_yaw(10)                  # eyes 10° left of the head's forward
    pose = Pose.make(0.0, (0.3, 1.6, 0.2), _yaw(30), gaze=gaze_head)
    loop = FrameLoop(scene, node, None, Script(lambda t: pose))
    state = loop.step(0.0, 0.0)
    v = node.head
    assert state.head is v and state.pose is pose
    assert_allclose(v.position, np.array([5, 0, -2]) + _rot_y(90) @ [0.3, 1.6, 0.2],
                    atol=1e-12)
    assert_allclose(v.position, [5.2, 1.6, -2.3], atol=1e-12)
    assert_allclose(v.forward, _forward_at_yaw(120), atol=1e-12)   # 90° node + 30° head
    assert_allclose(v.gaze, _forward_at_yaw(130), atol=1e-12)      # + 10° eyes
    assert_allclose(node.tracked.position, [0.3, 1.6, 0.2])

    # the same pose on a bare head is taken as a world pose
    bare = FrameLoop(Scene(), Head(), None, Script(lambda t: pose)).step(0.0, 0.0).head
    assert_allclose(bare.position, [0.3, 1.6, 0.2])
    assert not np.allclose(bare.position, v.position)


def test_amplifier_uses_the_composed_pose_of_the_same_frame():
    """A lamp 10 m to the world's −X is in the gaze only once the platform has turned 90°
    (at t = 0.5 s); the head sways within the node's frame every frame. Frame k's
    intensities must equal an amplification for frame k's composed pose, worked out here
    by hand, with no frame of lag when the platform turns."""
    dt = 0.1

    def platform_yaw(t):
        return 90.0 if t >= 0.5 - 1e-9 else 0.0

    def head_yaw(t):
        return 12.0 * np.sin(7.0 * t)

    def head_position(t):
        return np.array([0.1 * np.sin(3 * t), 1.7, 0.05 * t])

    scene = Scene()
    platform = scene.add(Node("platform", on_update=lambda n, t, _dt: setattr(
        n, "rotation", _yaw(platform_yaw(t)))))
    node = platform.add(HeadNode(Head(), name="head"))
    lamp = scene.add(LightNode(PointLight(position=(-10, 1.7, 0), intensity=2.0,
                                          name="lamp")))
    amp = Amplifier(gain_d=1.0)
    source = Script(lambda t: Pose.make(t, head_position(t), _yaw(head_yaw(t))))
    loop = FrameLoop(scene, node, amp, source)

    values, turned = [], []
    for k in range(10):
        t = k * dt
        state = loop.step(t, dt)
        r = _rot_y(platform_yaw(t))
        reference = Head.looking(r @ head_position(t), _forward_at_yaw(
            platform_yaw(t) + head_yaw(t)))
        expected = amp.update([lamp.light], reference, dt)
        assert_allclose(state.effective, expected, rtol=1e-12)
        assert_allclose(node.head.position, reference.position, atol=1e-12)
        assert lamp.effective == state.effective[0]
        values.append(float(state.effective[0]))
        turned.append(platform_yaw(t) > 0)
    values, turned = np.array(values), np.array(turned)
    assert turned[5] and not turned[4]
    assert np.all(values[~turned] < 1.05 * 2.0)     # out of the gaze: about its base
    assert np.all(values[turned] > 1.5 * 2.0)       # in the gaze from the turning frame on
    assert len(set(np.round(values[turned], 9))) > 1  # and each frame's head pose matters


def test_update_hook_moves_the_head_node():
    scene = Scene()

    def drive(node, t, dt):
        node.translation = (2.0 * t, 1.7, 0.0)
        node.rotation = _yaw(45.0 * t)

    node = scene.add(HeadNode(name="head", on_update=drive))
    loop = FrameLoop(scene, None, None)     # the scene's only head node
    assert loop.head_node is node and loop.head is node.head
    for t in (0.0, 1.0, 2.0):
        state = loop.step(t, 1.0)
        assert_allclose(state.head.position, [2.0 * t, 1.7, 0.0], atol=1e-12)
        assert_allclose(state.head.forward, _forward_at_yaw(45.0 * t), atol=1e-12)


def test_head_node_keeps_a_world_placed_head_and_its_gaze():
    v = Head.looking((1, 2, 3), (1, 0, -1), gaze=(1, 0.2, -1))
    scene = Scene()
    node = scene.add(HeadNode(v))
    scene.update(0.0, 0.0)
    assert_allclose(node.head.position, v.position, atol=1e-12)
    assert_allclose(node.head.forward, v.forward, atol=1e-12)
    assert_allclose(node.head.gaze, v.gaze, atol=1e-12)
    assert scene.find("head") is node


def test_frameloop_with_a_head_node_takes_poses_through_the_node():
    scene = Scene()
    platform = scene.add(Node("platform", translation=(0, 0, -10)))
    node = platform.add(HeadNode(name="head"))
    loop = FrameLoop(scene, None, None, Script(lambda t: Pose.make(t, (0, 1.7, 0))))
    assert loop.head_node is scene.find("head")
    loop.step(0.0, 0.0)
    assert_allclose(loop.head.position, [0, 1.7, -10])
    with pytest.raises(ValueError, match=r"the head is HeadNode 'head''s; move the node"):
        loop.head = Head()
    assert node.head is loop.head


def test_bad_tracked_pose_is_dropped_and_held_relative_to_the_moving_node():
    scene = Scene()
    platform = scene.add(Node("platform", on_update=lambda n, t, dt: setattr(
        n, "translation", (t, 0, 0))))
    node = platform.add(HeadNode(name="head"))
    good = Pose.make(0.0, (0, 1.7, 0))
    bad = Pose(1.0, np.array([0, np.nan, 0]), np.array([0, 0, 0, 1.0]))
    loop = FrameLoop(scene, node, Amplifier(), Script(lambda t: good if t == 0 else bad))
    loop.step(0.0, 0.0)
    state = loop.step(1.0, 1.0)
    assert loop.dropped_poses == 1 and state.pose is None
    assert node.tracked is good
    assert_allclose(node.head.position, [1, 1.7, 0])


def test_bad_input_names_the_node_and_field():
    with pytest.raises(ValueError, match=r"HeadNode 'head': head must be a lightamp Head"):
        HeadNode(object(), name="head")
    with pytest.raises(ValueError, match=r"HeadNode 'head': translation must be finite"):
        HeadNode(name="head", translation=(0, np.inf, 0))
    node = HeadNode(name="head")
    with pytest.raises(ValueError, match=r"HeadNode 'head': tracked pose must be a Pose"):
        node.track((0, 1.7, 0))
    bad = Pose(2.0, np.array([0, 0, 0.0]), np.array([0, 0, 0, 0.0]))
    with pytest.raises(ValueError, match=r"HeadNode 'head': tracked pose at t=2.0: "
                                         r"orientation"):
        node.track(bad)
    no_gaze = Pose(2.0, np.zeros(3), np.array([0, 0, 0, 1.0]), np.zeros(3))
    with pytest.raises(ValueError, match=r"HeadNode 'head': tracked pose .*gaze"):
        node.track(no_gaze)
    with pytest.raises(ValueError, match=r"HeadNode 'head' is not in the scene"):
        FrameLoop(Scene(), node)
    with pytest.raises(ValueError, match=r"exactly one HeadNode; it holds 0"):
        FrameLoop(Scene(), None)
    scene = Scene()
    scene.add(HeadNode(name="a"))
    scene.add(HeadNode(name="b"))
    with pytest.raises(ValueError, match=r"exactly one HeadNode; it holds 2"):
        FrameLoop(scene, None)
    with pytest.raises(ValueError, match=r"head must be a Head or a HeadNode"):
        FrameLoop(Scene(), "head")
    with pytest.raises(ValueError, match=r"FrameLoop: head must be a Head"):
        FrameLoop(Scene(), Head()).head = "head"
    # a node removed from the scene after the loop was built
    scene = Scene()
    node = scene.add(HeadNode(name="head"))
    loop = FrameLoop(scene, node)
    scene.root.remove(node)
    with pytest.raises(ValueError, match=r"HeadNode 'head' is no longer in the scene"):
        loop.step(0.0, 0.0)
