"""The OpenTrack receiver under backlog and flood, on real loopback sockets.

Bounded in count (at most 20,000 datagrams per test) and time (every wait ≤ 2 s). Work is
asserted by counting (datagrams read, poses built), never by timing: the times are in
benchmarks/bench_opentrack.py.
"""

import logging
import socket
import struct
import time

import pytest

from lightamp.tracking import OpenTrackReceiver, SourceStats, send_opentrack
from lightamp.tracking import opentrack as ot

WAIT_S = 2.0
#: A receive buffer of 64 KiB (Linux doubles it: about 150 datagrams): the bursts here fit.
BUFFER = 64 << 10


def wait_readable(rx):
    """Block (≤ 2 s) until the receiver's socket has a datagram."""
    import select
    r, _, _ = select.select([rx._sock], [], [], WAIT_S)
    assert r, "no datagram arrived on loopback in time"


def count_checks(rx):
    """Count the receiver's guard checks (its per-datagram Python step)."""
    calls = []
    real = rx.guard.check

    def counting(pose):
        calls.append(pose)
        return real(pose)

    rx.guard.check = counting
    return calls


def test_a_jumping_backlog_is_checked_in_one_pass_not_per_datagram():
    """A re-centred tracker: hundreds of valid datagrams, each far from the held pose.
    The guard sees at most ``guard_checks_per_sample`` per drain; all are counted."""
    with OpenTrackReceiver("127.0.0.1", 0, resync_after=None,
                           recv_buffer_bytes=BUFFER) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        send_opentrack(tx, rx.address, 0, 0, 0, 0, 0, 0)
        wait_readable(rx)
        assert rx.sample(0.0) is not None
        checks = count_checks(rx)
        for k in range(120):                      # fits the default receive buffer
            send_opentrack(tx, rx.address, 500, 0, 0, 90 + 0.001 * k, 0, 0)
        deadline = time.monotonic() + WAIT_S
        t, drains = 0.0, 0
        while rx.stats.received < 121 and time.monotonic() < deadline:
            t += 1 / 60
            drains += 1
            assert rx.sample(t) is None           # every one jumps: the old pose holds
        s = rx.stats
        assert s.received == 121
        assert len(checks) <= rx.guard_checks_per_sample * drains
        assert len(checks) < 10
        assert dict(s.dropped) == {"jump": 120}
        assert s.accepted + s.superseded + s.dropped_total == s.received


def test_the_tracker_is_found_among_a_newer_jumping_flood():
    """A second sender floods far-away poses; the true head's datagram, older than all
    of them in the same drain, is still the one taken."""
    with OpenTrackReceiver("127.0.0.1", 0, recv_buffer_bytes=BUFFER) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        send_opentrack(tx, rx.address, 0, 0, 0, 0, 0, 0)
        wait_readable(rx)
        assert rx.sample(0.0) is not None
        checks = count_checks(rx)
        send_opentrack(tx, rx.address, 0, 0, 0, 1.0, 0, 0)          # the head, 1° later
        for _ in range(120):
            send_opentrack(tx, rx.address, 900, 0, 0, 170, 0, 0)     # the flood
        deadline = time.monotonic() + WAIT_S
        pose = None
        while rx.stats.received < 122 and time.monotonic() < deadline:
            pose = rx.sample(0.1) or pose
        expect = ot.pose_from_opentrack((0, 0, 0, 1.0, 0, 0), 0.1)
        assert pose is not None
        assert abs(pose.orientation - expect.orientation).max() < 1e-12
        assert len(checks) == 1
        s = rx.stats
        assert s.dropped["jump"] == 120
        assert s.accepted + s.superseded + s.dropped_total == s.received == 122


def test_garbage_flood_is_counted_without_building_poses():
    with OpenTrackReceiver("127.0.0.1", 0, recv_buffer_bytes=BUFFER) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        checks = count_checks(rx)
        nan = struct.pack("<6d", float("nan"), 0, 0, 0, 0, 0)
        far = struct.pack("<6d", 0, 0, 0, 999.0, 0, 0)
        for k in range(120):
            tx.sendto((b"x" * (k % 47), nan, far)[k % 3], rx.address)
        deadline = time.monotonic() + WAIT_S
        while rx.stats.received < 120 and time.monotonic() < deadline:
            assert rx.sample(1.0) is None
        assert rx.stats.received == 120
        assert dict(rx.stats.dropped) == {"size": 40, "nonfinite": 40, "range": 40}
        assert checks == []


def test_oversized_datagram_is_a_size_drop_not_a_truncated_pose():
    with OpenTrackReceiver("127.0.0.1", 0) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        # The first 48 bytes are a perfectly good datagram: the rest must not be ignored.
        tx.sendto(struct.pack("<6d", 0, 0, 0, 10, 0, 0) + bytes(100), rx.address)
        wait_readable(rx)
        assert rx.sample(0.0) is None
        assert dict(rx.stats.dropped) == {"size": 1}


def test_a_backlog_larger_than_the_buffer_is_bounded_and_the_next_datagram_is_taken():
    """10,000 datagrams sent at once: the kernel keeps what the (bounded) receive buffer
    holds, one ``sample`` reads at most that, and the tracker's next datagram after it
    is the next frame's pose (newest-valid latency: one frame)."""
    with OpenTrackReceiver("127.0.0.1", 0) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for k in range(10_000):
            send_opentrack(tx, rx.address, 0, 0, 0, 0.0001 * k, 0, 0)
        wait_readable(rx)
        first = rx.sample(1.0)
        assert first is not None
        assert rx.stats.received <= 2 * rx.recv_buffer_granted // 48 + 1
        assert rx.stats.received <= rx.max_datagrams_per_sample
        before = -1
        while rx.stats.received != before:        # whatever else the kernel kept
            before = rx.stats.received
            rx.sample(1.0 + 1e-3)
        send_opentrack(tx, rx.address, 0, 0, 0, 1.5, 0, 0)
        wait_readable(rx)
        pose = rx.sample(2.0)
        expect = ot.pose_from_opentrack((0, 0, 0, 1.5, 0, 0), 2.0, origin=rx.origin)
        assert pose is not None
        assert abs(pose.orientation - expect.orientation).max() < 1e-15


def test_drop_details_are_not_formatted_unless_logged(caplog):
    calls = []

    def detail():
        calls.append(1)
        return "why"

    stats = SourceStats(name="s")
    with caplog.at_level(logging.ERROR, logger="lightamp.tracking"):
        stats.drop("size", detail)
        stats.drop("size", detail, count=1000)
    assert calls == []
    assert stats.dropped["size"] == 1001
    with caplog.at_level(logging.WARNING, logger="lightamp.tracking"):
        stats.drop("range", detail, count=3)
    assert calls == [1]
    assert "dropped sample #1 for range: why (and 2 more like it)" in caplog.text


def test_ipv6_loopback_is_accepted():
    with OpenTrackReceiver("::1", 0) as rx, \
            socket.socket(socket.AF_INET6, socket.SOCK_DGRAM) as tx:
        assert rx.address[0] == "::1"
        send_opentrack(tx, rx.address, 0, 0, 0, 30, 0, 0)
        wait_readable(rx)
        assert rx.sample(0.0) is not None
        assert rx.stats.name.startswith("opentrack [::1]:")


def test_listening_on_all_interfaces_warns_in_one_line(caplog):
    with caplog.at_level(logging.WARNING, logger="lightamp.tracking"):
        with OpenTrackReceiver("0.0.0.0", 0):
            pass
    warnings = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert len(warnings) == 1 and "\n" not in warnings[0]
    assert "all interfaces" in warnings[0] and "0.0.0.0" in warnings[0]
    caplog.clear()
    with caplog.at_level(logging.WARNING, logger="lightamp.tracking"):
        with OpenTrackReceiver("127.0.0.1", 0):
            pass
    assert not caplog.records


def test_unknown_host_is_one_line_naming_it():
    with pytest.raises(OSError, match=r"no-such-host\.invalid:4242") as err:
        OpenTrackReceiver("no-such-host.invalid", 4242)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("field", ["max_datagrams_per_sample", "guard_checks_per_sample"])
@pytest.mark.parametrize("bad", [0, -1, 1.5, "3", None])
def test_bad_limits_name_the_field(field, bad):
    with pytest.raises(ValueError, match=field):
        OpenTrackReceiver("127.0.0.1", 0, **{field: bad})


def test_open_source_takes_an_ipv6_loopback_address():
    from lightamp.tracking import close_source, open_source

    source = open_source("opentrack:[::1]:0")
    try:
        assert source.address[0] == "::1"
    finally:
        close_source(source)


def test_the_tracker_frame_matrix_is_the_quaternion_product():
    import numpy as np

    from lightamp.core.transforms import quat_multiply, quat_to_matrix
    from lightamp.tracking.opentrack import tracker_frame

    rng = np.random.default_rng(7)
    for _ in range(20):
        base = rng.normal(size=4)
        base /= np.linalg.norm(base)
        q = rng.normal(size=(5, 4))
        rotation, left = tracker_frame(base)
        np.testing.assert_allclose(q @ left.T, quat_multiply(base, q), atol=1e-15)
        np.testing.assert_allclose(rotation, quat_to_matrix(base), atol=0)
