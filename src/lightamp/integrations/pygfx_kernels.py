"""The pygfx integration's passes over the scene's world transforms, compiled (numba).

What pygfx gives per object (stamps, local positions) is read in Python, one attribute
per object; what is done with it (which objects moved, their world positions from their
parent's matrix, the lights' directions, a parent's world matrix from its components) is
one pass each here, instead of a numpy call per step (5–40 µs each in a cold frame).
Strict IEEE arithmetic (no fastmath).
"""

from __future__ import annotations

from typing import Any

from numba import types

from ..core.amplifier_kernel import compile_cached

_f8, _ip, _i8, _b1 = types.float64, types.intp, types.int64, types.boolean
_in1 = types.Array(_f8, 1, "A", readonly=True)
_in2 = types.Array(_f8, 2, "C", readonly=True)
_out2 = types.Array(_f8, 2, "C")
_idx = types.Array(_ip, 1, "C")
_cidx = types.Array(_ip, 1, "C", readonly=True)


def compose_py(parent: Any, position: Any, rotation: Any, scale: Any, out: Any) -> None:
    """``out = parent @ M``, ``M`` pylinalg's ``mat_compose(position, rotation, scale)``
    (the same operations: a unit quaternion ``(x, y, z, w)``, then the scale per column):
    a world matrix from its parent's and the object's own components."""
    x, y, z, w = rotation[0], rotation[1], rotation[2], rotation[3]
    x2, y2, z2 = x + x, y + y, z + z
    xx, xy, xz = x * x2, x * y2, x * z2
    yy, yz, zz = y * y2, y * z2, z * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    sx, sy, sz = scale[0], scale[1], scale[2]
    m = ((1 - (yy + zz)) * sx, (xy - wz) * sy, (xz + wy) * sz, position[0],
         (xy + wz) * sx, (1 - (xx + zz)) * sy, (yz - wx) * sz, position[1],
         (xz - wy) * sx, (yz + wx) * sy, (1 - (xx + yy)) * sz, position[2])
    for r in range(4):
        p0, p1, p2, p3 = parent[r, 0], parent[r, 1], parent[r, 2], parent[r, 3]
        for c in range(4):
            bottom = 1.0 if c == 3 else 0.0
            out[r, c] = p0 * m[c] + p1 * m[4 + c] + p2 * m[8 + c] + p3 * bottom


def moved_py(stamp: Any, seen: Any, slot: Any, slot_moved: Any, slot_check: Any,
             moved: Any, own: Any, check: Any) -> tuple[int, int, int]:
    """Which objects moved: ``own`` those whose ``stamp`` differs from ``seen`` (which
    takes it), ``moved`` those and the ones in a ``slot_moved`` slot (a parent that moved),
    ``check`` those whose parent must be read again (in a ``slot_check`` slot: a parent
    whose children changed; in slot 0, no parent, when their own stamp moved); returns
    the three counts."""
    km = ko = kc = 0
    for i in range(stamp.shape[0]):
        s = slot[i]
        o = stamp[i] != seen[i]
        if o:
            seen[i] = stamp[i]
            own[ko] = i
            ko += 1
        if o or slot_moved[s]:
            moved[km] = i
            km += 1
        if slot_check[s] and (o or s != 0):
            check[kc] = i
            kc += 1
    return km, ko, kc


def carry_py(position: Any, local: Any, fresh: Any, own: Any, k_own: int, matrices: Any,
             slot: Any, moved: Any, k_moved: int, light_at: Any, target_at: Any,
             direction: Any) -> None:
    """The first ``k_own`` objects of ``own`` take their ``fresh`` local positions; the
    first ``k_moved`` of ``moved`` their world positions (their slot's parent matrix
    times their local position, ``(N, 4)`` homogeneous); then each oriented light's
    ``direction`` row ``light_at[j]`` is its target's position minus its own."""
    for q in range(k_own):
        i = own[q]
        local[i, 0] = fresh[q, 0]
        local[i, 1] = fresh[q, 1]
        local[i, 2] = fresh[q, 2]
    for q in range(k_moved):
        i = moved[q]
        s = slot[i]
        lx, ly, lz, lw = local[i, 0], local[i, 1], local[i, 2], local[i, 3]
        for r in range(3):
            position[i, r] = (matrices[s, r, 0] * lx + matrices[s, r, 1] * ly
                              + matrices[s, r, 2] * lz + matrices[s, r, 3] * lw)
    for j in range(light_at.shape[0]):
        a, t = light_at[j], target_at[j]
        direction[a, 0] = position[t, 0] - position[a, 0]
        direction[a, 1] = position[t, 1] - position[a, 1]
        direction[a, 2] = position[t, 2] - position[a, 2]


compose = compile_cached(compose_py, types.void(
    types.Array(_f8, 2, "A", readonly=True), _in1, _in1, _in1, types.Array(_f8, 2, "C")))
moved = compile_cached(moved_py, types.UniTuple(_ip, 3)(
    types.Array(_i8, 1, "C", readonly=True), types.Array(_i8, 1, "C"), _cidx,
    types.Array(_b1, 1, "C", readonly=True), types.Array(_b1, 1, "C", readonly=True),
    _idx, _idx, _idx))
carry = compile_cached(carry_py, types.void(
    _out2, _out2, _in2, _cidx, _ip, types.Array(_f8, 3, "C", readonly=True), _cidx, _cidx,
    _ip, _cidx, _cidx, _out2))
