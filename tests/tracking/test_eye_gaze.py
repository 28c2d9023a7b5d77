"""Eye-tracker gaze from a trace: the amplification follows the eyes, not the head."""

import math

import numpy as np

from lightamp import Amplifier, Head, PointLight
from lightamp.core import Pose
from lightamp.core.transforms import quat_from_ypr_deg
from lightamp.tracking import TraceSource, write_trace


def direction(yaw_deg):
    """Unit direction in head coordinates, yaw positive to the left (0 = straight ahead)."""
    a = math.radians(yaw_deg)
    return (-math.sin(a), 0.0, -math.cos(a))


EYE = (0.0, 1.7, 0.0)
AHEAD = PointLight(name="ahead", position=(0.0, 1.7, -5.0), intensity=1.0)
RIGHT = PointLight(name="right", position=(5 * math.sin(math.radians(30)), 1.7,
                                           -5 * math.cos(math.radians(30))), intensity=1.0)

# (head yaw, gaze yaw in head coordinates): 1) all ahead; 2) head ahead, eyes 30° right;
# 3) head turned 30° right, eyes 30° left in the head = still on the light ahead.
PHASES = [(0.0, 0.0), (0.0, -30.0), (-30.0, 30.0)]


def session(with_gaze):
    poses = []
    for k, (head, eyes) in enumerate(PHASES):
        for j in range(10):
            t = k + j / 10
            poses.append(Pose.make(t, EYE, quat_from_ypr_deg(head, 0, 0),
                                   direction(eyes) if with_gaze else None))
    return poses


def replay(path):
    src, amp = TraceSource(path), Amplifier()
    out = []
    for k in range(len(PHASES)):
        head = Head.from_pose(src.sample(k + 0.5))
        out.append(amp.update([AHEAD, RIGHT], head))
    return np.array(out)


def test_amplification_follows_the_eyes(tmp_path):
    write_trace(tmp_path / "eyes.csv", session(with_gaze=True))
    write_trace(tmp_path / "head.csv", session(with_gaze=False))
    eyes, head = replay(tmp_path / "eyes.csv"), replay(tmp_path / "head.csv")
    full = 2.0  # gain rule, point light on the fovea: 1 + gain_d · 1
    # Phase 1: looking ahead either way.
    assert eyes[0, 0] == full and head[0, 0] == full
    # Phase 2: the eyes turn to the right light while the head stays: it is amplified
    # instead of the one ahead; head tracking alone still amplifies the one ahead.
    assert eyes[1, 1] == full and eyes[1, 0] < 1.3
    assert head[1, 0] == full and head[1, 1] < 1.3
    # Phase 3: the head turns right but the eyes stay on the light ahead.
    assert eyes[2, 0] == full and eyes[2, 1] < 1.3
    assert head[2, 1] == full and head[2, 0] < 1.3


def test_gaze_is_in_head_coordinates(tmp_path):
    # The same head-relative gaze means a different world direction once the head turns.
    write_trace(tmp_path / "eyes.csv", session(with_gaze=True))
    src = TraceSource(tmp_path / "eyes.csv")
    head = Head.from_pose(src.sample(2.5))
    np.testing.assert_allclose(head.gaze_direction, (0, 0, -1), atol=1e-12)
    np.testing.assert_allclose(head.forward, direction(-30), atol=1e-12)
