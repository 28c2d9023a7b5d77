"""The amplification terms of docs/method.md as pure, vectorised functions.

The public functions take lights along the leading axis (``(N, 3)`` arrays) and one
viewer (``eye (3,)``, ``gaze (3,)`` unit): the documented reference, which the tests hold the
amplifier to. The amplifier itself computes the same formulas light by light in one
compiled pass (:mod:`lightamp.core.amplifier_kernel`), with the rows of
:func:`gaze_frame_matrix`, which maps :attr:`lightamp.AmplifierLights.geometry` columns to
the gaze frame. Each result is finite and in its stated range for any finite input:
degenerate cases (light at the eye, behind the viewer, on the gaze axis) have defined
values.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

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


def orientation_term(direction: ArrayLike, gaze: ArrayLike) -> Array:
    """``A = clamp(−d · g, 0, 1)``, shape ``(N,)``.

    1 when a light points straight back along the gaze (into the eyes), falling as the
    cosine of the angle between ``−d`` and ``g``.
    """
    a = np.asarray(direction, dtype=np.float64) @ -np.asarray(gaze, dtype=np.float64)
    return np.clip(a, 0.0, 1.0, out=a)


def gaze_basis(gx: float, gy: float, gz: float) -> tuple[float, ...]:
    """``u, w, g`` as nine floats: two unit vectors across the gaze and the unit gaze
    (``u = g × helper``, the helper the axis least parallel to ``g``; ``w = g × u``).
    Plain float arithmetic, so the compiled amplifier uses this very function."""
    n = math.sqrt(gx * gx + gy * gy + gz * gz)
    gx, gy, gz = gx / n, gy / n, gz / n
    if abs(gx) < 0.9:
        ux, uy, uz = 0.0, gz, -gy
    else:
        ux, uy, uz = -gz, 0.0, gx
    m = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / m, uy / m, uz / m
    return (ux, uy, uz, gy * uz - gz * uy, gz * ux - gx * uz, gx * uy - gy * ux, gx, gy, gz)


def _basis(gaze: ArrayLike) -> tuple[tuple[float, float, float], ...]:
    """:func:`gaze_basis` of any 3-vector, as ``(u, w, g)``."""
    gx, gy, gz = (gaze if type(gaze) is tuple
                  else np.asarray(gaze, dtype=np.float64).reshape(3).tolist())
    b = gaze_basis(gx, gy, gz)
    return b[0:3], b[3:6], b[6:9]


def gaze_frame_matrix(eye: ArrayLike, gaze: ArrayLike, c_scale: float = 1.0,
                      a_scale: float = 1.0) -> Array:
    """``(4, 7)`` matrix taking a light's geometry column ``(d, p, w)`` (see
    :attr:`lightamp.AmplifierLights.geometry`) to ``(x, y, c_scale·c, −a_scale·d·g)``.

    ``x, y`` are the light's offset from the eye across the gaze, ``c`` its distance along
    it (``w = 0``, a directional light, gives ``x = y = c = 0``); the last row is the
    orientation term before clamping. The scales fold constant gains into the product.
    """
    ex, ey, ez = (eye if type(eye) is tuple
                  else np.asarray(eye, dtype=np.float64).reshape(3).tolist())
    u, w, g = _basis(gaze)
    k, a = float(c_scale), -float(a_scale)
    return np.array([
        [0.0, 0.0, 0.0, *u, -(u[0] * ex + u[1] * ey + u[2] * ez)],
        [0.0, 0.0, 0.0, *w, -(w[0] * ex + w[1] * ey + w[2] * ez)],
        [0.0, 0.0, 0.0, k * g[0], k * g[1], k * g[2], -k * (g[0] * ex + g[1] * ey + g[2] * ez)],
        [a * g[0], a * g[1], a * g[2], 0.0, 0.0, 0.0, 0.0],
    ])


def screen_term_from_frame(q: Array, hi: float = 1.0, *, out: Array | None = None,
                           scratch: Array | None = None) -> Array:
    """``hi · D_screen`` from gaze-frame rows ``q[:3] = (x, y, hi·s_f·c)``
    (:func:`gaze_frame_matrix` with ``c_scale = hi·s_f``).

    ``s = r / c`` with ``r = √(x² + y²)``, so ``D = clip(s_f·c / r, 0, 1)``: negative (→ 0)
    behind the viewer, huge (→ 1) on the gaze axis, 0 at the eye (``r`` is floored at a
    micrometre). A NaN input stays NaN, for the caller's guard to find.
    ``out`` and ``scratch`` (``(N,)`` each) avoid allocations.
    """
    with np.errstate(over="ignore", invalid="ignore"):   # absurd distances: inf, then 0
        r = np.multiply(q[0], q[0], out=scratch)
        r += np.multiply(q[1], q[1], out=out)
        np.maximum(r, _TINY * _TINY, out=r)
        np.sqrt(r, out=r)
        d = np.divide(q[2], r, out=out)
        np.maximum(d, 0.0, out=d)                # clip to [0, hi] (NaN stays NaN)
        return np.minimum(d, hi, out=d)


def _geometry(position: ArrayLike) -> Array:
    """``(7, N)`` geometry columns of positional lights (no direction, ``w = 1``)."""
    p = np.atleast_2d(np.asarray(position, dtype=np.float64))
    g = np.zeros((7, p.shape[0]))
    g[3:6], g[6] = p.T, 1.0
    return g


def screen_center_term(position: ArrayLike, eye: ArrayLike, gaze: ArrayLike,
                       fovea_deg: float = FOVEA_DEG) -> Array:
    """``D_screen = min(1, s_f / s)``, in ``[0, 1]``, shape ``(N,)``.

    The paper's ``1 / distance_to_screen_center`` regularised to saturate at 1 inside the
    fovea; 0 for lights behind the viewer or at the eye. ``s = tan θ``, ``θ`` the angle
    between the gaze and ``p − e``: where the light lands on an image plane at unit
    distance, measured from the screen centre.
    """
    m = gaze_frame_matrix(eye, gaze, fovea_radius(fovea_deg))
    return screen_term_from_frame(m @ _geometry(position))


def inverse_screen_distance(position: ArrayLike, eye: ArrayLike, gaze: ArrayLike,
                            s_f: float) -> Array:
    """``1 / max(s, s_f)`` (the paper-literal factor), or 0 where the light is not visible.

    Equal to ``D_screen / s_f``; in ``[0, 1/s_f]``, shape ``(N,)``.
    """
    q = gaze_frame_matrix(eye, gaze) @ _geometry(position)
    return screen_term_from_frame(q, 1.0 / s_f)


def beam_distance(position: ArrayLike, direction: ArrayLike, eye: ArrayLike) -> Array:
    """Distance from ``eye`` to each beam ray ``p + t·d, t ≥ 0`` (metres), shape ``(N,)``.

    Behind the lamp (``t < 0``) the nearest point is the lamp itself. ``d`` is unit.
    """
    d = np.asarray(direction, dtype=np.float64).T
    v = np.asarray(position, dtype=np.float64).T - np.asarray(eye, dtype=np.float64)[:, None]
    return beam_distance_rows(np.stack([d, v]))


def beam_distance_rows(dv: Array) -> Array:
    """:func:`beam_distance` from rows ``dv = (d, v)``, shape ``(2, 3, N)``: unit directions
    and ``v = p − e``. One product gives both ``v·d`` and ``|v|²``."""
    with np.errstate(over="ignore", invalid="ignore"):    # overflow: handled below
        t, dist2 = np.einsum("kij,ij->kj", dv, dv[1])
        np.minimum(t, 0.0, out=t)            # −(nearest ray parameter), t ≥ 0
        np.square(t, out=t)
        dist2 -= t                           # |v + t·d|² = |v|² − t² for a unit d
        np.maximum(dist2, 0.0, out=dist2)
        out = np.sqrt(dist2, out=dist2)
    if not math.isfinite(float(out.sum())):  # |v|² overflowed: a lamp beyond ~1e154 m
        bad = ~np.isfinite(out)
        out[bad] = _beam_distance_scaled(dv[:, :, bad])
    return out


def _beam_distance_scaled(dv: Array) -> Array:
    """:func:`beam_distance_rows` with each ``v`` scaled to at most 1 first (no overflow;
    a distance beyond the largest float is ``inf``: no beam term)."""
    d, v = dv[0], dv[1]
    scale = np.abs(v).max(axis=0)
    v = v / scale
    t = np.minimum((v * d).sum(axis=0), 0.0)
    dist2 = np.maximum((v * v).sum(axis=0) - t * t, 0.0)
    with np.errstate(over="ignore"):
        return np.sqrt(dist2) * scale


def beam_line_term(position: ArrayLike, direction: ArrayLike, eye: ArrayLike,
                   d_min: ArrayLike = 1.0, d_max: ArrayLike = 10.0) -> Array:
    """``D_beam`` (paper Figure 2): 1 within ``d_min`` of the beam ray, 0 beyond ``d_max``,
    linear between; in ``[0, 1]``, shape ``(N,)``. Requires ``d_min < d_max``.
    """
    d_min, d_max = np.asarray(d_min, np.float64), np.asarray(d_max, np.float64)
    d = np.subtract(d_max, beam_distance(position, direction, eye))
    d /= d_max - d_min
    return np.clip(d, 0.0, 1.0, out=d)
