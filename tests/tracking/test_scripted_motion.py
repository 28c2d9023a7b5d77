"""Scripted head motion: keyframes are hit, motion is continuous, slerp takes the short arc."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lightamp.core.transforms import quat_from_ypr_deg, quat_to_matrix, ypr_deg_from_quat
from lightamp.tracking import Keyframe, ScriptedMotion, look_around
from lightamp.tracking.base import quat_angle

FORWARD = np.array([0.0, 0.0, -1.0])


def forward(q):
    return quat_to_matrix(q) @ FORWARD


def motion(ease="smoothstep"):
    return ScriptedMotion([
        Keyframe(t=0.0, position=(0, 1.7, 0), ypr_deg=(0, 0, 0), gaze=(0, 0, -1)),
        Keyframe(t=1.0, position=(0.3, 1.6, -0.2), ypr_deg=(40, 10, 0), gaze=(0.2, 0, -1)),
        Keyframe(t=2.5, position=(0.1, 1.8, 0.4), ypr_deg=(-30, -5, 8), gaze=(0, 0.3, -1)),
        Keyframe(t=3.0, position=(0, 1.7, 0), orientation=(0, 0, 0, 1), gaze=(0, 0, -1)),
    ], ease=ease)


@pytest.mark.parametrize("ease", ["smoothstep", "linear"])
def test_hits_keyframes(ease):
    m = motion(ease)
    for i, t in enumerate(m.times):
        pose = m.sample(t)
        assert pose.t == t
        assert_allclose(pose.position, m.positions[i], atol=1e-12)
        assert quat_angle(pose.orientation, m.orientations[i]) < 1e-6
        assert_allclose(pose.gaze, m.gazes[i], atol=1e-9)
    assert_allclose(ypr_deg_from_quat(m.sample(1.0).orientation), (40, 10, 0), atol=1e-6)


@pytest.mark.parametrize("ease", ["smoothstep", "linear"])
def test_continuous(ease):
    m = motion(ease)
    ts = np.linspace(-0.5, 3.5, 4001)  # 1 ms steps
    poses = [m.sample(t) for t in ts]
    pairs = list(zip(poses[:-1], poses[1:], strict=True))
    dp = [np.linalg.norm(b.position - a.position) for a, b in pairs]
    da = [quat_angle(a.orientation, b.orientation) for a, b in pairs]
    # Fastest keyframe segment: ~70° in 1 s; at 1 ms steps nothing may jump by > 0.5°.
    assert max(dp) < 2e-3
    assert max(da) < np.radians(0.5)
    for p in poses:
        assert_allclose(np.linalg.norm(p.orientation), 1.0, atol=1e-12)
        assert_allclose(np.linalg.norm(p.gaze), 1.0, atol=1e-12)


def test_smoothstep_comes_to_rest_at_keyframes():
    m = motion("smoothstep")
    h = 1e-4
    # Angular speed just before and after the keyframe at t=1 is ~0 (eased), mid-segment not.
    near = quat_angle(m.sample(1.0 - h).orientation, m.sample(1.0).orientation) / h
    mid = quat_angle(m.sample(0.5).orientation, m.sample(0.5 + h).orientation) / h
    assert near < 0.01 * mid


def test_slerp_is_shortest_arc():
    # From yaw 170° to yaw -170°: the short way is 20° through 180°, not 340° through 0°.
    m = ScriptedMotion([Keyframe(t=0, ypr_deg=(170, 0, 0)), Keyframe(t=1, ypr_deg=(-170, 0, 0))],
                       ease="linear")
    mid = m.sample(0.5)
    assert_allclose(forward(mid.orientation), forward(quat_from_ypr_deg(180, 0, 0)), atol=1e-9)
    # And the same with the second keyframe given as the negated quaternion.
    q1 = -quat_from_ypr_deg(-170, 0, 0)
    m2 = ScriptedMotion([Keyframe(t=0, ypr_deg=(170, 0, 0)), Keyframe(t=1, orientation=q1)])
    total = sum(quat_angle(m2.sample(a).orientation, m2.sample(a + 0.01).orientation)
                for a in np.arange(0, 1, 0.01))
    assert total == pytest.approx(np.radians(20), rel=1e-3)


def test_clamps_outside_range():
    m = motion()
    for t, i in ((-10.0, 0), (-0.001, 0), (3.001, -1), (1e6, -1)):
        pose = m.sample(t)
        assert pose.t == t
        assert_allclose(pose.position, m.positions[i])
        assert quat_angle(pose.orientation, m.orientations[i]) < 1e-9


def test_single_keyframe_is_still():
    m = ScriptedMotion([{"t": 0.0, "position": (1, 2, 3), "ypr_deg": (10, 0, 0)}])
    assert_allclose(m.sample(-5).position, (1, 2, 3))
    assert_allclose(m.sample(5).orientation, quat_from_ypr_deg(10, 0, 0))


@pytest.mark.parametrize("frames, message", [
    ([], "at least one"),
    ([Keyframe(t=0, ypr_deg=(0, 0, 0)), Keyframe(t=0, ypr_deg=(0, 0, 0))], "keyframe 1: t=0"),
    ([Keyframe(t=0, ypr_deg=(0, 0, 0)), Keyframe(t=1, ypr_deg=(np.nan, 0, 0))],
     "keyframe 1: ypr_deg must be finite"),
    ([Keyframe(t=0, orientation=(0, 0, 0, 0))], "keyframe 0: orientation must be a non-zero"),
    ([Keyframe(t=0)], "keyframe 0: give exactly one"),
    ([Keyframe(t=0, ypr_deg=(0, 0, 0), gaze=(0, 0, -1)), Keyframe(t=1, ypr_deg=(0, 0, 0))],
     "keyframe 1: gaze must be given on every keyframe"),
    ([{"t": 0, "ypr": (0, 0, 0)}], "keyframe 0: unknown field"),
])
def test_bad_keyframes_name_the_item(frames, message):
    with pytest.raises(ValueError, match=message):
        ScriptedMotion(frames)


def test_look_around_reaches_and_holds_targets():
    targets = [(0.0, 0.0, 0.0), (1.0, 30.0, 10.0), (2.5, -20.0, 20.0)]
    m = look_around(targets, position=(0, 1.7, 0), dwell_s=0.25)
    for t, yaw, pitch in targets:
        for dt in (0.0, 0.1, 0.25):  # reached at t, held for the dwell
            ypr = ypr_deg_from_quat(m.sample(t + dt).orientation)
            assert_allclose(ypr, (yaw, pitch, 0.0), atol=1e-6)
    assert_allclose(m.sample(1.7).position, (0, 1.7, 0))
    # Positive yaw turns left (toward -X), positive pitch looks up (+Y).
    f = forward(m.sample(1.0).orientation)
    assert f[0] < 0 and f[1] > 0
    with pytest.raises(ValueError, match="target 1"):
        look_around([(0, 0, 0), (0.1, 10, 0)], dwell_s=0.2)
    with pytest.raises(ValueError, match="target 0"):
        look_around([(0, 0)])
