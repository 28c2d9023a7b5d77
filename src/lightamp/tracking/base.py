"""The pose-source protocol, drop statistics, and the guard that keeps bad samples out.

Every source the frame loop can read implements :class:`PoseSource`: ``sample(t)`` is
called once per frame with the frame time ``t`` (seconds) and returns a new
:class:`~lightamp.core.Pose`, or ``None`` when nothing new arrived (the caller keeps the last
pose). Sources that hold resources (sockets) also have ``close()``.

Live data (a network tracker, a custom source) goes through a :class:`PoseGuard`: samples
that are non-finite, out of range, out of order, duplicated or that jump faster than a head
can move are dropped and counted in :class:`SourceStats`, and the last good pose is held.
Nothing the guard lets through holds a NaN, an infinity or a non-unit quaternion.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.pose import Pose, PoseSource

log = logging.getLogger("lightamp.tracking")

#: Drop reasons used by the sources in this package (a source may add its own).
REASONS = ("size", "parse", "nonfinite", "range", "order", "duplicate", "jump", "sender")


def close_source(source: object) -> None:
    """Call ``source.close()`` if the source has one (sources without resources need not)."""
    close = getattr(source, "close", None)
    if callable(close):
        close()


class SourceWrapper:
    """Base of the sources that wrap another (``self.source``): closing one, or leaving its
    ``with`` block, closes the wrapped source."""

    source: object

    def close(self) -> None:
        close_source(self.source)

    def __enter__(self):  # noqa: ANN204 - returns the subclass
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class SampledTimes:
    """``start``, ``end`` and ``duration`` (seconds) of a source keyed on ``self.times``."""

    times: NDArray[np.float64]

    @property
    def start(self) -> float:
        """Time of the first sample, seconds."""
        return float(self.times[0])

    @property
    def end(self) -> float:
        """Time of the last sample, seconds."""
        return float(self.times[-1])

    @property
    def duration(self) -> float:
        return self.end - self.start


@dataclass
class SourceStats:
    """What a source received, accepted and dropped, by reason.

    Attributes
    ----------
    name
        the source's name, used in log messages.
    received
        samples (datagrams, trace rows, inner-source poses) that arrived.
    accepted
        samples that passed every check and became the current pose.
    superseded
        good samples replaced by a newer one before a frame used them (a
        burst of datagrams between two frames keeps only the newest).
    dropped
        counts of rejected samples by reason (see :data:`REASONS`).
    resyncs
        times the guard gave up holding the old pose after a run of consistent
        "jump" samples (the tracker was re-centred), see :class:`PoseGuard`.
    """

    name: str = "source"
    received: int = 0
    accepted: int = 0
    superseded: int = 0
    dropped: Counter[str] = field(default_factory=Counter)
    resyncs: int = 0

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())

    def drop(self, reason: str, detail: str | Callable[[], str] = "", *,
             count: int = 1) -> None:
        """Count ``count`` dropped samples; the first of each reason is logged as a warning.

        ``detail`` may be a function returning the text: it is called only when the
        message is logged, so a flood of drops costs no string formatting.
        """
        before = self.dropped[reason]
        self.dropped[reason] = before + count
        level = logging.WARNING if before == 0 else logging.DEBUG
        if log.isEnabledFor(level):
            text = detail() if callable(detail) else detail
            more = " (further drops of this kind are logged at DEBUG)" if before == 0 else ""
            many = f" (and {count - 1} more like it)" if count > 1 else ""
            log.log(level, "%s: dropped sample #%d for %s: %s%s%s", self.name, before + 1,
                    reason, text, many, more)

    def as_dict(self) -> dict[str, object]:
        """Plain-data copy: ``received``, ``accepted``, ``superseded``, ``resyncs``,
        ``dropped`` (a dict by reason) and ``dropped_total``."""
        return {"received": self.received, "accepted": self.accepted,
                "superseded": self.superseded, "resyncs": self.resyncs,
                "dropped": dict(self.dropped), "dropped_total": self.dropped_total}

    def summary(self) -> str:
        """One line for logs and the console."""
        drops = ", ".join(f"{k}={v}" for k, v in sorted(self.dropped.items())) or "none"
        return (f"{self.name}: received {self.received}, accepted {self.accepted}, "
                f"superseded {self.superseded}, resyncs {self.resyncs}, dropped {drops}")

    def log_summary(self, level: int = logging.INFO) -> None:
        log.log(level, "%s", self.summary())


def safe_unit(v: ArrayLike) -> NDArray[np.float64] | None:
    """``v`` scaled to unit length without overflow or underflow, or ``None`` if that is
    impossible (non-finite or zero)."""
    a = np.asarray(v, dtype=np.float64)
    if not np.all(np.isfinite(a)):
        return None
    m = float(np.max(np.abs(a))) if a.size else 0.0
    if not m > 0.0:
        return None
    a = a / m
    return a / float(np.linalg.norm(a))


def fmt_vec(v: ArrayLike) -> str:
    """``(1, 2.5, nan)``: a short, readable vector for messages."""
    return "(" + ", ".join(f"{float(x):.6g}" for x in np.ravel(v)) + ")"


def quat_angle(q0: ArrayLike, q1: ArrayLike) -> float:
    """Angle in radians of the rotation taking unit quaternion ``q0`` to ``q1`` (0…π)."""
    a = np.asarray(q0, dtype=np.float64)
    b = np.asarray(q1, dtype=np.float64)
    if float(np.dot(a, b)) < 0:
        b = -b
    # Accurate also for tiny angles, where acos(dot) loses half the digits.
    return 4.0 * math.atan2(float(np.linalg.norm(a - b)), float(np.linalg.norm(a + b)))


def clean_pose(pose: Pose, *, max_abs_position_m: float = 1e4
               ) -> tuple[Pose | None, str | None, str]:
    """Validate and normalise one pose without raising.

    Returns ``(pose, None, "")`` with a unit quaternion and unit gaze, or
    ``(None, reason, detail)`` with reason ``"nonfinite"`` or ``"range"``.
    """
    try:
        t = float(pose.t)
        p = np.asarray(pose.position, dtype=np.float64).reshape(3)
        q = np.asarray(pose.orientation, dtype=np.float64).reshape(4)
        g = None if pose.gaze is None else np.asarray(pose.gaze, dtype=np.float64).reshape(3)
    except (TypeError, ValueError, AttributeError) as exc:
        return None, "parse", f"not a pose: {exc}"
    if not math.isfinite(t):
        return None, "nonfinite", f"t={t}"
    if not np.all(np.isfinite(p)):
        return None, "nonfinite", f"position={fmt_vec(p)}"
    if float(np.max(np.abs(p))) > max_abs_position_m:
        return None, "range", f"position {fmt_vec(p)} beyond ±{max_abs_position_m:g} m"
    qn = safe_unit(q)
    if qn is None:
        return None, "nonfinite", f"orientation={fmt_vec(q)} is not a usable quaternion"
    gn = None
    if g is not None:
        gn = safe_unit(g)
        if gn is None:
            return None, "nonfinite", f"gaze={fmt_vec(g)} is not a usable direction"
    return Pose(t, p, qn, gn), None, ""


class PoseGuard:
    """Checks each new sample against the last good one; holds the last good pose.

    Parameters
    ----------
    stats
        where drops are counted (a new :class:`SourceStats` if omitted).
    max_speed_mps
        fastest believable head translation, metres per second.
    max_angular_speed_dps
        fastest believable head rotation, degrees per second.
    max_abs_position_m
        positions farther than this from the world origin are dropped
        as ``"range"`` (keeps huge finite values from overflowing later maths).
    resync_after
        after this many consecutive "jump" samples that agree with each other
        (each within the speed limits of the one before), accept the new position as the
        truth: the tracker was re-centred, not glitching. ``None`` never resyncs.

    Notes
    -----
    A sample is dropped, in this order, for: ``nonfinite`` (NaN/inf anywhere, zero
    quaternion or gaze), ``range``, ``order`` (``t`` earlier than the last good
    sample), ``duplicate`` (same ``t``), ``jump`` (``|Δp|/Δt > max_speed_mps`` or
    ``angle(Δq)/Δt > max_angular_speed_dps``). The first sample has nothing to jump from.
    """

    def __init__(self, stats: SourceStats | None = None, *, max_speed_mps: float = 5.0,
                 max_angular_speed_dps: float = 1000.0, max_abs_position_m: float = 1e4,
                 resync_after: int | None = 10) -> None:
        for name, value in (("max_speed_mps", max_speed_mps),
                            ("max_angular_speed_dps", max_angular_speed_dps),
                            ("max_abs_position_m", max_abs_position_m)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ValueError(f"PoseGuard: {name} must be finite and > 0, got {value!r}")
        if resync_after is not None and (not isinstance(resync_after, int) or resync_after < 1):
            raise ValueError(f"PoseGuard: resync_after must be an int ≥ 1 or None, "
                             f"got {resync_after!r}")
        self.stats = stats if stats is not None else SourceStats()
        self.max_speed_mps = float(max_speed_mps)
        self.max_angular_speed = math.radians(max_angular_speed_dps)
        self.max_abs_position_m = float(max_abs_position_m)
        self.resync_after = resync_after
        self.last: Pose | None = None
        self._candidate: Pose | None = None
        self._streak = 0

    def reset(self) -> None:
        """Forget the last good pose: the next finite sample is accepted as is."""
        self.last, self._candidate, self._streak = None, None, 0

    def _jump(self, a: Pose, b: Pose) -> str | None:
        dt = b.t - a.t
        dist = float(np.linalg.norm(b.position - a.position))
        if not dist <= self.max_speed_mps * dt:
            return f"moved {dist:.3g} m in {dt:.3g} s (limit {self.max_speed_mps} m/s)"
        ang = quat_angle(a.orientation, b.orientation)
        if not ang <= self.max_angular_speed * dt:
            return (f"turned {math.degrees(ang):.3g}° in {dt:.3g} s "
                    f"(limit {math.degrees(self.max_angular_speed):.4g}°/s)")
        return None

    def check(self, pose: Pose) -> tuple[Pose | None, str | None, str]:
        """Validate ``pose`` without changing state: ``(clean pose, None, "")`` if it may be
        accepted, else ``(None, reason, detail)``."""
        clean, reason, detail = clean_pose(pose, max_abs_position_m=self.max_abs_position_m)
        if clean is None:
            return None, reason, detail
        last = self.last
        if last is not None:
            if clean.t < last.t:
                return None, "order", (f"t={clean.t:.6g} is earlier than the last good "
                                       f"t={last.t:.6g}")
            if clean.t == last.t:
                return None, "duplicate", f"t={clean.t:.6g} is the last good sample's time"
            why = self._jump(last, clean)
            if why is not None:
                return clean, "jump", why
        return clean, None, ""

    def offer(self, pose: Pose) -> Pose | None:
        """Count ``pose`` as received; return it cleaned if accepted, else ``None``
        (dropped and counted; :attr:`last` still holds the last good pose)."""
        self.stats.received += 1
        return self.decide(*self.check(pose))

    def decide(self, clean: Pose | None, reason: str | None, detail: str = "", *,
               may_resync: bool = True) -> Pose | None:
        """Act on a :meth:`check` result: accept, resync after a run of consistent jumps
        (if ``may_resync``), or drop and count. Returns the accepted pose or ``None``."""
        if reason is None and clean is not None:
            return self.accept(clean)
        if reason == "jump" and clean is not None and may_resync and self._resync(clean):
            self.stats.resyncs += 1
            log.warning("%s: %d consistent samples far from the held pose: following the "
                        "tracker to its new position (resync)", self.stats.name, self._streak)
            return self.accept(clean)
        self.stats.drop(reason or "parse", detail)
        return None

    def accept(self, clean: Pose) -> Pose:
        """Make an already-checked pose the last good one."""
        self.last = clean
        self._candidate, self._streak = None, 0
        self.stats.accepted += 1
        return clean

    def _resync(self, clean: Pose) -> bool:
        if self.resync_after is None:
            return False
        cand = self._candidate
        if cand is not None and clean.t > cand.t and self._jump(cand, clean) is None:
            self._streak += 1
        else:
            self._streak = 1
        self._candidate = clean
        return self._streak >= self.resync_after


class GuardedSource(SourceWrapper):
    """Wraps any :class:`PoseSource` and passes on only samples its :class:`PoseGuard`
    accepts; bad ones are dropped and counted (see :attr:`stats`).

    Parameters
    ----------
    source
        the source to guard.
    name
        name for logs and :attr:`stats`.
    **limits
        passed to :class:`PoseGuard` (``max_speed_mps``, ``max_angular_speed_dps``,
        ``max_abs_position_m``, ``resync_after``).
    """

    def __init__(self, source: PoseSource, *, name: str = "guarded source",
                 **limits: float | int | None) -> None:
        self.source = source
        self.stats = SourceStats(name=name)
        self.guard = PoseGuard(self.stats, **limits)  # type: ignore[arg-type]

    @property
    def last(self) -> Pose | None:
        """The last good pose (held while bad samples are dropped)."""
        return self.guard.last

    def sample(self, t: float) -> Pose | None:
        try:
            pose = self.source.sample(t)
        except (ValueError, ArithmeticError) as exc:
            self.stats.received += 1
            self.stats.drop("parse", f"source raised {exc!r}")
            return None
        if pose is None:
            return None
        return self.guard.offer(pose)


