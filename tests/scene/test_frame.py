import numpy as np
import pytest
from numpy.testing import assert_allclose

from lightamp.core import Amplifier, Head, PointLight, Pose, SpotLight, presets
from lightamp.core.transforms import quat_from_ypr_deg
from lightamp.scene import FrameLoop, LightNode, Node, Scene


class SweepingHead:
    """A pose source whose yaw changes every frame (a different pose for each t)."""

    def __init__(self):
        self.calls = []

    def sample(self, t):
        self.calls.append(t)
        return Pose.make(t, (0.0, 1.7, 0.0), quat_from_ypr_deg(40.0 * np.sin(3 * t), 5 * t, 0))


def _scene():
    scene = Scene()
    heli = scene.add(Node("heli", translation=(0, 20, -30),
                          on_update=lambda n, t, dt: setattr(n, "translation",
                                                             (10 * np.cos(t), 20, -30))))
    lamp = heli.add(LightNode(presets.helicopter_lamp()))
    lamp.look_at((0, 1.7, 0))
    scene.add(LightNode(PointLight(position=(3, 2, -5), name="bulb")))
    scene.add(LightNode(SpotLight(position=(-3, 3, -4), direction=(0, -1, 0.2), name="spot")))
    return scene


def test_frame_k_intensities_come_from_frame_k_pose():
    scene, source = _scene(), SweepingHead()
    amp = presets.helicopter()
    seen = []
    loop = FrameLoop(scene, Head(), amp, source,
                     on_frame=lambda s: seen.append(s.effective.copy()))
    previous = None
    for k in range(12):
        t = k / 60
        state = loop.step(t, 1 / 60)
        assert state.index == k and state.pose.t == t
        # Evaluate directly: this frame's pose, this frame's light transforms.
        reference_head = Head.from_pose(source.sample(t))
        expected = amp.update(scene.lights(), reference_head, 1 / 60)
        assert_allclose(state.effective, expected, rtol=1e-12)
        assert_allclose([n.effective for n in scene.light_nodes()], expected, rtol=1e-12)
        assert_allclose(seen[-1], expected)  # the renderer callback sees the same frame
        if previous is not None:
            assert not np.allclose(expected, previous)  # the pose really changed
        previous = expected


def test_lights_are_moved_before_amplification():
    scene = _scene()
    head = Head.looking((0, 1.7, 0), (0, 0.3, -1))
    loop = FrameLoop(scene, head, presets.helicopter())
    state = loop.step(1.0, 0.1)
    lamp = scene.find("searchlight")
    assert_allclose(lamp.light.position, [10 * np.cos(1.0), 20, -30])
    assert_allclose(state.effective[0], presets.helicopter().update([lamp.light], head)[0])


def test_without_amplifier_effective_is_base_and_no_pose_keeps_head():
    scene = _scene()
    scene.find("bulb").light.enabled = False
    head = Head(position=(1, 2, 3))

    class Silent:
        def sample(self, t):
            return None

    state = FrameLoop(scene, head, None, Silent()).step(0.0, 0.0)
    assert_allclose(state.effective, [5.0, 0.0, 1.0])
    assert state.pose is None
    assert state.head is head


def test_bad_pose_is_dropped_and_last_good_held():
    scene = _scene()
    good = Pose.make(0.0, (1, 2, 3))
    bad = Pose(1.0, np.array([np.nan, 0, 0]), np.array([0, 0, 0, 1.0]))

    class Source:
        def sample(self, t):
            return good if t == 0 else bad

    loop = FrameLoop(scene, Head(), Amplifier(), Source())
    loop.step(0.0, 0.0)
    state = loop.step(1.0, 1.0)
    assert loop.dropped_poses == 1 and state.pose is None
    assert_allclose(state.head.position, [1, 2, 3])
    assert_allclose(loop.head.position, [1, 2, 3])
    assert np.all(np.isfinite(state.effective))


def test_run_and_bad_arguments():
    loop = FrameLoop(_scene(), Head(), Amplifier())
    states = list(loop.run(3, 0.5))
    assert [s.t for s in states] == [0.0, 0.5, 1.0]
    with pytest.raises(ValueError, match="dt"):
        loop.step(0.0, -1.0)
    with pytest.raises(ValueError, match="scene"):
        FrameLoop(object(), Head())
