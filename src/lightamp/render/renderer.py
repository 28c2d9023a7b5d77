"""The real-time renderer: fixed-function lighting per pixel, beams, LDR/HDR, stereo.

Per frame: lights are packed once (world space, :func:`~.lightpack.pack_lights`); per eye
they are moved into that eye's space and uploaded as one uniform block, each screen tile
gets the list of positional lights that can matter there (:mod:`.tiling`, an error
bound ``cull_error``), the meshes are drawn with ``shaders/lit.frag``, then the visible
beams and glows are added, and in HDR mode the float image is tone-mapped. Rows of every
returned image run top to bottom.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..core.lights import SpotLight
from ..core.transforms import gl_bytes, look_rotation
from ..core.viewer import Eye, Viewer
from ..scene.geometry import Mesh, cone
from ..scene.nodes import MeshNode, Scene
from .context import RenderError, build_program, create_headless_context
from .lightpack import LIGHT_BYTES, LightPack, eye_space_block, pack_lights
from .tiling import TileLists, TileSurfaces, bracket_bounds, tile_light_lists, tile_surfaces

Mode = Literal["ldr", "hdr"]
Tonemap = Literal["aces", "reinhard"]
_TONEMAPS = {"aces": 0, "reinhard": 1}
#: Meshes and textures unused for this many renders are released from the GPU caches.
_EVICT_AFTER = 240
#: Default light-culling error, linear colour per channel: half an 8-bit level in LDR;
#: in HDR ``_HDR_CULL_ERROR · min(1, 1 / exposure)``.
LDR_CULL_ERROR = 0.5 / 255.0
_HDR_CULL_ERROR = 1e-4
#: Forward shading: the depth pre-pass runs when the tile lists without it hold at least
#: this many lights per tile on average (measured crossover on llvmpipe: it costs about
#: one flat pass).
PREPASS_FROM_LIGHTS = 4.0
#: Deferred lighting is used when the lists (estimated as for the pre-pass; every
#: positional light without culling) hold at least this many lights per tile. Below
#: that one forward pass beats a G-buffer pass plus a lighting pass (llvmpipe, benchmark
#: park: 1 light 2.8× flat forward vs 3.0× deferred; 8 lights 4.5× vs 3.5×).
DEFERRED_FROM_LIGHTS = 4.0


def _mat3_bytes(m: NDArray[np.float64]) -> bytes:
    return np.ascontiguousarray(np.asarray(m, np.float32).T).tobytes()


def _coarser_depth(depth: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per-tile depth ranges ``(tiles_y, tiles_x, 2)`` for tiles twice as large."""
    ty, tx = -(-depth.shape[0] // 2), -(-depth.shape[1] // 2)
    near = np.full((2 * ty, 2 * tx), np.inf)
    far = np.full((2 * ty, 2 * tx), -np.inf)
    near[:depth.shape[0], :depth.shape[1]] = depth[..., 0]
    far[:depth.shape[0], :depth.shape[1]] = depth[..., 1]
    return np.stack([near.reshape(ty, 2, tx, 2).min(axis=(1, 3)),
                     far.reshape(ty, 2, tx, 2).max(axis=(1, 3))], axis=-1)


def _pixel_rays(projection: NDArray[np.float64], width: int, height: int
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


def _unit_beam_mesh() -> Mesh:
    """Cone side, apex at the origin, opening along −Z to z = −1 with radius 1."""
    side = cone(1.0, 1.0, segments=48, caps=False)
    m = np.eye(4)
    m[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # +Y → +Z, so the base (−Y) goes to −Z
    m[2, 3] = -0.5
    return side.transformed(m)


class Renderer:
    """Draws a :class:`~lightamp.scene.Scene` for a :class:`~lightamp.core.Viewer`.

    Parameters
    ----------
    width, height : per-eye image size in pixels.
    mode : ``"ldr"`` clamps every channel to [0, 1] as fixed-function GL does (the HMD of
        the paper); ``"hdr"`` renders linear float and tone-maps with ``exposure``.
    exposure : multiplies the linear colour before tone mapping (HDR only).
    tonemap : ``"aces"`` (Hill's ACES fit) or ``"reinhard"`` (``x / (1 + x)``).
    beams : draw the visible beams of spots that have a ``Beam``.
    glow : draw a glow sprite at each beam lamp.
    samples : MSAA samples (0 = off).
    ctx : an existing moderngl context (a window's); ``None`` creates a headless EGL one,
        owned (and released) by the renderer.
    beam_strength : beam brightness per unit of ``effective / base`` (linear units).
    glow_size : half-width of the glow sprite, metres.
    glow_strength : glow brightness per unit of ``effective / base``.
    light_culling : evaluate positional lights only in the screen tiles where they can
        matter (``False``: every light at every pixel, the reference path).
    cull_error : the most that the lights left out of a tile may add up to, linear colour
        per channel, ≥ 0. Default: half an 8-bit level (0.5/255) in LDR, so the image
        moves by at most one level; ``1e-4 · min(1, 1/exposure)`` in HDR. ``0`` leaves
        out only lights that contribute exactly nothing (spots off their cone).
    tile_size : tile edge in pixels for the light lists (≥ 4).
    depth_prepass : allow per-tile depth ranges for the lists (with culling, without
        MSAA, perspective only): read the depth back and bound each tile's depth range
        (tighter lists). Deferred: the G-buffer's depth, every frame. Forward: a depth
        pre-pass, when the lists average ≥ ``PREPASS_FROM_LIGHTS`` lights per tile; the
        lit pass then shades each pixel once (depth test ``<=``, no depth writes).
    deferred : without MSAA, with a perspective projection and when the lists average
        ≥ ``DEFERRED_FROM_LIGHTS`` lights per tile, draw the meshes once into a G-buffer
        (linear eye depth, octahedral normal, material slot of the nearest surface, its
        texture colour where one is textured; the position is rebuilt along the pixel's
        ray) and light every
        pixel once in a full-screen pass, with the same shader code and the same result
        as drawing them lit; the pre-pass's depth ranges then come from the G-buffer's
        depth at no extra pass. ``False``: forward shading (each mesh drawn lit).

    Notes
    -----
    :meth:`render` returns ``(H, W, 3)``: ``uint8`` in LDR mode (the clamped colour × 255,
    rounded); in HDR mode ``float32`` display values in [0, 1], i.e.
    ``clamp(T(exposure · c), 0, 1)`` with ``T`` the tone-mapping operator applied to the
    linear colour ``c``. Neither mode applies an sRGB transfer curve: values are what
    fixed-function GL would write to the framebuffer. :meth:`render_linear` gives ``c``.
    """

    def __init__(self, width: int, height: int, *, mode: Mode = "ldr", exposure: float = 1.0,
                 tonemap: Tonemap = "aces", beams: bool = True, glow: bool = True,
                 samples: int = 0, ctx: moderngl.Context | None = None,
                 beam_strength: float = 0.3, glow_size: float = 0.4,
                 glow_strength: float = 1.0, light_culling: bool = True,
                 cull_error: float | None = None, tile_size: int = 16,
                 depth_prepass: bool = True, deferred: bool = True) -> None:
        if int(width) != width or int(height) != height or width < 1 or height < 1:
            raise ValueError(f"Renderer: width and height must be integers ≥ 1, got "
                             f"{width}×{height}")
        if mode not in ("ldr", "hdr"):
            raise ValueError(f"Renderer: mode must be 'ldr' or 'hdr', got {mode!r}")
        if tonemap not in _TONEMAPS:
            raise ValueError(f"Renderer: tonemap must be 'aces' or 'reinhard', got {tonemap!r}")
        for name, value in (("exposure", exposure), ("beam_strength", beam_strength),
                            ("glow_size", glow_size), ("glow_strength", glow_strength)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Renderer: {name} must be finite and ≥ 0, got {value!r}")
        if int(samples) != samples or samples < 0:
            raise ValueError(f"Renderer: samples must be an integer ≥ 0, got {samples!r}")
        if cull_error is not None and not (math.isfinite(cull_error) and cull_error >= 0):
            raise ValueError(f"Renderer: cull_error must be finite and ≥ 0, got {cull_error!r}")
        if int(tile_size) != tile_size or tile_size < 4:
            raise ValueError(f"Renderer: tile_size must be an integer ≥ 4, got {tile_size!r}")
        self.width, self.height = int(width), int(height)
        self.mode: Mode = mode
        self.exposure = float(exposure)
        self.tonemap: Tonemap = tonemap
        self.beams, self.glow = bool(beams), bool(glow)
        self.beam_strength, self.glow_size = float(beam_strength), float(glow_size)
        self.glow_strength = float(glow_strength)
        self.samples = int(samples)
        self.light_culling = bool(light_culling)
        self._cull_error = None if cull_error is None else float(cull_error)
        self.tile_size = int(tile_size)
        self.depth_prepass = bool(depth_prepass)
        self.deferred = bool(deferred)
        self._owns_ctx = ctx is None
        self.ctx = create_headless_context() if ctx is None else ctx
        self._closed = False
        self._objects: list[Any] = []      # framebuffers, fixed programs and buffers
        self._meshes: dict[int, dict[str, Any]] = {}
        self._textures: dict[int, tuple[Any, moderngl.Texture, int]] = {}
        self._lit: dict[int, moderngl.Program] = {}
        self._lit_vaos: dict[tuple[int, int], moderngl.VertexArray] = {}
        self._gbuffers: dict[bool, moderngl.Framebuffer] = {}
        self._g_targets: list[moderngl.Texture] = []
        self._renders = 0
        #: Counters: ``shader_builds`` (lit programs compiled), ``draws`` (last image),
        #: ``tile_lights`` (mean positional lights per tile list, last image), ``prepass``
        #: (whether the last lit image used per-tile depth ranges: a pre-pass or the
        #: G-buffer), ``deferred`` (whether it used deferred lighting).
        self.stats: dict[str, Any] = {"shader_builds": 0, "draws": 0, "tile_lights": 0.0,
                                      "prepass": False, "deferred": False}
        #: The tile lists of the last lit image (``None`` before one, or for no lights).
        self.last_tiles: TileLists | None = None
        try:
            self._setup()
        except Exception:
            self.close()
            raise

    # --- setup ------------------------------------------------------------------------
    def _keep(self, obj: Any) -> Any:
        self._objects.append(obj)
        return obj

    def _setup(self) -> None:
        ctx = self.ctx
        if ctx.version_code < 330:
            raise RenderError(f"OpenGL 3.3 is needed, this context has {ctx.version_code}")
        self.max_lights = min(1024, int(ctx.info["GL_MAX_UNIFORM_BLOCK_SIZE"]) // LIGHT_BYTES)
        size = (self.width, self.height)
        dtype = "f1" if self.mode == "ldr" else "f4"
        self._color = self._keep(ctx.texture(size, 4, dtype=dtype))
        self._depth = self._keep(ctx.depth_renderbuffer(size))
        self._fbo = self._keep(ctx.framebuffer([self._color], self._depth))
        self._draw_fbo = self._fbo
        if self.samples:
            c = self._keep(ctx.renderbuffer(size, 4, samples=self.samples, dtype=dtype))
            d = self._keep(ctx.depth_renderbuffer(size, samples=self.samples))
            self._draw_fbo = self._keep(ctx.framebuffer([c], d))
        if self.mode == "hdr":
            self._display = self._keep(ctx.texture(size, 4, dtype="f4"))
            self._display_fbo = self._keep(ctx.framebuffer([self._display]))
            self._tonemap_prog = self._keep(build_program(ctx, "screen.vert", "tonemap.frag"))
            self._screen_vao = self._keep(ctx.vertex_array(self._tonemap_prog, []))
        self._flat_prog = self._keep(build_program(ctx, "lit.vert", "flat.frag"))
        self._depth_prog = self._keep(build_program(ctx, "lit.vert", "depth.frag"))
        self._flat_vaos: dict[int, moderngl.VertexArray] = {}
        self._beam_prog = self._keep(build_program(ctx, "beam.vert", "beam.frag"))
        beam = _unit_beam_mesh()
        self._beam_vbo = self._keep(ctx.buffer(np.hstack([beam.positions, beam.normals])
                                               .astype("f4").tobytes()))
        self._beam_ibo = self._keep(ctx.buffer(beam.indices.astype("u4").tobytes()))
        self._beam_vao = self._keep(ctx.vertex_array(
            self._beam_prog, [(self._beam_vbo, "3f 3f", "in_position", "in_normal")],
            self._beam_ibo, skip_errors=True))
        self._glow_prog = self._keep(build_program(ctx, "glow.vert", "glow.frag"))
        quad = np.array([-1, -1, 1, -1, -1, 1, 1, 1], "f4")
        self._glow_vbo = self._keep(ctx.buffer(quad.tobytes()))
        self._glow_vao = self._keep(ctx.vertex_array(
            self._glow_prog, [(self._glow_vbo, "2f", "in_corner")]))
        self._ubo: moderngl.Buffer | None = None
        self._ubo_capacity = 0
        # The Tiles block (lit.frag): its full declared size, allocated once.
        block = min(65536, int(ctx.info["GL_MAX_UNIFORM_BLOCK_SIZE"])) // 16 * 16
        self._list_words = block // 4
        self._lists = self._keep(ctx.buffer(reserve=block, dynamic=True))
        # Deferred lighting: the Materials block (4 vec4 per slot) and a full-screen pass.
        self.max_materials = min(1024, int(ctx.info["GL_MAX_UNIFORM_BLOCK_SIZE"]) // 64)
        self._materials = self._keep(ctx.buffer(reserve=self.max_materials * 64,
                                                dynamic=True))
        self._g_progs = {(texels, tex): self._keep(build_program(
            ctx, "gbuffer.vert", "gbuffer.frag", {"TEXELS": int(texels), "TEXTURED": int(tex)}))
            for texels in (False, True) for tex in (False, True) if texels or not tex}
        for prog in self._g_progs.values():
            if "u_texture" in prog:
                prog["u_texture"].value = 0
        # The deferred lighting pass's tile quads (6 corners of 2 floats per tile).
        n_tiles = -(-self.width // self.tile_size) * -(-self.height // self.tile_size)
        self._quads = self._keep(ctx.buffer(reserve=n_tiles * 48, dynamic=True))

    # --- resources --------------------------------------------------------------------
    @property
    def cull_error(self) -> float:
        """The light-culling error budget in use (linear colour per channel)."""
        if self._cull_error is not None:
            return self._cull_error
        if self.mode == "ldr":
            return LDR_CULL_ERROR
        return _HDR_CULL_ERROR * min(1.0, 1.0 / self.exposure) if self.exposure > 0 \
            else _HDR_CULL_ERROR

    def _capacity(self, n_lights: int) -> int:
        """Block slots for ``n_lights``: the next power of two ≥ 8."""
        if n_lights > self.max_lights:
            raise ValueError(f"scene has {n_lights} enabled lights; this OpenGL holds at most "
                             f"{self.max_lights} in one pass")
        return min(self.max_lights, max(8, 1 << max(0, n_lights - 1).bit_length()))

    def _lit_program(self, capacity: int, n_dir: int, tile: int, light_ambient: bool,
                     specular: bool, textured: bool, deferred: bool = False,
                     positional: bool = True) -> moderngl.Program:
        """The lit program for these defines (compiled once, then cached)."""
        key = (capacity, n_dir, tile, light_ambient, specular, textured, deferred, positional)
        prog = self._lit.get(key)
        if prog is None:
            defines = {
                "MAX_LIGHTS": capacity, "NUM_DIRECTIONAL": n_dir, "TILE_SIZE": tile,
                "TILES_X": -(-self.width // tile), "LIST_VEC4S": self._list_words // 4,
                "LIGHT_AMBIENT": int(light_ambient), "SPECULAR": int(specular),
                "TEXTURED": int(textured), "DEFERRED": int(deferred),
                "MAX_MATERIALS": self.max_materials, "POSITIONAL": int(positional)}
            prog = build_program(self.ctx, "tiles.vert" if deferred else "lit.vert",
                                 "lit.frag", defines)
            for name, attr, value in (("Lights", "binding", 0), ("Tiles", "binding", 1),
                                      ("Materials", "binding", 2), ("u_texture", "value", 0),
                                      ("u_g_surface", "value", 2), ("u_g_texel", "value", 3),
                                      ("u_viewport", "value", (self.width, self.height))):
                if name in prog:  # unused ones are compiled away
                    setattr(prog[name], attr, value)
            # Uniforms the compiler kept, and the values last written (to skip repeats).
            prog.extra = {"names": set(prog), "last": {}}
            self._lit[key] = prog
            self.stats["shader_builds"] += 1
        return prog

    def _light_buffers(self, capacity: int) -> None:
        """(Re)allocate the Lights block for ``capacity``."""
        if self._ubo_capacity == capacity and self._ubo is not None:
            return
        if self._ubo is not None:
            self._ubo.release()
        self._ubo = self.ctx.buffer(reserve=capacity * LIGHT_BYTES, dynamic=True)
        self._ubo_capacity = capacity

    def _depth_pass(self, meshes: list[MeshNode], view: NDArray[np.float64],
                    projection: NDArray[np.float64], tile: int) -> NDArray[np.float64]:
        """Draw only depth; return ``(tiles_y, tiles_x, 2)`` the nearest and farthest
        eye-space depth (−z, metres) drawn in each tile (near > far: nothing drawn)."""
        fbo, prog = self._draw_fbo, self._depth_prog
        fbo.color_mask = (False, False, False, False)
        prog["u_projection"].write(gl_bytes(projection))
        for node in meshes:
            prog["u_model_view"].write(gl_bytes(view @ node.world_matrix))
            self._vao(prog, self._gpu_mesh(node.mesh), self._lit_vaos,
                      (id(node.mesh), id(prog))).render(moderngl.TRIANGLES)
        fbo.color_mask = (True, True, True, True)
        return self._tile_depths(fbo, projection, tile)

    def _tile_depths(self, fbo: moderngl.Framebuffer, projection: NDArray[np.float64],
                     tile: int) -> NDArray[np.float64]:
        """Read ``fbo``'s depth back; per tile the nearest and farthest eye-space depth."""
        w, h = self.width, self.height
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

    def _prepass_applies(self, pack: LightPack, projection: NDArray[np.float64]) -> bool:
        perspective = np.allclose(projection[3], (0.0, 0.0, -1.0, 0.0))
        return (self.depth_prepass and self.light_culling and self.samples == 0
                and perspective and bool(pack.positional.any()))

    def _surfaces(self, meshes: list[MeshNode], worlds: NDArray[np.float64]
                  ) -> list[tuple[Any, Any, Any]]:
        """Per mesh node: world corners of its bounding box, material, flat world normal
        (``worlds``: the nodes' world matrices, stacked)."""
        out = []
        entries = [self._gpu_mesh(node.mesh) for node in meshes]
        boxes = (np.stack([e["corners"] for e in entries]) @ worlds[:, :3, :3].transpose(0, 2, 1)
                 + worlds[:, None, :3, 3]) if meshes else []
        for node, entry, corners, m in zip(meshes, entries, boxes, worlds, strict=True):
            normal = entry["flat_normal"]
            if normal is not None:
                normal = np.linalg.inv(m[:3, :3]).T @ normal
                length = float(np.linalg.norm(normal))
                normal = normal / length if length > 0 else None
            out.append((corners, node.material, normal))
        return out

    def _light_lists(self, pack: LightPack, view: NDArray[np.float64],
                     projection: NDArray[np.float64], tile: int,
                     surfaces: list[tuple[Any, Any, Any]], depth: NDArray[np.float64] | None,
                     covers: TileSurfaces | None) -> TileLists:
        bracket = bracket_bounds(pack, [mat for _, mat, _ in surfaces])
        return tile_light_lists(pack, view, projection, self.width, self.height, tile=tile,
                                error=self.cull_error, bracket=bracket,
                                cull=self.light_culling, depth=depth, surfaces=covers)

    def _upload_lights(self, pack: LightPack, view: NDArray[np.float64], capacity: int,
                       tiles: TileLists, words: NDArray[np.uint32]) -> None:
        """Write this eye's Lights block and tile lists (``words``), bind both."""
        assert self._ubo is not None
        self._ubo.write(eye_space_block(pack, view, capacity))
        self._ubo.bind_to_uniform_block(0)
        self._lists.write(words.tobytes())
        self._lists.bind_to_uniform_block(1)
        self.last_tiles = tiles
        self.stats["tile_lights"] = float(tiles.counts.mean()) if tiles.counts.size else 0.0

    def _gpu_mesh(self, mesh: Mesh) -> dict[str, Any]:
        entry = self._meshes.get(id(mesh))
        if entry is None or entry["mesh"] is not mesh:
            uvs = mesh.uvs if mesh.uvs is not None else np.zeros((mesh.vertex_count, 2))
            data = np.hstack([mesh.positions, mesh.normals, uvs]).astype("f4")
            lo, hi = mesh.bounds()
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                for z in (lo[2], hi[2])])
            normals = np.asarray(mesh.normals, np.float64)
            flat = (len(normals) > 0 and float(np.ptp(normals, axis=0).max()) <= 1e-7
                    and float(np.linalg.norm(normals[0])) > 0)
            entry = {"mesh": mesh, "vbo": self.ctx.buffer(data.tobytes()),
                     "ibo": self.ctx.buffer(mesh.indices.astype("u4").tobytes()),
                     "count": mesh.triangle_count * 3, "corners": corners,
                     "flat_normal": normals[0] / np.linalg.norm(normals[0]) if flat else None}
            self._meshes[id(mesh)] = entry
        entry["used"] = self._renders
        return entry

    def _vao(self, prog: moderngl.Program, entry: dict[str, Any],
             cache: dict[Any, moderngl.VertexArray], key: Any) -> moderngl.VertexArray:
        vao = cache.get(key)
        if vao is None:
            vao = self.ctx.vertex_array(
                prog, [(entry["vbo"], "3f 3f 2f", "in_position", "in_normal", "in_uv")],
                entry["ibo"], skip_errors=True)
            cache[key] = vao
            entry.setdefault("vaos", []).append((cache, key))
        return vao

    def _texture(self, image: NDArray[np.uint8]) -> moderngl.Texture:
        hit = self._textures.get(id(image))
        if hit is not None and hit[0] is image:
            self._textures[id(image)] = (image, hit[1], self._renders)
            return hit[1]
        if hit is not None:
            hit[1].release()
        h, w, c = image.shape
        # Row 0 is the top of the image; GL's first row is v = 0 (the bottom).
        tex = self.ctx.texture((w, h), c, np.ascontiguousarray(image[::-1]).tobytes())
        tex.build_mipmaps()
        tex.filter = (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.LINEAR)
        tex.repeat_x = tex.repeat_y = True
        self._textures[id(image)] = (image, tex, self._renders)
        return tex

    def _evict(self) -> None:
        old = [k for k, e in self._meshes.items() if self._renders - e["used"] > _EVICT_AFTER]
        for k in old:
            self._release_mesh(self._meshes.pop(k))
        for k, (_, tex, used) in list(self._textures.items()):
            if self._renders - used > _EVICT_AFTER:
                tex.release()
                del self._textures[k]

    @staticmethod
    def _release_mesh(entry: dict[str, Any]) -> None:
        for cache, key in entry.get("vaos", []):
            vao = cache.pop(key, None)
            if vao is not None:
                vao.release()
        entry["vbo"].release()
        entry["ibo"].release()

    # --- drawing ----------------------------------------------------------------------
    def pack(self, scene: Scene) -> LightPack:
        """Pack the scene's lights for this frame (share it across eyes)."""
        return pack_lights(scene)

    def _check_open(self) -> None:
        if self._closed:
            raise RenderError("this Renderer is closed")

    def _draw(self, scene: Scene, viewer: Viewer, eye: Eye, pack: LightPack,
              flat: tuple[float, float, float] | None = None) -> None:
        self._check_open()
        if not isinstance(scene, Scene):
            raise ValueError(f"render: scene must be a Scene, got {type(scene).__name__}")
        ctx = self.ctx
        self._renders += 1
        fbo = self._draw_fbo
        fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        fbo.depth_mask = True
        bg = tuple(float(x) for x in scene.background)
        fbo.clear(*bg, 1.0, depth=1.0)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        view = viewer.view_matrix(eye)
        projection = viewer.projection_matrix(eye)
        proj = gl_bytes(projection)
        meshes = [n for n in scene.mesh_nodes()
                  if n.world_visible and n.mesh.triangle_count > 0]
        worlds = np.stack([n.world_matrix for n in meshes]) if meshes else np.zeros((0, 4, 4))
        model_views = view @ worlds
        if flat is not None:
            prog = self._flat_prog
            prog["u_color"].value = flat
            prog["u_projection"].write(proj)
            for node, mv in zip(meshes, model_views, strict=True):
                prog["u_model_view"].write(gl_bytes(mv))
                self._vao(prog, self._gpu_mesh(node.mesh), self._flat_vaos,
                          id(node.mesh)).render(moderngl.TRIANGLES)
            draws = len(meshes)
        else:
            draws = self._draw_lit(scene, pack, meshes, worlds, model_views, view, projection)
            if (self.beams or self.glow) and pack.beams:
                draws += self._draw_beams(pack, view, proj)
        self.stats["draws"] = draws
        if self._renders % 64 == 0:
            self._evict()

    def _draw_lit(self, scene: Scene, pack: LightPack, meshes: list[MeshNode],
                  worlds: NDArray[np.float64], model_views: NDArray[np.float64],
                  view: NDArray[np.float64], projection: NDArray[np.float64]) -> int:
        """Lights, lists and the lit meshes (deferred or forward); returns the draw count."""
        capacity = self._capacity(len(pack))
        self._light_buffers(capacity)
        ambient = np.asarray(scene.global_ambient, np.float64)
        proj = gl_bytes(projection)
        normal_matrices = np.linalg.inv(model_views[:, :3, :3]).transpose(0, 2, 1)
        surfaces = self._surfaces(meshes, worlds)
        tile = self.tile_size
        n_positional = int(pack.positional.sum())
        coarse: list[float] = []

        def busy(threshold: float) -> bool:
            """Whether the lists hold ≥ ``threshold`` lights per tile: estimated with lists
            4× coarser and without the nodes' rectangles (cheap, never shorter)."""
            if n_positional < threshold or not self.light_culling:
                return n_positional >= threshold
            if not coarse:
                coarse.append(float(self._light_lists(pack, view, projection, 4 * tile,
                                                      surfaces, None, None).counts.mean()))
            return coarse[0] >= threshold

        deferred = (self.deferred and self.samples == 0 and bool(meshes)
                    and _pixel_rays(projection, self.width, self.height) is not None
                    and busy(DEFERRED_FROM_LIGHTS))
        slots = self._material_slots(meshes, ambient) if deferred else None
        # Depth ranges: free with the G-buffer; in forward shading they cost a depth
        # pre-pass, which pays when the lists are long.
        prepass = self._prepass_applies(pack, projection) and (
            slots is not None or busy(PREPASS_FROM_LIGHTS))
        if slots is not None:
            gbuffer = self._gbuffer_pass(meshes, slots, model_views, normal_matrices, proj)
            depth = self._tile_depths(gbuffer, projection, tile) if prepass else None
        else:
            depth = self._depth_pass(meshes, view, projection, tile) if prepass else None
        while True:  # tiles twice as large until the lists fit the Tiles block
            covers = tile_surfaces(surfaces, view, projection, self.width, self.height, tile)
            tiles = self._light_lists(pack, view, projection, tile, surfaces, depth, covers)
            words = tiles.block_words()
            if len(words) <= self._list_words:
                break
            tile *= 2
            depth = None if depth is None else _coarser_depth(depth)
        self._upload_lights(pack, view, capacity, tiles, words)
        self.stats["prepass"] = bool(prepass)
        self.stats["deferred"] = slots is not None
        light = (capacity, pack.num_directional, tile,
                 bool(pack.ambient[pack.positional].any()))
        if slots is not None:
            drawn = covers.covered if depth is None else depth[..., 0] <= depth[..., 1]
            return len(meshes) + self._lighting_pass(meshes, light, tiles, covers, drawn,
                                                     projection)
        ctx, fbo = self.ctx, self._draw_fbo
        if prepass:  # the depth is there: shade each pixel once
            ctx.depth_func = "<="
            fbo.depth_mask = False
        ready: set[int] = set()
        for j, node in enumerate(meshes):
            m = node.material
            prog = self._lit_program(*light, any(m.specular), m.texture is not None)
            if id(prog) not in ready:
                prog["u_projection"].write(proj)
                prog["u_clamp"].value = self.mode == "ldr"
                ready.add(id(prog))
            if "u_normal_matrix" in prog.extra["names"]:
                prog["u_normal_matrix"].write(_mat3_bytes(normal_matrices[j]))
            self._set_material(prog, node, ambient)
            prog["u_model_view"].write(gl_bytes(model_views[j]))
            self._vao(prog, self._gpu_mesh(node.mesh), self._lit_vaos,
                      (id(node.mesh), id(prog))).render(moderngl.TRIANGLES)
        if prepass:
            ctx.depth_func = "<"
            fbo.depth_mask = True
        return len(meshes)

    def _material_slots(self, meshes: list[MeshNode], scene_ambient: NDArray[np.float64]
                        ) -> list[int] | None:
        """Write the Materials block for ``meshes``; each mesh's slot (``None``: more
        materials than the block holds, so no deferred lighting)."""
        index: dict[int, int] = {}
        rows: list[list[float]] = []
        slots = []
        for node in meshes:
            m = node.material
            k = index.get(id(m))
            if k is None:
                k = index[id(m)] = len(rows)
                base = np.asarray(m.emission) + np.asarray(m.ambient) * scene_ambient
                rows.append([*base, 0.0, *m.ambient, 0.0, *m.diffuse, 0.0, *m.specular,
                             m.shininess])
            slots.append(k)
        if len(rows) > self.max_materials:
            return None
        self._materials.write(np.asarray(rows, np.float32).tobytes())
        return slots

    def _gbuffer(self, texels: bool) -> moderngl.Framebuffer:
        """The G-buffer on the shared depth: one RGBA32F target (eye depth, octahedral
        normal, material slot), + the texture colour where a textured material is drawn."""
        fbo = self._gbuffers.get(texels)
        if fbo is None:
            size = (self.width, self.height)
            while len(self._g_targets) < 1 + texels:
                self._g_targets.append(self._keep(self.ctx.texture(size, 4, dtype="f4")))
            fbo = self._keep(self.ctx.framebuffer(self._g_targets[:1 + texels], self._depth))
            self._gbuffers[texels] = fbo
        return fbo

    def _gbuffer_pass(self, meshes: list[MeshNode], slots: list[int],
                      model_views: NDArray[np.float64], normal_matrices: NDArray[np.float64],
                      proj: bytes) -> moderngl.Framebuffer:
        """Draw the meshes into the G-buffer (and the depth); returns its framebuffer."""
        texels = any(node.material.texture is not None for node in meshes)
        fbo = self._gbuffer(texels)
        fbo.use()
        fbo.clear(0.0, 0.0, 0.0, -1.0, depth=1.0)  # slot −1: nothing drawn
        for j, node in enumerate(meshes):
            textured = node.material.texture is not None
            prog = self._g_progs[(texels, textured)]
            if textured:
                self._texture(node.material.texture).use(0)
            prog["u_projection"].write(proj)
            prog["u_model_view"].write(gl_bytes(model_views[j]))
            prog["u_normal_matrix"].write(_mat3_bytes(normal_matrices[j]))
            prog["u_material"].value = float(slots[j])
            self._vao(prog, self._gpu_mesh(node.mesh), self._lit_vaos,
                      (id(node.mesh), id(prog))).render(moderngl.TRIANGLES)
        return fbo

    def _lighting_pass(self, meshes: list[MeshNode], light: tuple[int, int, int, bool],
                       tiles: TileLists, covers: TileSurfaces, drawn: NDArray[np.bool_],
                       projection: NDArray[np.float64]) -> int:
        """Light the G-buffer into the colour target (deferred); returns the draw count.

        Only tiles where something may be drawn are lit, each with the program it needs:
        without the list loop where its list is empty, without the specular term where
        no specular material's screen rectangle reaches (the term is 0 there).
        """
        ctx = self.ctx
        texels = any(node.material.texture is not None for node in meshes)
        tile, w, h = tiles.tile, self.width, self.height
        spec = covers.specular.max(axis=2) > 0
        classes = [(positional, specular, drawn & ((tiles.counts > 0) == positional)
                    & (spec == specular)) for positional in (True, False)
                   for specular in (True, False)]
        quads = []
        for *_, where in classes:
            # One quad per run of such tiles along a row: llvmpipe pays per triangle.
            steps = np.diff(np.pad(where, ((0, 0), (1, 1))).astype(np.int8), axis=1)
            (r, c0), (_, c1) = np.nonzero(steps == 1), np.nonzero(steps == -1)
            x0, y0 = c0 * tile, r * tile
            x1, y1 = np.minimum(c1 * tile, w), np.minimum(y0 + tile, h)
            quads.append(np.stack([x0, y0, x1, y0, x0, y1, x0, y1, x1, y0, x1, y1], -1))
        every = np.concatenate(quads).astype("f4")
        if len(every):
            self._quads.write(every.tobytes())
        rays = _pixel_rays(projection, w, h)
        for unit, target in enumerate(self._g_targets[:1 + texels], start=2):
            target.use(unit)
        self._materials.bind_to_uniform_block(2)
        self._draw_fbo.use()
        ctx.disable(moderngl.DEPTH_TEST)
        draws, first = 0, 0
        for (positional, specular, _), corners in zip(classes, quads, strict=True):
            if len(corners):
                prog = self._lit_program(*light, specular, texels, True, positional)
                prog["u_clamp"].value = self.mode == "ldr"
                if "u_ray" in prog.extra["names"]:  # compiled away where nothing needs x
                    prog["u_ray"].value = rays
                vao = self._lit_vaos.get(("tiles", id(prog)))
                if vao is None:
                    vao = ctx.vertex_array(prog, [(self._quads, "2f", "in_pixel")])
                    self._lit_vaos[("tiles", id(prog))] = vao
                vao.render(moderngl.TRIANGLES, vertices=6 * len(corners), first=first)
                draws += 1
            first += 6 * len(corners)
        ctx.enable(moderngl.DEPTH_TEST)
        return draws

    def _set_material(self, prog: moderngl.Program, node: MeshNode,
                      scene_ambient: NDArray[np.float64]) -> None:
        m = node.material
        base = np.asarray(m.emission) + np.asarray(m.ambient) * scene_ambient
        names, last = prog.extra["names"], prog.extra["last"]
        for name, value in (("u_base_color", tuple(float(x) for x in base)),
                            ("u_mat_ambient", m.ambient), ("u_mat_diffuse", m.diffuse),
                            ("u_mat_specular", m.specular), ("u_mat_shininess", m.shininess)):
            if name in names and last.get(name) != value:  # unused ones are compiled away
                prog[name].value = value
                last[name] = value
        if m.texture is not None:
            self._texture(m.texture).use(0)

    def _draw_beams(self, pack: LightPack, view: NDArray[np.float64], proj: bytes) -> int:
        ctx = self.ctx
        ctx.enable(moderngl.BLEND)
        ctx.blend_func = moderngl.ONE, moderngl.ONE
        ctx.blend_equation = moderngl.FUNC_ADD
        self._draw_fbo.depth_mask = False
        draws = 0
        for node, ratio in pack.beams:
            if ratio <= 0:
                continue
            light = node.light
            assert isinstance(light, SpotLight) and light.beam is not None
            color = np.asarray(light.color, np.float64)
            if self.beams:
                length = light.beam.length
                radius = light.beam.radius
                if radius is None:
                    radius = length * math.tan(math.radians(min(light.cutoff, 89.0)))
                model = np.eye(4)
                model[:3, :3] = look_rotation(light.direction) * np.array([radius, radius,
                                                                           length])
                model[:3, 3] = light.position
                mv = view @ model
                p = self._beam_prog
                p["u_model_view"].write(gl_bytes(mv))
                p["u_projection"].write(proj)
                p["u_normal_matrix"].write(_mat3_bytes(np.linalg.inv(mv[:3, :3]).T))
                p["u_color"].value = tuple(color * self.beam_strength)
                p["u_ratio"].value = float(ratio)
                self._beam_vao.render(moderngl.TRIANGLES)
                draws += 1
            if self.glow and self.glow_size > 0:
                center = view[:3, :3] @ np.asarray(light.position) + view[:3, 3]
                if center[2] < -1e-6:  # in front of the eye
                    g = self._glow_prog
                    g["u_center"].value = tuple(center)
                    g["u_size"].value = self.glow_size
                    g["u_projection"].write(proj)
                    g["u_color"].value = tuple(color * self.glow_strength)
                    g["u_ratio"].value = float(ratio)
                    self._glow_vao.render(moderngl.TRIANGLE_STRIP)
                    draws += 1
        self._draw_fbo.depth_mask = True
        ctx.disable(moderngl.BLEND)
        return draws

    def _resolve(self) -> None:
        if self._draw_fbo is not self._fbo:
            self.ctx.copy_framebuffer(self._fbo, self._draw_fbo)

    def _read(self, fbo: moderngl.Framebuffer, dtype: str) -> NDArray[Any]:
        data = fbo.read(viewport=(0, 0, self.width, self.height), components=3, dtype=dtype,
                        alignment=1)
        img = np.frombuffer(data, np.uint8 if dtype == "f1" else np.float32)
        return np.ascontiguousarray(img.reshape(self.height, self.width, 3)[::-1])

    def render(self, scene: Scene, viewer: Viewer, eye: Eye = "center", *,
               lights: LightPack | None = None, read: bool = True) -> NDArray[Any]:
        """One eye's image ``(H, W, 3)``: uint8 (LDR) or float32 in [0, 1] (HDR).

        ``lights`` is this frame's :meth:`pack` (packed here if ``None``). Call after
        ``Scene.update`` and the amplifier (i.e. in ``FrameLoop``'s ``on_frame``).
        ``read=False`` draws and waits for the GPU but reads nothing back (returns an
        empty array): for a window or a benchmark.
        """
        pack = self.pack(scene) if lights is None else lights
        self._draw(scene, viewer, eye, pack)
        self._resolve()
        if self.mode == "hdr":
            self._tonemap_pass()
        if not read:
            self.ctx.finish()
            return np.empty((0, 0, 3), np.uint8 if self.mode == "ldr" else np.float32)
        if self.mode == "ldr":
            return self._read(self._fbo, "f1")
        return self._read(self._display_fbo, "f4")

    @property
    def framebuffer(self) -> moderngl.Framebuffer:
        """The framebuffer holding the last displayed image (to blit into a window)."""
        return self._fbo if self.mode == "ldr" else self._display_fbo

    def render_linear(self, scene: Scene, viewer: Viewer, eye: Eye = "center", *,
                      lights: LightPack | None = None) -> NDArray[np.float32]:
        """The colour before display mapping, float32 ``(H, W, 3)``: unclamped linear in
        HDR mode; in LDR mode the clamped colour (what the framebuffer holds) / 255."""
        pack = self.pack(scene) if lights is None else lights
        self._draw(scene, viewer, eye, pack)
        self._resolve()
        if self.mode == "ldr":
            return self._read(self._fbo, "f1").astype(np.float32) / 255.0
        return self._read(self._fbo, "f4")

    def render_stereo(self, scene: Scene, viewer: Viewer, *,
                      layout: Literal["side-by-side", "separate"] = "side-by-side",
                      read: bool = True
                      ) -> NDArray[Any] | tuple[NDArray[Any], NDArray[Any]]:
        """Both eyes from one light packing: ``(H, 2W, 3)`` left | right for
        ``"side-by-side"``, or the tuple ``(left, right)`` for ``"separate"``."""
        if layout not in ("side-by-side", "separate"):
            raise ValueError(f"render_stereo: layout must be 'side-by-side' or 'separate', "
                             f"got {layout!r}")
        pack = self.pack(scene)
        left = self.render(scene, viewer, "left", lights=pack, read=read)
        right = self.render(scene, viewer, "right", lights=pack, read=read)
        if layout == "separate":
            return left, right
        return np.concatenate([left, right], axis=1)

    def render_flat(self, scene: Scene, viewer: Viewer, eye: Eye = "center", *,
                    color: tuple[float, float, float] = (1.0, 1.0, 1.0),
                    read: bool = True) -> NDArray[Any] | None:
        """The same geometry in one flat colour, no lighting: the rasteriser's floor."""
        self._draw(scene, viewer, eye, LightPack(*([np.zeros(0)] * 8), beams=[]),
                   flat=tuple(float(c) for c in color))
        self._resolve()
        if not read:
            self.ctx.finish()
            return None
        return self._read(self._fbo, "f1" if self.mode == "ldr" else "f4")

    def _tonemap_pass(self) -> None:
        ctx = self.ctx
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND)
        self._display_fbo.use()
        self._color.use(0)
        p = self._tonemap_prog
        p["u_hdr"].value = 0
        p["u_exposure"].value = self.exposure
        p["u_operator"].value = _TONEMAPS[self.tonemap]
        self._screen_vao.render(moderngl.TRIANGLES, vertices=3)

    # --- lifetime ---------------------------------------------------------------------
    def gl_objects(self) -> list[tuple[str, int]]:
        """``(type name, GL name)`` of every live GL object this renderer owns (for leak
        checks; the context itself is not listed)."""
        objs: list[Any] = list(self._objects)
        for e in self._meshes.values():
            objs += [e["vbo"], e["ibo"]]
        objs += list(self._lit_vaos.values()) + list(getattr(self, "_flat_vaos", {}).values())
        objs += [tex for _, tex, _ in self._textures.values()] + list(self._lit.values())
        if getattr(self, "_ubo", None) is not None:
            objs.append(self._ubo)
        return [(type(o).__name__, int(o.glo)) for o in objs]

    def close(self) -> None:
        """Release every GL object this renderer made (and its context if it owns it)."""
        if self._closed:
            return
        self._closed = True
        for entry in self._meshes.values():
            self._release_mesh(entry)
        self._meshes.clear()
        for vao in list(self._lit_vaos.values()) + list(getattr(self, "_flat_vaos", {})
                                                          .values()):
            vao.release()
        self._lit_vaos.clear()
        for _, tex, _ in self._textures.values():
            tex.release()
        self._textures.clear()
        for prog in self._lit.values():
            prog.release()
        self._lit.clear()
        if getattr(self, "_ubo", None) is not None:
            self._ubo.release()
            self._ubo = None
        for obj in reversed(self._objects):
            obj.release()
        self._objects.clear()
        if self._owns_ctx:
            self.ctx.release()

    def __enter__(self) -> Renderer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # a forgotten close still frees the GPU
        try:
            if not self._closed:
                self.close()
        except Exception:
            pass


__all__ = ["RenderError", "Renderer"]
