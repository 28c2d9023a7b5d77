"""A head pose sample: what a tracker (or a script, or a trace) gives for one instant."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray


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
        p = np.asarray(position, dtype=np.float64).reshape(3)
        q = np.asarray(orientation, dtype=np.float64).reshape(4)
        g = None if gaze is None else np.asarray(gaze, dtype=np.float64).reshape(3)
        pose = cls(float(t), p, q, g)
        problem = pose.problem()
        if problem:
            raise ValueError(f"pose at t={t}: {problem}")
        qn = q / np.linalg.norm(q)
        gn = None if g is None else g / np.linalg.norm(g)
        return cls(float(t), p, qn, gn)

    def problem(self) -> str | None:
        """Why this pose is unusable (naming the field), or ``None`` if it is fine."""
        if not np.isfinite(self.t):
            return "t must be finite"
        if not np.all(np.isfinite(self.position)):
            return "position must be finite"
        if not np.all(np.isfinite(self.orientation)) or np.linalg.norm(self.orientation) < 1e-9:
            return "orientation must be a finite non-zero quaternion"
        if self.gaze is not None and (
            not np.all(np.isfinite(self.gaze)) or np.linalg.norm(self.gaze) < 1e-9
        ):
            return "gaze must be a finite non-zero direction"
        return None


@runtime_checkable
class PoseSource(Protocol):
    """Anything that gives the head pose for a time: a script, a trace, a tracker.

    The frame loop calls ``sample(t)`` once per frame; sources holding resources (sockets)
    also have ``close()``.
    """

    def sample(self, t: float) -> Pose | None:
        """The pose for frame time ``t`` (seconds), or ``None`` for nothing new (keep the last)."""
        ...
