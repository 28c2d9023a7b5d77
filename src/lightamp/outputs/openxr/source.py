"""The headset as a pose source for the frame loop (any filter or recorder can wrap it).

The OpenXR frame comes first (``xrWaitFrame`` → locate at the predicted display time); the
session :meth:`~XrHeadSource.push` es that frame's head, and the frame loop's
``sample(t)`` then returns it, so frame k's amplification uses frame k's pose. Each pose
goes through a :class:`~lightamp.tracking.PoseGuard`: a non-finite, out-of-order or
impossible one is dropped and counted (:attr:`stats`) and the last good pose is held.
"""

from __future__ import annotations

from lightamp.core.pose import Pose
from lightamp.tracking.base import PoseGuard, SourceStats


class XrHeadSource:
    """``push(pose)`` once per OpenXR frame, ``sample(t)`` once per frame-loop step."""

    def __init__(self, name: str = "openxr") -> None:
        self.stats = SourceStats(name=name)
        self.guard = PoseGuard(self.stats)
        self._pending: Pose | None = None

    def push(self, pose: Pose | None) -> None:
        """This frame's head (``None``: the runtime could not locate it)."""
        self._pending = None if pose is None else self.guard.offer(pose)

    def sample(self, t: float) -> Pose | None:
        """The pushed pose, once (``None`` afterwards, or when it was dropped)."""
        pose, self._pending = self._pending, None
        return pose


__all__ = ["XrHeadSource"]
