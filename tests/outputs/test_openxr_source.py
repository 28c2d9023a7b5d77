"""The headset as a pose source: one pose per frame, bad ones dropped and counted."""

import math

import numpy as np

from lightamp.core.pose import Pose
from lightamp.outputs.openxr.source import XrHeadSource
from lightamp.tracking import FilteredSource, TraceRecorder


def test_pushed_pose_is_sampled_once():
    src = XrHeadSource()
    pose = Pose.make(0.0, (0, 1.7, 0))
    src.push(pose)
    got = src.sample(0.0)
    assert got is not None and np.allclose(got.position, (0, 1.7, 0))
    assert src.sample(0.0) is None                # nothing new until the next frame
    src.push(None)                                # the runtime lost tracking
    assert src.sample(0.05) is None


def test_bad_runtime_poses_are_dropped_and_counted():
    src = XrHeadSource()
    src.push(Pose.make(0.0, (0, 1.7, 0)))
    assert src.sample(0.0) is not None
    src.push(Pose(0.05, np.array([math.nan, 0, 0]), np.array([0, 0, 0, 1.0])))
    assert src.sample(0.05) is None
    src.push(Pose.make(0.10, (3.0, 1.7, 0)))      # 3 m in 0.1 s: not a head
    assert src.sample(0.10) is None
    assert src.stats.dropped == {"nonfinite": 1, "jump": 1}
    assert src.guard.last.t == 0.0                # the last good pose is held


def test_filter_and_recorder_wrap_it():
    src = XrHeadSource()
    rec = TraceRecorder(FilteredSource(src))
    for k in range(5):
        src.push(Pose.make(k * 0.05, (0.001 * k, 1.7, 0), (0, math.sin(0.01 * k), 0,
                                                           math.cos(0.01 * k))))
        rec.sample(k * 0.05)
    assert [p.t for p in rec.poses] == [k * 0.05 for k in range(5)]
    assert rec.stats is src.stats
