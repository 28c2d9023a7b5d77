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
from .terms import _TINY, gaze_basis

_TINY2 = _TINY * _TINY
_INF = math.inf

# C-contiguous arrays only: unit strides let the compiler use vector instructions (2.5–3×
# faster per light than any-layout arrays); AmplifierLights hands over contiguous ones.
_f8 = types.float64
_in = types.Array(_f8, 1, "C", readonly=True)
_out = types.Array(_f8, 1, "C")
_vec = types.UniTuple(_f8, 3)
#: geometry (7, N), eye, gaze, s_f, base, gain_d/gain_a per light (or empty), scalar
#: gains, gain rule?, max_gain (inf: none), beam lamps (indices, d_max, 1/span),
#: effective, terms (3, N: A, D, factor; or empty) -> all finite and ≥ 0?
_AMPLIFY = types.boolean(types.Array(_f8, 2, "C", readonly=True), _vec, _vec, _f8, _in, _in,
                         _in, _f8, _f8, types.boolean, _f8,
                         types.Array(types.intp, 1, "C", readonly=True), _in, _in, _out,
                         types.Array(_f8, 2, "C"))
#: previous, target, dt, rise_s, fall_s (0: instantaneous), out
_ADAPT = types.void(_in, _in, _f8, _f8, _f8, _out)


def frame_rows(eye: tuple[float, float, float], gaze: tuple[float, float, float],
               s_f: float) -> tuple[float, ...]:
    """The rows of :func:`~lightamp.core.terms.gaze_frame_matrix` ``(eye, gaze, s_f)``,
    entry by entry, without its zeros: ``u, −u·e, w, −w·e, s_f·g, −s_f·g·e, −g``."""
    ex, ey, ez = eye
    ux, uy, uz, wx, wy, wz, gx, gy, gz = _gaze_basis(gaze[0], gaze[1], gaze[2])
    return (ux, uy, uz, -(ux * ex + uy * ey + uz * ez),
            wx, wy, wz, -(wx * ex + wy * ey + wz * ez),
            s_f * gx, s_f * gy, s_f * gz, -s_f * (gx * ex + gy * ey + gz * ez),
            -gx, -gy, -gz)


def screen_light(geometry: Any, j: int, rows: tuple[float, ...]) -> tuple[float, float]:
    """``A = max(−d·g, 0)`` (unit ``d``, ``g``: only the 0 bound binds) and ``D_screen =
    clip(s_f·c / max(r, tiny), 0, 1)``, ``r = √(x² + y²)`` (0 behind the viewer and at the
    eye, 1 on the gaze axis) of light ``j``, from the gaze frame's ``rows``. NaN stays
    NaN."""
    ux, uy, uz, ue, wx, wy, wz, we, cx, cy, cz, ce, ax, ay, az = rows
    dx, dy, dz = geometry[0, j], geometry[1, j], geometry[2, j]
    px, py, pz, pw = geometry[3, j], geometry[4, j], geometry[5, j], geometry[6, j]
    a = ax * dx + ay * dy + az * dz
    a = 0.0 if a < 0.0 else a
    x = ux * px + uy * py + uz * pz + ue * pw
    y = wx * px + wy * py + wz * pz + we * pw
    c = cx * px + cy * py + cz * pz + ce * pw
    r2 = x * x + y * y
    r2 = _TINY2 if r2 < _TINY2 else r2
    d = c / math.sqrt(r2)
    d = 0.0 if d < 0.0 else d
    return a, (1.0 if d > 1.0 else d)


def beam_light(geometry: Any, j: int, eye: tuple[float, float, float], d_max: float,
               inv_span: float) -> float:
    """``D_beam = min((d_max − min(dist, d_max)) · inv_span, 1)`` of beam lamp ``j``:
    ``dist`` the eye's distance to the ray ``p + t·d, t ≥ 0`` (for an eye behind the lamp,
    to ``p``), from ``v = p − e`` and ``|v + t·d|² = |v|² − (v·d)²`` (unit ``d``); where
    ``|v|²`` overflows (a lamp beyond ~1e154 m) ``v`` is scaled to ≤ 1 first."""
    dx, dy, dz = geometry[0, j], geometry[1, j], geometry[2, j]
    vx, vy, vz = geometry[3, j] - eye[0], geometry[4, j] - eye[1], geometry[5, j] - eye[2]
    t = vx * dx + vy * dy + vz * dz
    t = 0.0 if t > 0.0 else t
    dist2 = (vx * vx + vy * vy + vz * vz) - t * t
    dist = math.sqrt(0.0 if dist2 < 0.0 else dist2)
    if not dist < _INF:                       # overflowed (or NaN, which stays NaN)
        scale = max(abs(vx), abs(vy), abs(vz))
        vx, vy, vz = vx / scale, vy / scale, vz / scale
        t = vx * dx + vy * dy + vz * dz
        t = 0.0 if t > 0.0 else t
        dist2 = (vx * vx + vy * vy + vz * vz) - t * t
        dist = math.sqrt(0.0 if dist2 < 0.0 else dist2) * scale
    d = (d_max - (d_max if dist > d_max else dist)) * inv_span
    return 1.0 if d > 1.0 else d


def amplify_py(geometry: Any, eye: tuple[float, float, float],
               gaze: tuple[float, float, float], s_f: float, base: Any, gain_d: Any,
               gain_a: Any, gd: float, ga: float, gain_rule: bool, max_gain: float,
               beam_at: Any, beam_d_max: Any, beam_inv_span: Any, effective: Any,
               terms: Any) -> bool:
    """Fill ``effective[j] = factor_j · base[j]`` for every light ``j`` (and, where
    ``terms`` is not empty, its rows ``A``, ``D``, ``factor``); return whether every value
    is finite and ≥ 0 (else the caller validates and names the light).

    ``geometry`` is :attr:`~lightamp.AmplifierLights.geometry` (rows ``dx, dy, dz, x, y, z,
    w``); ``eye`` (metres) and ``gaze`` (world) the head's. Gains: ``gain_d``/``gain_a``
    per light, or empty arrays for the scalars ``gd``/``ga``. ``gain_rule``: ``factor = 1
    + gd·D + ga·A`` with :func:`beam_light`'s ``D_beam`` for the beam lamps ``beam_at``
    (their ``d_max`` and ``1/(d_max − d_min)`` beside); otherwise (the paper rule)
    ``factor = gd·D_screen + ga·A``. The factor is capped at ``max_gain``. NaN inputs
    propagate to the result.

    Every light first takes the screen term, in a loop per case of gains that the compiler
    turns into vector instructions; the beam lamps are then done again one by one.
    """
    rows = _frame_rows(eye, gaze, s_f)
    n = effective.shape[0]
    own_d, own_a = gain_d.shape[0] > 0, gain_a.shape[0] > 0
    one = 1.0 if gain_rule else 0.0
    want_terms = terms.shape[0] > 0
    if want_terms:
        for j in range(n):
            a, d = _screen_light(geometry, j, rows)
            f = d * (gain_d[j] if own_d else gd) + a * (gain_a[j] if own_a else ga) + one
            f = max_gain if f > max_gain else f
            terms[0, j], terms[1, j], terms[2, j] = a, d, f
            effective[j] = f * base[j]
    elif own_d and own_a:
        for j in range(n):
            a, d = _screen_light(geometry, j, rows)
            f = d * gain_d[j] + a * gain_a[j] + one
            effective[j] = (max_gain if f > max_gain else f) * base[j]
    elif own_d:
        for j in range(n):
            a, d = _screen_light(geometry, j, rows)
            f = d * gain_d[j] + a * ga + one
            effective[j] = (max_gain if f > max_gain else f) * base[j]
    elif own_a:
        for j in range(n):
            a, d = _screen_light(geometry, j, rows)
            f = d * gd + a * gain_a[j] + one
            effective[j] = (max_gain if f > max_gain else f) * base[j]
    else:
        for j in range(n):
            a, d = _screen_light(geometry, j, rows)
            f = d * gd + a * ga + one
            effective[j] = (max_gain if f > max_gain else f) * base[j]
    if gain_rule:
        for b in range(beam_at.shape[0]):
            j = beam_at[b]
            a, _ = _screen_light(geometry, j, rows)
            d = _beam_light(geometry, j, eye, beam_d_max[b], beam_inv_span[b])
            f = d * (gain_d[j] if own_d else gd) + a * (gain_a[j] if own_a else ga) + 1.0
            f = max_gain if f > max_gain else f
            if want_terms:
                terms[1, j], terms[2, j] = d, f
            effective[j] = f * base[j]
    ok = True
    for j in range(n):
        e = effective[j]
        ok &= (e >= 0.0) & (e < _INF)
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


#: The functions compiled without a cache (warned about once).
_UNCACHED: list[str] = []


def compile_cached(fn: Callable[..., Any], signature: Any) -> Callable[..., Any]:
    """``fn`` compiled for ``signature`` (strict IEEE, no GIL), its machine code cached on
    disk where numba finds a writable folder, else compiled in this process (with one
    warning for all of lightamp's compiled passes)."""
    options = dict(nogil=True, error_model="numpy", fastmath=False)
    try:
        return numba.njit(signature, cache=True, **options)(fn)
    except RuntimeError as exc:      # numba: "cannot cache function …: no locator available"
        if "cannot cache" not in str(exc):
            raise
        if not _UNCACHED:
            warnings.warn(f"lightamp: no writable folder for numba's cache ({exc}); its "
                          f"compiled passes are compiled in every process (set "
                          f"NUMBA_CACHE_DIR)",
                          RuntimeWarning, stacklevel=2)
        _UNCACHED.append(fn.__name__)
        return numba.njit(signature, **options)(fn)


#: The compiled functions (same arguments); LLVM inlines the helpers into their callers.
_gaze_basis = numba.njit(gaze_basis)
_frame_rows = numba.njit(frame_rows)
_screen_light = numba.njit(screen_light)
_beam_light = numba.njit(beam_light)
amplify = compile_cached(amplify_py, _AMPLIFY)
adapt = compile_cached(adapt_py, _ADAPT)
