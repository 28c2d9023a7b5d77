"""GPU packing of lights: world-space arrays once per frame, eye-space std140 once per eye.

The std140 layout of one light (5 × vec4, 80 bytes) matches ``struct Light`` in
``shaders/lit.frag``. In the block the directional lights come first (the shader
evaluates them at every pixel), then the positional ones (reached through the tile
lists of :mod:`.tiling`), each group in scene order.
"""

from __future__ import annotations

from dataclasses import dataclass
from operator import attrgetter

import numpy as np
from numpy.typing import NDArray

from ..core.lights import DIRECTIONAL, SPOT
from ..scene.nodes import LightNode, Scene

#: Floats per light in the uniform block (5 vec4).
LIGHT_FLOATS = 20
LIGHT_BYTES = LIGHT_FLOATS * 4
_NO_SPOT = -2.0
_EFFECTIVE, _VISIBLE = attrgetter("effective"), attrgetter("world_visible")


@dataclass
class LightPack:
    """One frame's enabled lights in world coordinates (rows in scene order).

    ``positional`` ``(N,) bool``; ``position``/``direction`` ``(N, 3)`` world (for a
    directional light ``direction`` is the way its light travels); ``diffuse`` ``(N, 3)``
    = colour × effective; ``ambient`` ``(N, 3)``; ``cos_cutoff`` ``(N,)`` (−2: not a spot);
    ``attenuation`` ``(N, 3)``; ``exponent`` ``(N,)``. ``beams`` lists the beam lamps as
    ``(node, ratio)`` with ``ratio = effective / base``.
    """

    positional: NDArray[np.bool_]
    position: NDArray[np.float64]
    direction: NDArray[np.float64]
    diffuse: NDArray[np.float64]
    ambient: NDArray[np.float64]
    cos_cutoff: NDArray[np.float64]
    attenuation: NDArray[np.float64]
    exponent: NDArray[np.float64]
    beams: list[tuple[LightNode, float]]

    def __len__(self) -> int:
        return int(self.positional.shape[0])

    @property
    def num_directional(self) -> int:
        """How many of the lights are directional (the first slots of the block)."""
        return int(np.count_nonzero(~self.positional))

    def block_order(self) -> NDArray[np.intp]:
        """Pack rows in block order: directional lights first, then positional ones."""
        return np.concatenate([np.flatnonzero(~self.positional),
                               np.flatnonzero(self.positional)])


def pack_lights(scene: Scene) -> LightPack:
    """Pack the scene's enabled, visible lights (call after ``Scene.update`` and the
    amplifier), from the scene's light table: array gathers, no per-light fields read
    except each node's ``effective`` and ``world_visible``."""
    table = scene.light_table()
    nodes = scene.light_nodes()
    n = len(nodes)
    eff = np.fromiter(map(_EFFECTIVE, nodes), np.float64, n)
    keep = np.fromiter(map(_VISIBLE, nodes), bool, n)
    keep &= table.enabled
    idx = np.flatnonzero(keep)
    e = eff[idx]
    if not (np.isfinite(e).all() and e.min(initial=0.0) >= 0.0):
        i = int(idx[np.flatnonzero(~(np.isfinite(e) & (e >= 0)))[0]])
        raise ValueError(f"{nodes[i]._label()}: effective intensity must be finite, ≥ 0")
    ls = table.light_set()
    kind = table.kind[idx]
    spot = kind == SPOT
    cutoff = table.cutoff[idx]
    beams = [(nodes[i], nodes[i].ratio) for i in np.flatnonzero(keep & table.beam).tolist()]
    return LightPack(kind != DIRECTIONAL, ls.position[idx], ls.direction[idx],
                     table.color[idx] * e[:, None], table.ambient[idx],
                     np.where(spot, np.cos(np.radians(cutoff)), _NO_SPOT),
                     table.attenuation[idx], table.exponent[idx], beams)


def eye_space_block(pack: LightPack, view: NDArray[np.float64], capacity: int) -> bytes:
    """The ``Lights`` uniform block for one eye: ``capacity`` slots, the first ``len(pack)``
    filled in :meth:`LightPack.block_order`, as float32 std140 bytes."""
    n = len(pack)
    if n > capacity:
        raise ValueError(f"{n} lights do not fit a block of {capacity}")
    rot, trans = view[:3, :3], view[:3, 3]
    block = np.zeros((capacity, 5, 4), np.float32)
    o = pack.block_order()
    pos = pack.position[o] @ rot.T + trans
    axis = pack.direction[o] @ rot.T
    block[:n, 0, :3] = np.where(pack.positional[o, None], pos, -axis)  # directional: toward
    block[:n, 1, :3] = pack.diffuse[o]
    block[:n, 2, :3] = pack.ambient[o]
    block[:n, 3, :3] = axis
    block[:n, 3, 3] = pack.cos_cutoff[o]
    block[:n, 4, :3] = pack.attenuation[o]
    block[:n, 4, 3] = pack.exponent[o]
    return block.tobytes()
