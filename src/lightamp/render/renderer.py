"""The real-time renderer: fixed-function lighting per pixel, beams, LDR/HDR, views.

Per frame: lights are packed once (world space, :func:`~.lightpack.pack_lights`); per eye
they are moved into that eye's space and uploaded as one uniform block, each screen tile
gets the list of positional lights that can matter there (:mod:`.tiling`, an error
bound ``cull_error``, tighter with the depth ranges of :mod:`.depth`), the meshes are lit
with ``shaders/lit.frag`` (deferred, :mod:`.deferred`, or drawn lit here), then the
visible beams and glows are added (:mod:`.beams`), and the display image (tone-mapped
in HDR mode) is written into the view's viewport of the target it was handed
(:mod:`.target`). Meshes and textures live in a :class:`~.gpu_cache.GpuCache`. Rows of
every returned array run top to bottom.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Sequence
from typing import Any, Literal, TypeVar

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..core.transforms import (
    gl_bytes,
    gl_bytes_each,
    homogeneous_boxes_in_frustum,
    homogeneous_corners,
)
from ..core.view import View
from ..scene.material import Material
from ..scene.nodes import MeshNode, Node, Scene
from .batch import DRAW_FLOATS, MeshBatch
from .beams import BeamPass
from .context import RenderError, build_program, create_headless_context
from .culling import GpuLists, lists_on_gpu, strategy
from .deferred import DeferredPass, frag_ray_coefficients
from .depth import TileDepthPass, coarser_depth, depth_prepass
from .gpu_cache import GpuCache
from .gpu_lists import SURFACES_FROM_LIGHTS, GpuLightLists, Surfaces, gpu_lists_available
from .heap import keep_freed_heap
from .lightpack import LIGHT_BYTES, SHADER_INCLUDES, FrameLights, eye_space_blocks, pack_lights
from .options import RenderOptions
from .target import Target, view_viewport
from .tiling import (
    TileLists,
    TileSurfaces,
    bracket_bounds,
    every_light_lists,
    gpu_budget,
    light_reach,
    tile_light_lists,
    tile_surfaces,
)

Mode = Literal["ldr", "hdr"]
Tonemap = Literal["aces", "reinhard"]
_TONEMAPS = {"aces": 0, "reinhard": 1}
#: tonemap.frag's operator that copies the (clamped) LDR colour unchanged.
_COPY = 2
#: Meshes and textures unused for this many renders are released from the GPU caches,
#: checked every ``_EVICT_EVERY`` renders.
_EVICT_AFTER = 240
_EVICT_EVERY = 64
#: A still scene's meshes are marked used every this many renders (< _EVICT_AFTER).
_TOUCH_EVERY = 32
#: Direct framebuffers kept (one per target texture drawn into; more release them all).
_DIRECT_KEPT = 8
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
#: that one forward pass is as fast as a G-buffer pass plus a lighting pass (llvmpipe,
#: benchmark park: 1 light, estimate 1: forward 2.38–2.40× flat vs deferred 2.42–2.45×;
#: 8 lights, estimate ≈ 3–4: forward 4.5× vs deferred 2.7–2.9×).
DEFERRED_FROM_LIGHTS = 2.0


class _SceneDraw:
    """What the frames of a scene share while no node moves and no material changes:
    the drawn mesh nodes and their world matrices, their boxes, materials and flat normals
    (``surfaces``), their rows in the renderer's batch, the Materials block and per-mesh
    flags, each computed on first use (the renderer keeps the last scene's)."""

    def __init__(self, renderer: Renderer, scene: Scene) -> None:
        self.renderer = renderer
        self.meshes = [n for n in scene.mesh_nodes()
                       if n.world_visible and n.mesh.triangle_count > 0]
        self.worlds = (np.stack([n.world_matrix for n in self.meshes]) if self.meshes
                       else np.zeros((0, 4, 4)))
        self.ambient = np.asarray(scene.global_ambient, np.float64)
        self.entries = [renderer._cache.mesh(node.mesh) for node in self.meshes]
        self.materials = [n.material for n in self.meshes]
        #: Per mesh node: whether its material has a texture.
        self.textured = np.fromiter((m.texture is not None for m in self.materials), bool,
                                    len(self.materials))
        #: Per mesh node what program the batched forward pass draws it with: -1
        #: textured (drawn alone), else whether its material is specular.
        self.kinds = np.fromiter((-1 if m.texture is not None else int(any(m.specular))
                                  for m in self.materials), np.intp, len(self.materials))
        self._boxes: NDArray[np.float64] | None = None
        self._columns: NDArray[np.float64] | None = None
        self._normals: NDArray[np.float64] | None = None
        self._wide: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None
        self._surfaces: list[tuple[Any, Any, Any]] | None = None
        self._rows: tuple[NDArray[np.intp] | None, int] | None = None
        self._slots: tuple[list[int] | None, NDArray[np.float64] | None] | None = None
        self._shown: dict[bytes, _Shown] = {}
        self._touched = -_TOUCH_EVERY          # the GPU cache's frame when last touched

    def shown(self, inside: NDArray[np.bool_]) -> _Shown:
        """What the frame needs of the mesh nodes where ``inside`` ``(M,)`` (those in an
        eye's view volume), kept for the sets seen last."""
        key = inside.tobytes()
        hit = self._shown.get(key)
        if hit is None:
            if len(self._shown) >= 8:
                self._shown.clear()
            hit = self._shown[key] = _Shown(self, np.flatnonzero(inside))
        return hit

    def touch(self) -> None:
        """Mark the meshes used (the GPU cache keeps them): now and then, well within the
        frames after which an unused mesh is released."""
        frame = self.renderer._cache.frame
        if frame - self._touched >= _TOUCH_EVERY:
            for entry in self.entries:
                entry.used = frame
            self._touched = frame

    @property
    def boxes(self) -> NDArray[np.float64]:
        """``(M, 8, 3)``: the world corners of each mesh node's bounding box."""
        if self._boxes is None:
            corners = [entry.corners for entry in self.entries]
            w = self.worlds
            self._boxes = (np.stack(corners) @ w[:, :3, :3].transpose(0, 2, 1)
                           + w[:, None, :3, 3]) if corners else np.zeros((0, 8, 3))
        return self._boxes

    @property
    def box_columns(self) -> NDArray[np.float64]:
        """``(4, M·8)``: :attr:`boxes` as the frustum test's homogeneous columns."""
        if self._columns is None:
            self._columns = homogeneous_corners(self.boxes)
        return self._columns

    @property
    def normals(self) -> NDArray[np.float64]:
        """``(M, 3, 3)``: each mesh node's world normal matrix, the inverse transpose of
        its world matrix's 3×3 (an eye's normal matrix is its rigid view rotation times
        this: ``(R·M)⁻ᵀ = R·M⁻ᵀ``)."""
        if self._normals is None:
            w = self.worlds[:, :3, :3]
            self._normals = (np.linalg.inv(w).transpose(0, 2, 1) if len(w)
                             else np.zeros((0, 3, 3)))
        return self._normals

    @property
    def wide(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The world matrices side by side, ``(4, 4M)`` (row ``i`` of mesh ``m`` at
        columns ``4m…4m+3``), and the world normal matrices likewise, ``(3, 3M)``: every
        view's model-view (normal) matrices are then one product (:class:`_Eyes`)."""
        if self._wide is None:
            m = len(self.meshes)
            self._wide = (
                np.ascontiguousarray(self.worlds.transpose(1, 0, 2).reshape(4, 4 * m)),
                np.ascontiguousarray(self.normals.transpose(1, 0, 2).reshape(3, 3 * m)))
        return self._wide

    @property
    def surfaces(self) -> list[tuple[Any, Any, Any]]:
        if self._surfaces is None:
            self._surfaces = self.renderer._surfaces(self.meshes, self.worlds, self.boxes)
        return self._surfaces

    @property
    def rows(self) -> NDArray[np.intp] | None:
        """Each drawn mesh node's row in the renderer's :class:`~.batch.MeshBatch`
        (``None``: batched draws off or not available); again after the batch was
        rebuilt (for another scene's meshes)."""
        r = self.renderer
        if self._rows is None or self._rows[1] != r._batch.builds:
            rows = r._batch.entries([n.mesh for n in self.meshes]) if r.batched_draws else None
            self._rows = rows, r._batch.builds
        return self._rows[0]

    def slots(self) -> list[int] | None:
        """The meshes' Materials-block slots (the block written once, while it is this
        scene's)."""
        deferred = self.renderer._deferred_pass
        if self._slots is None or deferred.materials_of is not self:
            slots = deferred.material_slots(self.meshes, self.ambient)
            deferred.materials_of = self
            self._slots = slots, None if slots is None else np.asarray(slots, np.float64)
        return self._slots[0]

    def slot_values(self) -> NDArray[np.float64] | None:
        """:meth:`slots` as float64 (what the batched draws send)."""
        self.slots()
        assert self._slots is not None
        return self._slots[1]


class _Shown:
    """The mesh nodes of a :class:`_SceneDraw` that an eye draws (``index``, ascending):
    the nodes, whether one is textured, their material colours' channel maxima
    (ambient, diffuse, specular: ``(9,)``, what the every-light lists bound), and what
    the batched passes need of them."""

    def __init__(self, draw: _SceneDraw, index: NDArray[np.intp]) -> None:
        self.index = index.copy()
        self.meshes = [draw.meshes[i] for i in index.tolist()]
        self.texels = bool(draw.textured[index].any())
        unique = {id(n.material): n.material for n in self.meshes}.values()
        cols = np.array([(*m.ambient, *m.diffuse, *m.specular) for m in unique], np.float64)
        self.colour_max = cols.max(axis=0) if len(cols) else None
        self._draw = draw
        self._runs: list[tuple[int, int, bool | None]] | None = None
        self._rows_of: NDArray[np.intp] | None = None
        self._rows: NDArray[np.intp] | None = None
        self._instances: dict[int, NDArray[np.intp]] = {}

    def rows_in(self, rows: NDArray[np.intp]) -> NDArray[np.intp]:
        """The nodes' rows of ``rows`` (every node's batch rows), kept while those are."""
        if self._rows_of is not rows:
            self._rows, self._rows_of = rows[self.index], rows
        return self._rows

    def instances(self, k: int) -> NDArray[np.intp]:
        """The nodes' rows in a frame's per-draw table (:meth:`_Eyes.per_draw`) for its
        view ``k``."""
        hit = self._instances.get(k)
        if hit is None:
            hit = self._instances[k] = k * len(self._draw.meshes) + self.index
        return hit

    @property
    def runs(self) -> list[tuple[int, int, bool | None]]:
        """The forward pass's runs ``(lo, hi, specular)`` of consecutive nodes that one
        batched program draws (``specular``: its variant; ``None``: a textured node,
        drawn alone), in draw order."""
        if self._runs is None:
            kind = self._draw.kinds[self.index]
            cuts = (np.flatnonzero(kind[1:] != kind[:-1]) + 1).tolist()
            self._runs = [(lo, hi, None if kind[lo] < 0 else bool(kind[lo]))
                          for lo, hi in zip([0, *cuts], [*cuts, len(kind)], strict=True)]
        return self._runs


class _Eyes:
    """What the views of one frame share, computed for all of them at once: their view
    matrices ``(E, 4, 4)``; every mesh node's model-view and normal matrix in every view
    (one product each); the batch's per-draw rows (:data:`~.batch.DRAW_FLOATS` float32:
    model-view and normal matrix column-major, material slot) of every view; the beams'
    uniforms (the renderer writes every view's Lights block in one buffer write for it).
    The products give the values eye by eye products give, bit for bit."""

    def __init__(self, draw: _SceneDraw, views: NDArray[np.float64]) -> None:
        self.draw, self.views = draw, views
        self._mv: NDArray[np.float64] | None = None
        self._nm: NDArray[np.float64] | None = None
        self._table: tuple[NDArray[np.float64] | None, NDArray[np.float32]] | None = None
        #: The beams' per-view uniforms (:meth:`BeamPass.uniforms`), once made.
        self.beams: list[Any] | None = None

    @property
    def model_views(self) -> NDArray[np.float64]:
        """``(E, 4, M, 4)``: view ``e``'s model-view matrix of mesh ``m`` is ``[e, :, m]``."""
        if self._mv is None:
            e, m = len(self.views), len(self.draw.meshes)
            self._mv = (self.views.reshape(4 * e, 4) @ self.draw.wide[0]).reshape(e, 4, m, 4)
        return self._mv

    @property
    def normal_matrices(self) -> NDArray[np.float64]:
        """``(E, 3, M, 3)``: each view's rigid rotation times each mesh node's world normal
        matrix (``(R·M)⁻ᵀ = R·M⁻ᵀ``), laid out as :attr:`model_views`."""
        if self._nm is None:
            e, m = len(self.views), len(self.draw.meshes)
            rotations = np.ascontiguousarray(self.views[:, :3, :3]).reshape(3 * e, 3)
            self._nm = (rotations @ self.draw.wide[1]).reshape(e, 3, m, 3)
        return self._nm

    def per_draw(self, slots: NDArray[np.float64] | None) -> NDArray[np.float32]:
        """``(E·M, DRAW_FLOATS)``: every view's per-draw rows of every mesh node (view
        ``e``'s of node ``m`` at row ``e·M + m``), with the material ``slots`` ``(M,)``
        (0 for ``None``); the batch writes it once for every pass of the frame."""
        if self._table is None or self._table[0] is not slots:
            e, m = len(self.views), len(self.draw.meshes)
            table = np.empty((e, m, DRAW_FLOATS), np.float32)
            # Column-major: each matrix transposed into a 4×4 (3×3) view of its columns.
            table[:, :, :16].reshape(e, m, 4, 4)[...] = self.model_views.transpose(0, 2, 3, 1)
            table[:, :, 16:25].reshape(e, m, 3, 3)[...] = self.normal_matrices.transpose(
                0, 2, 3, 1)
            table[:, :, 25] = 0.0 if slots is None else slots
            self._table = slots, table.reshape(e * m, DRAW_FLOATS)
        return self._table[1]


class _Eye:
    """One view of a frame: its projection and view matrix, the mesh nodes in its view
    volume (``shown``; ``index`` into the frame's meshes) and its place ``k`` in the
    frame's :class:`_Eyes`; the drawn nodes' matrices as the passes take them."""

    def __init__(self, eyes: _Eyes, k: int, projection: NDArray[np.float64],
                 shown: _Shown) -> None:
        self.eyes, self.k, self.projection, self.shown = eyes, k, projection, shown
        self.index = shown.index
        self.view = eyes.views[k]
        self._projected: tuple[bytes, Any, bool] | None = None

    def projected(self, renderer: Renderer
                  ) -> tuple[bytes, tuple[float, float, float, float] | None, bool]:
        """:meth:`Renderer._projection` of this eye's projection (looked up once)."""
        if self._projected is None:
            self._projected = renderer._projection(self.projection)
        return self._projected

    @property
    def model_views(self) -> NDArray[np.float64]:
        """``(K, 4, 4)``: the drawn nodes' model-view matrices."""
        return self.eyes.model_views[self.k][:, self.index].transpose(1, 0, 2)

    @property
    def normal_matrices(self) -> NDArray[np.float64]:
        """``(K, 3, 3)``: the drawn nodes' normal matrices."""
        return self.eyes.normal_matrices[self.k][:, self.index].transpose(1, 0, 2)

    def per_draw(self, slots: NDArray[np.float64] | None
                 ) -> tuple[NDArray[np.float32], NDArray[np.intp]]:
        """The frame's per-draw table (``slots``: every node's material slot, or
        ``None``) and the drawn nodes' rows in it."""
        return self.eyes.per_draw(slots), self.shown.instances(self.k)


class _Frame:
    """What both eyes of one frame share (eye-independent, computed on first use): the
    scene's :class:`_SceneDraw` (its mesh nodes, boxes, surfaces, Materials block), the
    lights' bracket bounds, and the coarse estimate of lights per tile that chooses
    deferred lighting or a pre-pass (taken from the first eye drawn, so both eyes of a
    stereo frame are drawn the same way)."""

    def __init__(self, renderer: Renderer, scene: Scene, pack: FrameLights) -> None:
        self.renderer, self.scene, self.pack = renderer, scene, pack
        self.draw = renderer._scene_draw(scene)
        self.meshes, self.worlds, self.ambient = (self.draw.meshes, self.draw.worlds,
                                                  self.draw.ambient)
        #: Positional lights, and whether one has an ambient colour (the lit programs'
        #: defines).
        self.n_positional = pack.n_positional
        self.light_ambient = pack.positional_ambient
        #: Whether this frame builds per-tile light lists (the renderer's strategy).
        self.per_tile = renderer.culling.per_tile_lists(self.n_positional,
                                                        renderer.width, renderer.height)
        #: Whether those lists are built on the GPU (the strategy's choice, where the
        #: context runs compute shaders).
        self.on_gpu = (self.per_tile and renderer._gpu_lists is not None
                       and lists_on_gpu(renderer.culling, self.n_positional, renderer.width,
                                        renderer.height))
        self._reach: NDArray[np.float32] | None = None
        self._covers: TileSurfaces | None = None
        self._bracket: NDArray[np.float64] | None = None
        #: Mean lights per tile of the coarse lists (``None``: not estimated yet).
        self.estimate: float | None = None
        #: The Lights block's slots and the tile size the lists start with (set on the
        #: first lit eye).
        self.capacity: int | None = None
        self.tile = 0

    @property
    def boxes(self) -> NDArray[np.float64]:
        """``(M, 8, 3)``: the world corners of each mesh node's bounding box."""
        return self.draw.boxes

    @property
    def surfaces(self) -> list[tuple[Any, Any, Any]]:
        return self.draw.surfaces

    @property
    def bracket(self) -> NDArray[np.float64]:
        if self._bracket is None:
            self._bracket = bracket_bounds(self.pack, [m for _, m, _ in self.surfaces])
        return self._bracket

    @property
    def reach(self) -> NDArray[np.float32]:
        """Per positional light what the GPU lists need (:func:`~.tiling.light_reach`,
        over the materials of every drawn node)."""
        if self._reach is None:
            self._reach = light_reach(self.pack, (n.material for n in self.meshes),
                                      self.renderer.cull_error)
        return self._reach

    @property
    def covers(self) -> TileSurfaces:
        """One tile's surfaces, from the materials of every drawn node (GPU lists: the
        lighting pass's specular choice)."""
        if self._covers is None:
            r = self.renderer
            size = max(r.width, r.height)
            self._covers = every_light_lists(self.pack, (n.material for n in self.meshes),
                                             r.width, r.height, size, r.cull_error)[0]
        return self._covers

    @property
    def rows(self) -> NDArray[np.intp] | None:
        return self.draw.rows

    def slots(self) -> list[int] | None:
        """The meshes' Materials-block slots."""
        return self.draw.slots()


_Method = TypeVar("_Method", bound=Callable[..., Any])
#: The context a renderer made current last (``None``: none yet, or it was released).
_current: moderngl.Context | None = None


def make_current(ctx: moderngl.Context) -> None:
    """Make ``ctx`` current: moderngl sends GL calls to whichever context is current, so
    two renderers (or a renderer and a target) with contexts of their own would otherwise
    draw into (and crash) each other's. It stays current afterwards (glcontext's EGL
    backend cannot restore the one before: its exit leaves none current)."""
    global _current
    ctx.__enter__()
    _current = ctx


def _in_context(method: _Method) -> _Method:
    """``method`` with the renderer's context made current first (a closed renderer
    raises :class:`RenderError`)."""
    @functools.wraps(method)
    def run(self: Renderer, *args: Any, **kwargs: Any) -> Any:
        if self._closed:
            raise RenderError("this Renderer is closed")
        make_current(self.ctx)
        return method(self, *args, **kwargs)
    return run  # type: ignore[return-value]


class Renderer:
    """Draws a :class:`~lightamp.scene.Scene` as seen from each :class:`~lightamp.core.View`
    into a :class:`~lightamp.render.target.Target` it is handed.

        renderer = Renderer(640, 480)
        eyes = side_by_side(profile.views(head), 640, 480)   # left | right in one target
        renderer.render(scene, eyes, target)                 # both eyes, one light packing

    Parameters
    ----------
    width, height
        per-view image size in pixels (each view's viewport in a target).
    mode
        ``"ldr"`` clamps every channel to [0, 1] as fixed-function GL does (the HMD of
        the paper); ``"hdr"`` renders linear float and tone-maps with ``exposure``.
    exposure
        multiplies the linear colour before tone mapping (HDR only).
    tonemap
        ``"aces"`` (Hill's ACES fit) or ``"reinhard"`` (``x / (1 + x)``).
    beams
        draw the visible beams of spots that have a ``Beam``.
    glow
        draw a glow sprite at each beam lamp.
    samples
        MSAA samples (0 = off).
    ctx
        an existing moderngl context (a window's); ``None`` creates a headless EGL one,
        owned (and released) by the renderer. Each renderer call makes the renderer's
        context current and leaves it so: code drawing in another context with moderngl
        makes that one current again (``with ctx:``).
    beam_strength
        beam brightness per unit of ``effective / base`` (linear units).
    glow_size
        half-width of the glow sprite, metres.
    glow_strength
        glow brightness per unit of ``effective / base``.
    options
        the performance switches (:class:`~lightamp.render.options.RenderOptions`:
        light culling and its error, tile size, depth pre-pass, deferred lighting,
        frustum culling); the defaults measure fastest and keep the image.

    Notes
    -----
    :meth:`render` writes display values into the target: in LDR mode the clamped colour
    (as fixed-function GL writes it; an 8-bit target holds it × 255, rounded); in HDR mode
    ``clamp(T(exposure · c), 0, 1)`` with ``T`` the tone-mapping operator applied to the
    linear colour ``c``. Neither mode applies an sRGB transfer curve.
    :meth:`render_linear` gives ``c`` from the renderer's own buffer.
    """

    def __init__(self, width: int, height: int, *, mode: Mode = "ldr", exposure: float = 1.0,
                 tonemap: Tonemap = "aces", beams: bool = True, glow: bool = True,
                 samples: int = 0, ctx: moderngl.Context | None = None,
                 beam_strength: float = 0.3, glow_size: float = 0.4,
                 glow_strength: float = 1.0, options: RenderOptions | None = None) -> None:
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
        options = RenderOptions() if options is None else options
        if not isinstance(options, RenderOptions):
            raise ValueError(f"Renderer: options must be a RenderOptions, got "
                             f"{type(options).__name__}")
        self.width, self.height = int(width), int(height)
        self.mode: Mode = mode
        self.exposure = float(exposure)
        self.tonemap: Tonemap = tonemap
        self.beams, self.glow = bool(beams), bool(glow)
        self.beam_strength, self.glow_size = float(beam_strength), float(glow_size)
        self.glow_strength = float(glow_strength)
        self.samples = int(samples)
        self.options = options
        self.culling = strategy(options.light_culling)
        self._owns_ctx = ctx is None
        keep_freed_heap()   # else llvmpipe's per-frame blocks fault in anew: see heap.py
        self.ctx = create_headless_context() if ctx is None else ctx
        self._closed = False
        # Framebuffers, fixed programs, buffers and what the passes make: released on close.
        self._objects: list[Any] = []
        self._cache = GpuCache(self.ctx)
        self._batch = MeshBatch(self.ctx)
        self._lit: dict[tuple[Any, ...], moderngl.Program] = {}
        self._ubo: moderngl.Buffer | None = None
        self._ubo_capacity = 0
        self._ubo_holds: _Eyes | None = None    # whose Lights blocks the buffer holds
        #: Framebuffers of a target's colour texture and the renderer's depth, kept by the
        #: texture (its identity; the texture itself, so that the identity stays its).
        self._directs: dict[int, tuple[moderngl.Texture, moderngl.Framebuffer]] = {}
        self._lists_hold: TileLists | None = None   # the lists the Tiles block holds
        self._last_draw: tuple[Scene, tuple[Any, ...], _SceneDraw] | None = None
        self._projections: dict[bytes, tuple[bytes, Any, bool]] = {}
        self._every_last: tuple[tuple[Any, ...], tuple[TileSurfaces, TileLists]] | None = None
        #: Counters: ``shader_builds`` (lit programs compiled), ``draws`` (last image),
        #: ``meshes`` (mesh nodes drawn in the last image: those in the eye's view volume),
        #: ``tile_lights`` (mean positional lights per tile list, last image), ``prepass``
        #: (whether the last lit image used per-tile depth ranges: a pre-pass or the
        #: G-buffer), ``deferred`` (whether it used deferred lighting), ``direct``
        #: (whether the last view was drawn straight into its target, without a copy).
        self.stats: dict[str, Any] = {"shader_builds": 0, "draws": 0, "meshes": 0,
                                      "tile_lights": 0.0, "prepass": False,
                                      "deferred": False, "direct": False}
        #: The tile lists of the last lit image (``None`` before one, for no lights, or
        #: where they were built on the GPU: then :attr:`gpu_lists` ``.read()`` has them);
        #: what the Tiles block holds when not ``None``.
        self.last_tiles: TileLists | None = None
        self._tile_lights = 0.0
        #: The compute pass building lists on the GPU (``None``: no OpenGL 4.3).
        self.gpu_lists: GpuLightLists | None = None
        self._gpu_lists: GpuLightLists | None = None
        try:
            make_current(self.ctx)
            self._setup()
        except moderngl.Error as exc:             # e.g. out of GPU memory
            self.close()
            raise RenderError(f"Renderer: cannot set up {self.width}×{self.height} images "
                              f"({self.mode}, {self.samples} samples): "
                              f"{str(exc).splitlines()[0] if str(exc) else exc!r}") from exc
        except Exception:
            self.close()
            raise

    # --- setup ------------------------------------------------------------------------
    def _keep(self, obj: Any) -> Any:
        """Own ``obj`` (released on close)."""
        self._objects.append(obj)
        return obj

    def _check_limits(self, ctx: moderngl.Context) -> None:
        """``ValueError`` naming the field if the image size or MSAA samples exceed what
        this GL implementation can allocate (asked before allocating anything)."""
        info = ctx.info
        vw, vh = info.get("GL_MAX_VIEWPORT_DIMS", (1 << 30, 1 << 30))
        most = min(int(info.get("GL_MAX_TEXTURE_SIZE", 1 << 30)),
                   int(info.get("GL_MAX_RENDERBUFFER_SIZE", 1 << 30)), int(vw), int(vh))
        if self.width > most or self.height > most:
            raise ValueError(f"Renderer: width × height {self.width}×{self.height} exceeds "
                             f"this OpenGL's largest image; allowed: each side ≤ {most}")
        max_samples = int(info.get("GL_MAX_SAMPLES", 0))
        if self.samples > max_samples:
            raise ValueError(f"Renderer: samples {self.samples} exceeds this OpenGL's "
                             f"largest MSAA; allowed: 0…{max_samples}")

    def _setup(self) -> None:
        ctx = self.ctx
        if ctx.version_code < 330:
            raise RenderError(f"OpenGL 3.3 is needed, this context has {ctx.version_code}")
        self.max_lights = min(1024, int(ctx.info["GL_MAX_UNIFORM_BLOCK_SIZE"]) // LIGHT_BYTES)
        self._ubo_align = max(4, int(ctx.info.get("GL_UNIFORM_BUFFER_OFFSET_ALIGNMENT", 256)))
        self._check_limits(ctx)
        size = (self.width, self.height)
        dtype = "f1" if self.mode == "ldr" else "f4"
        self._color = self._keep(ctx.texture(size, 4, dtype=dtype))
        # A depth texture (not a renderbuffer): TileDepthPass samples it.
        self._depth = self._keep(ctx.depth_texture(size))
        self._depth.compare_func = ""
        self._fbo = self._keep(ctx.framebuffer([self._color], self._depth))
        self._draw_fbo = self._fbo
        if self.samples:
            c = self._keep(ctx.renderbuffer(size, 4, samples=self.samples, dtype=dtype))
            d = self._keep(ctx.depth_renderbuffer(size, samples=self.samples))
            self._draw_fbo = self._keep(ctx.framebuffer([c], d))
        # Writes each view's display image into its target (tone-mapped, or copied).
        self._present_prog = self._keep(build_program(ctx, "screen.vert", "tonemap.frag"))
        self._screen_vao = self._keep(ctx.vertex_array(self._present_prog, []))
        self._flat_prog = self._keep(build_program(ctx, "lit.vert", "flat.frag"))
        self._flat_batched = self._keep(build_program(ctx, "lit.vert", "flat.frag",
                                                      {"BATCHED": 1}))
        self._depth_prog = self._keep(build_program(ctx, "lit.vert", "depth.frag"))
        self._beam_pass = BeamPass(ctx, self._keep)
        # The Tiles block (lit.frag): its full declared size, allocated once.
        block = min(65536, int(ctx.info["GL_MAX_UNIFORM_BLOCK_SIZE"])) // 16 * 16
        self._list_words = block // 4
        self._lists = self._keep(ctx.buffer(reserve=block, dynamic=True))
        if gpu_lists_available(ctx):
            self._gpu_lists = self.gpu_lists = GpuLightLists(ctx, self._keep, self._list_words)
            # One block per eye: the second eye's dispatch never waits for the first's pass.
            self._gpu_out = [self._keep(ctx.buffer(reserve=block)) for _ in range(2)]
            self._gpu_eye = 0
        elif isinstance(self.culling, GpuLists):
            raise RenderError(f"light_culling='gpu' needs OpenGL 4.3 compute shaders; this "
                              f"context has {ctx.version_code}")
        self._tile_depth = TileDepthPass(ctx, self._keep, self._depth, self.width,
                                         self.height, self.tile_size)
        self._deferred_pass = DeferredPass(ctx, self._keep, self._cache, self.width,
                                           self.height, self.tile_size, self._depth)
        self.max_materials = self._deferred_pass.max_materials

    @property
    def depth_texture(self) -> moderngl.Texture:
        """The depth of the last view drawn (GL window depth in [0, 1], ``width × height``),
        e.g. for a compositor's depth layer (OpenXR's ``XR_KHR_composition_layer_depth``)."""
        return self._depth

    # --- options (one source: self.options) ---------------------------------------------
    light_culling = property(lambda self: self.options.light_culling,
                             doc="RenderOptions.light_culling")
    tile_size = property(lambda self: self.options.tile_size, doc="RenderOptions.tile_size")
    depth_prepass = property(lambda self: self.options.depth_prepass,
                             doc="RenderOptions.depth_prepass")
    deferred = property(lambda self: self.options.deferred, doc="RenderOptions.deferred")
    frustum_culling = property(lambda self: self.options.frustum_culling,
                               doc="RenderOptions.frustum_culling")
    batched_draws = property(lambda self: self.options.batched_draws,
                             doc="RenderOptions.batched_draws")

    # --- resources --------------------------------------------------------------------
    @property
    def cull_error(self) -> float:
        """The light-culling error budget in use (linear colour per channel)."""
        if self.options.cull_error is not None:
            return float(self.options.cull_error)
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
                     positional: bool = True, batched: bool = False) -> moderngl.Program:
        """The lit program for these defines (compiled once, then cached)."""
        key = (capacity, n_dir, tile, light_ambient, specular, textured, deferred, positional,
               batched)
        prog = self._lit.get(key)
        if prog is None:
            defines = {
                "MAX_LIGHTS": capacity, "NUM_DIRECTIONAL": n_dir, "TILE_SIZE": tile,
                "TILES_X": -(-self.width // tile),
                "NUM_TILES": -(-self.width // tile) * -(-self.height // tile),
                "LIST_VEC4S": self._list_words // 4,
                "LIGHT_AMBIENT": int(light_ambient), "SPECULAR": int(specular),
                "TEXTURED": int(textured), "DEFERRED": int(deferred),
                "MAX_MATERIALS": self.max_materials, "POSITIONAL": int(positional),
                "BATCHED": int(batched)}
            prog = build_program(self.ctx, "tiles.vert" if deferred else "lit.vert",
                                 "lit.frag", defines, SHADER_INCLUDES)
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

    def _light_buffers(self, capacity: int, eyes: int = 1) -> None:
        """(Re)allocate the Lights buffer for ``capacity`` slots and ``eyes`` blocks (at
        least two: a stereo frame's)."""
        size = max(2, eyes) * self._block_stride(capacity)
        if self._ubo_capacity == capacity and self._ubo is not None and self._ubo.size >= size:
            return
        if self._ubo is not None:
            self._ubo.release()
        self._ubo = self.ctx.buffer(reserve=size, dynamic=True)
        self._ubo_capacity = capacity
        self._ubo_holds = None

    def _block_stride(self, capacity: int) -> int:
        """Bytes from one eye's Lights block to the next in the buffer: the block's size
        rounded up to the GL's uniform-buffer offset alignment."""
        align = self._ubo_align
        return -(-capacity * LIGHT_BYTES // align) * align

    def _write_light_blocks(self, pack: FrameLights, eye: _Eye, capacity: int
                            ) -> tuple[int, int]:
        """Every view's Lights block in one write (on the frame's first eye); this eye's
        ``(offset, size)`` in the buffer."""
        assert self._ubo is not None
        stride = self._block_stride(capacity)
        if self._ubo_holds is not eye.eyes:
            self._ubo.write(eye_space_blocks(pack, eye.eyes.views, capacity, stride))
            self._ubo_holds = eye.eyes
        return eye.k * stride, capacity * LIGHT_BYTES

    def _prepass_applies(self, work: _Frame, perspective: bool) -> bool:
        if not (self.depth_prepass and work.per_tile and self.samples == 0):
            return False
        return perspective and work.n_positional > 0

    def _projection(self, projection: NDArray[np.float64]
                    ) -> tuple[bytes, tuple[float, float, float, float] | None, bool]:
        """For a projection matrix: its GLSL bytes, the deferred pass's ray coefficients
        (``None``: not a perspective frustum) and whether it is a perspective one; kept for
        the projections seen last (a headset's stay the same from frame to frame)."""
        key = projection.tobytes()
        hit = self._projections.get(key)
        if hit is None:
            if len(self._projections) >= 16:
                self._projections.clear()
            hit = self._projections[key] = (
                gl_bytes(projection), frag_ray_coefficients(projection, self.width, self.height),
                bool(np.allclose(projection[3], (0.0, 0.0, -1.0, 0.0))))
        return hit

    def _every_light_lists(self, pack: FrameLights, visible: _Shown, tile: int
                           ) -> tuple[TileSurfaces, TileLists]:
        """:func:`~.tiling.every_light_lists` for these lights' counts and these mesh
        nodes, kept while they stay the same (the lists and bounds depend on nothing
        else)."""
        key = (len(pack), pack.n_positional, tile, self.cull_error, visible)
        last = self._every_last
        if last is None or last[0] != key:
            self._every_last = last = (key, every_light_lists(
                pack, (n.material for n in visible.meshes), self.width, self.height, tile,
                self.cull_error, colour_max=visible.colour_max))
        return last[1]

    def _surfaces(self, meshes: list[MeshNode], worlds: NDArray[np.float64],
                  boxes: NDArray[np.float64]) -> list[tuple[Any, Any, Any]]:
        """Per mesh node: world corners of its bounding box, material, flat world normal
        (``worlds``: the nodes' world matrices, stacked; ``boxes``: their box corners)."""
        out = []
        entries = [self._cache.mesh(node.mesh) for node in meshes]
        for node, entry, corners, m in zip(meshes, entries, boxes, worlds, strict=True):
            normal = entry.flat_normal
            if normal is not None:
                normal = np.linalg.inv(m[:3, :3]).T @ normal
                length = float(np.linalg.norm(normal))
                normal = normal / length if length > 0 else None
            out.append((corners, node.material, normal))
        return out

    def _light_lists(self, pack: FrameLights, view: NDArray[np.float64],
                     projection: NDArray[np.float64], tile: int,
                     bracket: NDArray[np.float64], depth: NDArray[np.float64] | None,
                     covers: TileSurfaces | None) -> TileLists:
        return tile_light_lists(pack, view, projection, self.width, self.height, tile=tile,
                                error=self.cull_error, bracket=bracket,
                                cull=True, depth=depth, surfaces=covers)

    def _upload_lights(self, pack: FrameLights, eye: _Eye, capacity: int,
                       tiles: TileLists) -> None:
        """Bind this eye's Lights block (every eye's written on the first) and write and
        bind the tile lists."""
        assert self._ubo is not None
        offset, size = self._write_light_blocks(pack, eye, capacity)
        self._ubo.bind_to_uniform_block(0, offset=offset, size=size)
        if tiles is not self._lists_hold:    # (the same lists: the block holds them)
            self._lists.write(tiles.block_words().tobytes())
            self._lists_hold = tiles
            self._tile_lights = float(tiles.counts.mean()) if tiles.counts.size else 0.0
        self._lists.bind_to_uniform_block(1)
        self.last_tiles = tiles
        self.stats["tile_lights"] = self._tile_lights

    # --- drawing ----------------------------------------------------------------------
    def pack(self, scene: Scene) -> FrameLights:
        """Pack the scene's lights for this frame (share it across eyes)."""
        return pack_lights(scene)

    def _frame(self, scene: Scene, pack: FrameLights) -> _Frame:
        if not isinstance(scene, Scene):
            raise ValueError(f"render: scene must be a Scene, got {type(scene).__name__}")
        return _Frame(self, scene, pack)

    def _scene_draw(self, scene: Scene) -> _SceneDraw:
        """The scene's :class:`_SceneDraw`: the last one while no node moved, was hidden
        or shown, added or removed, no mesh, material or material field changed and the
        scene's ambient is the same (stamps: nothing is compared per mesh)."""
        key = (Node._topology, Node._moves, Material.changes,
               np.asarray(scene.global_ambient, np.float64).tobytes())
        last = self._last_draw
        if last is None or last[0] is not scene or last[1] != key:
            self._last_draw = last = (scene, key, _SceneDraw(self, scene))
        last[2].touch()
        return last[2]

    def _eyes(self, work: _Frame, views: tuple[View, ...]) -> list[_Eye]:
        """Per view its projection, view matrix and the mesh nodes in its view volume
        (indices into the frame's meshes), the frustum test of every view in one pass."""
        if not views:
            return []
        matrices = np.array([x for v in views for m in (v.projection_rows(), v.view_rows())
                             for row in m for x in row]).reshape(-1, 4, 4)
        projections = matrices[0::2]
        stack = _Eyes(work.draw, matrices[1::2])
        if not self.frustum_culling:
            every = work.draw.shown(np.ones(len(work.meshes), bool))
            return [_Eye(stack, k, p, every) for k, p in enumerate(projections)]
        inside = homogeneous_boxes_in_frustum(work.draw.box_columns,
                                              projections @ stack.views)
        draw = work.draw
        return [_Eye(stack, k, p, draw.shown(row))
                for k, (p, row) in enumerate(zip(projections, inside, strict=True))]

    def _draw(self, work: _Frame, view: View,
              flat: tuple[float, float, float] | None = None,
              eye: _Eye | None = None) -> None:
        """Draw one view of ``work`` (lit, or in the flat colour ``flat``); ``eye``: the
        view's :meth:`_eyes` entry, if made."""
        if not isinstance(view, View):
            raise ValueError(f"render: view must be a lightamp View, got "
                             f"{type(view).__name__}")
        scene, pack = work.scene, work.pack
        ctx = self.ctx
        frame = self._cache.next_frame()
        fbo = self._draw_fbo
        fbo.use()
        ctx.viewport = (0, 0, self.width, self.height)
        fbo.depth_mask = True
        bg = tuple(scene.background.tolist())
        fbo.clear(*bg, 1.0, depth=1.0)
        ctx.disable(moderngl.BLEND | moderngl.CULL_FACE)
        ctx.enable(moderngl.DEPTH_TEST)
        if eye is None:
            eye = self._eyes(work, (view,))[0]
        proj = eye.projected(self)[0]
        shown = eye.shown
        meshes = shown.meshes
        if flat is not None:
            rows = work.rows
            prog = self._flat_prog if rows is None else self._flat_batched
            prog["u_color"].value = flat
            prog["u_projection"].write(proj)
            if rows is not None:
                draws = self._batch.draw(prog, shown.rows_in(rows), *eye.per_draw(None))
            else:
                u_model_view = prog["u_model_view"]
                for node, mv in zip(meshes, gl_bytes_each(eye.model_views), strict=True):
                    u_model_view.write(mv)
                    self._cache.vao(prog, node.mesh).render(moderngl.TRIANGLES)
                draws = len(meshes)
        else:
            draws = self._draw_lit(work, shown, eye)
            beams = self._beam_uniforms(pack, eye.eyes)
            if beams is not None:
                draws += self._beam_pass.draw(fbo, beams[eye.k], proj, beams=self.beams,
                                              glow=self.glow, glow_size=self.glow_size)
        self.stats["draws"] = draws
        self.stats["meshes"] = len(meshes)
        if frame % _EVICT_EVERY == 0:
            self._cache.evict(_EVICT_AFTER)

    def _draw_lit(self, work: _Frame, visible: _Shown, eye: _Eye) -> int:
        """Lights, lists and the lit meshes (deferred or forward); returns the draw count."""
        pack, ambient = work.pack, work.ambient
        meshes = visible.meshes
        view, projection = eye.view, eye.projection
        capacity, tile = self._light_layout(work, eye.eyes)
        proj, rays, perspective = eye.projected(self)
        n_positional = work.n_positional

        def busy(threshold: float) -> bool:
            """Whether the lists hold ≥ ``threshold`` lights per tile: estimated with lists
            4× coarser and without the nodes' rectangles (cheap, never shorter), once per
            frame (the first eye drawn); with lists on the GPU, every positional light."""
            if n_positional < threshold or not work.per_tile or work.on_gpu:
                return n_positional >= threshold
            if work.estimate is None:
                work.estimate = float(self._light_lists(pack, view, projection, 4 * tile,
                                                        work.bracket, None, None)
                                      .counts.mean())
            return work.estimate >= threshold

        deferred = (self.deferred and self.samples == 0 and bool(meshes)
                    and rays is not None and busy(DEFERRED_FROM_LIGHTS))
        every_slot = work.slots() if deferred else None
        slots = None if every_slot is None else work.draw.slot_values()
        # Depth ranges: free with the G-buffer; in forward shading they cost a depth
        # pre-pass, which pays when the lists are long.
        prepass = self._prepass_applies(work, perspective) and (
            slots is not None or busy(PREPASS_FROM_LIGHTS))
        w, h = self.width, self.height
        depth = None
        g_draws = 0
        if slots is not None:
            rows = work.rows
            g_draws = self._deferred_pass.gbuffer_pass(meshes, eye, slots, proj, self._batch,
                                                       None if rows is None
                                                       else visible.rows_in(rows),
                                                       texels=visible.texels)
            if prepass and work.on_gpu:
                if len(work.reach) < SURFACES_FROM_LIGHTS:  # else from the G-buffer's pixels
                    self._tile_depth.reduce()      # sampled in place by the compute pass
            elif prepass:
                depth = self._tile_depth.ranges(projection)
        elif prepass:
            depth = depth_prepass(self._depth_prog, self._draw_fbo, self._cache, meshes, view,
                                  projection, self._tile_depth, read=not work.on_gpu)
        step = self.tile_size
        while depth is not None and step < tile:    # ranges for the tiles started with
            depth, step = coarser_depth(depth), 2 * step
        if work.on_gpu:
            return self._draw_gpu_lists(work, meshes, eye, capacity, tile, prepass, slots,
                                        g_draws)
        if not work.per_tile:
            covers, tiles = self._every_light_lists(pack, visible, tile)
        else:
            while True:  # tiles twice as large until the lists fit the Tiles block
                covers = tile_surfaces(work.surfaces, view, projection, w, h, tile)
                tiles = self._light_lists(pack, view, projection, tile, work.bracket, depth,
                                          covers)
                if tiles.block_size() <= self._list_words:
                    break
                tile *= 2
                depth = None if depth is None else coarser_depth(depth)
        self._upload_lights(pack, eye, capacity, tiles)
        self.stats["prepass"] = bool(prepass)
        self.stats["deferred"] = slots is not None
        light = (capacity, pack.num_directional, tile, work.light_ambient)
        if slots is not None:
            drawn = covers.covered if depth is None else depth[..., 0] <= depth[..., 1]

            def lit_program(specular: bool, textured: bool, positional: bool
                            ) -> moderngl.Program:
                return self._lit_program(*light, specular, textured, True, positional)

            return g_draws + self._deferred_pass.lighting_pass(
                self._draw_fbo, meshes, lit_program, self.mode == "ldr", tiles, covers, drawn,
                projection, texels=visible.texels, rays=rays)
        return self._draw_forward(work, meshes, eye, light, proj, ambient, prepass)

    def _light_layout(self, work: _Frame, eyes: _Eyes) -> tuple[int, int]:
        """The frame's Lights-block slots and first tile size (chosen once), with the
        Lights buffer allocated for them and ``eyes``' blocks."""
        if work.capacity is None:
            work.capacity = self._capacity(len(work.pack))
            work.tile = self._first_tile(work)
        self._light_buffers(work.capacity, len(eyes.views))
        return work.capacity, work.tile

    def _before_draws(self, work: _Frame, eyes: list[_Eye], lit: bool) -> None:
        """What every view of a frame needs, made in one stretch before the first draw
        (the passes would find it made): the batch's per-draw table; for a lit frame the
        Lights blocks of every view, written, and the beams' uniforms. Between the GPU's
        passes the same numpy steps run slower (their caches cold)."""
        if not eyes:
            return
        stack = eyes[0].eyes
        if work.rows is not None:
            stack.per_draw(work.draw.slot_values() if lit else None)
        if not lit:
            return
        capacity, _ = self._light_layout(work, stack)
        self._write_light_blocks(work.pack, eyes[0], capacity)
        self._beam_uniforms(work.pack, stack)

    def _beam_uniforms(self, pack: FrameLights, eyes: _Eyes) -> list[Any] | None:
        """Every view's beam and glow uniforms (made once per frame; ``None``: no beam
        or glow drawn)."""
        if not ((self.beams or self.glow) and pack.beams):
            return None
        if eyes.beams is None:
            eyes.beams = self._beam_pass.uniforms(pack, eyes.views,
                                                  beam_strength=self.beam_strength,
                                                  glow_strength=self.glow_strength)
        return eyes.beams

    def _first_tile(self, work: _Frame) -> int:
        """The tile size a frame's lists start with. Tile heads and offsets (two words a
        tile) may fill at most half the Tiles block: at a headset's resolution 16 px tiles
        would not fit even with empty lists. Without culling one tile covers the image:
        its list is every positional light. Lists on the GPU cannot be retried with
        larger tiles: their pool keeps at least three quarters of the block."""
        tile = self.tile_size
        share = 8 if work.on_gpu else 4
        while (share * -(-self.width // tile) * -(-self.height // tile) > self._list_words
               or not work.per_tile and tile < max(self.width, self.height)):
            tile *= 2
        return tile

    def _draw_gpu_lists(self, work: _Frame, meshes: list[MeshNode], eye: _Eye,
                        capacity: int, tile: int, prepass: bool,
                        slots: NDArray[np.float64] | None, g_draws: int) -> int:
        """The lit pass with the lists built by the compute pass (:mod:`.gpu_lists`),
        from the depth reduction when ``prepass`` (the G-buffer's or the pre-pass's,
        already reduced): nothing read back, nothing per light per tile here."""
        pack, projection = work.pack, eye.projection
        assert self._ubo is not None and self._gpu_lists is not None
        lights = self._write_light_blocks(pack, eye, capacity)
        out = self._gpu_out[self._gpu_eye]
        self._gpu_eye ^= 1
        n = len(work.reach)
        surfaces = None
        if slots is not None and prepass and n >= SURFACES_FROM_LIGHTS:
            # deferred, many lights: the tiles' own pixels
            d = self._deferred_pass
            rays = frag_ray_coefficients(projection, self.width, self.height)
            assert rays is not None
            surfaces = Surfaces(d.surface, self._depth, d.bind_materials, d.max_materials,
                                rays, (self.width, self.height))
        self._gpu_lists.dispatch(out, self._ubo, capacity, len(pack) - n, work.reach,
                                 projection, self.width, self.height, tile,
                                 gpu_budget(self.cull_error, n),
                                 self._tile_depth if prepass else None, surfaces,
                                 lights_range=lights)
        self._ubo.bind_to_uniform_block(0, offset=lights[0], size=lights[1])
        out.bind_to_uniform_block(1)
        self.last_tiles = None
        self.stats["tile_lights"] = float("nan")     # known only on the GPU
        self.stats["prepass"] = bool(prepass)
        self.stats["deferred"] = slots is not None
        light = (capacity, pack.num_directional, tile, work.light_ambient)
        if slots is not None:
            def lit_program(specular: bool, textured: bool, positional: bool
                            ) -> moderngl.Program:
                return self._lit_program(*light, specular, textured, True, positional)

            tiles_x, tiles_y = -(-self.width // tile), -(-self.height // tile)
            return g_draws + self._deferred_pass.lighting_pass(
                self._draw_fbo, meshes, lit_program, self.mode == "ldr", None, work.covers,
                np.ones((tiles_y, tiles_x), bool), projection, tile=tile)
        return self._draw_forward(work, meshes, eye, light, gl_bytes(projection),
                                  work.ambient, prepass)

    def _draw_forward(self, work: _Frame, meshes: list[MeshNode], eye: _Eye,
                      light: tuple[int, int, int, bool], proj: bytes,
                      ambient: NDArray[np.float64], prepass: bool) -> int:
        """Draw each mesh lit (``light``: the lit program's light defines); after a depth
        pre-pass each pixel is shaded once. Batched where it can be: one multi-draw per
        run of consecutive untextured meshes that need the same program (the scene's
        draw order is kept: it decides ties at equal depth), textured ones one by one.
        Returns the draw calls."""
        ctx, fbo = self.ctx, self._draw_fbo
        if prepass:  # the depth is there: shade each pixel once
            ctx.depth_func = "<="
            fbo.depth_mask = False
        rows = work.rows
        every_slot = work.slots() if rows is not None else None
        visible = eye.shown
        if every_slot is None or not meshes:
            runs: list[tuple[int, int, bool | None]] = [(0, len(meshes), None)]
        else:
            runs = visible.runs
            drawn_rows = visible.rows_in(rows)
            table, instances = eye.per_draw(work.draw.slot_values())
            self._deferred_pass.bind_materials()
        draws = 0
        ready: set[int] = set()     # the programs this eye's projection is written to

        def prepared(prog: moderngl.Program) -> moderngl.Program:
            if id(prog) not in ready:
                prog["u_projection"].write(proj)
                prog["u_clamp"].value = self.mode == "ldr"
                ready.add(id(prog))
            return prog

        for lo, hi, specular in runs:
            if specular is not None:    # batched (rows and slots are set)
                prog = prepared(self._lit_program(*light, specular, False, batched=True))
                draws += self._batch.draw(prog, drawn_rows[lo:hi], table, instances[lo:hi])
                continue
            model_views, normal_matrices = eye.model_views, eye.normal_matrices
            for node, mv, nm in zip(meshes[lo:hi], gl_bytes_each(model_views[lo:hi]),
                                    gl_bytes_each(normal_matrices[lo:hi]), strict=True):
                m = node.material
                prog = prepared(self._lit_program(*light, any(m.specular),
                                                  m.texture is not None))
                if "u_normal_matrix" in prog.extra["names"]:
                    prog["u_normal_matrix"].write(nm)
                self._set_material(prog, node, ambient)
                prog["u_model_view"].write(mv)
                self._cache.vao(prog, node.mesh).render(moderngl.TRIANGLES)
                draws += 1
        if prepass:
            ctx.depth_func = "<"
            fbo.depth_mask = True
        return draws

    def _set_material(self, prog: moderngl.Program, node: MeshNode,
                      scene_ambient: NDArray[np.float64]) -> None:
        """Write ``node``'s material uniforms that changed; bind its texture."""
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
            self._cache.texture(m.texture).use(0)

    def _resolve(self) -> None:
        if self._draw_fbo is not self._fbo:
            self.ctx.copy_framebuffer(self._fbo, self._draw_fbo)

    def _read(self, fbo: moderngl.Framebuffer, dtype: str) -> NDArray[Any]:
        data = fbo.read(viewport=(0, 0, self.width, self.height), components=3, dtype=dtype,
                        alignment=1)
        img = np.frombuffer(data, np.uint8 if dtype == "f1" else np.float32)
        return np.ascontiguousarray(img.reshape(self.height, self.width, 3)[::-1])

    @_in_context
    def render(self, scene: Scene, views: View | Sequence[View],
               target: Target | Sequence[Target], *, lights: FrameLights | None = None) -> None:
        """Draw ``views`` (one :class:`~lightamp.core.View`, or several: both eyes) into
        ``target``: each view's display image goes to its viewport there (the whole target
        for ``None``), or, with one target per view, into its own.

        The views share one light packing (``lights``: this frame's :meth:`pack`, packed
        here if ``None``) and the frame's view-independent work (node boxes, bracket
        bounds, Materials block, the deferred/pre-pass choice). Call after ``Scene.update``
        and the amplifier (i.e. in ``FrameLoop``'s ``on_frame``). Nothing is read back
        and the GPU is not waited for: the target does that when asked for its pixels.
        """
        pack = self.pack(scene) if lights is None else lights
        self._views(self._frame(scene, pack), views, target)

    @_in_context
    def render_flat(self, scene: Scene, views: View | Sequence[View],
                    target: Target | Sequence[Target], *,
                    color: tuple[float, float, float] = (1.0, 1.0, 1.0)) -> None:
        """The same geometry in one flat colour, no lighting (the rasteriser's floor),
        into ``target`` as :meth:`render` does."""
        work = self._frame(scene, FrameLights.empty())
        self._views(work, views, target, flat=tuple(float(c) for c in color))

    def _views(self, work: _Frame, views: View | Sequence[View],
               target: Target | Sequence[Target],
               flat: tuple[float, float, float] | None = None) -> None:
        views = (views,) if isinstance(views, View) else tuple(views)
        if _is_target(target) or not isinstance(target, Sequence):
            targets: tuple[Any, ...] = (target,) * len(views)
        else:
            targets = tuple(target)
        if len(targets) != len(views):
            raise ValueError(f"render: {len(views)} views but {len(targets)} targets (give "
                             f"one target, or one per view)")
        places = []
        for k, (view, tgt) in enumerate(zip(views, targets, strict=True)):
            if not isinstance(view, View):
                raise ValueError(f"render: view {k} must be a lightamp View, got "
                                 f"{type(view).__name__}")
            if not _is_target(tgt):
                raise ValueError(f"render: target {k} has no moderngl framebuffer "
                                 f"(got {type(tgt).__name__})")
            if tgt.framebuffer.ctx is not self.ctx:
                raise ValueError(f"render: target {k}'s framebuffer belongs to another GL "
                                 f"context than this renderer's")
            places.append(view_viewport(view, tgt, (self.width, self.height), k))
            for j in range(k):
                if targets[j] is tgt and _overlap(places[j], places[k]):
                    raise ValueError(f"render: views {j} and {k} overlap in their target "
                                     f"({places[j]}, {places[k]}); lay them out with "
                                     f"core.side_by_side or give one target per view")
        eyes = self._eyes(work, views)
        self._before_draws(work, eyes, lit=flat is None)
        if self._directs:        # (a target's texture released since: not kept for it)
            self._drop_directs(released=True)
        for view, eye, tgt, viewport in zip(views, eyes, targets, places, strict=True):
            direct = self._direct_framebuffer(tgt.framebuffer, viewport)
            self.stats["direct"] = direct is not None
            if direct is None:
                self._draw(work, view, flat, eye)
                self._resolve()
                self._present(tgt.framebuffer, viewport, tonemap=flat is None)
                continue
            own, self._draw_fbo = self._draw_fbo, direct
            try:
                self._draw(work, view, flat, eye)
            finally:
                self._draw_fbo = own

    def _direct_framebuffer(self, fbo: moderngl.Framebuffer,
                            viewport: tuple[int, int, int, int]) -> moderngl.Framebuffer | None:
        """A framebuffer of the target's colour texture and this renderer's depth, to draw
        a view straight into, or ``None`` where the image must be copied: an LDR renderer
        without MSAA, the view covering the whole 8-bit target. The pixels are the same
        either way (the copy of an 8-bit image is exact); this saves the copy."""
        if self.samples or self.mode == "hdr":
            return None
        if viewport != (0, 0, self.width, self.height) or fbo.size != (self.width, self.height):
            return None
        colour = fbo.color_attachments
        if len(colour) != 1 or not isinstance(colour[0], moderngl.Texture):
            return None
        texture = colour[0]
        if texture.dtype != "f1" or texture.samples:
            return None
        kept = self._directs.get(id(texture))
        if kept is not None and kept[0] is texture and not isinstance(texture.mglo,
                                                                     moderngl.InvalidObject):
            return kept[1]
        if len(self._directs) >= _DIRECT_KEPT:
            self._drop_directs()
        direct = self.ctx.framebuffer([texture], self._depth)
        self._directs[id(texture)] = (texture, direct)
        return direct

    def _drop_directs(self, released: bool = False) -> None:
        """Release the kept direct framebuffers (``released``: only those whose target
        texture its owner released)."""
        for key, (texture, fbo) in list(self._directs.items()):
            if not released or isinstance(texture.mglo, moderngl.InvalidObject):
                fbo.release()
                del self._directs[key]

    def _present(self, fbo: moderngl.Framebuffer, viewport: tuple[int, int, int, int],
                 *, tonemap: bool) -> None:
        """Write the resolved image into ``fbo`` at ``viewport``: tone-mapped (HDR, lit)
        or copied as it is."""
        ctx = self.ctx
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        fbo.use()
        ctx.viewport = viewport
        self._color.use(0)
        p = self._present_prog
        p["u_hdr"].value = 0
        p["u_origin"].value = viewport[:2]
        p["u_exposure"].value = self.exposure
        p["u_operator"].value = (_TONEMAPS[self.tonemap] if tonemap and self.mode == "hdr"
                                 else _COPY)
        self._screen_vao.render(moderngl.TRIANGLES, vertices=3)

    @_in_context
    def render_linear(self, scene: Scene, view: View, *,
                      lights: FrameLights | None = None) -> NDArray[np.float32]:
        """One view's colour before display mapping, read from the renderer's own buffer,
        float32 ``(H, W, 3)``, row 0 at the top: unclamped linear in HDR mode; in LDR
        mode the clamped colour (what fixed-function GL writes) / 255. For measurements
        and tests (it waits for the GPU)."""
        pack = self.pack(scene) if lights is None else lights
        self._draw(self._frame(scene, pack), view)
        self._resolve()
        if self.mode == "ldr":
            return self._read(self._fbo, "f1").astype(np.float32) / 255.0
        return self._read(self._fbo, "f4")

    # --- lifetime ---------------------------------------------------------------------
    def gl_objects(self) -> list[tuple[str, int]]:
        """``(type name, GL name)`` of every live GL object this renderer owns (for leak
        checks; the context itself is not listed)."""
        objs: list[Any] = [*self._objects, *self._cache.objects(), *self._lit.values(),
                           *self._batch.objects(), *(fbo for _, fbo in self._directs.values())]
        if self._gpu_lists is not None:
            objs += self._gpu_lists.objects()
        if self._ubo is not None:
            objs.append(self._ubo)
        return [(type(o).__name__, int(o.glo)) for o in objs]

    def close(self) -> None:
        """Release every GL object this renderer made (and its context if it owns it)."""
        if self._closed:
            return
        self._closed = True
        # Released in this renderer's context, then the one current before is made current
        # again: a close from the garbage collector may come in the middle of another
        # renderer's frame.
        global _current
        before = _current
        if isinstance(self.ctx.mglo, moderngl.InvalidObject):  # released by its owner
            return
        make_current(self.ctx)
        self._drop_directs()
        self._cache.release()
        self._batch.release()
        if self._gpu_lists is not None:
            self._gpu_lists.release()
        for prog in self._lit.values():
            prog.release()
        self._lit.clear()
        if self._ubo is not None:
            self._ubo.release()
            self._ubo = None
        for obj in reversed(self._objects):
            obj.release()
        self._objects.clear()
        if self._owns_ctx:
            self.ctx.release()
        if (before is not None and before is not self.ctx
                and not isinstance(before.mglo, moderngl.InvalidObject)):
            make_current(before)
        elif self._owns_ctx:
            _current = None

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


def _overlap(a: tuple[int, int, int, int], b: tuple[int, int, int, int]) -> bool:
    return a[0] < b[0] + b[2] and b[0] < a[0] + a[2] and a[1] < b[1] + b[3] and b[1] < a[1] + a[3]


def _is_target(obj: object) -> bool:
    return isinstance(getattr(obj, "framebuffer", None), moderngl.Framebuffer)


__all__ = ["RenderError", "RenderOptions", "Renderer", "Target", "make_current"]
