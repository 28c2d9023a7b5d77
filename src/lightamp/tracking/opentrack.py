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

import logging
import math
import socket
import struct
import time
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core import Pose
from ..core.transforms import quat_to_matrix, quats_from_ypr_deg
from .base import PoseGuard, SourceStats, fmt_vec, safe_unit

DATAGRAM = struct.Struct("<6d")
DATAGRAM_SIZE = DATAGRAM.size  # 48
DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 4242
AXES = ("x", "y", "z", "yaw", "pitch", "roll")
#: Signs taking OpenTrack's (x, y, z, yaw, pitch, roll) to lightamp's (see the table above).
DEFAULT_SIGNS = (-1.0, 1.0, 1.0, -1.0, 1.0, 1.0)
#: Bytes per receive slot: a datagram of OpenTrack's size fits; longer ones are cut
#: there by the kernel, which still reports their true size (MSG_TRUNC).
_SLOT = 64
_TRUNC = getattr(socket, "MSG_TRUNC", 0)
#: Largest magnitude a tracker reports: ±1000 cm for x, y, z, ±360° for the angles.
_LIMITS = np.array([1000.0, 1000.0, 1000.0, 360.0, 360.0, 360.0])
log = logging.getLogger("lightamp.tracking")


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
    base = safe_unit(origin_orientation)
    if base is None:
        raise ValueError("OpenTrack: origin_orientation must be a non-zero quaternion")
    v = np.asarray(values, dtype=np.float64).reshape(1, 6)
    position, orientation = map_opentrack(v, np.asarray(tuple(signs), float),
                                          np.asarray(origin, dtype=np.float64).reshape(3),
                                          *tracker_frame(base))
    return Pose(float(t), position[0], orientation[0], None)


def tracker_frame(base: NDArray[np.float64]) -> tuple[NDArray[np.float64],
                                                       NDArray[np.float64]]:
    """The tracker's frame in the world from its unit orientation ``base``: the rotation
    ``(3, 3)`` for offsets and the ``(4, 4)`` matrix ``M`` with ``base ⊗ q = M @ q``
    (computed once per receiver, not per frame)."""
    x, y, z, w = (float(c) for c in base)
    left = np.array([[w, -z, y, x], [z, w, -x, y], [-y, x, w, z], [-x, -y, -z, w]])
    return quat_to_matrix(base), left


def map_opentrack(values: NDArray[np.float64], signs: NDArray[np.float64],
                  origin: NDArray[np.float64], rotation: NDArray[np.float64],
                  left: NDArray[np.float64]
                  ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """:func:`pose_from_opentrack` for a batch: ``values`` ``(n, 6)`` (cm, degrees) →
    world positions ``(n, 3)`` and unit quaternions ``(n, 4)``; ``rotation``, ``left``
    from :func:`tracker_frame`. One numpy pass, so a whole drain costs about one
    datagram."""
    v = values * signs
    local = quats_from_ypr_deg(v[:, 3:])
    position = origin + (v[:, :3] / 100.0) @ rotation.T
    return position, local @ left.T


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


def _why(reason: str, size: int, values: NDArray[np.float64]) -> str:
    """The log detail of a dropped datagram (built only when the drop is logged)."""
    if reason == "size":
        got = f"{size}" if size <= _SLOT or not _TRUNC else f"more than {_SLOT}"
        return f"datagram of {got} bytes (expected {DATAGRAM_SIZE})"
    if reason == "nonfinite":
        return f"values {fmt_vec(values)}"
    return f"values {fmt_vec(values)} beyond ±1000 cm / ±360°"


def _is_wildcard(host: str) -> bool:
    return host in ("0.0.0.0", "::", "")


def _fmt_addr(address: tuple[str, int]) -> str:
    host, port = address[0], address[1]
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def _bind_udp(host: str, port: int, recv_buffer_bytes: int) -> socket.socket:
    """A non-blocking UDP socket bound to ``host:port`` (IPv4 or IPv6, as ``host`` is)."""
    where = _fmt_addr((host, port))
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_DGRAM)
    except (socket.gaierror, UnicodeError) as exc:
        raise OSError(f"OpenTrackReceiver: cannot listen on {where}: unknown host "
                      f"({exc})") from None
    family, _type, _proto, _name, addr = infos[0]
    sock = socket.socket(family, socket.SOCK_DGRAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, recv_buffer_bytes)
    except OSError:
        pass  # keep the OS default
    try:
        sock.bind(addr)
    except OSError as exc:
        sock.close()
        raise OSError(f"OpenTrackReceiver: cannot listen on {where}: "
                      f"{exc.strerror or exc}") from None
    sock.setblocking(False)
    return sock


class OpenTrackReceiver:
    """A :class:`~lightamp.tracking.base.PoseSource` fed by OpenTrack's UDP output.

    Parameters
    ----------
    host, port
        where to listen (default ``127.0.0.1:4242``; port 0 lets the OS pick,
        see :attr:`address`). IPv6 hosts (``::1``) work too. Listening beyond loopback
        needs an explicit host and logs a warning (``0.0.0.0`` / ``::`` take datagrams
        from any machine on the network).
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
        sustained flood can take from a frame; the rest wait for the next frame).
    recv_buffer_bytes
        requested socket receive buffer. It bounds the backlog the kernel
        keeps between frames, hence the work of one ``sample``: the default (32 KiB;
        Linux doubles it) holds about 80 datagrams, 0.3 s of a 250 Hz tracker.
        When it is full the kernel drops newer datagrams; the tracker's next datagram
        after a drain is taken (see :attr:`recv_buffer_granted` for what the OS gave).
    guard_checks_per_sample
        how many of the newest well-formed datagrams of one drain
        are turned into poses and offered to the guard (newest first, stopping at the
        first that passes); older ones count as ``superseded``.
    follow_sender
        ``True`` (default): once a datagram is accepted, follow its sender
        (:attr:`sender`) by connecting the socket to it, so the kernel refuses everyone
        else's datagrams before they fill the buffer: a second sender flooding the port
        neither costs a frame time nor crowds out the tracker's datagrams. Datagrams from
        others already queued then are dropped as ``"sender"``; later ones are refused by
        the kernel unseen (not counted). ``False``: take any sender's datagrams.
    sender_timeout_s
        when the followed sender has sent nothing for this long (seconds of
        ``time.monotonic``), the receiver listens to any sender again (a restarted
        OpenTrack sends from a new port).

    Notes
    -----
    ``sample(t)`` drains the socket without blocking into a preallocated buffer, one
    64-byte slot per datagram, and classifies the whole drain at once with numpy: wrong
    sizes (``"size"``), non-finite values (``"nonfinite"``) and values beyond any
    tracker's range (``"range"``: ``|angle| > 360°`` or ``|x|,|y|,|z| > 1000 cm``) are
    dropped and counted in :attr:`stats`. Only the newest few well-formed datagrams become
    poses; the first of them the guard accepts (no ``"jump"``) is returned, stamped with
    the frame time ``t``; newer ones the guard refused are drops, older ones superseded.
    ``None`` if nothing good arrived; the last good pose is held in :attr:`last`.
    """

    def __init__(self, host: str = DEFAULT_HOST, port: int = DEFAULT_PORT, *,
                 origin: ArrayLike = (0.0, 1.7, 0.0),
                 origin_orientation: ArrayLike = (0.0, 0.0, 0.0, 1.0),
                 invert: Iterable[str] = (), max_speed_mps: float = 5.0,
                 max_angular_speed_dps: float = 1000.0, resync_after: int | None = 10,
                 max_datagrams_per_sample: int = 1024,
                 recv_buffer_bytes: int = 32 << 10,
                 guard_checks_per_sample: int = 4, follow_sender: bool = True,
                 sender_timeout_s: float = 1.0) -> None:
        o = np.asarray(origin, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(o)):
            raise ValueError(f"OpenTrackReceiver: origin must be finite, got {tuple(o)}")
        if safe_unit(origin_orientation) is None:
            raise ValueError("OpenTrackReceiver: origin_orientation must be a finite "
                             "non-zero quaternion")
        for name, value in (("max_datagrams_per_sample", max_datagrams_per_sample),
                            ("guard_checks_per_sample", guard_checks_per_sample)):
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"OpenTrackReceiver: {name} must be an integer ≥ 1, "
                                 f"got {value!r}")
        if not (isinstance(sender_timeout_s, int | float) and not isinstance(sender_timeout_s, bool)
                and math.isfinite(sender_timeout_s) and sender_timeout_s > 0):
            raise ValueError(f"OpenTrackReceiver: sender_timeout_s must be a finite number of "
                             f"seconds > 0, got {sender_timeout_s!r}")
        self.follow_sender = bool(follow_sender)
        self.sender_timeout_s = float(sender_timeout_s)
        #: The sender being followed (its address), or ``None`` while any is taken.
        self.sender: tuple[str, int] | None = None
        self._heard = 0.0                 # when the followed sender was last heard
        #: Why the socket is not bound now (its port taken while a silent sender was let
        #: go: :meth:`sample` binds again each call), or ``None``.
        self.unbound: str | None = None
        self._mixed = True                # the queue may hold others' datagrams
        self._senders: list[tuple[str, int] | None] = [None] * max_datagrams_per_sample
        self.origin = o
        self.origin_orientation = np.asarray(origin_orientation, dtype=np.float64)
        self.signs = opentrack_signs(invert)
        self._signs = np.asarray(self.signs, dtype=np.float64)
        self._frame = tracker_frame(safe_unit(origin_orientation))
        self.max_datagrams_per_sample = max_datagrams_per_sample
        self.guard_checks_per_sample = guard_checks_per_sample
        self.stats = SourceStats(name=f"opentrack {host}:{port}")
        self.guard = PoseGuard(self.stats, max_speed_mps=max_speed_mps,
                               max_angular_speed_dps=max_angular_speed_dps,
                               resync_after=resync_after)
        # One slot per datagram: the drain writes, numpy reads the whole batch.
        self._slots = bytearray(_SLOT * max_datagrams_per_sample)
        self._views = [memoryview(self._slots)[k * _SLOT:(k + 1) * _SLOT]
                       for k in range(max_datagrams_per_sample)]
        self._sizes = np.zeros(max_datagrams_per_sample, dtype=np.int64)
        self._recv_buffer_bytes = int(recv_buffer_bytes)
        self._sock = _bind_udp(host, int(port), self._recv_buffer_bytes)
        self.address: tuple[str, int] = self._sock.getsockname()[:2]
        self.stats.name = f"opentrack {_fmt_addr(self.address)}"
        self.recv_buffer_granted = self._sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF)
        if _is_wildcard(self.address[0]):
            log.warning("OpenTrack: listening on all interfaces (%s): any machine on the "
                        "network can move the head", _fmt_addr(self.address))

    @property
    def last(self) -> Pose | None:
        """The last good pose (``None`` until the first good datagram)."""
        return self.guard.last

    def _drain(self) -> int:
        """Read pending datagrams into the slots (their true sizes in ``_sizes``, their
        senders in ``_senders`` while the queue may hold anyone's); returns how many were
        kept (datagrams from others than the followed sender are dropped here)."""
        if self._mixed and self.follow_sender:
            return self._drain_from_any()
        recv_into, sizes = self._sock.recv_into, []
        for view in self._views:
            try:
                sizes.append(recv_into(view, _SLOT, _TRUNC))
            except (BlockingIOError, InterruptedError):
                break
            except OSError as exc:  # e.g. ICMP errors surfacing on some platforms
                self._socket_error(exc)
        self._sizes[:len(sizes)] = sizes
        return len(sizes)

    def _drain_from_any(self) -> int:
        """:meth:`_drain` noting each datagram's sender (``recvfrom``)."""
        recvfrom_into, views, senders = self._sock.recvfrom_into, self._views, self._senders
        sizes, followed, others = [], self.sender, 0
        emptied = False
        for _ in range(len(views)):
            try:
                size, sender = recvfrom_into(views[len(sizes)], _SLOT, _TRUNC)
            except (BlockingIOError, InterruptedError):
                emptied = True
                break
            except OSError as exc:
                self._socket_error(exc)
                continue
            if followed is not None and sender[:2] != followed:
                others += 1
                continue
            senders[len(sizes)] = sender[:2]
            sizes.append(size)
        if others:
            self.stats.received += others
            self.stats.drop("sender", lambda: f"{others} datagram(s) from others than the "
                            f"followed sender {_fmt_addr(followed)}", count=others)
        if emptied and followed is not None:
            self._mixed = False          # connected and drained: only the sender's now
        self._sizes[:len(sizes)] = sizes
        return len(sizes)

    def _socket_error(self, exc: OSError) -> None:
        self.stats.received += 1
        self.stats.drop("parse", lambda: f"socket error {exc}")

    def _classify(self, n: int) -> NDArray[np.intp]:
        """Indices of the drain's well-formed datagrams; the bad ones counted by reason."""
        sizes = self._sizes[:n]
        values = np.frombuffer(self._slots, dtype="<f8", count=n * _SLOT // 8
                               ).reshape(n, _SLOT // 8)[:, :6]
        with np.errstate(invalid="ignore"):       # NaN compares false: not inside
            inside = (np.abs(values) <= _LIMITS).all(axis=1) & (sizes == DATAGRAM_SIZE)
        good = np.flatnonzero(inside)
        if good.size < n:
            self._count_bad(sizes, values)
        return good

    def _count_bad(self, sizes: NDArray[np.int64], values: NDArray[np.float64]) -> None:
        """Count the drain's bad datagrams by reason (size, nonfinite, range)."""
        sized = sizes == DATAGRAM_SIZE
        finite = sized & np.isfinite(values).all(axis=1)
        with np.errstate(invalid="ignore"):
            inside = finite & (np.abs(values) <= _LIMITS).all(axis=1)
        for reason, bad in (("size", ~sized), ("nonfinite", sized & ~finite),
                            ("range", finite & ~inside)):
            count = int(np.count_nonzero(bad))
            if count:
                i = int(np.flatnonzero(bad)[0])
                self.stats.drop(reason, lambda i=i, reason=reason: _why(reason, sizes[i],
                                                                        values[i]),
                                count=count)

    def _follow(self, sender: tuple[str, int] | None, now: float) -> None:
        """Connect to ``sender``: the kernel refuses others' datagrams from now on."""
        if sender is None:
            return
        try:
            self._sock.connect(sender)
        except OSError as exc:
            log.warning("OpenTrack: cannot follow sender %s (%s): taking any sender",
                        _fmt_addr(sender), exc.strerror or exc)
            return
        self.sender, self._heard, self._mixed = sender, now, True
        try:                          # nothing queued from before: only the sender's now
            self._sock.recv_into(self._views[0], 1, socket.MSG_PEEK)
        except (BlockingIOError, InterruptedError):
            self._mixed = False
        except OSError:
            pass
        log.info("OpenTrack: following sender %s; others are refused until it is silent "
                 "for %g s", _fmt_addr(sender), self.sender_timeout_s)

    def _release(self) -> None:
        """Listen to any sender again: a fresh socket on the same address (a UDP socket
        cannot be disconnected portably)."""
        log.info("OpenTrack: sender %s silent for %g s: taking any sender",
                 _fmt_addr(self.sender), self.sender_timeout_s)
        self._sock.close()
        self.sender, self._mixed = None, True
        self._rebind()

    def _rebind(self) -> bool:
        """Bind the fresh socket of :meth:`_release`; ``False`` while the port is taken
        (another program bound it in between): said once, tried again each sample."""
        try:
            self._sock = _bind_udp(self.address[0], self.address[1], self._recv_buffer_bytes)
        except OSError as exc:
            if self.unbound is None:
                log.warning("OpenTrack: %s; trying again each frame", exc)
            self.unbound = str(exc)
            return False
        self.unbound = None
        return True

    def sample(self, t: float) -> Pose | None:
        """Drain the socket; the newest good datagram as a pose stamped ``t``, or ``None``."""
        now = time.monotonic()
        if self.sender is not None and now - self._heard > self.sender_timeout_s:
            self._release()
        if self.unbound is not None and not self._rebind():
            return None
        mixed = self._mixed
        n = self._drain()
        if n == 0:
            return None
        if self.sender is not None:
            self._heard = now
        self.stats.received += n
        pose, slot = self._choose(t, n)
        if pose is not None and self.follow_sender and self.sender is None and mixed:
            self._follow(self._senders[slot], now)
        return pose

    def _choose(self, t: float, n: int) -> tuple[Pose | None, int]:
        """The pose the drain's ``n`` datagrams give (``None`` if none) and its slot."""
        good = self._classify(n)
        if good.size == 0:
            return None, -1
        values = np.frombuffer(self._slots, dtype="<f8", count=n * _SLOT // 8
                               ).reshape(n, _SLOT // 8)[good, :6]
        position, orientation = map_opentrack(values, self._signs, self.origin, *self._frame)
        # Newest first. A vectorised pre-check finds those the guard would take; the
        # guard confirms the newest few of them. Newer ones it refuses are drops ("jump",
        # counted at once), older ones superseded.
        m = good.size
        last = self.guard.last
        if last is not None and not float(t) > last.t:   # order/duplicate: all alike
            clean, reason, detail = self.guard.check(Pose(float(t), position[-1],
                                                          orientation[-1], None))
            self.stats.drop(reason or "order", detail, count=m)
            return None, -1
        fits = self._fits(t, position, orientation)
        order = np.arange(m)[::-1] if fits is None else np.flatnonzero(fits)[::-1]
        if order.size == 0:                        # none fits: the newest may resync
            pose = Pose(float(t), position[-1], orientation[-1], None)
            accepted = self.guard.decide(*self.guard.check(pose), may_resync=True)
            if accepted is not None:
                self.stats.superseded += m - 1
                return accepted, int(good[-1])
            self._count_refused(m - 1)
            return None, -1
        checked = order[:self.guard_checks_per_sample].tolist()
        for rank, k in enumerate(checked):
            pose = Pose(float(t), position[k], orientation[k], None)
            accepted = self.guard.decide(*self.guard.check(pose), may_resync=k == m - 1)
            if accepted is not None:
                # newer ones: `rank` refused by the guard (counted), the rest by the
                # pre-check; older ones are superseded
                self._count_refused(m - 1 - k - rank)
                self.stats.superseded += k
                return accepted, int(good[k])
        self._count_refused(m - order.size)
        self.stats.superseded += order.size - len(checked)
        return None, -1

    def _fits(self, t: float, position: NDArray[np.float64], orientation: NDArray[np.float64]
              ) -> NDArray[np.bool_] | None:
        """Which candidates may pass the guard's jump test against the held pose (its
        limits, a hair wider: the guard confirms); ``None`` when there is nothing to compare
        with. The turn is bounded through ``|q·held| = cos(angle/2)``: few numpy calls."""
        last = self.guard.last
        if last is None:
            return None
        dt = float(t) - last.t
        if not dt > 0:
            return np.zeros(len(position), dtype=bool)     # order/duplicate: all alike
        guard = self.guard
        d = position - last.position
        near = np.einsum("ij,ij->i", d, d) <= (guard.max_speed_mps * dt) ** 2 * (1 + 1e-9)
        half = 0.5 * guard.max_angular_speed * dt
        bound = math.cos(half) - 1e-9 if half < math.pi / 2 else -1.0
        return near & (np.abs(orientation @ last.orientation) >= bound)

    def _count_refused(self, count: int) -> None:
        """Count ``count`` candidates the pre-check refused and the guard never saw."""
        if count > 0:
            self.stats.drop("jump", "farther from the held pose than a head moves",
                            count=count)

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
