"""open_source specs for the CLI, and recording a session to a trace."""

import socket

import pytest
from numpy.testing import assert_allclose

from lightamp.core import Pose
from lightamp.tracking import (
    FilteredSource,
    OpenTrackReceiver,
    PoseSource,
    ScriptedMotion,
    TraceError,
    TraceSource,
    close_source,
    open_source,
    read_trace,
    record_session,
    send_opentrack,
    write_trace,
)


@pytest.fixture
def trace_file(tmp_path):
    path = tmp_path / "t.csv"
    write_trace(path, [Pose.make(k / 10, (0, 1.6, 0), (0, 0, 0, 1)) for k in range(5)])
    return path


def test_trace_specs(trace_file):
    for spec in (f"trace:{trace_file}", str(trace_file)):
        src = open_source(spec)
        assert isinstance(src, TraceSource) and isinstance(src, PoseSource)
        assert_allclose(src.sample(0.2).position, (0, 1.6, 0))
    with pytest.raises(TraceError, match="no header"):
        (trace_file.parent / "bad.csv").write_text("\n")
        open_source(f"trace:{trace_file.parent / 'bad.csv'}")


def test_opentrack_spec_listens_and_receives():
    src = open_source("opentrack:127.0.0.1:0", origin=(0, 1.5, 0))
    try:
        assert isinstance(src, OpenTrackReceiver) and src.address[1] > 0
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
            send_opentrack(tx, src.address, 0, 10, 0, 0, 0, 0)
            pose = None
            for k in range(1000):  # bounded
                pose = src.sample(k / 60)
                if pose is not None:
                    break
        assert_allclose(pose.position, (0, 1.6, 0))
    finally:
        close_source(src)


def test_scripted_specs_and_filter():
    still = open_source("still")
    assert isinstance(still, ScriptedMotion)
    assert_allclose(still.sample(3).position, (0, 1.7, 0))
    look = open_source("look-around", filter=True, min_cutoff=1.0, beta=0.5)
    assert isinstance(look, FilteredSource) and isinstance(look.source, ScriptedMotion)
    assert look.orientation_filter.min_cutoff == 1.0 and look.orientation_filter.beta == 0.5
    assert look.source.duration > 5


@pytest.mark.parametrize("spec", ["", "webcam", "still:1,2,3", "trace:", "opentrack:x:y"])
def test_bad_specs(spec):
    with pytest.raises(ValueError):
        open_source(spec)


def test_record_session_is_deterministic(tmp_path):
    src = open_source("look-around")
    for name in ("a.csv", "b.csv"):
        rows = record_session(src, tmp_path / name, duration_s=2.0, rate_hz=50, realtime=False)
        assert rows == 101
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    poses = read_trace(tmp_path / "a.csv")
    assert poses[0].t == 0.0 and poses[-1].t == 2.0
    assert_allclose(poses[50].orientation, src.sample(1.0).orientation, atol=1e-15)


def test_record_session_realtime_short(tmp_path):
    frames = []
    rows = record_session(open_source("still"), tmp_path / "r.csv", duration_s=0.1,
                          rate_hz=60, on_frame=lambda t, k: frames.append(k))
    assert rows == 7 and frames == list(range(7))
    assert len(read_trace(tmp_path / "r.csv")) == 7
    with pytest.raises(ValueError, match="duration_s"):
        record_session(open_source("still"), tmp_path / "x.csv", duration_s=0)
    assert not (tmp_path / "x.csv").exists()
