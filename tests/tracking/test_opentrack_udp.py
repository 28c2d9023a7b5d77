"""OpenTrack "UDP over network": a real receiver socket on 127.0.0.1 (OS-assigned port)
and a real sending client. Every wait is bounded (2 s) and every burst is bounded (2000)."""

import socket
import struct
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from lightamp.core.transforms import quat_from_ypr_deg, quat_to_matrix
from lightamp.tracking import (
    DATAGRAM_SIZE,
    OpenTrackReceiver,
    parse_address,
    pose_from_opentrack,
    send_opentrack,
)

WAIT_S = 2.0


class Clock:
    """Frame times: each poll is a new 60 Hz frame."""

    def __init__(self):
        self.t = 0.0

    def __call__(self):
        self.t += 1 / 60
        return self.t


@pytest.fixture
def link():
    # a 64 KiB buffer (Linux doubles it): about 150 datagrams, a burst of 100 fits
    rx = OpenTrackReceiver("127.0.0.1", 0, origin=(0.0, 1.7, 0.0), recv_buffer_bytes=64 << 10)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    yield rx, tx, Clock()
    tx.close()
    rx.close()


def poll(rx, clock, received):
    """Sample frame after frame until ``received`` datagrams have arrived (bounded wait);
    returns the poses the frames got (None where nothing new)."""
    out = [rx.sample(clock())]
    deadline = time.monotonic() + WAIT_S
    while rx.stats.received < received and time.monotonic() < deadline:
        out.append(rx.sample(clock()))
    assert rx.stats.received == received, "datagrams did not arrive on loopback in time"
    return out


def newest(poses):
    got = [p for p in poses if p is not None]
    return got[-1] if got else None


def axes(pose):
    r = quat_to_matrix(pose.orientation)
    return -r[:, 2], r[:, 1]  # forward, up


def test_defaults():
    assert DATAGRAM_SIZE == 48
    with OpenTrackReceiver(port=0) as rx:
        assert rx.address[0] == "127.0.0.1" and rx.address[1] > 0
        assert rx.sample(0.0) is None  # non-blocking: nothing there, returns at once
        assert rx.last is None


def test_mapping_of_axes(link):
    rx, tx, clock = link
    addr = rx.address
    n = 0

    def send(*values):
        nonlocal n
        send_opentrack(tx, addr, *values)
        n += 1
        clock.t += 1.0  # far apart in time: the jump limits stay out of the way
        return newest(poll(rx, clock, n))

    # OpenTrack yaw +90° is a turn to the right: our forward becomes +X.
    fwd, up = axes(send(0, 0, 0, 90, 0, 0))
    assert_allclose(fwd, (1, 0, 0), atol=1e-12)
    assert_allclose(up, (0, 1, 0), atol=1e-12)
    # Pitch +30° looks up, roll +20° tilts the head to its left (up leans toward -X).
    fwd, up = axes(send(0, 0, 0, 0, 30, 0))
    assert_allclose(fwd, (0, np.sin(np.radians(30)), -np.cos(np.radians(30))), atol=1e-12)
    fwd, up = axes(send(0, 0, 0, 0, 0, 20))
    assert_allclose(up, (-np.sin(np.radians(20)), np.cos(np.radians(20)), 0), atol=1e-12)
    # Yaw, then pitch, then roll, as our R = Ry(yaw)·Rx(pitch)·Rz(roll) with yaw negated.
    pose = send(0, 0, 0, 40, -10, 5)
    assert_allclose(pose.orientation, quat_from_ypr_deg(-40, -10, 5), atol=1e-12)
    # x, y, z in cm: +x is the head's left (our -X), +y up, +z back (our +Z), from origin.
    pose = send(10, 5, 20, 0, 0, 0)
    assert_allclose(pose.position, (-0.10, 1.75, 0.20), atol=1e-12)
    assert pose.gaze is None
    assert rx.stats.accepted == 5 and not rx.stats.dropped


def test_invert_and_origin_orientation():
    with OpenTrackReceiver("127.0.0.1", 0, invert={"yaw", "x"}) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        send_opentrack(tx, rx.address, 10, 0, 0, 90, 0, 0)
        pose = newest(poll(rx, Clock(), 1))
        fwd, _ = axes(pose)
        assert_allclose(fwd, (-1, 0, 0), atol=1e-12)
        assert_allclose(pose.position, (0.10, 1.7, 0), atol=1e-12)
    with pytest.raises(ValueError, match="unknown axis 'heave'"):
        OpenTrackReceiver("127.0.0.1", 0, invert={"heave"})
    # A tracker whose zero faces +Z in the world: its forward and its x axis turn with it.
    turned = quat_from_ypr_deg(180, 0, 0)
    pose = pose_from_opentrack((10, 0, 0, 0, 0, 0), 0.0, origin=(1, 1.5, 2),
                               origin_orientation=turned)
    assert_allclose(axes(pose)[0], (0, 0, 1), atol=1e-12)
    assert_allclose(pose.position, (1.10, 1.5, 2), atol=1e-12)


def test_garbage_is_dropped_counted_and_last_good_held(link):
    rx, tx, clock = link
    addr = rx.address
    good = struct.pack("<6d", 1, 2, 3, 10, 5, 0)
    tx.sendto(good, addr)
    first = newest(poll(rx, clock, 1))
    assert first is not None
    garbage = [
        (b"", "size"), (good[:47], "size"), (good + b"\0", "size"), (good * 2, "size"),
        (bytes(1000), "size"),
        (struct.pack("<6d", float("nan"), 0, 0, 0, 0, 0), "nonfinite"),
        (struct.pack("<6d", 0, 0, 0, float("inf"), 0, 0), "nonfinite"),
        (struct.pack("<6d", 0, 0, 0, 0, 0, -float("inf")), "nonfinite"),
        (struct.pack("<6d", 1e6, 0, 0, 0, 0, 0), "range"),
        (struct.pack("<6d", 0, 0, 0, 0, 1e9, 0), "range"),
        (struct.pack("<6d", 1, 2, 3, 170, 5, 0), "jump"),     # 160° in 1/60 s
        (struct.pack("<6d", 300, 2, 3, 10, 5, 0), "jump"),    # 3 m in 1/60 s
    ]
    expected = {}
    for k, (data, reason) in enumerate(garbage):
        if reason == "jump":
            clock.t = first.t  # the jump arrives in the very next frame
        tx.sendto(data, addr)
        out = poll(rx, clock, 2 + k)
        assert all(p is None for p in out), reason
        assert rx.last is first  # the last good pose is held
        expected[reason] = expected.get(reason, 0) + 1
        assert dict(rx.stats.dropped) == expected
    # A good datagram after the garbage is taken again.
    tx.sendto(struct.pack("<6d", 1, 2, 3, 11, 5, 0), addr)
    after = newest(poll(rx, clock, 2 + len(garbage)))
    assert after is not None and after is not first
    assert rx.stats.accepted == 2


def test_burst_leaves_the_newest_sample(link):
    rx, tx, clock = link
    addr = rx.address
    # 1000 datagrams in 10 bursts of 100 between frames. 100 fits the receiver's bounded
    # receive buffer (64 KiB here: about 150 small datagrams), so the kernel drops none of them: the
    # receiver must still keep only the newest of each burst.
    bursts, size, k = 10, 100, 0
    for _burst in range(bursts):
        for _ in range(size):
            send_opentrack(tx, addr, 0.001 * k, 0, 0, 0.001 * k, 0, 0)
            k += 1
        pose = newest(poll(rx, clock, k))
        expect = pose_from_opentrack((0.001 * (k - 1), 0, 0, 0.001 * (k - 1), 0, 0), pose.t)
        assert_allclose(pose.position, expect.position, atol=1e-15)
        assert_allclose(pose.orientation, expect.orientation, atol=1e-15)
    s = rx.stats
    assert s.received == bursts * size
    assert s.accepted + s.superseded + s.dropped_total == s.received
    assert s.dropped_total == 0
    assert s.accepted <= s.received // 100


def test_drain_is_bounded_per_frame():
    with OpenTrackReceiver("127.0.0.1", 0, max_datagrams_per_sample=50,
                           recv_buffer_bytes=64 << 10) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for k in range(120):
            send_opentrack(tx, rx.address, 0, 0, 0, 0.01 * k, 0, 0)
        clock = Clock()
        yaws = []
        deadline = time.monotonic() + WAIT_S
        while rx.stats.received < 120 and time.monotonic() < deadline:
            before = rx.stats.received
            pose = rx.sample(clock())
            assert rx.stats.received - before <= 50
            if pose is not None:
                yaws.append(pose.orientation[1])
        assert rx.stats.received == 120
        # The frame that read datagrams 0..49 took #49, the next #99, the last #119.
        expect = [pose_from_opentrack((0, 0, 0, 0.01 * i, 0, 0), 0).orientation[1]
                  for i in (49, 99, 119)]
        assert_allclose(yaws, expect, atol=1e-15)


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
anything = st.floats(allow_nan=True, allow_infinity=True, width=64)


@settings(max_examples=60, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.lists(st.one_of(finite, anything), min_size=6, max_size=6),
                min_size=1, max_size=5))
def test_no_nan_from_any_datagram(link, datagrams):
    rx, tx, clock = link
    start = rx.stats.received
    for values in datagrams:
        tx.sendto(struct.pack("<6d", *values), rx.address)
    for pose in poll(rx, clock, start + len(datagrams)) + [rx.last]:
        if pose is None:
            continue
        assert np.all(np.isfinite(pose.position)) and np.all(np.abs(pose.position) < 20)
        assert abs(np.linalg.norm(pose.orientation) - 1) < 1e-12


@pytest.mark.parametrize("spec, expect", [
    (None, ("127.0.0.1", 4242)), ("", ("127.0.0.1", 4242)), ("5555", ("127.0.0.1", 5555)),
    ("0.0.0.0:4243", ("0.0.0.0", 4243)), ("localhost", ("localhost", 4242)),
    ("[::1]:4242", ("::1", 4242)),
])
def test_parse_address(spec, expect):
    assert parse_address(spec) == expect


@pytest.mark.parametrize("spec", ["host:port", "127.0.0.1:70000"])
def test_parse_address_errors(spec):
    with pytest.raises(ValueError, match="port"):
        parse_address(spec)


def test_the_sender_fixture_passes_over_a_port_in_use(opentrack_sender, monkeypatch):
    """The ``opentrack_sender`` fixture (tests/conftest.py) picks its port below the OS's
    ephemeral range and skips one in use (here its first pick, held by a real socket);
    a receiver bound to the port it gives hears the tracker."""
    import random

    real_choice = random.choice
    picks = []

    def first_the_busy_port(ports):
        picks.append(ports)
        return busy if len(picks) == 1 else real_choice(ports)

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as taken:
        taken.bind(("127.0.0.1", 0))
        busy = taken.getsockname()[1]
        monkeypatch.setattr(random, "choice", first_the_busy_port)
        with opentrack_sender(yaw=-30.0, max_datagrams=300) as port:
            assert port != busy and len(picks) >= 2 and port in picks[-1]
            with OpenTrackReceiver("127.0.0.1", port) as rx:
                clock, pose = Clock(), None
                deadline = time.monotonic() + WAIT_S
                while pose is None and time.monotonic() < deadline:
                    pose = rx.sample(clock())
                    time.sleep(0.005)
    assert pose is not None, "the fixture's datagrams did not arrive"
    assert_allclose(pose.orientation, pose_from_opentrack((0, 0, 0, -30, 0, 0), 0).orientation,
                    atol=1e-12)
