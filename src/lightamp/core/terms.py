"""The amplification terms of SPEC §3 as pure, vectorised functions.

Every function takes lights along the leading axis (``(N, 3)`` arrays) and one viewer
(``eye (3,)``, ``gaze (3,)`` unit). They are fastest on column-major (Fortran-ordered)
``(N, 3)`` arrays, the layout of :class:`lightamp.LightSet`, where every step runs over
long contiguous columns. Each result is finite and in its stated range for any
finite input: degenerate cases (light at the eye, behind the viewer, on the gaze axis)
have defined values.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

_ONES3 = np.ones(3)
#: Distances (metres) below this count as zero: a light within a micrometre of the eye is
#: "at the eye", so rounding in a moved world (|p|·1e-16) cannot put it on the gaze axis.
_TINY = 1e-6

#: Default fovea: the high-acuity area, 15° across (the paper's "full moon").
FOVEA_DEG = 15.0


def fovea_radius(fovea_deg: float = FOVEA_DEG) -> float:
    """``s_f = tan(fovea/2)``: the fovea's radius on an image plane at unit distance."""
    if not 0 < fovea_deg < 180:
        raise ValueError(f"fovea_deg must be in (0, 180), got {fovea_deg}")
    return math.tan(math.radians(fovea_deg) / 2)


def _rowdot(a: Array, b: Array) -> Array:
    """Row-wise dot products of ``(N, 3)`` arrays via BLAS (fast for any memory layout)."""
    return (a * b) @ _ONES3


def orientation_term(direction: ArrayLike, gaze: ArrayLike) -> Array:
    """``A = clamp(−d · g, 0, 1)``, shape ``(N,)``.

    1 when a light points straight back along the gaze (into the eyes), falling as the
    cosine of the angle between ``−d`` and ``g``.
    """
    a = np.asarray(direction, dtype=np.float64) @ -np.asarray(gaze, dtype=np.float64)
    return np.clip(a, 0.0, 1.0, out=a)


def gaze_basis(gaze: ArrayLike, s_f: float = 1.0) -> Array:
    """Rows: two unit vectors perpendicular to ``gaze``, then ``s_f · gaze``: ``(3, 3)``.

    The last row is scaled by ``s_f`` so that :func:`to_gaze_frame` yields ``s_f·c``, the
    numerator of the screen-centre term, with no extra pass.
    """
    gx, gy, gz = np.asarray(gaze, dtype=np.float64).reshape(3).tolist()
    n = math.sqrt(gx * gx + gy * gy + gz * gz)
    gx, gy, gz = gx / n, gy / n, gz / n
    # u = g × helper, helper the axis least parallel to g; then w = g × u.
    if abs(gx) < 0.9:
        ux, uy, uz = 0.0, gz, -gy
    else:
        ux, uy, uz = -gz, 0.0, gx
    m = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / m, uy / m, uz / m
    return np.array([
        [ux, uy, uz],
        [gy * uz - gz * uy, gz * ux - gx * uz, gx * uy - gy * ux],
        [s_f * gx, s_f * gy, s_f * gz],
    ])


def to_gaze_frame(position: ArrayLike, eye: ArrayLike, basis: Array, *,
                  out: Array | None = None) -> Array:
    """Light positions relative to the eye in the gaze frame, ``(3, N)``: ``x, y`` across
    the gaze and ``s_f·c``, ``c`` the distance along it (``basis`` from :func:`gaze_basis`).

    One BLAS product; the ``position.T`` it reads is contiguous when ``position`` is
    column-major.
    """
    q = np.matmul(basis, np.asarray(position, dtype=np.float64).T, out=out)
    q -= (basis @ np.asarray(eye, dtype=np.float64))[:, None]
    return q


def screen_term_from_frame(q: Array, *, out: Array | None = None,
                           scratch: Array | None = None) -> Array:
    """``D_screen`` from gaze-frame coordinates ``q = (x, y, s_f·c)`` (:func:`to_gaze_frame`).

    ``s = r / c`` with ``r = √(x² + y²)``, so ``D = clip(s_f·c / r, 0, 1)``: negative (→ 0)
    behind the viewer, huge (→ 1) on the gaze axis, 0 at the eye (``r`` is floored at a
    micrometre). A NaN input stays NaN, for the caller's guard to find.
    ``out`` and ``scratch`` (``(N,)`` each) avoid allocations in a hot loop.
    """
    x, y, c_sf = q
    with np.errstate(over="ignore", invalid="ignore"):   # absurd distances: inf, then 0
        r = np.multiply(x, x, out=scratch)
        d = np.multiply(y, y, out=out)
        r += d
        np.sqrt(r, out=r)
        np.maximum(r, _TINY, out=r)
        np.divide(c_sf, r, out=d)
    np.maximum(d, 0.0, out=d)
    return np.minimum(d, 1.0, out=d)


def screen_center_term(position: ArrayLike, eye: ArrayLike, gaze: ArrayLike,
                       fovea_deg: float = FOVEA_DEG) -> Array:
    """``D_screen = min(1, s_f / s)`` (SPEC §3), in ``[0, 1]``, shape ``(N,)``.

    The paper's ``1 / distance_to_screen_center`` regularised to saturate at 1 inside the
    fovea; 0 for lights behind the viewer or at the eye. ``s = tan θ``, ``θ`` the angle
    between the gaze and ``p − e``: where the light lands on an image plane at unit
    distance, measured from the screen centre.
    """
    s_f = fovea_radius(fovea_deg)
    return screen_term_from_frame(to_gaze_frame(np.atleast_2d(position), eye,
                                                gaze_basis(gaze, s_f)))


def inverse_screen_distance(position: ArrayLike, eye: ArrayLike, gaze: ArrayLike,
                            s_f: float) -> Array:
    """``1 / max(s, s_f)`` (the paper-literal factor), or 0 where the light is not visible.

    Equal to ``D_screen / s_f``; in ``[0, 1/s_f]``, shape ``(N,)``.
    """
    q = to_gaze_frame(np.atleast_2d(position), eye, gaze_basis(gaze, s_f))
    return screen_term_from_frame(q) / s_f


def beam_distance(position: ArrayLike, direction: ArrayLike, eye: ArrayLike) -> Array:
    """Distance from ``eye`` to each beam ray ``p + t·d, t ≥ 0`` (metres), shape ``(N,)``.

    Behind the lamp (``t < 0``) the nearest point is the lamp itself. ``d`` is unit.
    """
    w = np.asarray(eye, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    t = _rowdot(w, np.asarray(direction, dtype=np.float64))
    np.maximum(t, 0.0, out=t)                # nearest ray parameter, t ≥ 0
    t *= t
    dist2 = _rowdot(w, w)
    dist2 -= t                               # |w − t·d|² = |w|² − t² for a unit d
    np.maximum(dist2, 0.0, out=dist2)
    return np.sqrt(dist2, out=dist2)


def beam_line_term(position: ArrayLike, direction: ArrayLike, eye: ArrayLike,
                   d_min: ArrayLike = 1.0, d_max: ArrayLike = 10.0) -> Array:
    """``D_beam`` (paper Figure 2): 1 within ``d_min`` of the beam ray, 0 beyond ``d_max``,
    linear between; in ``[0, 1]``, shape ``(N,)``. Requires ``d_min < d_max``.
    """
    d_min, d_max = np.asarray(d_min, np.float64), np.asarray(d_max, np.float64)
    d = np.subtract(d_max, beam_distance(position, direction, eye))
    d /= d_max - d_min
    np.maximum(d, 0.0, out=d)
    return np.minimum(d, 1.0, out=d)
