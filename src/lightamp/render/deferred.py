"""Deferred lighting: the meshes drawn once into a G-buffer, then every pixel lit once.

The G-buffer is one RGBA32F target (linear eye depth, octahedral normal, material slot)
on the renderer's depth buffer, plus the texture colour where a textured material is
drawn. It is never cleared: the lighting pass depth-tests its quads (drawn at the far
plane, passing where the depth buffer holds something nearer), so it reads only pixels
the G-buffer pass wrote this frame. Materials go to the ``Materials`` uniform block, one
slot each. The lighting pass is ``lit.frag`` with ``DEFERRED`` over quads covering the
screen tiles, each kind of tile with the program it needs; it gives the same image as
drawing the meshes lit.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..core.transforms import gl_bytes_each
from ..scene.nodes import MeshNode
from .batch import DrawMatrices, MeshBatch
from .context import build_program
from .gpu_cache import GpuCache
from .tiling import TileLists, TileSurfaces


def frag_ray_coefficients(projection: NDArray[np.float64], width: int, height: int
               ) -> tuple[float, float, float, float] | None:
    """``(sx, ox, sy, oy)``: a pixel's eye-space ray for the deferred pass, ``x/−z = sx ·
    x_window + ox`` and ``y/−z = sy · y_window + oy`` (window coordinates of the full
    viewport, pixel centres at +0.5), so the position is ``−z · (x/−z, y/−z, −1)``.
    ``None`` when ``projection`` is not an (off-axis) perspective frustum."""
    p = projection
    if not (p[0, 1] == p[0, 3] == p[1, 0] == p[1, 3] == 0.0 and p[0, 0] != 0.0
            and p[1, 1] != 0.0 and np.array_equal(p[3], (0.0, 0.0, -1.0, 0.0))):
        return None
    # x_ndc = 2 x_window / width − 1 = p00 · x/−z − p02
    return (2.0 / (width * p[0, 0]), (p[0, 2] - 1.0) / p[0, 0],
            2.0 / (height * p[1, 1]), (p[1, 2] - 1.0) / p[1, 1])


class DeferredPass:
    """The G-buffer, its programs, the ``Materials`` block and the tile quads for one
    image size; ``keep`` takes ownership of each GL object made (the renderer releases
    them), ``depth`` is the renderer's depth buffer."""

    def __init__(self, ctx: moderngl.Context, keep: Callable[[Any], Any], cache: GpuCache,
                 width: int, height: int, tile_size: int,
                 depth: moderngl.Renderbuffer) -> None:
        self.ctx, self._keep, self._cache = ctx, keep, cache
        self.width, self.height = width, height
        self._depth = depth
        #: Materials the block holds (4 vec4 per slot).
        self.max_materials = min(1024, int(ctx.info["GL_MAX_UNIFORM_BLOCK_SIZE"]) // 64)
        self._materials = keep(ctx.buffer(reserve=self.max_materials * 64, dynamic=True))
        self._g_progs = {(texels, tex): keep(build_program(
            ctx, "gbuffer.vert", "gbuffer.frag", {"TEXELS": int(texels), "TEXTURED": int(tex)}))
            for texels in (False, True) for tex in (False, True) if texels or not tex}
        self._g_batched = keep(build_program(ctx, "gbuffer.vert", "gbuffer.frag", {
            "TEXELS": 0, "TEXTURED": 0, "BATCHED": 1}))
        self._g_projection: bytes | None = None   # what _g_batched's u_projection holds
        for prog in self._g_progs.values():
            if "u_texture" in prog:
                prog["u_texture"].value = 0
        # The lighting pass's tile quads (6 corners of 2 floats per tile).
        n_tiles = -(-width // tile_size) * -(-height // tile_size)
        self._quads = keep(ctx.buffer(reserve=n_tiles * 48, dynamic=True))
        self._gbuffers: dict[bool, moderngl.Framebuffer] = {}
        self._targets: list[moderngl.Texture] = []
        self._quad_vaos: dict[int, moderngl.VertexArray] = {}  # by id(program)
        #: Whose materials the block holds (the renderer's tag; ``None``: written by none).
        self.materials_of: object = None
        #: The lists, surfaces and drawn tiles the quads buffer was last written for, and
        #: its classes' quad counts.
        self._last_quads: tuple[Any, Any, Any, list[tuple[bool, bool, int]]] | None = None

    def material_slots(self, meshes: list[MeshNode], scene_ambient: NDArray[np.float64]
                       ) -> list[int] | None:
        """Write the Materials block for ``meshes``; each mesh's slot (``None``: more
        materials than the block holds, so no deferred lighting)."""
        index: dict[int, int] = {}
        rows: list[tuple[Any, ...]] = []
        slots = []
        for node in meshes:
            m = node.material
            k = index.get(id(m))
            if k is None:
                k = index[id(m)] = len(rows)
                rows.append((*m.emission, 0.0, *m.ambient, 0.0, *m.diffuse, 0.0, *m.specular,
                             m.shininess))
            slots.append(k)
        if len(rows) > self.max_materials:
            return None
        block = np.array(rows, np.float64).reshape(-1, 16)
        block[:, 0:3] += block[:, 4:7] * scene_ambient   # base = e_m + a_m * a_scene
        self._materials.write(block.astype(np.float32).tobytes())
        self.materials_of = None
        return slots

    @property
    def surface(self) -> moderngl.Texture:
        """The G-buffer's surface target (eye depth, octahedral normal, material slot), as
        the last G-buffer pass wrote it."""
        return self._targets[0]

    def bind_materials(self) -> None:
        """Bind the Materials block (as :meth:`material_slots` last wrote it) to binding 2,
        where lit.frag reads it."""
        self._materials.bind_to_uniform_block(2)

    def _gbuffer(self, texels: bool) -> moderngl.Framebuffer:
        """The G-buffer's framebuffer, with the texture-colour target if ``texels``."""
        fbo = self._gbuffers.get(texels)
        if fbo is None:
            size = (self.width, self.height)
            while len(self._targets) < 1 + texels:
                self._targets.append(self._keep(self.ctx.texture(size, 4, dtype="f4")))
            fbo = self._keep(self.ctx.framebuffer(self._targets[:1 + texels], self._depth))
            self._gbuffers[texels] = fbo
        return fbo

    def gbuffer_pass(self, meshes: list[MeshNode], eye: DrawMatrices,
                     slots: NDArray[np.float64], proj: bytes, batch: MeshBatch | None = None,
                     rows: NDArray[np.intp] | None = None, *,
                     texels: bool | None = None) -> int:
        """Draw the meshes into the G-buffer and the depth buffer (cleared by the caller;
        the G-buffer's targets are not cleared: see the module notes); returns the draw
        calls made. ``eye``: the view's matrices of ``meshes``, ``slots``: every node's
        material slot (``(M,)``, ``eye.index`` picks the drawn ones'). With a ``batch``
        and the meshes' ``rows`` in it, meshes without a texture are drawn in one call.
        ``texels``: whether one is textured, if known."""
        if texels is None:
            texels = any(node.material.texture is not None for node in meshes)
        fbo = self._gbuffer(texels)
        fbo.use()
        if batch is not None and rows is not None and not texels:
            prog = self._g_batched
            if self._g_projection != proj:     # (both eyes: usually the same)
                prog["u_projection"].write(proj)
                self._g_projection = proj
            return batch.draw(prog, rows, *eye.per_draw(slots))
        model_views, normal_matrices = eye.model_views, eye.normal_matrices
        drawn_slots = slots[eye.index].tolist()
        uniforms: dict[int, tuple[Any, Any, Any]] = {}
        for node, mv, nm, slot in zip(meshes, gl_bytes_each(model_views),
                                      gl_bytes_each(normal_matrices), drawn_slots,
                                      strict=True):
            textured = node.material.texture is not None
            prog = self._g_progs[(texels, textured)]
            if textured:
                self._cache.texture(node.material.texture).use(0)
            u = uniforms.get(id(prog))
            if u is None:
                prog["u_projection"].write(proj)
                u = uniforms[id(prog)] = (prog["u_model_view"], prog["u_normal_matrix"],
                                          prog["u_material"])
            u[0].write(mv)
            u[1].write(nm)
            u[2].value = float(slot)
            self._cache.vao(prog, node.mesh).render(moderngl.TRIANGLES)
        return len(meshes)

    def _write_quads(self, tile: int, listed: NDArray[np.bool_], covers: TileSurfaces,
                     drawn: NDArray[np.bool_]) -> list[tuple[bool, bool, int]]:
        """Write the lighting pass's tile quads (``tile`` px tiles; ``listed``: the tiles
        whose list holds a light), class by class (positional lights or not, specular term
        or not); returns each class and its number of quads."""
        w, h = self.width, self.height
        spec = covers.specular.max(axis=2) > 0
        classes = [(positional, specular, drawn & (listed == positional)
                    & (spec == specular)) for positional in (True, False)
                   for specular in (True, False)]
        quads = []
        edges = np.zeros((drawn.shape[0], drawn.shape[1] + 2), np.int8)  # 0 | tiles | 0
        for *_, where in classes:
            if not where.any():
                quads.append(np.zeros((0, 12)))
                continue
            # One quad per run of such tiles along a row: llvmpipe pays per triangle.
            edges[:, 1:-1] = where
            steps = edges[:, 1:] - edges[:, :-1]
            (r, c0), (_, c1) = np.nonzero(steps == 1), np.nonzero(steps == -1)
            x0, y0 = c0 * tile, r * tile
            x1, y1 = np.minimum(c1 * tile, w), np.minimum(y0 + tile, h)
            quads.append(np.stack([x0, y0, x1, y0, x0, y1, x0, y1, x1, y0, x1, y1], -1))
        every = np.concatenate(quads).astype("f4")
        if len(every):
            self._quads.write(every.tobytes())
        return [(positional, specular, len(q))
                for (positional, specular, _), q in zip(classes, quads, strict=True)]

    def lighting_pass(self, fbo: moderngl.Framebuffer, meshes: list[MeshNode],
                      lit_program: Callable[[bool, bool, bool], moderngl.Program],
                      clamp: bool, tiles: TileLists | None, covers: TileSurfaces,
                      drawn: NDArray[np.bool_], projection: NDArray[np.float64], *,
                      tile: int | None = None, texels: bool | None = None,
                      rays: tuple[float, float, float, float] | None = None) -> int:
        """Light the G-buffer into ``fbo``; returns the draw count.

        ``lit_program(specular, textured, positional)`` is the deferred lit program for
        this frame's lights; ``clamp`` clamps the colour (LDR). Only tiles where something
        may be drawn (``drawn``) are lit, each with the program it needs: without the list
        loop where its list is empty, without the specular term where no specular
        material's screen rectangle reaches (the term is 0 there). ``tiles=None``: the
        lists are on the GPU (``tile`` px tiles), so every tile runs the list loop.
        ``texels`` (whether a mesh is textured) and ``rays`` (:func:`frag_ray_coefficients`),
        if known.
        """
        ctx = self.ctx
        if texels is None:
            texels = any(node.material.texture is not None for node in meshes)
        last = self._last_quads
        if (tiles is not None and last is not None and last[0] is tiles
                and last[1] is covers and last[2] is drawn):
            counts = last[3]                  # the same lists: the quads buffer holds them
        else:
            if tiles is not None:
                tile, listed = tiles.tile, tiles.counts > 0
            else:
                assert tile is not None
                listed = np.ones(drawn.shape, bool)
            counts = self._write_quads(tile, listed, covers, drawn)
            self._last_quads = (tiles, covers, drawn, counts)
        if rays is None:
            rays = frag_ray_coefficients(projection, self.width, self.height)
        for unit, target in enumerate(self._targets[:1 + texels], start=2):
            target.use(unit)
        self.bind_materials()
        fbo.use()
        # Quads at the far plane (window depth 1, the clear value): they pass only where
        # the G-buffer pass drew; no depth writes (the beams test against that depth).
        ctx.enable(moderngl.DEPTH_TEST)
        ctx.depth_func = ">"
        fbo.depth_mask = False
        draws, first = 0, 0
        for positional, specular, quads in counts:
            if quads:
                prog = lit_program(specular, texels, positional)
                last = prog.extra["last"]        # the values its uniforms hold
                if last.get("u_clamp") != clamp:
                    prog["u_clamp"].value = last["u_clamp"] = clamp
                if "u_ray" in prog.extra["names"] and last.get("u_ray") != rays:
                    prog["u_ray"].value = last["u_ray"] = rays  # (away where nothing needs x)
                vao = self._quad_vaos.get(id(prog))
                if vao is None:
                    vao = self._keep(ctx.vertex_array(prog, [(self._quads, "2f", "in_pixel")]))
                    self._quad_vaos[id(prog)] = vao
                vao.render(moderngl.TRIANGLES, vertices=6 * quads, first=first)
                draws += 1
            first += 6 * quads
        ctx.depth_func = "<"
        fbo.depth_mask = True
        return draws
