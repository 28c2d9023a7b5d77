"""Trace files: round trips, deterministic replay, strict errors with file+line+field,
atomic writes, and recording a running source."""

import os

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lightamp.core import Pose
from lightamp.tracking import (
    TraceError,
    TraceRecorder,
    TraceSource,
    look_around,
    read_trace,
    write_trace,
)
from lightamp.tracking.base import quat_angle


def session(n=50, gaze=True, seed=3):
    """A wandering head with an eye tracker that loses the eyes now and then."""
    rng = np.random.default_rng(seed)
    poses = []
    for i in range(n):
        q = rng.normal(size=4)
        g = None
        if gaze and i % 7 != 3:
            g = rng.normal(size=3) + (0, 0, -3)
        poses.append(Pose.make(0.5 + i / 60, rng.normal(size=3) + (0, 1.7, 0), q, g))
    return poses


def same_rotation(a, b, tol=1e-9):
    return quat_angle(a, b) < tol


@pytest.mark.parametrize("encoding", ["quat", "ypr"])
def test_round_trip(tmp_path, encoding):
    poses = session()
    path = tmp_path / "s.csv"
    assert write_trace(path, poses, orientation=encoding) == len(poses)
    back = read_trace(path)
    assert len(back) == len(poses)
    for a, b in zip(poses, back, strict=True):
        assert b.t == a.t
        assert_allclose(b.position, a.position, rtol=0, atol=0)  # repr floats: exact
        assert same_rotation(a.orientation, b.orientation, 1e-9 if encoding == "quat" else 1e-7)
        if a.gaze is None:
            assert b.gaze is None
        else:
            assert_allclose(b.gaze, a.gaze, atol=1e-15)
    header = [ln for ln in path.read_text().splitlines() if not ln.startswith("#")][0]
    assert header.endswith("gx,gy,gz")
    assert ("qx,qy,qz,qw" in header) == (encoding == "quat")


def test_round_trip_without_gaze(tmp_path):
    poses = session(gaze=False)
    write_trace(tmp_path / "h.csv", poses)
    assert "gx" not in (tmp_path / "h.csv").read_text()
    assert all(p.gaze is None for p in read_trace(tmp_path / "h.csv"))


def test_documented_example_reads(tmp_path):
    path = tmp_path / "example.csv"
    path.write_text(
        "# a hand-written trace\n"
        "t,x,y,z,yaw,pitch,roll,gx,gy,gz\n"
        "0.0, 0.0, 1.7, 0.0, 0, 0, 0, 0, 0, -1\n"
        "\n"
        "0.5, 0.0, 1.7, 0.0, 30, 5, 0, , , \n"
        "1.0, 0.1, 1.7, 0.0, 45, 10, 0, 0.2, 0, -1\n")
    poses = read_trace(path)
    assert [p.t for p in poses] == [0.0, 0.5, 1.0]
    assert poses[1].gaze is None
    assert_allclose(np.linalg.norm(poses[2].gaze), 1.0)


def test_replay_is_deterministic_and_exact_at_samples(tmp_path):
    poses = session()
    write_trace(tmp_path / "s.csv", poses)
    frames = np.arange(0.0, 2.0, 1 / 90)  # not the recording rate, and beyond both ends
    runs = []
    for _ in range(2):
        src = TraceSource(tmp_path / "s.csv")
        runs.append([src.sample(t) for t in frames])
    for a, b in zip(*runs, strict=True):
        assert a.t == b.t
        assert np.array_equal(a.position, b.position)
        assert np.array_equal(a.orientation, b.orientation)
        assert (a.gaze is None and b.gaze is None) or np.array_equal(a.gaze, b.gaze)
    src = TraceSource(tmp_path / "s.csv")
    for p in poses:  # at a recorded time, the recorded pose comes back
        s = src.sample(p.t)
        assert np.array_equal(s.position, p.position)
        assert same_rotation(s.orientation, p.orientation)
    assert np.array_equal(src.sample(-3).position, poses[0].position)
    assert np.array_equal(src.sample(99).position, poses[-1].position)
    mid = src.sample((poses[0].t + poses[1].t) / 2)
    assert_allclose(mid.position, (poses[0].position + poses[1].position) / 2)


HEADER = "t,x,y,z,qx,qy,qz,qw\n"
GOOD = "0.0,0,1.7,0,0,0,0,1\n"


@pytest.mark.parametrize("body, line, field, words", [
    (HEADER + GOOD + "0.1,0,1.7,0,0,0,0\n", 3, None, "expected 8 fields"),
    (HEADER + GOOD + "0.1,0,abc,0,0,0,0,1\n", 3, "y", "not a number"),
    (HEADER + GOOD + "0.1,0,1.7,nan,0,0,0,1\n", 3, "z", "finite"),
    (HEADER + GOOD + "0.1,0,1.7,0,0,0,0,inf\n", 3, "qw", "finite"),
    (HEADER + GOOD + "0.1,0,1.7,0,0,0,0,0\n", 3, "qw", "non-zero"),
    (HEADER + GOOD + "0.2,0,1.7,0,0,0,0,1\n0.1,0,1.7,0,0,0,0,1\n", 4, "t", "line 3"),
    (HEADER + GOOD + "# comment\n0.0,0,1.7,0,0,0,0,1\n", 4, "t", "duplicate time"),
    ("t,x,y,z,qx,qy,qz\n" + GOOD, 1, "qw", "missing"),
    ("t,x,y,z,qx,qy,qz,qw,yaw\n", 1, None, "not both"),
    ("t,x,y,z,qx,qy,qz,qw,gx,gy\n", 1, "gz", "all of gx,gy,gz"),
    ("t,x,y,z,qx,qy,qz,qw,speed\n", 1, "speed", "unknown column"),
    ("t,x,y,z,qx,qy,qz,qw,gx,gy,gz\n0,0,1.7,0,0,0,0,1,0,,-1\n", 2, "gy", "all three"),
])
def test_errors_name_file_line_and_field(tmp_path, body, line, field, words):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    with pytest.raises(TraceError) as err:
        read_trace(path)
    e = err.value
    assert e.line == line and e.field == field
    msg = str(e)
    assert msg.startswith(f"{path}:{line}:")
    assert words in msg
    if field:
        assert f"'{field}'" in msg


def test_empty_and_headerless(tmp_path):
    (tmp_path / "e.csv").write_text("# nothing\n\n")
    with pytest.raises(TraceError, match="no header"):
        read_trace(tmp_path / "e.csv")
    (tmp_path / "h.csv").write_text(HEADER)
    with pytest.raises(TraceError, match="no samples"):
        read_trace(tmp_path / "h.csv")


def test_lenient_read_drops_and_counts(tmp_path):
    path = tmp_path / "messy.csv"
    path.write_text(HEADER + GOOD + "0.1,0,1.7,nan,0,0,0,1\n" + "0.2,0,x,0,0,0,0,1\n"
                    + "0.3,0,1.7,0,0,0,0,1\n" + "0.3,0,1.7,0,0,0,0,1\n"
                    + "0.25,0,1.7,0,0,0,0,1\n" + "0.4,0,1.7,0,0,0,0,1\n")
    src = TraceSource(path, strict=False)
    assert [p.t for p in src.poses] == [0.0, 0.3, 0.4]
    s = src.stats
    assert s.received == 7 and s.accepted == 3
    assert dict(s.dropped) == {"nonfinite": 1, "parse": 1, "duplicate": 1, "order": 1}


def test_atomic_write_leaves_nothing_half_written(tmp_path):
    path = tmp_path / "out.csv"
    path.write_text("old content\n")
    poses = session(200)
    bad = poses[:150] + [Pose(poses[150].t, np.array([np.nan, 0, 0]), poses[150].orientation)]
    bad += poses[151:]
    with pytest.raises(ValueError, match="pose 150"):
        write_trace(path, bad)
    assert path.read_text() == "old content\n"
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]

    def failing():  # a source of poses that breaks halfway through the write
        yield from poses[:100]
        raise RuntimeError("tracker unplugged")

    with pytest.raises(RuntimeError):
        write_trace(tmp_path / "new.csv", failing())
    with pytest.raises(ValueError, match="pose 2: t="):
        write_trace(tmp_path / "new.csv", [poses[0], poses[1], poses[1]])
    assert sorted(os.listdir(tmp_path)) == ["out.csv"]


def test_recorder_records_every_frame_and_replays_identically(tmp_path):
    class Sparse:
        """A live-like source: a new pose only on every third frame."""

        def __init__(self):
            self.motion = look_around([(0, 0, 0), (1, 40, 10), (2, -20, 0)])
            self.k = 0

        def sample(self, t):
            self.k += 1
            return self.motion.sample(t) if self.k % 3 == 1 else None

    frames = [k / 60 for k in range(150)]
    rec = TraceRecorder(Sparse())
    used, current = [], None
    for t in frames:
        p = rec.sample(t)
        current = p if p is not None else current  # what the frame loop keeps
        used.append(current)
    rec.sample(frames[-1])  # a repeated frame time is not recorded twice
    assert len(rec.poses) == len(frames)
    path = tmp_path / "rec.csv"
    assert rec.save(path) == len(frames)
    replay = TraceSource(path)
    for t, u in zip(frames, used, strict=True):
        r = replay.sample(t)
        assert np.array_equal(r.position, u.position)
        assert same_rotation(r.orientation, u.orientation, 1e-12)
    with pytest.raises(ValueError, match="nothing recorded"):
        TraceRecorder(Sparse()).save(tmp_path / "none.csv")


def test_examples_in_the_docs_read(tmp_path):
    from pathlib import Path

    doc = Path(__file__).resolve().parents[2] / "docs" / "tracking.md"
    blocks = doc.read_text().split("```")[1::2]
    traces = [b for b in blocks if "t,x,y,z" in b]
    assert len(traces) >= 2
    for k, block in enumerate(traces):
        text = "\n".join(ln.split("   (")[0] for ln in block.strip().splitlines())
        path = tmp_path / f"doc{k}.csv"
        path.write_text(text + "\n")
        poses = read_trace(path)
        assert len(poses) >= 2
        assert all(abs(np.linalg.norm(p.orientation) - 1) < 1e-12 for p in poses)


def test_written_trace_has_the_usual_file_mode(tmp_path):
    import os
    import stat

    from lightamp.core import Pose
    from lightamp.tracking import write_trace

    umask = os.umask(0o022)
    try:
        path = tmp_path / "mode.csv"
        write_trace(path, [Pose.make(0.0, (0, 1.7, 0)), Pose.make(0.1, (0, 1.7, 0))])
    finally:
        os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644


def test_record_into_a_missing_folder_fails_before_recording(tmp_path):
    import pytest

    from lightamp.tracking import open_source, record_session

    with pytest.raises(OSError, match="nothing was recorded"):
        record_session(open_source("still"), tmp_path / "no" / "such" / "t.csv",
                       duration_s=0.1, realtime=False)
