"""Light amplification inside a Panda3D app (Ursina runs on Panda3D: pass its ``app``).

```python
from lightamp.integrations.panda3d import attach
amp = attach(base)                     # base: your ShowBase; its camera is the head
amp = attach(base, amplifier=lightamp.core.presets.helicopter(),
             gains={"searchlight": LightGains(d_min=1, d_max=10)})
amp.detach()                           # every light back to its own colour, exactly
```

**When it runs.** One task, ``"lightamp-amplify"``, at ``sort=49``: after the app's tasks
(default sort 0), intervals (20) and collisions (30), before ``igLoop`` renders (50), so the
colours drawn in frame k come from frame k's camera pose and light transforms (the
method's frame order).
One amplification per frame, for the camera node (the cyclopean eye: a stereo lens or two
stereo display regions on it share it).

**What it finds.** The ``PointLight``, ``Spotlight`` and ``DirectionalLight`` nodes under
``root`` (default ``base.render``). Lights added to, removed from or moved between the
parents of lights already found are seen at the next frame (the parent's number of
children changed); elsewhere under ``root`` a rescan finds them: a walk of ``root``'s
subtree spread over ``rescan_frames`` frames (each frame visits its share of the nodes and
checks as large a share of the lights' colours, so no frame pays for a whole rescan; a
subtree whose bounds stayed the object the last walk saw, so that nothing came or went
under it, is not walked again), and at once :meth:`PandaAmplification.refresh`. So a light added
under a new node is found within two walks (``2 × rescan_frames`` frames). Each light's
*base* colour is its ``get_color()`` when found; each frame the integration writes ``base ×
effective`` with ``set_color`` (lightamp's base intensity is 1, so ``effective`` is the gain
rule's factor). A colour the app sets itself while attached becomes the new base when the
rescan sees it (within two walks). :meth:`detach` writes every base colour back (the same
float32 values).

**Refused, by name** (logged once, listed in :attr:`PandaAmplification.problems`, left as
they are): ``AmbientLight`` (ambient light is not amplified), area lights
(``RectangleLight``, ``SphereLight``), any other light type, and a light with a negative or
non-finite colour. A light whose world direction is zero this frame (a zero scale above it)
keeps its base colour until it is usable again.

**Coordinates**, written once in :func:`to_lightamp`: Panda3D is right-handed and Z-up
with +Y forward; lightamp is right-handed and Y-up with −Z forward, so a Panda3D point or
vector ``(x, y, z)`` is lightamp's ``(x, z, −y)`` (a proper rotation, −90° about X). A
spotlight shines along its lens's view vector (+Y unless set otherwise); a
``DirectionalLight`` along its ``get_direction()``; a camera looks along its lens's view
vector (+Y by default; Ursina sets +Z, with +Y up). Each is carried to the world through
the node's net transform (rotated, scaled, nested parents), rows of Panda3D's row-vector
matrices.

**Rendering.** Panda3D's fixed-function lighting evaluates the OpenGL equation per vertex,
so lit surfaces need vertices where the light varies. Its automatic shader generator
(``setShaderAuto``) needs Cg on some drivers (not on Mesa llvmpipe headless); the lights
this module writes are the same either way.
"""

from __future__ import annotations

import logging
import math
import operator
from collections import deque
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from panda3d.core import (
    ClockObject,
    ColorBlendAttrib,
    DirectionalLight,
    Geom,
    GeomNode,
    GeomTriangles,
    GeomVertexArrayFormat,
    GeomVertexData,
    GeomVertexFormat,
    GeomVertexWriter,
    InternalName,
    Light,
    LightLensNode,
    LightNode,
    LVector3f,
    NodePath,
    PandaNode,
    PointLight,
    PTA_LMatrix4f,
    PTA_LVecBase4f,
    Spotlight,
)

from ..core.amplifier import Amplifier
from ..core.head import Head
from . import engine_kernels
from .engine_lights import EngineAttachment, EngineLights, LightGains

__all__ = ["LightGains", "PandaAmplification", "attach", "to_lightamp", "from_lightamp"]

log = logging.getLogger("lightamp.integrations.panda3d")
Array = NDArray[np.float64]


_KINDS = {PointLight: "point", Spotlight: "spot", DirectionalLight: "directional"}
_WALK_SHARE = 16                               # nodes a rescan step visits at least
_LIGHT_NODES = (LightLensNode, LightNode)      # what ``**/+LightLensNode`` and ``+LightNode`` find
_UNSUPPORTED = {"AmbientLight": "ambient light is not amplified",
                "RectangleLight": "area lights are not supported",
                "SphereLight": "area lights are not supported"}


#: Panda3D world → lightamp world, ``(x, y, z) → (x, z, −y)`` (see the module docstring),
#: as an index and a sign per column: ``v[..., AXES] * SIGNS``.
AXES, SIGNS = [0, 2, 1], np.array([1.0, 1.0, -1.0])     # back: v[..., AXES] * SIGNS[AXES]


#: Right-multiplying a Panda3D row-vector 4×4 by this gives its rows' xyz in lightamp's frame.
_TO_LIGHTAMP = np.zeros((4, 3))
_TO_LIGHTAMP[AXES, [0, 1, 2]] = SIGNS


def to_lightamp(v: ArrayLike) -> Array:
    """Panda3D points or vectors ``(..., 3)`` in lightamp's frame: ``(x, z, −y)``."""
    return np.asarray(v, np.float64)[..., AXES] * SIGNS


def from_lightamp(v: ArrayLike) -> Array:
    """lightamp points or vectors ``(..., 3)`` in Panda3D's frame: ``(x, −z, y)``."""
    return np.asarray(v, np.float64)[..., AXES] * SIGNS[AXES]


def _local_axis(node: Any, kind: str) -> tuple[float, float, float]:
    """The axis a light shines along in its own frame: a ``DirectionalLight``'s direction,
    a spotlight's lens view vector (+Y unless the app set another, as Ursina does)."""
    if kind == "directional":
        return tuple(node.getDirection())
    if kind == "spot":
        return tuple(node.getLens().getViewVector())
    return (0.0, 1.0, 0.0)




_THIS = operator.attrgetter("this")             # a Panda3D object's C++ pointer
_VIEW, _UP = LVector3f(0, 1, 0), LVector3f(0, 0, 1)     # a lens's default axes


def _matrices(mats: list[Any]) -> NDArray[np.float64]:
    """Panda3D ``LMatrix4f`` objects as one ``(N, 4, 4)`` array (through one PTA)."""
    if not mats:
        return np.zeros((0, 4, 4))
    return np.asarray(PTA_LMatrix4f(mats), np.float64)


class PandaAmplification(EngineAttachment):
    """The amplifier attached to a Panda3D app (see the module docstring); made by
    :func:`attach`.

    Attributes
    ----------
    amplifier
        the :class:`~lightamp.core.Amplifier` run each frame (rules, gains,
        ``max_gain``, ``rise_s``/``fall_s``, presets).
    gaze
        ``None`` (the camera's forward axis), a unit direction in Panda3D world
        coordinates, or a callable returning one each frame (an eye tracker).
    paths
        the light NodePaths amplified, in the light set's order.
    factor
        this frame's effective/base per light (same order).
    problems
        light name → why it is refused or left at its base.
    frames
        amplifications run (one per rendered frame).
    """

    def __init__(self, base: Any, camera: NodePath | None, amplifier: Amplifier | None,
                 gains: Mapping[str, LightGains] | None, root: NodePath | None, sort: int,
                 rescan_frames: int, gaze: ArrayLike | Callable[[], ArrayLike] | None) -> None:
        super().__init__(amplifier, gains, rescan_frames, gaze)
        self.base = base
        self.camera: NodePath = camera if camera is not None else base.cam
        self.root: NodePath = root if root is not None else base.render
        self.paths: list[NodePath] = []
        self._lights: list[Any] = []                 # the light nodes (set_color)
        self._keys: list[int] = []                   # their C++ pointers
        self._found_sorted: list[int] = []           # every light node found, refused too
        #: the lights refused for their colour, with it: looked at each frame
        self._colour_refused: list[tuple[Any, tuple[float, ...]]] = []
        #: the spread rescan (see _walk_step): nodes left to visit, light keys found
        self._walk_stack: list[Any] = []
        self._walk_found: list[int] = []
        self._walk_seen = 0
        self._walk_size = 1                          # nodes the last walk visited
        self._walk_budget = 1
        self._colour_at = 0                          # the next light whose colour to check
        self._walk_wait = 0                          # frames until the next step
        self._walk_steps_left = 0                    # steps this walk planned, left
        #: node key → (its bounds, the light keys under it) from the last walk, and the
        #: same being kept by this one (see _keep)
        self._walk_held: dict[int, tuple[Any, list[int]]] = {}
        self._walk_kept: dict[int, tuple[Any, list[int]]] = {}
        self._base = np.zeros((0, 4))                # base RGBA per light
        self._rgba = np.zeros((0, 4))                # RGBA last written (float32 rows)
        #: every light node seen (by its C++ pointer) → (node, base colour)
        self._known: dict[int, tuple[Any, tuple[float, ...]]] = {}
        self._beams: list[tuple[NodePath, NodePath]] = []
        self._head: Head | None = None
        self._head_state: Any = None                 # the camera's net state of _head
        self._view, self._up = LVector3f(_VIEW), LVector3f(_UP)   # its lens's axes
        self._default_axes = True
        self._lens_of: NodePath | None = None       # the camera whose _get_lens this is
        self._get_lens: Callable[[], Any] | None = None
        self.refresh()
        self._task = base.taskMgr.add(self._step_task, "lightamp-amplify", sort=sort)
        self.attached = True

    # --- finding lights --------------------------------------------------------------
    def refresh(self) -> None:
        """Find the root's lights again (added, removed, recoloured by the app): what the
        rescan calls when it saw a change."""
        found = (list(self.root.findAllMatches("**/+LightLensNode"))
                 + list(self.root.findAllMatches("**/+LightNode")))
        if not self.root.isEmpty() and _is_light(self.root.node()):
            found.insert(0, self.root)
        keys = [p.node().this for p in found]      # the C++ nodes (wrappers are new)
        paths, kinds, names, bases, local, now = [], [], [], [], [], []
        self._colour_refused = []
        last = dict(zip(self._keys, self._written_f32().tolist(), strict=True))
        seen = set()
        for path, key in zip(found, keys, strict=True):
            if key in seen:
                continue
            seen.add(key)
            node = path.node()
            name = node.getName() or type(node).__name__
            kind = _KINDS.get(type(node))
            if kind is None:
                self._refuse(name, _UNSUPPORTED.get(type(node).__name__,
                                                    f"{type(node).__name__} is not supported"))
                continue
            colour = tuple(node.getColor())
            if key in last and colour != tuple(last[key]):
                self._known.pop(key, None)          # the app set a colour: the new base
            base_colour = self._known.get(key, (node, colour))[1]
            if not all(math.isfinite(c) and c >= 0 for c in base_colour[:3]):
                self._refuse(name, f"colour must be finite and ≥ 0, got {base_colour[:3]}")
                self._colour_refused.append((node, colour))
                continue
            self._known[key] = (node, base_colour)
            self.refused.pop(name, None)
            paths.append(path)
            kinds.append(kind)
            names.append(name)
            bases.append(base_colour)
            local.append(_local_axis(node, kind))
            now.append(colour)
        self._found_sorted = sorted(keys)
        self._walk_stack = []                        # the next walk starts afresh
        self._walk_size = 1 if self.root.isEmpty() else self.root.countNumDescendants() + 1
        # lights grouped by parent (each parent's net transform read once, its lights a
        # contiguous block: see _read_geometry), in the order found within a group
        parent_paths = [p.getParent() for p in paths]
        where: dict[int, int] = {}
        self._parents: list[NodePath] = []
        for pp in parent_paths:
            if pp.node().this not in where:
                where[pp.node().this] = len(self._parents)
                self._parents.append(pp)
        group = [where[pp.node().this] for pp in parent_paths]
        order = sorted(range(len(paths)), key=group.__getitem__)
        paths, kinds, names, bases, local, now = (
            [seq[i] for i in order] for seq in (paths, kinds, names, bases, local, now))
        self._group_list = [group[i] for i in order]
        self._group_of = np.array(self._group_list, np.intp).reshape(-1)
        first = np.arange(len(self._parents))
        self._blocks = list(zip(np.searchsorted(self._group_of, first, "left").tolist(),
                                np.searchsorted(self._group_of, first, "right").tolist(),
                                strict=True))
        self.paths, self._lights = paths, [p.node() for p in paths]
        n = len(paths)
        self._parent_nodes = [p.node() for p in self._parents]
        #: per parent: its number of children and the light nodes among them (refused
        #: too), which a changed number of children is checked against (see _restructured)
        self._child_counts = list(map(PandaNode.getNumChildren, self._parent_nodes))
        under: dict[int, list[int]] = {k: [] for k in where}
        for path, key in zip(found, keys, strict=True):
            parent = path.getParent()
            if not parent.isEmpty() and parent.node().this in under:
                under[parent.node().this].append(key)
        self._light_children = [sorted(under[p.this]) for p in self._parent_nodes]
        self._local_states: list[Any] = []            # held: see _read_geometry
        self._parent_states: list[Any] = []
        self._bound_keys: list[int] = []
        self._origin_local = np.zeros((n, 4))         # origin in the parent's frame (x,y,z,1)
        self._axis_local = np.zeros((n, 3))           # shining axis in the parent's frame
        self._world_position = np.zeros((n, 3))        # lightamp's frame
        self._world_direction = np.zeros((n, 3))
        #: each light's colour as written, one float32 row per light (Panda3D keeps colours
        #: as float32) in one array: numpy fills the rows, and each light's row is passed to
        #: its set_color through a wrapper made once (a view of its row)
        rgba_rows = PTA_LVecBase4f.emptyArray(n)
        self._rgba = np.asarray(rgba_rows).reshape(n, 4)
        self._rows = list(rgba_rows)
        self._rgba_rows = rgba_rows                   # held: the wrappers view its memory
        self._keys = [node.this for node in self._lights]
        self._index = {key: i for i, key in enumerate(self._keys)}
        self._base = np.array(bases, np.float64).reshape(-1, 4)
        self._base_rgb = self._base[:, :3].T.copy()    # (3, N): the factor broadcasts
        self._rgba[:] = np.array(now, np.float64).reshape(-1, 4)   # what each light has
        self._rgba[:, 3] = self._base[:, 3]           # written with its base's alpha
        self._rgb = self._rgba[:, :3].T                # (3, N), a view of the rows
        #: the factor each light's colour was last written with; NaN (unknown: a light may
        #: hold an earlier factor's colour) until the next frame writes every light
        self._written = np.full(n, np.nan)
        self._changed = np.zeros(n, np.intp)          # work: the lights to write
        self._local_dir = np.array(local, np.float64).reshape(-1, 3)
        self.lights = EngineLights(names, kinds, self.gains, self.amplifier)
        self.factor = np.ones(len(paths))

    def _written_f32(self) -> NDArray[np.float64]:
        """The RGBA last written per light, as Panda3D keeps it (float32)."""
        return self._rgba.astype(np.float64)

    # --- each frame ------------------------------------------------------------------
    def _step_task(self, task: Any) -> int:
        self.step(float(ClockObject.getGlobalClock().getDt()))
        return task.cont

    def head(self) -> Head:
        """This frame's head: the camera's net position and lens axes (view along, up), in
        lightamp's frame, and the gaze (if any). The same camera state, lens axes and no
        app gaze: last frame's head (a ``Head`` is a value)."""
        camera = self.camera
        state = camera.getNetTransform()
        if camera is not self._lens_of:             # its node's lens getter, looked up once
            node = camera.node()
            self._get_lens = getattr(node, "getLens", None)
            self._lens_of = camera
        lens = self._get_lens() if self._get_lens is not None else None
        view = lens.getViewVector() if lens else _VIEW
        up = lens.getUpVector() if lens else _UP
        gaze = self._app_gaze()
        if view != self._view or up != self._up:       # the lens's axes: copies kept
            self._view, self._up = LVector3f(view), LVector3f(up)
            self._default_axes = view == _VIEW and up == _UP
            self._head_state = None
        if gaze is None and state == self._head_state:
            return self._head
        g = None if gaze is None else to_lightamp(gaze)
        try:
            if (self._default_axes and not state.hasNonzeroShear()
                    and (state.hasIdentityScale() or (state.hasUniformScale()
                                                      and state.getUniformScale() > 0))):
                # a rotation and a positive scale: Panda3D's own quaternion (r, i, j, k)
                # of the camera's +Y-forward, +Z-up frame is the head's, axes converted
                px, py, pz = state.getPos()
                r, i, j, k = state.getQuat()
                if g is None and math.isfinite(px + py + pz + r + i + j + k):
                    head = Head._trusted(px, pz, -py, i, k, -j, r)   # all finite: checked
                else:
                    head = Head((px, pz, -py), (i, k, -j, r), g)
            else:                                   # sheared, mirrored or another lens axis
                mat = state.getMat()
                px, py, pz = mat.getRow3(3)
                fx, fy, fz = mat.xformVec(view)
                ux, uy, uz = mat.xformVec(up)
                n = math.sqrt(fx * fx + fy * fy + fz * fz)
                if not (math.isfinite(n + px + py + pz + ux + uy + uz) and n > 1e-12):
                    raise ValueError("has a zero or non-finite pose")
                head = Head.looking((px, pz, -py), (fx, fz, -fy), (ux, uz, -uy), g)
        except ValueError as exc:
            raise ValueError(f"lightamp: camera: {exc}") from None
        self._head, self._head_state = head, (state if gaze is None else None)
        return head

    def step(self, dt: float = 1 / 60) -> NDArray[np.float64]:
        """Read the lights and camera, amplify once, write the colours; the task calls it
        each frame (call it yourself only for a frame you render without ``taskMgr``)."""
        if self._walk_step() or self._colour_refused and any(
                tuple(node.getColor()) != colour for node, colour in self._colour_refused):
            self.refresh()                       # lights added, removed or recoloured
        try:
            moved = self._read_geometry()
        except (AssertionError, _Restructured):  # a parent removed, or lights under it
            self.refresh()
            moved = self._read_geometry()
        if moved:                                # else the set already holds them
            self.lights.place(self._world_position, self._world_direction)
        factor = self._amplify(dt)
        if factor is None:
            return self.factor
        self._write(factor)
        self.factor = factor
        self.frames += 1
        for beam, light in self._beams:
            i = self._index.get(light.node().this)
            f = 1.0 if i is None else float(factor[i])
            beam.setColorScale(f, f, f, 1.0)
        return factor

    def _read_geometry(self) -> bool:
        """This frame's world positions and directions (lightamp's frame) into
        ``self._world_position`` and ``_world_direction``; whether any changed since the
        last call.

        Panda3D recomputes a net transform per query once anything in the graph moved
        (about 10 µs a light), so each light's *local* transform (``PandaNode`` keeps it:
        no path walk) is carried through its parent's net transform, read once per distinct
        parent: each light keeps its origin and axis in its parent's frame, and a parent's
        block of lights goes to the world in two matrix products.

        What changed is found without a call per light where nothing under a parent moved:
        a transform set under a node marks that node's bounds stale until someone (the
        cull pass, a collision pass) computes them anew, as a new object; so a parent whose
        bounds are not stale and are the object held from the last frame has no light
        whose transform changed. Under the others each light's ``TransformState`` is
        compared with the one held (equal for the same shared state or the same
        transform), and its number of children with the one held: a light added, removed
        or moved to another parent changes it (:class:`_Restructured`: found again). Two
        lights swapping parents in one frame keep both numbers: seen by the rescan."""
        # a parent's bounds: None while stale (something under it changed and nobody has
        # computed them yet: not forced here, the frame's cull pass does it), else the
        # volume object, which is new once they were computed again
        bounds = [None if node.isBoundsStale() else node.getBounds()
                  for node in self._parent_nodes]
        bound_keys = [None if b is None else b.this for b in bounds]
        parents = list(map(NodePath.getNetTransform, self._parents))
        parents_same = parents == self._parent_states
        local = self._local_states
        if len(local) != len(self._lights):
            local = list(map(PandaNode.getTransform, self._lights))
            moved = list(range(len(local)))
            blocks = set(range(len(parents)))
        else:
            stale = [j for j, (a, b) in enumerate(zip(bound_keys, self._bound_keys,
                                                      strict=True)) if a is None or a != b]
            if not stale and parents_same:
                return False
            for j in stale:                          # children added or removed under it
                if (PandaNode.getNumChildren(self._parent_nodes[j]) != self._child_counts[j]
                        and self._restructured(j)):
                    raise _Restructured
            moved: list[int] = []
            for j in stale:                          # re-read those parents' lights
                lo, hi = self._blocks[j]
                now = list(map(PandaNode.getTransform, self._lights[lo:hi]))
                before = local[lo:hi]
                if now != before:
                    moved += [lo + i for i, (a, b) in enumerate(zip(now, before, strict=True))
                              if a != b]
                    local[lo:hi] = now
            blocks = set() if parents_same else {
                j for j, (a, b) in enumerate(zip(parents, self._parent_states, strict=True))
                if a != b}
            blocks.update(map(self._group_list.__getitem__, moved))
        self._held_bounds, self._bound_keys = bounds, bound_keys   # held: no reused pointer
        self._local_states, self._parent_states = local, parents
        if not blocks:
            return False
        if moved:
            m = _matrices([local[i].getMat() for i in moved])
            self._origin_local[moved] = m[:, 3]
            self._axis_local[moved] = np.einsum("ni,nij->nj", self._local_dir[moved],
                                                m[:, :3, :3])
        position, direction = self._world_position, self._world_direction
        order = sorted(blocks)
        # the parents' rows, columns in lightamp's axis order with their signs
        to_world = _matrices([parents[j].getMat() for j in order]) @ _TO_LIGHTAMP
        for j, m in zip(order, to_world, strict=True):
            lo, hi = self._blocks[j]
            np.matmul(self._origin_local[lo:hi], m, out=position[lo:hi])
            np.matmul(self._axis_local[lo:hi], m[:3], out=direction[lo:hi])
        return True

    def _restructured(self, j: int) -> bool:
        """Whether the light nodes among parent ``j``'s children changed (its number of
        children did); else the new number is kept (other nodes came or went)."""
        node = self._parent_nodes[j]
        now = sorted(c.this for c in node.getChildren() if isinstance(c, _LIGHT_NODES))
        if now != self._light_children[j]:
            return True
        self._child_counts[j] = node.getNumChildren()
        return False

    def _walk_step(self) -> bool:
        """A share of the rescan: the next nodes of a depth-first walk of the root's
        subtree, and as large a share of the lights' colours. A walk takes ``steps`` steps
        of at least ``_WALK_SHARE`` nodes each (fewer steps for small scenes: a step's cost
        is mostly its fixed part), one every ``rescan_frames // steps`` frames, so it ends
        within about ``rescan_frames`` frames and no frame pays for all of it; a walk
        larger than the last one does the rest in doubling steps, one a frame. A subtree
        whose bounds are the object they were when the last walk left it is not walked:
        its lights are taken from that walk (see :meth:`_keep`). Whether it found a
        change: a light whose colour is not the one written (the app set it), or, at the
        walk's end, light nodes other than those found (added or removed anywhere under the
        root). Stashed nodes are not walked, as ``findAllMatches`` does not find them."""
        if self._walk_wait:
            self._walk_wait -= 1
            return False
        steps = max(1, min(self.rescan_frames, -(-self._walk_size // _WALK_SHARE)))
        self._walk_wait = self.rescan_frames // steps - 1
        n = len(self._lights)
        if n:                                        # the colours, a slice a step
            lo = self._colour_at if self._colour_at < n else 0
            hi = lo + -(-n // steps)
            self._colour_at = hi
            if list(map(Light.getColor, self._lights[lo:hi])) != self._rows[lo:hi]:
                return True
        stack = self._walk_stack
        if not stack:                                # a new walk, from the root itself
            if self.root.isEmpty():
                return False
            stack.append([(self.root.node(),), 0, None, 0])
            self._walk_found, self._walk_seen, self._walk_kept = [], 0, {}
            self._walk_budget = max(_WALK_SHARE, -(-self._walk_size // steps))
            self._walk_steps_left = steps
        found, held, kept = self._walk_found, self._walk_held, self._walk_kept
        count, child = PandaNode.getNumChildren, PandaNode.getChild   # unbound: no lookup
        visits = 0
        while stack and visits < self._walk_budget:
            top = stack[-1]               # [node, its next child, its bounds, found from]
            parent, i = top[0], top[1]
            if type(parent) is tuple:                # the root
                node = parent[0] if not i else None
            else:                                    # counted again: the app may have
                node = child(parent, i) if i < count(parent) else None   # removed some
            if node is None:                         # a subtree done: its lights kept
                stack.pop()                          # with its bounds if they held
                if type(parent) is not tuple:
                    self._keep(parent, top[2], top[3])
                continue
            top[1] = i + 1
            visits += 1
            key = _THIS(node)
            if isinstance(node, _LIGHT_NODES):
                found.append(key)
            if count(node):
                bounds = None if node.isBoundsStale() else node.getBounds()
                last = held.get(key)
                if bounds is not None and last is not None and last[0].this == bounds.this:
                    found.extend(last[1])            # nothing came or went under it
                    kept[key] = last
                else:
                    stack.append([node, 0, bounds, len(found)])
        self._walk_seen += visits
        self._walk_steps_left -= 1
        if stack:
            if self._walk_steps_left <= 0:           # larger than the last walk: the
                self._walk_budget *= 2               # rest in doubling steps, each frame
                self._walk_wait = 0
            return False
        self._walk_size = max(self._walk_seen, 1)
        self._walk_held = kept
        return sorted(found) != self._found_sorted

    def _keep(self, node: Any, bounds: Any, start: int) -> None:
        """A walked subtree's light nodes, kept with its bounds for the next walk: while a
        node's bounds stay that object (held: its address is not reused), nothing was
        added, removed or moved under it (any change marks them stale; computing them
        again makes a new object), so the next walk takes its lights from here."""
        if bounds is not None and not node.isBoundsStale() and (
                node.getBounds().this == bounds.this):
            self._walk_kept[_THIS(node)] = (bounds, self._walk_found[start:])

    def _write(self, factor: NDArray[np.float64]) -> None:
        """``set_color(base × factor)`` for the lights whose factor changed, each light's
        colour passed through its float32 row (see :meth:`refresh`)."""
        k = engine_kernels.colours(self._base_rgb, factor, self._written, self._rgba,
                                   self._changed)
        if not k:
            return
        if k == len(self._lights):
            nodes, rows = self._lights, self._rows
        else:
            pick = operator.itemgetter(*self._changed[:k].tolist())
            nodes, rows = (pick(self._lights), pick(self._rows)) if k > 1 else (
                (pick(self._lights),), (pick(self._rows),))
        # map over the unbound method: no Python frame per light
        deque(map(Light.setColor, nodes, rows), maxlen=0)

    # --- beams and detaching -----------------------------------------------------------
    def add_beam(self, light: NodePath, *, length: float = 30.0, radius: float | None = None,
                 alpha: float = 0.25, segments: int = 24, rings: int = 8) -> NodePath:
        """A visible beam on a spotlight: an additive cone from the lamp along its lens +Y,
        depth-tested without depth writes, fading from ``alpha`` at the lamp to 0 at
        ``length`` (metres); ``radius`` at the far end defaults to ``length · tan(cutoff)``.
        Its brightness follows the light's effective/base each frame (a colour scale), up
        to ``1 / alpha`` times its base (4× at 0.25): GL clamps colours to 1 above it."""
        node = light.node()
        if not isinstance(node, Spotlight):
            raise ValueError(f"lightamp: add_beam needs a Spotlight, got {type(node).__name__} "
                             f"{node.getName()!r}")
        if not (length > 0 and math.isfinite(length)):
            raise ValueError(f"lightamp: beam length must be > 0, got {length}")
        if radius is None:
            radius = length * math.tan(math.radians(node.getLens().getFov()[0] / 2))
        colour = tuple(node.getColor())[:3]
        peak = max(max(colour), 1e-9)
        beam = light.attachNewNode(_cone(length, radius, [c / peak for c in colour], alpha,
                                         segments, rings))
        beam.setAttrib(ColorBlendAttrib.make(ColorBlendAttrib.MAdd,
                                             ColorBlendAttrib.OIncomingAlpha,
                                             ColorBlendAttrib.OOne))
        beam.setDepthWrite(False)
        beam.setDepthTest(True)
        beam.setLightOff(1)
        beam.setTwoSided(True)
        beam.setBin("fixed", 100)
        beam.setColorScale(1, 1, 1, 1)
        self._beams.append((beam, light))
        return beam

    def detach(self) -> None:
        """Stop amplifying and write every light's base colour back exactly."""
        if not self.attached:
            return
        self.base.taskMgr.remove(self._task)
        for node, colour in self._known.values():
            node.setColor(colour)
        for beam, _light in self._beams:
            if not beam.isEmpty():
                beam.setColorScale(1, 1, 1, 1)
        self.attached = False


class _Restructured(Exception):
    """Light nodes came or went under a parent of the lights found: find them again."""


def _is_light(node: Any) -> bool:
    return hasattr(node, "getColor") and type(node).__name__.endswith("Light")


def _cone(length: float, radius: float, rgb: list[float], alpha: float, segments: int,
          rings: int) -> GeomNode:
    """A cone along +Y from the origin (apex) to ``length``, open at the far end. Its
    vertex colours are ``rgb · alpha`` (float32) with alpha falling linearly from 1 to 0:
    the blend (colour × alpha) draws ``rgb · alpha · (1 − t)``, and a colour scale up to
    ``1 / alpha`` brightens it before fixed-function GL clamps colours to 1."""
    array = GeomVertexArrayFormat()
    array.addColumn(InternalName.getVertex(), 3, Geom.NTFloat32, Geom.CPoint)
    array.addColumn(InternalName.getColor(), 4, Geom.NTFloat32, Geom.CColor)
    fmt = GeomVertexFormat.registerFormat(GeomVertexFormat(array))
    vdata = GeomVertexData("beam", fmt, Geom.UHStatic)
    vertex, color = GeomVertexWriter(vdata, "vertex"), GeomVertexWriter(vdata, "color")
    for r in range(rings + 1):
        t = r / rings
        for s in range(segments):
            a = 2 * math.pi * s / segments
            vertex.addData3(radius * t * math.cos(a), length * t, radius * t * math.sin(a))
            color.addData4(*(c * alpha for c in rgb), 1 - t)
    tris = GeomTriangles(Geom.UHStatic)
    for r in range(rings):
        for s in range(segments):
            a, b = r * segments + s, r * segments + (s + 1) % segments
            tris.addVertices(a, b, a + segments)
            tris.addVertices(b, b + segments, a + segments)
    geom = Geom(vdata)
    geom.addPrimitive(tris)
    node = GeomNode("lightamp-beam")
    node.addGeom(geom)
    return node


def attach(base: Any, camera: NodePath | None = None, *, amplifier: Amplifier | None = None,
           gains: Mapping[str, LightGains] | None = None, root: NodePath | None = None,
           sort: int = 49, rescan_frames: int = 30,
           gaze: ArrayLike | Callable[[], ArrayLike] | None = None) -> PandaAmplification:
    """Attach light amplification to a running ``ShowBase`` (see the module docstring).

    ``camera`` is the head (default ``base.cam``); ``gains`` per light name; ``sort`` the
    task's place in the frame (after the app's tasks, before ``igLoop`` at 50)."""
    if not 0 < sort < 50:
        raise ValueError(f"lightamp: sort must be between the app's tasks and igLoop "
                         f"(0 < sort < 50), got {sort}")
    return PandaAmplification(base, camera, amplifier, gains, root, sort, rescan_frames, gaze)
