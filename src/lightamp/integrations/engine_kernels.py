"""The integrations' per-frame passes over the lights, compiled (numba, as the amplifier).

At 64 lights each numpy call on the lights' arrays costs more than its arithmetic (5–10 µs
in a frame, cold), and a frame made ~10 of them: writing this frame's world geometry into
the light set and checking it, and finding the lights whose factor changed and filling
their colours or intensities (pygfx: straight into the columns of the lights' records, and
seeing the app's own writes there). Each is one pass here (about 1–2 µs a call). Strict
IEEE arithmetic (no fastmath): the same values as the numpy expressions they replace.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numba import types

from ..core.amplifier_kernel import compile_cached

_f8, _f4, _ip = types.float64, types.float32, types.intp
_in1 = types.Array(_f8, 1, "C", readonly=True)
_out1 = types.Array(_f8, 1, "C")
_in2 = types.Array(_f8, 2, "C", readonly=True)
_idx = types.Array(_ip, 1, "C")


def place_py(position: Any, direction: Any, positional: Any, oriented: Any,
             geometry: Any) -> bool:
    """Each light's world ``position`` (``(N, 3)``; where ``positional`` is 1) and unit
    ``direction`` (where ``oriented`` is 1; others 0) into the set's ``(7, N)`` geometry
    rows ``dx, dy, dz, x, y, z``; ``False`` (rows partly written) at the first light with
    a non-finite value or a zero direction: the caller then takes the checking path."""
    for j in range(position.shape[0]):
        px = position[j, 0] * positional[j]
        py = position[j, 1] * positional[j]
        pz = position[j, 2] * positional[j]
        dx = direction[j, 0] * oriented[j]
        dy = direction[j, 1] * oriented[j]
        dz = direction[j, 2] * oriented[j]
        n2 = dx * dx + dy * dy + dz * dz + (1.0 - oriented[j])   # unused: 1, never zero
        if not (math.isfinite(px + py + pz) and math.isfinite(n2) and n2 > 1e-18):
            return False
        n = math.sqrt(n2)
        geometry[0, j] = dx / n
        geometry[1, j] = dy / n
        geometry[2, j] = dz / n
        geometry[3, j] = px
        geometry[4, j] = py
        geometry[5, j] = pz
    return True


def colours_py(base_rgb: Any, factor: Any, written: Any, rgba: Any, changed: Any) -> int:
    """For each light whose ``factor`` differs from ``written`` (NaN: always): ``written``
    set to it, ``base_rgb × factor`` (``(3, N)``) into its float32 ``rgba`` row (``(N,
    4)``; alpha left), its index into ``changed``; returns how many."""
    k = 0
    for j in range(factor.shape[0]):
        f = factor[j]
        if f != written[j]:
            written[j] = f
            rgba[j, 0] = base_rgb[0, j] * f
            rgba[j, 1] = base_rgb[1, j] * f
            rgba[j, 2] = base_rgb[2, j] * f
            changed[k] = j
            k += 1
    return k


def record_intensities_py(column: Any, rows: Any, lights: Any, base: Any, factor: Any,
                          written_factor: Any, written: Any, changed: Any,
                          app: int) -> tuple[int, int]:
    """For the lights ``lights[q]`` whose float32 intensities are ``column[rows[q]]``, one
    pass: a light whose intensity no longer is ``written[j]`` (the app set it) is left as
    it is and its index goes into ``changed[app]`` (``app`` counting on); any other whose
    ``factor`` differs from ``written_factor`` (NaN: always) gets ``written_factor`` set to
    it and ``float32(base × factor)`` into its row and ``written``. Returns how many were
    written and the new ``app``."""
    k = 0
    for q in range(lights.shape[0]):
        j, r = lights[q], rows[q]
        if column[r] != written[j]:
            changed[app] = j
            app += 1
            continue
        f = factor[j]
        if f != written_factor[j]:
            written_factor[j] = f
            v = np.float32(base[j] * f)
            column[r] = v
            written[j] = v
            k += 1
    return k, app


place = compile_cached(place_py, types.boolean(_in2, _in2, _in1, _in1, types.Array(_f8, 2, "C")))
colours = compile_cached(colours_py, _ip(_in2, _in1, _out1, types.Array(_f4, 2, "C"), _idx))
_cidx = types.Array(_ip, 1, "C", readonly=True)
record_intensities = compile_cached(record_intensities_py, types.UniTuple(_ip, 2)(
    types.Array(_f4, 1, "A"), _cidx, _cidx, _in1, _in1, _out1, types.Array(_f4, 1, "C"), _idx,
    _ip))
