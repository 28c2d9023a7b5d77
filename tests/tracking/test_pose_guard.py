"""The guard: bad samples are dropped and counted, the last good pose held, never a NaN."""

import logging

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from lightamp.core import Pose
from lightamp.core.transforms import quat_from_ypr_deg
from lightamp.tracking import GuardedSource, PoseGuard, SourceStats


class ListSource:
    """A source that plays back a fixed list of samples, one per call (None = nothing new)."""

    def __init__(self, samples):
        self.samples = list(samples)
        self.closed = False

    def sample(self, t):
        return self.samples.pop(0) if self.samples else None

    def close(self):
        self.closed = True


def raw(t, p=(0, 1.7, 0), q=(0, 0, 0, 1), g=None):
    """A Pose built without validation, as a buggy tracker driver might."""
    return Pose(t, np.asarray(p, float), np.asarray(q, float),
                None if g is None else np.asarray(g, float))


def test_drops_each_kind_and_holds_last_good(caplog):
    good0 = raw(0.00)
    good1 = raw(0.02, p=(0.01, 1.7, 0), q=quat_from_ypr_deg(2, 0, 0))
    bad = [
        raw(0.03, p=(np.nan, 1.7, 0)),                 # nonfinite
        raw(0.04, q=(0, 0, 0, 0)),                     # nonfinite (zero quaternion)
        raw(0.05, g=(np.inf, 0, -1)),                  # nonfinite gaze
        raw(0.06, p=(1e300, 0, 0)),                    # range
        raw(0.01),                                     # order
        raw(0.02, p=(0.01, 1.7, 0), q=quat_from_ypr_deg(2, 0, 0)),  # duplicate
        raw(0.07, p=(3.0, 1.7, 0)),                    # jump: 3 m in 50 ms
        raw(0.08, q=quat_from_ypr_deg(120, 0, 0)),     # jump: 118° in 60 ms
    ]
    good2 = raw(0.10, p=(0.02, 1.7, 0), q=quat_from_ypr_deg(3, 0, 0))
    src = GuardedSource(ListSource([good0, good1, *bad, good2]), name="test tracker",
                        resync_after=None)
    with caplog.at_level(logging.WARNING, logger="lightamp.tracking"):
        out = [src.sample(i / 60) for i in range(10)]
        held = src.last
        out += [src.sample(i / 60) for i in range(10, 12)]
    assert out[0] is not None and out[1] is not None
    assert all(o is None for o in out[2:10])
    assert held is out[1]
    assert out[10] is not None and out[10].t == 0.10
    assert out[11] is None  # the inner source has nothing new
    s = src.stats
    assert s.received == 11 and s.accepted == 3
    assert dict(s.dropped) == {"nonfinite": 3, "range": 1, "order": 1, "duplicate": 1,
                               "jump": 2}
    assert s.as_dict()["dropped_total"] == 8
    # The first drop of each reason is logged, naming the source.
    warned = [r.getMessage() for r in caplog.records]
    assert any("test tracker" in m and "jump" in m for m in warned)
    assert "dropped" in s.summary() and "jump=2" in s.summary()
    src.close()
    assert src.source.closed


def test_output_is_normalised():
    src = GuardedSource(ListSource([raw(0, q=(0, 0, 0, 7), g=(0, 0, -3))]))
    pose = src.sample(0)
    assert_allclose(pose.orientation, (0, 0, 0, 1))
    assert_allclose(pose.gaze, (0, 0, -1))


def test_resync_follows_a_recentred_tracker():
    # The tracker is re-centred: the head "jumps" 2 m and stays there. After resync_after
    # consistent samples the guard follows it instead of holding the old pose for ever.
    far = [raw(0.1 + k / 60, p=(2.0 + 0.001 * k, 1.7, 0)) for k in range(6)]
    src = GuardedSource(ListSource([raw(0.0), *far]), resync_after=4)
    out = [src.sample(0) for _ in range(7)]
    assert [o is not None for o in out] == [True, False, False, False, True, True, True]
    assert src.stats.resyncs == 1 and src.stats.dropped["jump"] == 3
    # Inconsistent garbage never resyncs.
    rng = np.random.default_rng(1)
    junk = [raw(0.1 + k / 60, p=rng.uniform(-100, 100, 3)) for k in range(50)]
    src2 = GuardedSource(ListSource([raw(0.0), *junk]), resync_after=4)
    assert sum(src2.sample(0) is not None for _ in range(51)) == 1
    assert src2.stats.resyncs == 0


def test_source_raising_is_a_drop():
    class Broken:
        def sample(self, t):
            raise ValueError("checksum")

    src = GuardedSource(Broken())
    assert src.sample(0) is None
    assert src.stats.dropped["parse"] == 1


@pytest.mark.parametrize("kwargs, message", [
    ({"max_speed_mps": 0}, "max_speed_mps"),
    ({"max_angular_speed_dps": float("nan")}, "max_angular_speed_dps"),
    ({"resync_after": 0}, "resync_after"),
])
def test_bad_limits(kwargs, message):
    with pytest.raises(ValueError, match=message):
        PoseGuard(SourceStats(), **kwargs)


floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
vec = lambda n: st.lists(floats, min_size=n, max_size=n)  # noqa: E731


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(floats, vec(3), vec(4), st.one_of(st.none(), vec(3))),
                min_size=1, max_size=8))
def test_no_nan_ever_passes(samples):
    guard = PoseGuard(SourceStats(), resync_after=2)
    for t, p, q, g in samples:
        out = guard.offer(raw(t, p, q, g))
        for pose in (out, guard.last):
            if pose is None:
                continue
            assert np.isfinite(pose.t)
            assert np.all(np.isfinite(pose.position))
            assert np.all(np.abs(pose.position) <= 1e4)
            assert abs(np.linalg.norm(pose.orientation) - 1) < 1e-9
            if pose.gaze is not None:
                assert abs(np.linalg.norm(pose.gaze) - 1) < 1e-9
    s = guard.stats
    assert s.received == len(samples) == s.accepted + s.dropped_total
