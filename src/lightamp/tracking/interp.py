"""Interpolation helpers shared by scripted motion and trace replay (numpy only).

Rotations use :func:`lightamp.core.transforms.quat_slerp` (shortest arc); directions use
the same great-circle interpolation on unit 3-vectors.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.transforms import normalize, quat_slerp

Array = NDArray[np.float64]


def smoothstep(u: float) -> float:
    """``3u² − 2u³`` on ``[0, 1]``: eases in and out with zero slope at both ends."""
    u = min(1.0, max(0.0, u))
    return u * u * (3.0 - 2.0 * u)


def slerp_direction(a: ArrayLike, b: ArrayLike, u: float) -> Array:
    """Great-circle interpolation between unit vectors ``a`` (u=0) and ``b`` (u=1).

    Nearly opposite vectors have no unique arc; the result is still a unit vector.
    """
    a, b = normalize(a), normalize(b)
    dot = float(np.clip(np.dot(a, b), -1.0, 1.0))
    if dot > 0.9995:
        return normalize(a + u * (b - a))
    theta = math.acos(dot)
    s = math.sin(theta)
    if s < 1e-9:
        # Opposite: rotate about any axis perpendicular to a.
        perp = normalize(np.cross(a, (1.0, 0.0, 0.0) if abs(a[0]) < 0.9 else (0.0, 1.0, 0.0)))
        return normalize(math.cos(u * math.pi) * a + math.sin(u * math.pi) * perp)
    return normalize((math.sin((1 - u) * theta) * a + math.sin(u * theta) * b) / s)


def bracket(times: Array, t: float) -> tuple[int, float]:
    """Segment index ``i`` and fraction ``u`` with ``times[i] ≤ t ≤ times[i+1]``, clamped.

    ``times`` is strictly increasing with at least one entry; before the first time the
    result is ``(0, 0.0)``, after the last ``(n-2, 1.0)`` (or ``(0, 0.0)`` for one entry).
    """
    n = len(times)
    if n == 1 or t <= times[0]:
        return 0, 0.0
    if t >= times[-1]:
        return n - 2, 1.0
    i = int(np.searchsorted(times, t, side="right")) - 1
    u = (t - times[i]) / (times[i + 1] - times[i])
    return i, float(u)


def catmull_rom_tangents(times: Array, points: Array) -> Array:
    """Non-uniform Catmull–Rom tangents ``m_i = (p_{i+1} − p_{i−1}) / (t_{i+1} − t_{i−1})``
    (units per second), zero at the two ends so motion starts and stops at rest."""
    m = np.zeros_like(points)
    if len(points) > 2:
        m[1:-1] = (points[2:] - points[:-2]) / (times[2:] - times[:-2])[:, None]
    return m


def hermite(p0: Array, p1: Array, m0: Array, m1: Array, h: float, u: float) -> Array:
    """Cubic Hermite segment from ``p0`` to ``p1`` over duration ``h`` with end tangents
    ``m0``, ``m1`` (per second), at fraction ``u`` in ``[0, 1]``."""
    u2, u3 = u * u, u * u * u
    return ((2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * h * m0
            + (-2 * u3 + 3 * u2) * p1 + (u3 - u2) * h * m1)


def slerp_quat(q0: ArrayLike, q1: ArrayLike, u: float) -> Array:
    """Shortest-arc slerp, renormalised (thin wrapper over the core's ``quat_slerp``)."""
    return normalize(quat_slerp(q0, q1, u))


def as_times(values: Sequence[float], what: str) -> Array:
    """Times as a strictly increasing finite float array; ``ValueError`` names the index."""
    t = np.asarray(values, dtype=np.float64)
    if t.ndim != 1 or len(t) == 0:
        raise ValueError(f"{what}: need at least one time")
    for i, v in enumerate(t):
        if not math.isfinite(v):
            raise ValueError(f"{what} {i}: t must be finite, got {v}")
        if i and v <= t[i - 1]:
            raise ValueError(f"{what} {i}: t={v} must be later than t={t[i - 1]} "
                             f"of {what} {i - 1}")
    return t
