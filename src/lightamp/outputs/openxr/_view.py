"""Stand-in for ``lightamp.core.Fov`` and ``lightamp.core.View`` until they land.

The shared API (an eye's pose plus an asymmetric field of view as four angles, OpenXR's
``XrFovf``) is being built in the core; :mod:`.views` imports the core's classes when they
exist and these otherwise. Same fields, same meaning, same matrices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lightamp.core.transforms import invert_rigid, quat_to_matrix


@dataclass(frozen=True)
class Fov:
    """Field of view as four angles from the view axis, radians (OpenXR ``XrFovf``):
    ``left < 0 < right``, ``down < 0 < up`` for a usual eye."""

    left: float
    right: float
    up: float
    down: float

    def __post_init__(self) -> None:
        for name in ("left", "right", "up", "down"):
            v = getattr(self, name)
            if not (math.isfinite(v) and -math.pi / 2 < v < math.pi / 2):
                raise ValueError(f"Fov: {name} must be finite and within ±90°, got {v!r}")
        if not (self.left < self.right and self.down < self.up):
            raise ValueError(f"Fov: need left < right and down < up, got {self}")


@dataclass(frozen=True)
class View:
    """One eye or camera: pose (world), field of view, clip planes (metres), viewport
    ``(x, y, width, height)`` in pixels."""

    position: ArrayLike
    orientation: ArrayLike
    fov: Fov
    near: float = 0.05
    far: float = 500.0
    viewport: tuple[int, int, int, int] | None = None

    def view_matrix(self) -> NDArray[np.float64]:
        """4×4 world-to-eye matrix."""
        m = np.eye(4)
        m[:3, :3] = quat_to_matrix(np.asarray(self.orientation, np.float64))
        m[:3, 3] = np.asarray(self.position, np.float64)
        return invert_rigid(m)

    def projection(self) -> NDArray[np.float64]:
        """4×4 OpenGL projection of the four angles (OpenXR's, SPEC §7)."""
        tl, tr = math.tan(self.fov.left), math.tan(self.fov.right)
        tu, td = math.tan(self.fov.up), math.tan(self.fov.down)
        n, f = float(self.near), float(self.far)
        p = np.zeros((4, 4))
        p[0, 0] = 2.0 / (tr - tl)
        p[0, 2] = (tr + tl) / (tr - tl)
        p[1, 1] = 2.0 / (tu - td)
        p[1, 2] = (tu + td) / (tu - td)
        p[2, 2] = -(f + n) / (f - n)
        p[2, 3] = -2.0 * f * n / (f - n)
        p[3, 2] = -1.0
        return p
