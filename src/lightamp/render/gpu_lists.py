"""Per-tile light lists built on the GPU: a compute shader writes the ``Tiles`` block.

``shaders/light_lists.comp`` runs one invocation per screen tile on the eye's Lights block
(already uploaded), the per-tile depth ranges of :class:`~.depth.TileDepthPass` (its
reduction target, sampled in place: nothing is read back) and, per positional light, the
eye-independent numbers of :func:`~.tiling.light_reach`. It bounds each light's
contribution to the tile as :mod:`.tiling` does, leaves out the smallest bounds while
their sum stays within the same budget and writes the lists in the layout ``lit.frag``
reads. The CPU does nothing per light per tile: per frame ``O(lights)`` numbers go up,
per eye the side planes when the projection changed, then one dispatch.

From the depth ranges its bound is the CPU's without the per-tile materials and the
flat-surface ``n·l`` (so never smaller: its lists hold the CPU's lights or more); in a
deferred frame with many lights (:data:`SURFACES_FROM_LIGHTS`) it reads each tile's
pixels in the G-buffer instead (exact depths, the materials drawn, the flat-surface
``n·l`` where they share one normal: as short as the CPU's). Each bound is rounded up
against float32, and the budget made smaller by what float32 sums
can lose (:func:`~.tiling.gpu_budget`), so every pixel stays within ``cull_error``. The
lists are packed into a pool of the block with one atomic counter; a tile whose list
finds no room there gets every light (exact, offset 0), never a truncated list.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import moderngl
import numpy as np
from numpy.typing import NDArray

from .context import RenderError, shader_source
from .depth import WINDOW_DEPTH_SLACK, TileDepthPass
from .lightpack import SHADER_INCLUDES
from .tiling import TileLists, _frustum, gpu_bound_defines

#: OpenGL version with compute shaders and shader storage buffers.
GL_NEEDED = 430
#: Texture unit the compute shader samples the depth reduction from.
_RANGES_UNIT = 6
#: Texture units of the G-buffer's surface target and the depth buffer (surfaces).
_SURFACE_UNIT, _DEPTH_BUFFER_UNIT = 7, 8
#: Positional lights from which a deferred frame's lists read the tiles' surfaces from the
#: G-buffer's pixels (lists about half as long as from the depth ranges alone, for two
#: texel fetches a pixel). Measured on llvmpipe, the park at 2×640×480, per eye (loaded
#: machine): 64 lights, lights per tile 8.3 → 4.0 (the CPU's 4.6) for a dispatch of
#: 8 → 23–28 ms; 8 lights 0.92 → 0.86 for 1 → 30 ms: the pixels pay only with many.
SURFACES_FROM_LIGHTS = 16
_GROUP = 8


@dataclass(frozen=True)
class Surfaces:
    """What the compute pass reads of a deferred frame: the G-buffer's surface target
    (eye depth, octahedral normal, material slot), the depth buffer (drawn this frame
    where < 1), ``bind_materials()`` binding the Materials block to binding 2 (with
    ``max_materials`` slots), the pixel ray (``deferred.frag_ray_coefficients``) and the
    image ``size``."""

    g_surface: moderngl.Texture
    depth: moderngl.Texture
    bind_materials: Callable[[], None]
    max_materials: int
    ray: tuple[float, float, float, float]
    size: tuple[int, int]


def gpu_lists_available(ctx: moderngl.Context) -> bool:
    """Whether ``ctx`` runs compute shaders (OpenGL ≥ 4.3)."""
    return ctx.version_code >= GL_NEEDED


class GpuLightLists:
    """The compute pass for one renderer: ``keep`` takes ownership of each GL object made;
    ``list_words`` is the Tiles block's size in ``uint32`` words."""

    def __init__(self, ctx: moderngl.Context, keep: Callable[[Any], Any],
                 list_words: int) -> None:
        if not gpu_lists_available(ctx):
            raise RenderError(f"light_culling='gpu' needs OpenGL 4.3 compute shaders; this "
                              f"context has {ctx.version_code}")
        self.ctx, self._keep, self.list_words = ctx, keep, int(list_words)
        self._programs: dict[tuple[Any, ...], moderngl.ComputeShader] = {}
        self._used = keep(ctx.buffer(reserve=4))
        self._reach = keep(ctx.buffer(reserve=16 * 64, dynamic=True))
        self._sides = keep(ctx.buffer(reserve=16 * 64, dynamic=True))
        self._sides_key: bytes | None = None
        self._bounds: moderngl.Buffer | None = None
        #: Keep every bound of the last dispatch (for :meth:`read`; costs a write per
        #: light and tile).
        self.record_bounds = False
        self._last: tuple[moderngl.Buffer, int, int, int, int, int] | None = None

    def _program(self, capacity: int, first_slot: int, tiles: tuple[int, int], tile: int,
                 depth: TileDepthPass | None, step: int, surfaces: Surfaces | None
                 ) -> moderngl.ComputeShader:
        d = depth.layout() if depth is not None else (1, 1, 1, 1)
        size = surfaces.size if surfaces is not None else (1, 1)
        materials = surfaces.max_materials if surfaces is not None else 1
        key = (capacity, first_slot, tiles, tile, d, step, self.record_bounds, size,
               materials)
        prog = self._programs.get(key)
        if prog is None:
            defines: dict[str, object] = {
                "MAX_LIGHTS": capacity, "FIRST_SLOT": first_slot, "TILES_X": tiles[0],
                "TILES_Y": tiles[1], "DEPTH": int(depth is not None), "DEPTH_STEP": step,
                "DEPTH_TILES_X": d[0], "DEPTH_TILES_Y": d[1], "DEPTH_PARTS": d[2],
                "DEPTH_PART_ROWS": d[3], "LIST_WORDS": self.list_words,
                "SURFACES": int(surfaces is not None), "WIDTH": size[0], "HEIGHT": size[1],
                "TILE_SIZE": tile, "MAX_MATERIALS": materials,
                "DEPTH_SLACK": repr(WINDOW_DEPTH_SLACK),
                "WRITE_BOUNDS": int(self.record_bounds), **gpu_bound_defines()}
            source = shader_source("light_lists.comp", defines, SHADER_INCLUDES)
            try:
                prog = self._keep(self.ctx.compute_shader(source))
            except Exception as exc:
                raise RenderError(f"shader light_lists.comp failed to build: {exc}") from exc
            for name, unit in (("u_depth", _RANGES_UNIT), ("u_g_surface", _SURFACE_UNIT),
                               ("u_depth_buffer", _DEPTH_BUFFER_UNIT)):
                if name in prog:      # compiled away where not used
                    prog[name].value = unit
            self._programs[key] = prog
        return prog

    def dispatch(self, out: moderngl.Buffer, lights: moderngl.Buffer, capacity: int,
                 first_slot: int, reach: NDArray[np.float32], projection: NDArray[np.float64],
                 width: int, height: int, tile: int, budget: float,
                 depth: TileDepthPass | None, surfaces: Surfaces | None = None, *,
                 lights_range: tuple[int, int] = (0, -1)) -> None:
        """Write the lists of one eye into ``out`` (then bindable as the Tiles block):
        ``lights`` holds the eye's Lights block (``capacity`` slots, positional ones from
        ``first_slot``), ``reach`` is :func:`~.tiling.light_reach`, ``tile`` the tile edge
        (a power-of-two multiple of ``depth``'s, whose reduction holds this eye's depth),
        ``budget`` :func:`~.tiling.gpu_budget`; with ``surfaces`` (deferred) the tiles'
        depths, materials and flat normals come from the G-buffer's pixels instead of
        ``depth``; ``lights_range``: the eye's block's ``(offset, size)`` in ``lights``
        (bytes; size −1: the rest of the buffer)."""
        ctx = self.ctx
        n = len(reach)
        tiles = (-(-width // tile), -(-height // tile))
        if 2 * tiles[0] * tiles[1] + (n + 1) // 2 > self.list_words:
            raise ValueError(f"{tiles[0]}×{tiles[1]} tiles and {n} lights do not fit the "
                             f"Tiles block of {self.list_words} words")
        if surfaces is not None:
            depth = None
        step = 1 if depth is None else tile // depth.tile
        prog = self._program(capacity, first_slot, tiles, tile, depth, step, surfaces)
        frustum = _frustum(projection, width, height, tile)
        key = frustum.sides[0].tobytes() + frustum.sides[2].tobytes()
        if key != self._sides_key:
            sides = np.concatenate(frustum.sides).astype(np.float32)
            if sides.nbytes > self._sides.size:
                self._sides.orphan(sides.nbytes)
            self._sides.write(sides.tobytes())
            self._sides_key = key
        data = np.ascontiguousarray(reach, np.float32).tobytes() or bytes(16)
        if len(data) > self._reach.size:
            self._reach.orphan(len(data))
        self._reach.write(data)
        self._used.write(bytes(4))
        lights.bind_to_uniform_block(0, offset=lights_range[0], size=lights_range[1])
        out.bind_to_storage_buffer(1)
        self._used.bind_to_storage_buffer(2)
        self._reach.bind_to_storage_buffer(3)
        self._sides.bind_to_storage_buffer(4)
        if self.record_bounds:
            size = max(4, 4 * n * tiles[0] * tiles[1])
            if self._bounds is None or self._bounds.size < size:
                if self._bounds is not None:
                    self._bounds.release()
                self._bounds = self.ctx.buffer(reserve=size)
            self._bounds.bind_to_storage_buffer(5)
        if surfaces is not None:
            surfaces.g_surface.use(_SURFACE_UNIT)
            surfaces.depth.use(_DEPTH_BUFFER_UNIT)
            surfaces.bind_materials()
            prog["u_ray"].value = surfaces.ray
        if depth is not None:
            depth.target.use(_RANGES_UNIT)
            p = np.asarray(projection, np.float64)
            prog["u_depth_to_eye"].value = (float(p[2, 2]), float(p[2, 3]))
        prog["u_positional"].value = n
        prog["u_budget"].value = budget
        prog["u_visible"].value = 2.0 * frustum.far
        prog.run(-(-tiles[0] // _GROUP), -(-tiles[1] // _GROUP))
        # The lit pass reads the lists as a uniform block.
        ctx.memory_barrier(moderngl.UNIFORM_BARRIER_BIT)
        self._last = (out, tile, *tiles, first_slot, n)

    def read(self) -> TileLists:
        """The lists of the last dispatch, read back (waits for the GPU; for tests and
        inspection): counts, which lights each tile keeps, offsets; ``bounds`` the
        GPU's bounds where :attr:`record_bounds` was set, else NaN."""
        if self._last is None:
            raise RuntimeError("GpuLightLists.read: nothing dispatched yet")
        out, tile, tx, ty, first_slot, n = self._last
        n_tiles = tx * ty
        words = np.frombuffer(out.read(), np.uint32)
        heads = words[:n_tiles]
        counts = (heads & 0xFFFF).astype(np.int64)
        first = (heads >> 16).astype(np.int64)
        halves = np.stack([words & 0xFFFF, words >> 16], axis=1).ravel().astype(np.int64)
        keep = np.zeros((n_tiles, n), bool)
        for t in np.flatnonzero(counts):
            keep[t, halves[first[t]:first[t] + counts[t]] - first_slot] = True
        offset = words[n_tiles:2 * n_tiles].view(np.float32).astype(np.float64)
        if self.record_bounds and self._bounds is not None:
            bounds = np.frombuffer(self._bounds.read(size=4 * n * n_tiles), np.float32)
            bounds = bounds.astype(np.float64).reshape(ty, tx, n)
        else:
            bounds = np.full((ty, tx, n), np.nan)
        return TileLists(tile, tx, ty, first_slot, counts.reshape(ty, tx),
                         keep.reshape(ty, tx, n), bounds, float("nan"),
                         offset.reshape(ty, tx))

    def objects(self) -> list[Any]:
        """GL objects made outside ``keep`` (for leak checks)."""
        return [] if self._bounds is None else [self._bounds]

    def release(self) -> None:
        if self._bounds is not None:
            self._bounds.release()
            self._bounds = None
