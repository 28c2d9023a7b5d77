"""``lightamp record`` as a real process: a scripted source is paced in real time (not as
fast as it can), Ctrl-C or SIGTERM saves what was recorded at once, the drop counts are
printed, and a live source's warnings land on lines of their own, not inside the
progress bar. Loopback UDP only; every wait bounded."""

import signal
import socket
import struct
import subprocess
import sys
import time

import pytest

from lightamp.tracking import read_trace


def ctrl_c_default():
    """In the child before it runs: SIGINT as a terminal's Ctrl-C has it (a test runner
    started in the background hands its children SIGINT ignored, and Python keeps that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def wait_for_trace_start(proc, seconds=60.0):
    """Wait until the recording loop runs (its progress bar is on stderr)."""
    deadline = time.monotonic() + seconds
    seen = ""
    while time.monotonic() < deadline:
        seen += proc.stderr.read1(4096).decode()
        if "recording" in seen:
            return seen
        time.sleep(0.05)
    raise AssertionError(f"record did not start: {seen!r}")


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_recording_is_saved_at_once(tmp_path, sig):
    out = tmp_path / "head.csv"
    proc = subprocess.Popen([sys.executable, "-m", "lightamp.cli", "record", str(out),
                             "--source", "look-around", "--duration", "3600", "--rate", "60"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=ctrl_c_default)
    wait_for_trace_start(proc)
    started = time.monotonic()
    time.sleep(1.0)
    proc.send_signal(sig)
    sent = time.monotonic()
    stdout, stderr = proc.communicate(timeout=30)
    saved_in = time.monotonic() - sent
    assert proc.returncode == 0, stderr.decode()
    poses = read_trace(out)
    elapsed = sent - started
    # paced: at most what real time allows (a margin for the start), not millions
    assert 1 <= len(poses) <= 60 * (elapsed + 5)
    assert f"wrote {len(poses)} poses to {out}" in stdout.decode()
    assert saved_in < 30                           # bounded by the wait above, reported


def free_udp_port() -> int:
    """A loopback UDP port free a moment ago (another test run may take it before the
    command binds it: :func:`record_live` then tries another)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def record_live(out, *args, tries=3):
    """``lightamp record OUT --source opentrack:127.0.0.1:PORT ARGS`` started and
    recording: ``(process, port, its stderr so far)``; a port taken between the probe and
    the bind is retried with another."""
    for _ in range(tries):
        port = free_udp_port()
        proc = subprocess.Popen([sys.executable, "-m", "lightamp.cli", "record", str(out),
                                 "--source", f"opentrack:127.0.0.1:{port}", *args],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        deadline, seen = time.monotonic() + 60.0, ""
        while time.monotonic() < deadline:
            seen += proc.stderr.read1(4096).decode()
            if "recording" in seen:
                return proc, port, seen
            if proc.poll() is not None:
                seen += proc.stderr.read().decode()
                break
            time.sleep(0.05)
        if "cannot listen on" not in seen:
            proc.kill()
            raise AssertionError(f"record did not start: {seen!r}")
    raise AssertionError(f"no free port in {tries} tries: {seen!r}")


def test_drop_counts_are_printed_and_warnings_stay_out_of_the_bar(tmp_path):
    out = tmp_path / "live.csv"
    proc, port, seen = record_live(out, "--duration", "3", "--rate", "30")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for k in range(100):                       # good, garbage, non-finite
            tx.sendto(struct.pack("<6d", 0, 0, 0, 0.01 * k, 0, 0), ("127.0.0.1", port))
            tx.sendto(b"junk", ("127.0.0.1", port))
            tx.sendto(struct.pack("<6d", float("nan"), 0, 0, 0, 0, 0), ("127.0.0.1", port))
            time.sleep(0.01)
    stdout, stderr = proc.communicate(timeout=60)
    stdout, stderr = stdout.decode(), seen + stderr.decode()
    assert proc.returncode == 0, stderr
    assert "dropped nonfinite=" in stdout and "size=" in stdout, stdout
    warnings = [seg for line in stderr.split("\n") for seg in line.split("\r")
                if "WARNING" in seg]
    assert warnings, stderr
    assert all(w.startswith("WARNING: ") for w in warnings), warnings
