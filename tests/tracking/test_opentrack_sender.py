"""The receiver follows one sender: once a datagram is accepted, the socket is connected to
its sender, so the kernel refuses a second sender's flood before it fills the buffer; the
tracker's datagrams keep arriving. A sender silent for ``sender_timeout_s`` is let go (a
restarted OpenTrack sends from a new port). Real UDP sockets on 127.0.0.1."""

import select
import socket
import struct
import time

import numpy as np
import pytest

from lightamp.tracking import OpenTrackReceiver, pose_from_opentrack

FAR = struct.pack("<6d", 900, 0, 0, 170, 0, 0)


def head(yaw):
    return struct.pack("<6d", 0, 0, 0, yaw, 0, 0)


def udp():
    """A sender on loopback (bound, so its address is the one the receiver sees)."""
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    return s


def arrived(rx, wait=2.0):
    return bool(select.select([rx._sock], [], [], wait)[0])


def is_head(pose, yaw, t):
    expect = pose_from_opentrack((0, 0, 0, yaw, 0, 0), t)
    return pose is not None and abs(np.dot(pose.orientation, expect.orientation)) > 1 - 1e-12


@pytest.mark.parametrize("follow", [True, False])
def test_a_second_senders_flood_does_not_crowd_out_the_tracker(follow):
    """2,000 datagrams from another socket (the buffer holds about 80), then the tracker's:
    followed, it arrives; taking any sender, the full buffer has no room for it."""
    with OpenTrackReceiver("127.0.0.1", 0, follow_sender=follow) as rx, udp() as tracker, \
            udp() as other:
        tracker.sendto(head(0.0), rx.address)
        assert arrived(rx)
        assert is_head(rx.sample(0.0), 0.0, 0.0)
        assert rx.sender == (tracker.getsockname() if follow else None)
        for k in range(2000):
            try:
                other.sendto(FAR if k % 2 else b"junk", rx.address)
            except ConnectionRefusedError:      # the kernel's port-unreachable, echoed back
                pass
        tracker.sendto(head(1.0), rx.address)
        assert arrived(rx, 0.5) or not follow
        pose = rx.sample(1 / 60)
        if follow:
            assert is_head(pose, 1.0, 1 / 60)
            assert rx.stats.received == 2
        else:
            assert not is_head(pose, 1.0, 1 / 60)      # lost: the kernel had no room
        s = rx.stats
        assert s.accepted + s.superseded + s.dropped_total == s.received


def test_others_queued_before_the_follow_are_dropped_and_counted():
    with OpenTrackReceiver("127.0.0.1", 0, max_datagrams_per_sample=1) as rx, \
            udp() as tracker, udp() as other:
        tracker.sendto(head(0.0), rx.address)
        for _ in range(3):                       # queued behind it, before the connect
            other.sendto(head(0.5), rx.address)
        assert arrived(rx)
        assert is_head(rx.sample(0.0), 0.0, 0.0)     # reads one: the tracker's
        assert rx.sender == tracker.getsockname()
        tracker.sendto(head(1.0), rx.address)
        poses = [rx.sample(k / 60) for k in range(1, 6)]
        assert rx.stats.dropped["sender"] == 3
        assert any(is_head(p, 1.0, k / 60) for k, p in enumerate(poses, start=1))
        assert not any(is_head(p, 0.5, k / 60) for k, p in enumerate(poses, start=1))
        s = rx.stats
        assert s.received == 5
        assert s.accepted + s.superseded + s.dropped_total == s.received


def test_a_silent_sender_is_let_go_and_a_new_one_followed():
    with OpenTrackReceiver("127.0.0.1", 0, sender_timeout_s=0.2) as rx, udp() as first:
        address = rx.address
        first.sendto(head(0.0), address)
        assert arrived(rx)
        assert rx.sample(0.0) is not None
        with udp() as restarted:                 # OpenTrack restarted: a new source port
            restarted.sendto(head(2.0), address)     # refused: the first is followed
            assert not arrived(rx, 0.05)
            assert rx.sample(0.1) is None
            time.sleep(0.25)
            assert rx.sample(0.5) is None            # silent too long: any sender again
            assert rx.sender is None and rx.address == address
            restarted.sendto(head(2.0), address)
            assert arrived(rx)
            assert is_head(rx.sample(0.6), 2.0, 0.6)
            assert rx.sender == restarted.getsockname()


def test_a_port_taken_while_a_silent_sender_is_let_go_is_bound_again_later(monkeypatch):
    """Letting a sender go closes the socket and binds a fresh one: a program that takes
    the port in between (here a real socket bound in that gap) costs frames without a
    pose, not an exception out of ``sample``; once the port is free the tracker is heard."""
    from lightamp.tracking import opentrack

    thieves = []
    real_bind = opentrack._bind_udp

    def port_taken_in_the_gap(host, port, buffer):
        if not thieves:
            thief = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            thief.bind((host, port))
            thieves.append(thief)
        return real_bind(host, port, buffer)

    with OpenTrackReceiver("127.0.0.1", 0, sender_timeout_s=0.1) as rx, udp() as tracker:
        address = rx.address
        tracker.sendto(head(0.0), address)
        assert arrived(rx)
        assert rx.sample(0.0) is not None
        monkeypatch.setattr(opentrack, "_bind_udp", port_taken_in_the_gap)
        time.sleep(0.15)
        assert rx.sample(0.2) is None and rx.unbound is not None     # no exception
        assert rx.sample(0.3) is None and rx.unbound is not None     # still taken
        thieves[0].close()
        assert rx.sample(0.4) is None and rx.unbound is None         # bound again
        assert rx.address == address
        tracker.sendto(head(3.0), address)
        assert arrived(rx)
        assert is_head(rx.sample(0.5), 3.0, 0.5)


def test_a_sender_that_keeps_sending_stays_followed():
    with OpenTrackReceiver("127.0.0.1", 0, sender_timeout_s=0.2) as rx, udp() as tracker, \
            udp() as other:
        for k in range(8):                       # 0.4 s, twice the timeout
            tracker.sendto(head(0.1 * k), rx.address)
            assert arrived(rx)
            assert is_head(rx.sample(0.05 * k + 0.01), 0.1 * k, 0.05 * k + 0.01)
            other.sendto(head(3.0), rx.address)
            time.sleep(0.05)
        assert rx.sender == tracker.getsockname()


def test_sender_timeout_must_be_a_positive_number():
    for bad in (0, -1.0, float("nan"), float("inf"), "1", True):
        with pytest.raises(ValueError, match="sender_timeout_s"):
            OpenTrackReceiver("127.0.0.1", 0, sender_timeout_s=bad)
