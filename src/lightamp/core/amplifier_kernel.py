"""The amplifier's per-frame arithmetic, compiled: one scalar pass over the lights.

Per light it is a few dozen flops (docs/method.md: the gaze-frame coordinates, ``D_screen``
or ``D_beam``, ``A``, the rule's factor, the cap), which a numpy pipeline spreads over a
dozen array calls that each cost more than the arithmetic. numba compiles the loop once
and caches the machine code on disk (next to this file, or in numba's user-wide cache
where the package folder is read-only, or ``NUMBA_CACHE_DIR``); where no cache folder is
writable it compiles in every process. Strict IEEE arithmetic: no fastmath, no FMA
contraction, so results agree with :mod:`lightamp.core.terms` to the last bits.

Imported by :class:`~lightamp.core.Amplifier` on first use (``import numba`` costs about
half a second, which commands that amplify nothing should not pay).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from typing import Any

import numba
from numba import types

#: Distances (metres) below this count as zero, squared (see :mod:`.terms`).
from .terms import _TINY

_TINY2 = _TINY * _TINY
_INF = math.inf

_f8 = types.float64
_in = types.Array(_f8, 1, "A", readonly=True)
_out = types.Array(_f8, 1, "A")
_vec = types.UniTuple(_f8, 3)
#: geometry (7, N), eye, gaze, s_f, base, gain_d/gain_a per light (or empty), scalar
#: gains, gain rule?, max_gain (inf: none), beam lamps (indices, d_max, 1/span),
#: effective, terms (3, N: A, D, factor; or empty) -> all finite and ≥ 0?
_AMPLIFY = types.boolean(types.Array(_f8, 2, "A", readonly=True), _vec, _vec, _f8, _in, _in,
                         _in, _f8, _f8, types.boolean, _f8,
                         types.Array(types.intp, 1, "A", readonly=True), _in, _in, _out,
                         types.Array(_f8, 2, "A"))
#: previous, target, dt, rise_s, fall_s (0: instantaneous), out
_ADAPT = types.void(_in, _in, _f8, _f8, _f8, _out)


def gaze_basis(gx: float, gy: float, gz: float) -> tuple[float, ...]:
    """``u, w, g`` (nine floats): two unit vectors across the gaze and the unit gaze, as
    :func:`lightamp.core.terms._basis` gives them (``u = g × helper``, the helper the axis
    least parallel to ``g``; ``w = g × u``)."""
    n = math.sqrt(gx * gx + gy * gy + gz * gz)
    gx, gy, gz = gx / n, gy / n, gz / n
    if abs(gx) < 0.9:
        ux, uy, uz = 0.0, gz, -gy
    else:
        ux, uy, uz = -gz, 0.0, gx
    m = math.sqrt(ux * ux + uy * uy + uz * uz)
    ux, uy, uz = ux / m, uy / m, uz / m
    return (ux, uy, uz, gy * uz - gz * uy, gz * ux - gx * uz, gx * uy - gy * ux, gx, gy, gz)


def amplify_py(geometry: Any, eye: tuple[float, float, float],
               gaze: tuple[float, float, float], s_f: float, base: Any, gain_d: Any,
               gain_a: Any, gd: float, ga: float, gain_rule: bool, max_gain: float,
               beam_at: Any, beam_d_max: Any, beam_inv_span: Any, effective: Any,
               terms: Any) -> bool:
    """Fill ``effective[j] = factor_j · base[j]`` for every light ``j`` (and, where
    ``terms`` is not empty, its rows ``A``, ``D``, ``factor``); return whether every value
    is finite and ≥ 0 (else the caller validates and names the light).

    ``geometry`` is :attr:`~lightamp.AmplifierLights.geometry` (rows ``dx, dy, dz, x, y, z,
    w``); ``eye`` (metres) and ``gaze`` (world) the head's. Each light is mapped to the
    gaze frame with the rows of :func:`~lightamp.core.terms.gaze_frame_matrix`. Gains:
    ``gain_d``/``gain_a`` per light, or empty arrays for the scalars ``gd``/``ga``.
    ``gain_rule``: ``factor = 1 + gd·D + ga·A`` with ``D_beam`` for the beam lamps
    ``beam_at`` (ascending indices, ``D_beam = min((d_max − min(dist, d_max)) · inv_span,
    1)``); otherwise (the paper rule) ``factor = gd·D_screen + ga·A``. The factor is capped
    at ``max_gain``. NaN inputs propagate to the result.
    """
    ex, ey, ez = eye
    ux, uy, uz, wx, wy, wz, gx, gy, gz = _gaze_basis(gaze[0], gaze[1], gaze[2])
    # The rows of gaze_frame_matrix(eye, gaze, s_f), entry by entry.
    ue = -(ux * ex + uy * ey + uz * ez)
    we = -(wx * ex + wy * ey + wz * ez)
    cx, cy, cz = s_f * gx, s_f * gy, s_f * gz
    ce = -s_f * (gx * ex + gy * ey + gz * ez)
    ax, ay, az = -gx, -gy, -gz
    n = effective.shape[0]
    own_d, own_a = gain_d.shape[0] > 0, gain_a.shape[0] > 0
    want_terms = terms.shape[0] > 0
    beams = beam_at.shape[0]
    next_beam = beam_at[0] if beams > 0 else -1
    b = 0
    ok = True
    for j in range(n):
        dx, dy, dz = geometry[0, j], geometry[1, j], geometry[2, j]
        px, py, pz, pw = geometry[3, j], geometry[4, j], geometry[5, j], geometry[6, j]
        # A = max(−d·g, 0) (unit d, g: only the 0 bound binds); NaN stays NaN.
        a = ax * dx + ay * dy + az * dz
        if a < 0.0:
            a = 0.0
        if j == next_beam and gain_rule:
            # D_beam: the eye's distance to the ray p + t·d, t ≥ 0 (for an eye behind the
            # lamp, to p); v = p − e, |v + t·d|² = |v|² − (v·d)² for a unit d.
            vx, vy, vz = px - ex, py - ey, pz - ez
            t = vx * dx + vy * dy + vz * dz
            if t > 0.0:
                t = 0.0
            dist2 = (vx * vx + vy * vy + vz * vz) - t * t
            if dist2 < 0.0:
                dist2 = 0.0
            dist = math.sqrt(dist2)
            if not dist < _INF:              # |v|² overflowed (a lamp beyond ~1e154 m),
                scale = max(abs(vx), abs(vy), abs(vz))   # or NaN: v scaled to ≤ 1 first
                vx, vy, vz = vx / scale, vy / scale, vz / scale
                t = vx * dx + vy * dy + vz * dz
                if t > 0.0:
                    t = 0.0
                dist2 = (vx * vx + vy * vy + vz * vz) - t * t
                if dist2 < 0.0:
                    dist2 = 0.0
                dist = math.sqrt(dist2) * scale
            hi = beam_d_max[b]
            if dist > hi:
                dist = hi
            d = (hi - dist) * beam_inv_span[b]
            if d > 1.0:
                d = 1.0
        else:
            # D_screen = clip(s_f·c / max(r, tiny), 0, 1), r = √(x² + y²): 0 behind the
            # viewer and at the eye, 1 on the gaze axis.
            x = ux * px + uy * py + uz * pz + ue * pw
            y = wx * px + wy * py + wz * pz + we * pw
            c = cx * px + cy * py + cz * pz + ce * pw
            r2 = x * x + y * y
            if r2 < _TINY2:
                r2 = _TINY2
            d = c / math.sqrt(r2)
            if d < 0.0:
                d = 0.0
            if d > 1.0:
                d = 1.0
        if j == next_beam:
            b += 1
            next_beam = beam_at[b] if b < beams else -1
        f = d * (gain_d[j] if own_d else gd) + a * (gain_a[j] if own_a else ga)
        if gain_rule:
            f += 1.0
        if f > max_gain:
            f = max_gain
        e = f * base[j]
        effective[j] = e
        if not (e >= 0.0 and e < _INF):
            ok = False
        if want_terms:
            terms[0, j] = a
            terms[1, j] = d
            terms[2, j] = f
    return ok


def adapt_py(previous: Any, target: Any, dt: float, rise_s: float, fall_s: float,
             out: Any) -> None:
    """Temporal adaptation: ``out = prev + (target − prev)·(1 − exp(−dt/τ))`` with ``τ``
    ``rise_s`` where the target is above the previous value, else ``fall_s`` (seconds;
    0: the target at once). Frame-rate independent; a huge ``dt`` gives the target."""
    for i in range(out.shape[0]):
        p, q = previous[i], target[i]
        tau = rise_s if q > p else fall_s
        alpha = -math.expm1(-dt / tau) if tau > 0.0 else 1.0
        out[i] = p + (q - p) * alpha


def _compile(fn: Callable[..., Any], signature: Any) -> Callable[..., Any]:
    """``fn`` compiled for ``signature``, its machine code cached on disk where numba finds
    a writable folder, else compiled in this process (with a warning)."""
    options = dict(nogil=True, error_model="numpy", fastmath=False)
    try:
        return numba.njit(signature, cache=True, **options)(fn)
    except RuntimeError as exc:      # numba: "cannot cache function …: no locator available"
        if "cannot cache" not in str(exc):
            raise
        warnings.warn(f"lightamp: no writable folder for numba's cache ({exc}); the "
                      f"amplifier is compiled in every process (set NUMBA_CACHE_DIR)",
                      RuntimeWarning, stacklevel=2)
        return numba.njit(signature, **options)(fn)


#: The compiled :func:`gaze_basis`, :func:`amplify_py` and :func:`adapt_py` (same arguments).
_gaze_basis = numba.njit(inline="always")(gaze_basis)
amplify = _compile(amplify_py, _AMPLIFY)
adapt = _compile(adapt_py, _ADAPT)
