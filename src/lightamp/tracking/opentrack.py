"""OpenTrack's "UDP over network" output, received on a non-blocking socket.

Each datagram is 48 bytes: six float64 in the sender's byte order (little-endian on x86
and ARM, which this receiver assumes): ``x, y, z`` in centimetres, then ``yaw, pitch,
roll`` in degrees (OpenTrack's ``TX, TY, TZ, Yaw, Pitch, Roll`` order). OpenTrack's
default port is 4242.

Axis mapping (OpenTrack → lightamp)
-----------------------------------
lightamp is right-handed, +Y up, the head looks down −Z, ``R = Ry(yaw)·Rx(pitch)·Rz(roll)``
with positive yaw turning left, positive pitch looking up, positive roll tilting left.
OpenTrack's own plugins for trackers that report in exactly that frame (the Oculus Rift
SDK 1.x and SteamVR/OpenVR trackers) convert as ``Yaw = −yaw``, ``Pitch = +pitch``,
``Roll = +roll``, ``TX = −x``, ``TY = +y``, ``TZ = +z`` (times 100 for cm); OpenTrack
composes yaw, then pitch, then roll (Tait–Bryan, heading first) as we do. So we assume,
and invert here:

==========  =======================  ====================================
OpenTrack   meaning (positive)       lightamp
==========  =======================  ====================================
x (cm)      head moves to its left   ``position.x = origin.x − x/100``
y (cm)      head moves up            ``position.y = origin.y + y/100``
z (cm)      head moves back          ``position.z = origin.z + z/100``
yaw (°)     head turns right         ``yaw = −Yaw``
pitch (°)   head looks up            ``pitch = +Pitch``
roll (°)    head tilts left          ``roll = +Roll``
==========  =======================  ====================================

This is an assumption from OpenTrack's source, not a documented contract; a tracker or
profile may differ (OpenTrack's Options → Output can invert any axis). If an axis moves
the wrong way, pass ``invert={"yaw", ...}`` (names: x, y, z, yaw, pitch, roll) to flip it
relative to the table.
"""

from __future__ import annotations

import math
import socket
import struct
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike

from ..core import Pose
from ..core.transforms import quat_from_ypr_deg, quat_multiply, quat_to_matrix
from .base import PoseGuard, SourceStats, fmt_vec, safe_unit

DATAGRAM = struct.Struct("<6d")
DATAGRAM_SIZE = DATAGRAM.size  # 48
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 4242
AXES = ("x", "y", "z", "yaw", "pitch", "roll")
#: Signs taking OpenTrack's (x, y, z, yaw, pitch, roll) to lightamp's (see the table above).
DEFAULT_SIGNS = (-1.0, 1.0, 1.0, -1.0, 1.0, 1.0)
_MAX_DATAGRAM = 65536


def opentrack_signs(invert: Iterable[str] = ()) -> tuple[float, ...]:
    """The six axis signs, with the named axes flipped relative to :data:`DEFAULT_SIGNS`."""
    names = list(invert)
    bad = [n for n in names if n not in AXES]
    if bad:
        raise ValueError(f"OpenTrack: unknown axis {bad[0]!r} to invert (axes: {AXES})")
    return tuple(-s if a in names else s for a, s in zip(AXES, DEFAULT_SIGNS, strict=True))


def pose_from_opentrack(values: ArrayLike, t: float, *,
                        origin: ArrayLike = (0.0, 1.7, 0.0),
                        origin_orientation: ArrayLike = (0.0, 0.0, 0.0, 1.0),
                        signs: Iterable[float] = DEFAULT_SIGNS) -> Pose:
    """Map one OpenTrack sample ``(x, y, z cm, yaw, pitch, roll deg)`` to a lightamp pose.

    The values must be finite (:class:`OpenTrackReceiver` checks before calling).

    Parameters
    ----------
    values
        the six numbers of a datagram.
    t
        the pose's time stamp, seconds.
    origin
        world position (metres) of the tracker's zero, e.g. standing eye height.
    origin_orientation
        world orientation (quaternion) of the tracker's zero: the
        tracker's frame is rotated by it, so its "forward" can face any way in the world.
    signs
        per-axis signs (see :func:`opentrack_signs`).
    """
    v = np.asarray(values, dtype=np.float64).reshape(6) * np.asarray(tuple(signs), float)
    base = safe_unit(origin_orientation)
    if base is None:
        raise ValueError("OpenTrack: origin_orientation must be a non-zero quaternion")
    local = quat_from_ypr_deg(v[3], v[4], v[5])
    offset = quat_to_matrix(base) @ (v[:3] / 100.0)
    position = np.asarray(origin, dtype=np.float64).reshape(3) + offset
    return Pose(float(t), position, quat_multiply(base, local), None)


def send_opentrack(sock: socket.socket, addr: tuple[str, int], x: float, y: float, z: float,
                   yaw: float, pitch: float, roll: float) -> int:
    """Send one OpenTrack datagram (cm, degrees) the way OpenTrack does; returns bytes sent.

    For tests and for simulating a tracker::

        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        send_opentrack(s, ("127.0.0.1", 4242), 0, 0, 0, 30, 0, 0)  # head turned 30° right
    """
    return sock.sendto(DATAGRAM.pack(x, y, z, yaw, pitch, roll), addr)


def parse_address(spec: str | None, *, default_host: str = DEFAULT_HOST,
                  default_port: int = DEFAULT_PORT) -> tuple[str, int]:
    """``"HOST:PORT"``, ``"PORT"``, ``"HOST"`` or ``None``/``""`` → ``(host, port)``."""
    if not spec:
        return default_host, default_port
    host, sep, port_text = spec.rpartition(":")
    if not sep:
        if spec.isdigit():
            host, port_text = default_host, spec
        else:
            host, port_text = spec, str(default_port)
    host = host.strip("[]") or default_host
    try:
        port = int(port_text)
    except ValueError:
        raise ValueError(f"OpenTrack address {spec!r}: port must be a number, "
                         f"got {port_text!r}") from None
    if not 0 <= port <= 65535:
        raise ValueError(f"OpenTrack address {spec!r}: port must be in 0…65535, got {port}")
    return host, port


class OpenTrackReceiver:
    """A :class:`~lightamp.tracking.base.PoseSource` fed by OpenTrack's UDP output.

    Parameters
    ----------
    host, port
        where to listen (default ``127.0.0.1:4242``; port 0 lets the OS pick,
        see :attr:`address`). Listening beyond loopback needs an explicit host.
    origin
        world position (metres) of the tracker's zero; default standing eye height.
    origin_orientation
        world orientation of the tracker's zero (quaternion).
    invert
        axis names to flip relative to the default mapping (module docstring).
    max_speed_mps, max_angular_speed_dps, resync_after
        jump limits of the
        :class:`~lightamp.tracking.base.PoseGuard`.
    max_datagrams_per_sample
        most datagrams one ``sample`` call reads (bounds the time a
        flood can take from a frame; the rest wait for the next frame).
    recv_buffer_bytes
        requested socket receive buffer, so bursts between frames are not
        dropped by the kernel (the OS may grant less; see :attr:`recv_buffer_granted`).

    Notes
    -----
    ``sample(t)`` drains the socket without blocking and returns the newest good datagram
    as a pose stamped ``t`` (the frame time), or ``None`` if nothing good arrived. Wrong
    sizes (``"size"``), non-finite values (``"nonfinite"``), values beyond any tracker's
    range (``"range"``: ``|angle| > 360°`` or ``|x|,|y|,|z| > 1000 cm``) and jumps
    (``"jump"``) are dropped and counted in :attr:`stats`; good datagrams older than the
    newest good one in the same drain count as ``superseded``. The last good pose is held
    in :attr:`last`.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *,
                 origin: ArrayLike = (0.0, 1.7, 0.0),
                 origin_orientation: ArrayLike = (0.0, 0.0, 0.0, 1.0),
                 invert: Iterable[str] = (), max_speed_mps: float = 5.0,
                 max_angular_speed_dps: float = 1000.0, resync_after: int | None = 10,
                 max_datagrams_per_sample: int = 10_000,
                 recv_buffer_bytes: int = 4 << 20) -> None:
        o = np.asarray(origin, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(o)):
            raise ValueError(f"OpenTrackReceiver: origin must be finite, got {tuple(o)}")
        if safe_unit(origin_orientation) is None:
            raise ValueError("OpenTrackReceiver: origin_orientation must be a finite "
                             "non-zero quaternion")
        if int(max_datagrams_per_sample) < 1:
            raise ValueError("OpenTrackReceiver: max_datagrams_per_sample must be ≥ 1")
        self.origin = o
        self.origin_orientation = np.asarray(origin_orientation, dtype=np.float64)
        self.signs = opentrack_signs(invert)
        self.max_datagrams_per_sample = int(max_datagrams_per_sample)
        self.stats = SourceStats(name=f"opentrack {host}:{port}")
        self.guard = PoseGuard(self.stats, max_speed_mps=max_speed_mps,
                               max_angular_speed_dps=max_angular_speed_dps,
                               resync_after=resync_after)
        self._buf = bytearray(_MAX_DATAGRAM)
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, int(recv_buffer_bytes))
        except OSError:
            pass  # keep the OS default
        try:
            self._sock.bind((host, int(port)))
        except OSError as exc:
            self._sock.close()
            raise OSError(f"OpenTrackReceiver: cannot listen on {host}:{port}: {exc}") from exc
        self._sock.setblocking(False)
        self.address: tuple[str, int] = self._sock.getsockname()[:2]
        self.stats.name = f"opentrack {self.address[0]}:{self.address[1]}"
        self.recv_buffer_granted = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)

    @property
    def last(self) -> Pose | None:
        """The last good pose (``None`` until the first good datagram)."""
        return self.guard.last

    def _values(self, n: int) -> tuple[float, ...] | None:
        """Decode one received datagram of ``n`` bytes, or count why it is dropped."""
        if n != DATAGRAM_SIZE:
            self.stats.drop("size", f"datagram of {n} bytes (expected {DATAGRAM_SIZE})")
            return None
        values = DATAGRAM.unpack_from(self._buf, 0)
        if not all(math.isfinite(v) for v in values):
            self.stats.drop("nonfinite", f"values {fmt_vec(values)}")
            return None
        if any(abs(v) > 1000.0 for v in values[:3]) or any(abs(v) > 360.0 for v in values[3:]):
            self.stats.drop("range", f"values {fmt_vec(values)} beyond ±1000 cm / ±360°")
            return None
        return values

    def sample(self, t: float) -> Pose | None:
        """Drain the socket; the newest good datagram as a pose stamped ``t``, or ``None``."""
        good: list[tuple[float, ...]] = []
        for _ in range(self.max_datagrams_per_sample):
            try:
                n = self._sock.recv_into(self._buf)
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:  # e.g. ICMP errors surfacing on some platforms
                self.stats.received += 1
                self.stats.drop("parse", f"socket error {exc}")
                continue
            self.stats.received += 1
            values = self._values(n)
            if values is not None:
                good.append(values)
        if not good:
            return None
        # Newest first: the first that passes the guard wins; newer ones that fail are
        # drops, older ones are superseded.
        for k in range(len(good) - 1, -1, -1):
            pose = pose_from_opentrack(good[k], t, origin=self.origin,
                                       origin_orientation=self.origin_orientation,
                                       signs=self.signs)
            accepted = self.guard.decide(*self.guard.check(pose),
                                         may_resync=k == len(good) - 1)
            if accepted is not None:
                self.stats.superseded += k
                return accepted
        return None

    def close(self) -> None:
        """Close the socket (idempotent)."""
        self._sock.close()

    def __enter__(self) -> OpenTrackReceiver:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:
        sock = getattr(self, "_sock", None)
        if sock is not None:
            sock.close()
