"""Per-tile depth ranges for the light lists: a depth-only pre-pass and the reduction.

A range is ``(near, far)``, the nearest and farthest eye-space depth (−z, metres) drawn
in a screen tile; ``near > far`` (``inf``, ``−inf``) where the tile drew nothing. The
renderer reduces the depth buffer per tile on the GPU (:class:`TileDepthPass`, ``2 ·
tiles`` floats read back); :func:`tile_depths` reads the whole buffer back and reduces
it with numpy (the reference: both give the same ranges).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..core.transforms import gl_bytes
from ..scene.nodes import MeshNode
from .context import build_program
from .gpu_cache import GpuCache

#: Texture unit the reduction samples the depth buffer from.
_DEPTH_UNIT = 5
#: The reduction's bands (each a share of every tile's rows) and their spacing in rows:
#: llvmpipe bins the target in 64-pixel squares, one raster thread each.
_PARTS = 2
_BIN = 64
#: Each range is widened by this many window-depth units (±4 steps of a 24-bit buffer)
#: before it is turned into eye depths (the GPU lists use the same).
WINDOW_DEPTH_SLACK = 4.0 / (1 << 24)


class TileDepthPass:
    """The per-tile depth ranges of a depth texture, reduced on the GPU.

    ``depth`` is the renderer's depth buffer (a depth texture, its compare mode off),
    ``width × height`` pixels, ``tile`` the tile edge (pixels); ``keep`` takes ownership
    of each GL object made. One full-screen triangle over a ``(tiles_x, tiles_y)`` RG32F
    target (``shaders/tile_depth.frag``) replaces reading back ``width · height`` depths
    and reducing them with numpy (≈ 1.8 vs 3.5 ms per 640×480 eye on llvmpipe).
    """

    def __init__(self, ctx: moderngl.Context, keep: Callable[[Any], Any],
                 depth: moderngl.Texture, width: int, height: int, tile: int) -> None:
        self.ctx, self._depth = ctx, depth
        self.tile = int(tile)
        self.tiles = (-(-width // tile), -(-height // tile))
        tx, ty = self.tiles
        self._stride = -(-ty // _BIN) * _BIN
        self._prog = keep(build_program(ctx, "screen.vert", "tile_depth.frag", {
            "TILE_SIZE": self.tile, "TILES_Y": ty, "PARTS": _PARTS,
            "PART_ROWS": self._stride}))
        self._prog["u_depth"].value = _DEPTH_UNIT
        self._target = keep(ctx.texture((tx, (_PARTS - 1) * self._stride + ty), 2,
                                        dtype="f4"))
        self._fbo = keep(ctx.framebuffer([self._target]))
        self._vao = keep(ctx.vertex_array(self._prog, []))

    @property
    def target(self) -> moderngl.Texture:
        """The reduction's RG32F target (see :meth:`layout`), for the GPU light lists."""
        return self._target

    def layout(self) -> tuple[int, int, int, int]:
        """``(tiles_x, tiles_y, bands, rows between bands)`` of :attr:`target`: tile
        ``(x, y)``'s band ``p`` is texel ``(x, p · rows + y)``, its smallest window depth
        in ``r``, its largest drawn one in ``g``."""
        return (*self.tiles, _PARTS, self._stride)

    def reduce(self) -> None:
        """Reduce what is in the depth buffer now into :attr:`target` (on the GPU,
        nothing read back). Leaves depth testing off and this pass's framebuffer bound."""
        self.ctx.disable(moderngl.DEPTH_TEST)
        self._fbo.use()
        self._depth.use(_DEPTH_UNIT)
        self._vao.render(moderngl.TRIANGLES, vertices=3)

    def ranges(self, projection: NDArray[np.float64]) -> NDArray[np.float64]:
        """The ``(tiles_y, tiles_x, 2)`` depth ranges of what is in the depth buffer now
        (``projection``: the perspective it was drawn with). Leaves depth testing off
        and this pass's framebuffer bound."""
        self.reduce()
        tx, ty = self.tiles
        bands = np.frombuffer(self._fbo.read(components=2, dtype="f4", alignment=1),
                              np.float32).reshape(-1, tx, 2)
        parts = [bands[p * self._stride:p * self._stride + ty] for p in range(_PARTS)]
        g = np.stack([np.minimum.reduce([b[..., 0] for b in parts]),
                      np.maximum.reduce([b[..., 1] for b in parts])], axis=-1)
        # The sampled depth is the GL window depth z / (2^24 − 1) of the 24-bit z;
        # glReadPixels (tile_depths) gives z / 2^24 on Mesa: ≤ 1 step apart, far inside
        # the 4-step slack of _eye_ranges.
        d = g.astype(np.float64)
        return _eye_ranges(d[..., 0], d[..., 1], projection)


def depth_prepass(prog: moderngl.Program, fbo: moderngl.Framebuffer, cache: GpuCache,
                  meshes: list[MeshNode], view: NDArray[np.float64],
                  projection: NDArray[np.float64], reduce: TileDepthPass, *,
                  read: bool = True) -> NDArray[np.float64] | None:
    """Draw only the depth of ``meshes`` into ``fbo`` with ``prog`` (``depth.frag``);
    returns the ``(tiles_y, tiles_x, 2)`` depth ranges (``reduce``: on ``fbo``'s depth),
    or with ``read=False`` leaves them in ``reduce``'s target (``None``)."""
    fbo.color_mask = (False, False, False, False)
    prog["u_projection"].write(gl_bytes(projection))
    for node in meshes:
        prog["u_model_view"].write(gl_bytes(view @ node.world_matrix))
        cache.vao(prog, node.mesh).render(moderngl.TRIANGLES)
    fbo.color_mask = (True, True, True, True)
    depth = reduce.ranges(projection) if read else None
    if not read:
        reduce.reduce()
    fbo.use()
    fbo.ctx.enable(moderngl.DEPTH_TEST)
    return depth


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
    return _eye_ranges(lo.astype(np.float64), hi.astype(np.float64), projection)


def _eye_ranges(lo: NDArray[np.float64], hi: NDArray[np.float64],
                projection: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-tile (smallest, largest drawn) window depths → eye-space ranges."""
    empty = lo >= 1.0
    # ±4 steps of a 24-bit depth buffer, then window depth → eye distance (perspective)
    slack = WINDOW_DEPTH_SLACK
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
