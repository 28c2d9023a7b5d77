"""Benchmark: the OpenTrack receiver's ``sample()`` under backlog and flood, on real
loopback UDP sockets (127.0.0.1 only).

Run: ``make bench-opentrack`` (or ``python benchmarks/bench_opentrack.py [--quick]``).

- *backlog*: 10,000 valid datagrams that each jump far from the held pose (a re-centred
  tracker) are sent at once, then one ``sample()`` is timed;
- *flood*: another process floods the port as fast as it can (garbage, or valid
  datagrams far from the head) while a tracker process sends the true head at 250 Hz;
  the frame loop calls ``sample()`` at 60 Hz and the time of each call is recorded, and
  the *age* of the pose in use at each frame (frame time − when the tracker sent it):
  the newest-valid latency;
- *quiet*: the tracker alone, for the latency floor.

Times are wall clock and the calling thread's CPU time (on a shared machine the wall time
also holds waits for a core). Each case runs the receiver as it is (*now*: it follows the
tracker once it has accepted a datagram from it, so the kernel refuses the flooder's),
the same receiver taking any sender (*any*: ``follow_sender=False``) and, side by side in
the same run, the one the issue measured (*before*: a 4 MiB buffer drained up to 10,000
datagrams per call, every well-formed one turned into a pose and offered to the guard,
every drop message formatted). The first drop of each kind is logged once per receiver
(a warning line); the backlog case has each receiver log its ``jump`` line before the
timed call, as a running session has.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import socket
import statistics
import struct
import time

import numpy as np

from lightamp.core.transforms import ypr_deg_from_quat
from lightamp.tracking import OpenTrackReceiver, pose_from_opentrack
from lightamp.tracking.base import fmt_vec

FRAME_S = 1 / 60
TRACKER_HZ = 250
DATAGRAM = struct.Struct("<6d")


class BeforeReceiver(OpenTrackReceiver):
    """The receiver as it was: drain everything (≤ 10,000), a pose and a guard check
    per well-formed datagram (newest first), drop messages formatted eagerly."""

    def __init__(self, host: str, port: int, **kw) -> None:
        super().__init__(host, port, recv_buffer_bytes=4 << 20, max_datagrams_per_sample=1,
                         **kw)
        self._buf = bytearray(65536)

    def sample(self, t):  # noqa: ANN001, ANN201
        good = []
        for _ in range(10_000):
            try:
                n = self._sock.recv_into(self._buf)
            except (BlockingIOError, InterruptedError):
                break
            self.stats.received += 1
            if n != 48:
                self.stats.drop("size", f"datagram of {n} bytes (expected 48)")
                continue
            v = DATAGRAM.unpack_from(self._buf, 0)
            if not all(np.isfinite(v)):
                self.stats.drop("nonfinite", f"values {fmt_vec(v)}")
                continue
            if any(abs(x) > 1000 for x in v[:3]) or any(abs(x) > 360 for x in v[3:]):
                self.stats.drop("range", f"values {fmt_vec(v)} beyond ±1000 cm / ±360°")
                continue
            good.append(v)
        for k in range(len(good) - 1, -1, -1):
            pose = pose_from_opentrack(good[k], t, origin=self.origin, signs=self.signs)
            accepted = self.guard.decide(*self.guard.check(pose), may_resync=k == len(good) - 1)
            if accepted is not None:
                self.stats.superseded += k
                return accepted
        return None


KINDS = ("before", "any", "now")


def make(kind: str) -> OpenTrackReceiver:
    if kind == "before":
        return BeforeReceiver("127.0.0.1", 0, origin=(0.0, 0.0, 0.0), resync_after=None)
    return OpenTrackReceiver("127.0.0.1", 0, origin=(0.0, 0.0, 0.0), resync_after=None,
                             follow_sender=kind == "now")


def backlog(kind: str, n: int, reps: int) -> tuple[float, float, int]:
    """Median wall and CPU ms of one sample() after ``n`` jumping datagrams; datagrams
    it read."""
    times, cpus, read = [], [], []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as tx:
        for _ in range(reps):
            with make(kind) as rx:
                tx.sendto(DATAGRAM.pack(0, 0, 0, 0, 0, 0), rx.address)
                time.sleep(0.01)
                rx.sample(0.0)
                tx.sendto(DATAGRAM.pack(500, 0, 0, 90, 0, 0), rx.address)   # its jump line
                time.sleep(0.01)
                rx.sample(FRAME_S / 2)
                for k in range(n):
                    tx.sendto(DATAGRAM.pack(500, 0, 0, 90 + 1e-4 * k, 0, 0), rx.address)
                time.sleep(0.02)
                before = rx.stats.received
                t0, c0 = time.perf_counter(), time.thread_time()
                rx.sample(FRAME_S)
                cpus.append(time.thread_time() - c0)
                times.append(time.perf_counter() - t0)
                read.append(rx.stats.received - before)
    return (statistics.median(times) * 1e3, statistics.median(cpus) * 1e3,
            int(statistics.median(read)))


def _flooder(port: int, mode: str, seconds: float, ready) -> None:  # noqa: ANN001
    # jumping: two far-apart poses in turn, each far from the head and from the other
    payloads = {"garbage": [b"\x00" * 13] * 2,
                "jumping": [DATAGRAM.pack(800, 0, 0, 170, 0, 0),
                            DATAGRAM.pack(-800, 0, 0, -10, 0, 0)]}[mode]
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        ready.set()
        end = time.monotonic() + seconds
        addr = ("127.0.0.1", port)
        while time.monotonic() < end:
            for k in range(256):
                try:
                    s.sendto(payloads[k & 1], addr)
                except OSError:
                    pass


def _tracker(port: int, seconds: float, conn, ready) -> None:  # noqa: ANN001
    """The true head at 250 Hz: sample k has yaw = (k mod 3600)·0.1 − 180 (OpenTrack
    degrees), so the pose a frame uses says which one it is."""
    sent = []
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        ready.set()
        start = time.monotonic()
        k = 0
        while (now := time.monotonic()) < start + seconds:
            due = start + k / TRACKER_HZ
            if now < due:
                time.sleep(due - now)
            s.sendto(DATAGRAM.pack(0, 0, 0, (k % 3600) * 0.1 - 180.0, 0, 0),
                     ("127.0.0.1", port))
            sent.append(time.monotonic())
            k += 1
    conn.send(sent)


def flood(kind: str, mode: str | None, seconds: float) -> dict[str, float]:
    """Frame loop at 60 Hz under a flood (``None``: the tracker alone)."""
    ctx = mp.get_context("spawn")
    with make(kind) as rx:
        port = rx.address[1]
        ready = ctx.Event()
        procs = []
        mine, theirs = ctx.Pipe()
        tracking = ctx.Event()
        procs.append(ctx.Process(target=_tracker, args=(port, seconds + 1.0, theirs, tracking)))
        procs[-1].start()
        tracking.wait(10)
        while rx.sample(0.0) is None:             # the head first, then the flood
            time.sleep(0.001)
        if mode is not None:
            procs.append(ctx.Process(target=_flooder, args=(port, mode, seconds + 0.5, ready)))
            procs[-1].start()
            ready.wait(10)
        call_ms, cpu_ms, used = [], [], []   # per frame: sample() wall, CPU; (wall, seq)
        start = time.monotonic()
        seq = None
        frame = 1
        while time.monotonic() < start + seconds:
            due = start + frame * FRAME_S
            wait = due - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            t0, c0 = time.perf_counter(), time.thread_time()
            pose = rx.sample(frame * FRAME_S)
            call_ms.append((time.perf_counter() - t0) * 1e3)
            cpu_ms.append((time.thread_time() - c0) * 1e3)
            if pose is not None:
                yaw = -ypr_deg_from_quat(pose.orientation)[0]
                seq = round((yaw + 180.0) / 0.1) % 3600
            used.append((time.monotonic(), seq))
            frame += 1
        sent = mine.recv()
        for p in procs:
            p.join(10)
    ages = []
    for wall, s in used[15:]:                       # after the first quarter second
        if s is None:
            continue
        # the newest send of this sequence number before the frame
        candidates = [sent[k] for k in range(s, len(sent), 3600) if sent[k] <= wall]
        if candidates:
            ages.append((wall - max(candidates)) / FRAME_S)
    arr = np.array(call_ms[15:] or call_ms)
    cpu = np.array(cpu_ms[15:] or cpu_ms)
    return {"median_ms": float(np.median(arr)), "p99_ms": float(np.percentile(arr, 99)),
            "cpu_median_ms": float(np.median(cpu)), "cpu_p99_ms": float(np.percentile(cpu, 99)),
            "max_ms": float(arr.max()), "frames": len(arr),
            "age_median": float(np.median(ages)) if ages else float("nan"),
            "age_p95": float(np.percentile(ages, 95)) if ages else float("nan"),
            "received": rx.stats.received}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    args = ap.parse_args()
    reps, seconds = (3, 2.0) if args.quick else (7, 5.0)
    print("backlog: 10,000 jumping datagrams queued, then one sample()")
    print(f"{'receiver':>9} {'wall ms':>9} {'cpu ms':>9} {'datagrams read':>15}")
    res = {}
    for kind in KINDS:
        res[kind] = backlog(kind, 10_000, reps)
        print(f"{kind:>9} {res[kind][0]:9.3f} {res[kind][1]:9.3f} {res[kind][2]:15d}")
    print(f"before / now (CPU): {res['before'][1] / res['now'][1]:.0f}x")
    print()
    print(f"60 Hz frame loop, tracker at {TRACKER_HZ} Hz, {seconds:g} s each; "
          "age = frame time - when the tracker sent the pose in use, in frames")
    print(f"{'flood':>8} {'receiver':>9} {'median ms':>10} {'p99 ms':>8} {'max ms':>8} "
          f"{'cpu med':>8} {'cpu p99':>8} {'frames':>7} {'age med':>8} {'age p95':>8} "
          f"{'datagrams':>10}")
    for mode in (None, "garbage", "jumping"):
        for kind in KINDS:
            r = flood(kind, mode, seconds)
            print(f"{mode or 'none':>8} {kind:>9} {r['median_ms']:10.3f} {r['p99_ms']:8.3f} "
                  f"{r['max_ms']:8.3f} {r['cpu_median_ms']:8.3f} {r['cpu_p99_ms']:8.3f} "
                  f"{r['frames']:7d} {r['age_median']:8.2f} "
                  f"{r['age_p95']:8.2f} {r['received']:10d}")


if __name__ == "__main__":
    main()
