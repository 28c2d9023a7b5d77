"""A head pose sample: what a tracker (or a script, or a trace) gives for one instant."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .checks import finite_vector, number, unit_vector

#: Farthest a pose may be from the world origin: squared distances must not overflow.
MAX_POSITION_M = 1e150


@dataclass(frozen=True)
class Pose:
    """Head pose at time ``t``.

    Attributes
    ----------
    t
        seconds (the source's clock).
    position
        head position, world, metres, ``(3,)``.
    orientation
        head-to-world rotation as a unit quaternion ``(x, y, z, w)``.
    gaze
        eye-tracker gaze as a unit direction in *head* coordinates (``(0, 0, -1)`` is
        straight ahead), or ``None`` without an eye tracker.
    """

    t: float
    position: NDArray[np.float64]
    orientation: NDArray[np.float64]
    gaze: NDArray[np.float64] | None = None

    @classmethod
    def make(cls, t: float, position: ArrayLike, orientation: ArrayLike = (0, 0, 0, 1),
             gaze: ArrayLike | None = None) -> Pose:
        """Build and validate a pose; ``ValueError`` names the bad field."""
        item = f"pose at t={t!r}"
        t = number(t, "pose", "t")
        p = finite_vector(position, 3, item, "position")
        q = finite_vector(orientation, 4, item, "orientation")
        g = None if gaze is None else finite_vector(gaze, 3, item, "gaze")
        pose = cls(t, p, q, g)
        problem = pose.problem()
        if problem:
            raise ValueError(f"pose at t={t}: {problem}")
        qn = unit_vector(q, 4, f"pose at t={t}", "orientation", what="quaternion")
        gn = None if g is None else unit_vector(g, 3, f"pose at t={t}", "gaze")
        return cls(float(t), p, qn, gn)

    def problem(self) -> str | None:
        """Why this pose is unusable (naming the field), or ``None`` if it is fine."""
        for name, n in (("position", 3), ("orientation", 4), ("gaze", 3)):
            value = getattr(self, name)
            if value is None and name == "gaze":
                continue
            try:
                ok = np.asarray(value, dtype=np.float64).shape == (n,)
            except (TypeError, ValueError):
                ok = False
            if not ok:
                return f"{name} must be {n} numbers, got {value!r}"
        try:
            if not np.isfinite(float(self.t)):
                return "t must be finite"
        except (TypeError, ValueError):
            return f"t must be a number, got {self.t!r}"
        if not np.all(np.isfinite(self.position)):
            return "position must be finite"
        if _length(np.asarray(self.position, dtype=np.float64)) > MAX_POSITION_M:
            return f"position must be within {MAX_POSITION_M:g} m of the origin"
        q = np.asarray(self.orientation, dtype=np.float64)
        if not np.all(np.isfinite(q)) or _length(q) < 1e-9:
            return "orientation must be a finite non-zero quaternion"
        g = None if self.gaze is None else np.asarray(self.gaze, dtype=np.float64)
        if g is not None and (not np.all(np.isfinite(g)) or _length(g) < 1e-9):
            return "gaze must be a finite non-zero direction"
        return None


def _length(v: NDArray[np.float64]) -> float:
    """Euclidean length without overflow or underflow (finite input)."""
    m = float(np.max(np.abs(v))) if v.size else 0.0
    return 0.0 if m == 0.0 else m * float(np.linalg.norm(v / m))


@runtime_checkable
class PoseSource(Protocol):
    """Anything that gives the head pose for a time: a script, a trace, a tracker.

    The frame loop calls ``sample(t)`` once per frame; sources holding resources (sockets)
    also have ``close()``.
    """

    def sample(self, t: float) -> Pose | None:
        """The pose for frame time ``t`` (seconds), or ``None`` for nothing new (keep the last)."""
        ...
