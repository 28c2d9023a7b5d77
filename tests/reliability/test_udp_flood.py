"""A hostile flood on a real loopback OpenTrack port (127.0.0.1 only), bounded in count
(20,000 datagrams in CI, 400,000 under ``make fuzz``) and in time (every wait ≤ 2 s).

Between frames a burst of garbage and of valid-but-far datagrams (a second sender, a
re-centred tracker) arrives with the true head's datagram somewhere among them. Every
frame must take the head's datagram, do bounded work (datagrams read, guard checks),
count everything it read, and never let a non-finite or non-unit pose out."""

import select
import socket
import struct

import numpy as np

from lightamp.tracking import OpenTrackReceiver, pose_from_opentrack

from .conftest import size

TOTAL = size(20_000, 400_000)
BURST = 100                      # fits a 64 KiB receive buffer: the kernel drops none
BUFFER = 64 << 10


def garbage(rng, *, far_poses: bool = True) -> bytes:
    """A bad datagram; with ``far_poses`` also valid ones far from the head."""
    kind = rng.integers(6 if far_poses else 3)
    if kind == 0:
        return bytes(rng.integers(0, 256, rng.integers(0, 200), dtype=np.uint8))
    if kind == 1:
        return struct.pack("<6d", *rng.choice([np.nan, np.inf, -np.inf, 1.0], 6))
    if kind == 2:
        return struct.pack("<6d", *(rng.normal(size=6) * 1e6))            # out of range
    if kind == 3:
        return bytes(rng.integers(0, 256, 48, dtype=np.uint8))            # random doubles
    # valid but far from the head: a second tracker, or a re-centred one
    return struct.pack("<6d", *rng.uniform(-900, 900, 3), *rng.uniform(-180, 180, 3))


def test_the_head_survives_a_flood():
    rng = np.random.default_rng(16)
    with OpenTrackReceiver("127.0.0.1", 0, origin=(0.0, 1.7, 0.0), resync_after=None,
                           recv_buffer_bytes=BUFFER) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        assert rx.recv_buffer_granted // 768 >= BURST    # the kernel keeps a whole burst
        checks = []
        real = rx.guard.check
        rx.guard.check = lambda pose: checks.append(1) or real(pose)
        # the head first (with nothing held yet, the newest valid datagram is taken)
        # (away from the origin, where random bytes decoding to tiny doubles would land)
        tx.sendto(struct.pack("<6d", 50, 20, 0, 30, 0, 0), rx.address)
        assert select.select([rx._sock], [], [], 2.0)[0]
        assert rx.sample(0.0) is not None
        sent, frame, yaw = 1, 0, 30.0
        while sent < TOTAL:
            frame += 1
            t = frame / 60
            yaw += rng.uniform(-2, 2)                    # the head turns slowly
            head = struct.pack("<6d", 50, 20, 0, yaw, 0, 0)
            where = rng.integers(BURST)
            for k in range(BURST):
                tx.sendto(head if k == where else garbage(rng), rx.address)
            sent += BURST
            assert select.select([rx._sock], [], [], 2.0)[0]
            before, checks[:] = rx.stats.received, []
            pose = rx.sample(t)
            read = rx.stats.received - before
            assert read <= rx.max_datagrams_per_sample
            assert len(checks) <= rx.guard_checks_per_sample + 1
            if read < BURST:                             # the rest arrives next frame
                pose = rx.sample(t + 1e-4) or pose
            expect = pose_from_opentrack((50, 20, 0, yaw, 0, 0), t, origin=(0, 1.7, 0))
            assert pose is not None, f"frame {frame}: the head's datagram was lost"
            assert np.isfinite(pose.position).all()
            assert abs(np.linalg.norm(pose.orientation) - 1) < 1e-12
            assert abs(np.dot(pose.orientation, expect.orientation)) > 1 - 1e-12
        s = rx.stats
        assert s.received == sent
        assert s.accepted + s.superseded + s.dropped_total == s.received
        assert s.accepted == frame + 1


def test_a_burst_beyond_the_buffer_is_bounded_and_the_next_frame_is_current():
    """More than the buffer holds, as fast as the sender can: one frame reads at most
    what the kernel kept, and the head's next datagram is the next frame's pose."""
    with OpenTrackReceiver("127.0.0.1", 0, resync_after=None) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        rng = np.random.default_rng(3)
        for _ in range(size(10_000, 100_000)):
            tx.sendto(garbage(rng, far_poses=False), rx.address)
        assert select.select([rx._sock], [], [], 2.0)[0]
        before = rx.stats.received
        rx.sample(1.0)
        assert rx.stats.received - before <= rx.max_datagrams_per_sample
        while select.select([rx._sock], [], [], 0)[0]:
            rx.sample(1.0)
        tx.sendto(struct.pack("<6d", 0, 0, 0, 12.0, 0, 0), rx.address)
        assert select.select([rx._sock], [], [], 2.0)[0]
        pose = rx.sample(2.0)
        expect = pose_from_opentrack((0, 0, 0, 12.0, 0, 0), 2.0)
        assert pose is not None
        assert abs(np.dot(pose.orientation, expect.orientation)) > 1 - 1e-12


def test_the_followed_tracker_is_current_under_a_second_senders_flood():
    """Another socket floods the port between frames with more than the buffer holds
    (10,000 datagrams in CI, 200,000 under ``make fuzz``); the tracker's datagram of each
    frame is that frame's pose (latency: none), and none of the flood reaches the drain."""
    rng = np.random.default_rng(7)
    total = size(10_000, 200_000)
    with OpenTrackReceiver("127.0.0.1", 0, origin=(0.0, 1.7, 0.0), resync_after=None) as rx, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tracker, \
            socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as other:
        tracker.bind(("127.0.0.1", 0))
        tracker.sendto(struct.pack("<6d", 50, 20, 0, 30, 0, 0), rx.address)
        assert select.select([rx._sock], [], [], 2.0)[0]
        assert rx.sample(0.0) is not None
        assert rx.sender == tracker.getsockname()
        flood = 2 * BURST
        sent, frame, yaw = 0, 0, 30.0
        while sent < total:
            frame += 1
            t = frame / 60
            yaw += rng.uniform(-2, 2)
            for _ in range(flood):
                try:
                    other.sendto(garbage(rng), rx.address)
                except ConnectionRefusedError:
                    pass
            sent += flood
            tracker.sendto(struct.pack("<6d", 50, 20, 0, yaw, 0, 0), rx.address)
            assert select.select([rx._sock], [], [], 2.0)[0]
            pose = rx.sample(t)
            expect = pose_from_opentrack((50, 20, 0, yaw, 0, 0), t, origin=(0, 1.7, 0))
            assert pose is not None, f"frame {frame}: the tracker's datagram was lost"
            assert abs(np.dot(pose.orientation, expect.orientation)) > 1 - 1e-12
        assert rx.stats.received == rx.stats.accepted == frame + 1
