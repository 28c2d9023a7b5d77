"""Per-tile depth ranges for the light lists: a depth-only pre-pass and the read-back.

A range is ``(near, far)``, the nearest and farthest eye-space depth (−z, metres) drawn
in a screen tile; ``near > far`` (``inf``, ``−inf``) where the tile drew nothing.
"""

from __future__ import annotations

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..core.transforms import gl_bytes
from ..scene.nodes import MeshNode
from .gpu_cache import GpuCache


def depth_prepass(prog: moderngl.Program, fbo: moderngl.Framebuffer, cache: GpuCache,
                  meshes: list[MeshNode], view: NDArray[np.float64],
                  projection: NDArray[np.float64], width: int, height: int, tile: int
                  ) -> NDArray[np.float64]:
    """Draw only the depth of ``meshes`` into ``fbo`` with ``prog`` (``depth.frag``);
    returns the ``(tiles_y, tiles_x, 2)`` depth ranges."""
    fbo.color_mask = (False, False, False, False)
    prog["u_projection"].write(gl_bytes(projection))
    for node in meshes:
        prog["u_model_view"].write(gl_bytes(view @ node.world_matrix))
        cache.vao(prog, node.mesh).render(moderngl.TRIANGLES)
    fbo.color_mask = (True, True, True, True)
    return tile_depths(fbo, projection, width, height, tile)


def tile_depths(fbo: moderngl.Framebuffer, projection: NDArray[np.float64], width: int,
                height: int, tile: int) -> NDArray[np.float64]:
    """Read ``fbo``'s depth back; the ``(tiles_y, tiles_x, 2)`` depth ranges
    (``projection``: the perspective it was drawn with)."""
    w, h = width, height
    d = np.frombuffer(fbo.read(viewport=(0, 0, w, h), components=1, attachment=-1, dtype="f4",
                               alignment=1), np.float32).reshape(h, w)
    tx, ty = -(-w // tile), -(-h // tile)
    if (ty * tile, tx * tile) != (h, w):
        d = np.pad(d, ((0, ty * tile - h), (0, tx * tile - w)), constant_values=1.0)
    # 1.0 is the clear value (background): it never lowers a minimum, and a tile whose
    # minimum is 1.0 drew nothing. Reduced over each tile's rows first (long contiguous
    # runs), then across its columns: 3× faster than one reduction over both axes.
    drawn = np.where(d < 1.0, d, np.float32(0.0))
    lo = d.reshape(ty, tile, -1).min(axis=1).reshape(ty, tx, tile).min(axis=2)
    hi = drawn.reshape(ty, tile, -1).max(axis=1).reshape(ty, tx, tile).max(axis=2)
    lo, hi = lo.astype(np.float64), hi.astype(np.float64)
    empty = lo >= 1.0
    # ±4 steps of a 24-bit depth buffer, then window depth → eye distance (perspective)
    slack = 4.0 / (1 << 24)
    p22, p23 = projection[2, 2], projection[2, 3]

    def eye_depth(z: NDArray[np.float64]) -> NDArray[np.float64]:
        return p23 / (2.0 * np.clip(z, 0.0, 1.0) - 1.0 + p22)

    near = np.where(empty, np.inf, eye_depth(lo - slack))
    far = np.where(empty, -np.inf, eye_depth(hi + slack))
    return np.stack([near, far], axis=-1)


def coarser_depth(depth: NDArray[np.float64]) -> NDArray[np.float64]:
    """The depth ranges ``depth`` for tiles twice as large."""
    ty, tx = -(-depth.shape[0] // 2), -(-depth.shape[1] // 2)
    near = np.full((2 * ty, 2 * tx), np.inf)
    far = np.full((2 * ty, 2 * tx), -np.inf)
    near[:depth.shape[0], :depth.shape[1]] = depth[..., 0]
    far[:depth.shape[0], :depth.shape[1]] = depth[..., 1]
    return np.stack([near.reshape(ty, 2, tx, 2).min(axis=(1, 3)),
                     far.reshape(ty, 2, tx, 2).max(axis=(1, 3))], axis=-1)
