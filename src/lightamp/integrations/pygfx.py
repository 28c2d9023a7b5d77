"""Light amplification inside a pygfx app.

```python
from lightamp.integrations.pygfx import attach
amp = attach(scene, camera, renderer=renderer)   # runs before each renderer.render frame
amp = attach(scene, camera)                      # or call amp.update() before rendering
amp.detach()                                     # every light back to its own intensity
```

**When it runs.** With ``renderer=``, on the renderer's ``before_render`` event, which
pygfx dispatches once per frame (the first ``render`` after a flush) before it reads the
lights, after the app has moved things: frame k's intensities come from frame k's camera
pose (the method's frame order). Several ``render`` calls into one frame (two eye
cameras, side by side) share that one amplification. Without a renderer, call
:meth:`PygfxAmplification.update` yourself before ``renderer.render``.

**The head** is ``camera``'s world pose: any ``WorldObject`` looking down its −Z with +Y
up (a camera, or for stereo the group that carries both eye cameras; note that pygfx's
``look_at`` turns a camera's −Z but a plain group's +Z toward the target). pygfx's world is
lightamp's (right-handed, +Y up, metres, −Z forward), so no conversion is needed.

**What it finds.** The ``PointLight``, ``SpotLight`` and ``DirectionalLight`` objects in
``scene``, found again within ``rescan_frames`` updates of being added or removed (each
update compares a share of the scene's children lists with copies: no walk of the scene,
no frame paying for all of it) and by :meth:`refresh`. A spot or directional light shines
from its world position toward its ``target``'s world position (pygfx's convention; a
light whose parent is a camera shines along the camera's −Z, as pygfx does). The *base*
is each light's ``intensity`` when found; a value the app sets while attached is seen at
the next update and becomes the new base. Each frame the integration writes ``base ×
effective`` (lightamp's base is 1, so ``effective`` is the factor) into the light's
uniform record, where pygfx's renderer reads it, for the lights whose factor changed, in
one compiled pass: while attached, each light's record is a row of a table the
integration holds (pygfx's ``Buffer.set_data``; see :meth:`PygfxAmplification._adopt`).
Positions and directions are recomputed only for lights and targets that moved (their
own, or a parent's, stamp: see :class:`_WorldPoints`). :meth:`detach` gives every light
its own record back, at its base, exactly.

**Refused, by name** (logged once, listed in ``problems``, left as they are):
``AmbientLight`` (not amplified), other light types, negative or non-finite intensity or
colour, a uniform record not as pygfx makes it. A light whose direction is zero this
frame (its target at its own position) keeps its base until it is usable again.
"""

from __future__ import annotations

import logging
import math
import operator
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np
import pygfx as gfx
import pylinalg as la
from numpy.typing import ArrayLike, NDArray

from ..core.amplifier import Amplifier
from ..core.head import Head
from . import engine_kernels, pygfx_kernels
from .engine_lights import EngineAttachment, EngineLights, LightGains

__all__ = ["LightGains", "PygfxAmplification", "attach", "beam", "place_beam"]

_LAST_MODIFIED = operator.attrgetter("last_modified")
log = logging.getLogger("lightamp.integrations.pygfx")
Array = NDArray[np.float64]

_IDENTITY = np.eye(4)
_KINDS = {gfx.PointLight: "point", gfx.SpotLight: "spot", gfx.DirectionalLight: "directional"}


class PygfxAmplification(EngineAttachment):
    """The amplifier attached to a pygfx scene (see the module docstring); made by
    :func:`attach`.

    Attributes
    ----------
    amplifier
        the :class:`~lightamp.core.Amplifier` run each frame.
    gaze
        ``None`` (the camera's −Z), a unit world direction, or a callable giving one.
    lights_found
        the pygfx lights amplified, in the light set's order.
    factor
        this frame's effective/base per light.
    problems
        light name → why it is refused or left at its base.
    frames
        amplifications run.
    """

    def __init__(self, scene: gfx.WorldObject, camera: gfx.WorldObject,
                 amplifier: Amplifier | None, gains: Mapping[str, LightGains] | None,
                 renderer: Any, rescan_frames: int,
                 gaze: ArrayLike | Callable[[], ArrayLike] | None) -> None:
        super().__init__(amplifier, gains, rescan_frames, gaze)
        self.scene, self.camera = scene, camera
        self.lights_found: list[gfx.Light] = []
        self._known: dict[int, tuple[gfx.Light, float]] = {}   # id → (light, base)
        self._written = np.zeros(0)
        self._value_refused: list[gfx.Light] = []   # refused for values (may change)
        self._app = 0                                # lights the app set (last write)
        self._scan_at = 0                            # where the spread rescan goes on
        self._ours: dict[int, tuple[Any, Any, int]] = {}   # light id → (our view, table, row)
        self._original: dict[int, tuple[gfx.Light, Any]] = {}   # → pygfx's own record
        self._nodes: list[gfx.WorldObject] = []      # the scene's objects as last seen,
        self._node_worlds: list[Any] = []            # their world transforms
        self._node_children: list[list[Any]] = []    # and copies of their children lists
        self._beams: list[tuple[gfx.Mesh, gfx.Light, NDArray[np.float32]]] = []
        self._last_time: float | None = None
        self._head: Head | None = None
        self._head_stamp: int | None = None           # the camera's world stamp of _head
        self._parent_seen: Any = None                 # the camera's parent, its world stamp,
        self._parent_stamp: int | None = None         # and whether that world is the identity
        self._parent_identity = False
        self.refresh()
        self.renderer = renderer
        if renderer is not None:
            renderer.add_event_handler(self._before_render, "before_render")
        self.attached = True

    # --- finding lights --------------------------------------------------------------
    def refresh(self) -> None:
        """Find the scene's lights again (added, removed, changed by the app): what the
        spread rescan (see :meth:`_rescan_step`) calls when it saw a change."""
        nodes = list(self.scene.iter())
        every = [obj for obj in nodes if isinstance(obj, gfx.Light)]
        self._track(nodes)
        last = {id(light): w for light, w in
                zip(self.lights_found, self._written.tolist(), strict=True)}
        found, kinds, names, bases, records = [], [], [], [], []
        dtypes: dict[str, np.dtype] = {}
        self._value_refused = []
        for obj in every:
            name = obj.name or f"{type(obj).__name__}#{obj.id}"
            kind = _KINDS.get(type(obj))
            if kind is None:
                self._refuse(name, "ambient light is not amplified"
                             if isinstance(obj, gfx.AmbientLight)
                             else f"{type(obj).__name__} is not supported")
                continue
            intensity = obj.intensity
            if id(obj) in last and intensity != last[id(obj)]:
                self._known.pop(id(obj), None)      # the app set it: the new base
            base = self._known.get(id(obj), (obj, intensity))[1]
            record = obj.uniform_buffer.data
            why = (_values_refused(record, base) if _usable_record(record, dtypes, kind)
                   else "its uniform record is not the one pygfx makes for it")
            if why is not None:
                self._refuse(name, why)
                self._value_refused.append(obj)
                continue
            self._known[id(obj)] = (obj, base)
            self.refused.pop(name, None)
            records.append(record)
            found.append(obj)
            kinds.append(kind)
            names.append(name)
            bases.append(base)
        kept = set(map(id, found))
        for light in self.lights_found:              # gone or refused: as it was
            if id(light) not in kept:
                ours = id(light) in self._known and light.intensity == last[id(light)]
                self._release(light)
                if ours:
                    light.intensity = self._known[id(light)][1]
        self.lights_found = found
        self._base = np.array(bases, np.float64)
        #: each light's intensity as its record holds it after our last write (float32;
        #: the app's own write differs), the factor it was written with (NaN: unknown,
        #: e.g. after a refresh, so the next update writes every light), and where
        #: its record lives (see :meth:`_adopt`)
        self._records, self._groups = self._adopt(found, kinds, records)
        self._written = np.array([r["intensity"] for r in self._records], np.float32)
        self._written_factor = np.full(len(found), np.nan)
        self._changed = np.zeros(len(found), np.intp)     # work: the lights the app set
        self._oriented = [i for i, k in enumerate(kinds) if k != "point"]
        self._on_camera = [i for i in self._oriented if isinstance(found[i].parent, gfx.Camera)]
        aimed = [i for i in self._oriented if i not in self._on_camera]
        n = len(found)
        self._points = _WorldPoints(found + [found[i].target for i in aimed], aimed,
                                    list(range(n, n + len(aimed))), n)
        self._position = self._points.position[:n]
        self._direction = self._points.direction
        self.lights = EngineLights(names, kinds, self.gains, self.amplifier)
        self.factor = np.ones(n)
        self._since_scan = self._scan_at = 0

    def _adopt(self, found: list[gfx.Light], kinds: list[str], records: list[Any]
               ) -> tuple[list[Any], list[tuple[NDArray[np.float32], NDArray[np.intp],
                                                NDArray[np.intp]]]]:
        """Each light's uniform record moved, once, into a table of records we own.

        pygfx 0.17 reads a light's values from its record when it draws: the renderer's
        light state (``renderers/wgpu/engine/renderstate.py``, ``prepare_for_draw``)
        copies each light's ``uniform_buffer.data`` into its own lights buffer every frame
        ("These buffers are not actually used directly but copied to the renderstate's
        buffer"); the light's own buffer never gets a GPU counterpart, so the
        ``intensity`` setter's ``update_full`` marks nothing that is read. So a light's
        record is copied into a row of a table (one per kind of light and per refresh
        that found new lights) and the light's buffer is pointed at that row (pygfx's
        public ``Buffer.set_data``: a 0-d view, same type and size; ~0.2 ms a light, as
        numpy parses the record's buffer format, so a light already in a table stays in
        it): the light and pygfx read and write it as before, and the integration reads
        and writes intensities as one strided float32 column per table, in compiled
        passes, in memory it holds. :meth:`detach` (and a light leaving the scene) copies
        the row back into pygfx's own record and points the buffer at it again; a record
        the app sets itself is seen by the spread rescan (a refresh adopts it). More than
        ``_MAX_TABLES`` tables in use: all lights are moved into fresh ones.

        Returns the records (our views) and per table its intensity column and its
        lights' rows and indices."""
        views = list(records)
        mine = [self._ours.get(id(light)) for light in found]
        fresh = [i for i, m in enumerate(mine) if m is None or m[0] is not records[i]]
        if len({id(m[1]) for m in mine if m is not None}) > _MAX_TABLES:
            fresh = list(range(len(found)))          # too many tables: all into new ones
        for kind in ("point", "spot", "directional"):
            at = [i for i in fresh if kinds[i] == kind]
            if not at:
                continue
            table = np.empty(len(at), records[at[0]].dtype)
            for r, i in enumerate(at):
                light, record = found[i], records[i]
                table[r] = record
                if mine[i] is None or mine[i][0] is not record:   # pygfx's or the app's
                    self._original[id(light)] = (light, record)
                views[i] = table[r:r + 1].reshape(())
                self._ours[id(light)] = (views[i], table, r)
                light.uniform_buffer.set_data(views[i])
        groups: dict[int, tuple[Any, list[int], list[int]]] = {}
        for i, light in enumerate(found):
            _view, table, r = self._ours[id(light)]
            group = groups.setdefault(id(table), (table, [], []))
            group[1].append(r)
            group[2].append(i)
        return views, [(table["intensity"], np.array(rows, np.intp), np.array(at, np.intp))
                       for table, rows, at in groups.values()]

    def _release(self, light: gfx.Light) -> None:
        """Give a light its own record back (our row's values copied into it)."""
        mine = self._ours.pop(id(light), None)
        original = self._original.pop(id(light), None)
        if mine is not None and original is not None and light.uniform_buffer.data is mine[0]:
            original[1][...] = mine[0]
            light.uniform_buffer.set_data(original[1])

    def _track(self, nodes: list[gfx.WorldObject]) -> None:
        """Keep these objects' children lists (as copies) for the rescan to compare."""
        self._nodes, self._taken_out = nodes, 0
        self._node_worlds = [obj.world for obj in nodes]
        self._node_children = [list(w.children) for w in self._node_worlds]

    def _regrown(self, at: int, end: int) -> bool:
        """The objects ``at:end`` whose children changed gained or lost no light (in the
        subtrees added to the scene or taken out of it; a light given another parent in
        the scene is its own update's business): their copies are brought up to date,
        objects new to the scene tracked (appended: no object changes place, so each is
        still looked at once a cycle), and ``True``. ``False``: a full :meth:`refresh` is
        needed (also once objects taken out outnumber half of those tracked: it drops
        them)."""
        by_world = None
        added: list[gfx.WorldObject] = []
        for i in range(at, min(end, len(self._nodes))):
            now = self._node_worlds[i].children
            if now == self._node_children[i]:
                continue
            obj = self._nodes[i]
            if _in_scene(obj, self.scene):
                old = set(map(id, self._node_children[i]))
                for child in obj.children:
                    if id(child.world) not in old:
                        added += child.iter()
                kept = set(map(id, now))
                if by_world is None:
                    by_world = {id(w): o for o, w in zip(self._nodes, self._node_worlds,
                                                         strict=True)}
                for w in self._node_children[i]:
                    child = by_world.get(id(w))
                    if id(w) not in kept and child is not None and not _in_scene(child,
                                                                                self.scene):
                        if any(isinstance(o, gfx.Light) for o in child.iter()):
                            return False
                        self._taken_out += 1
            self._node_children[i] = list(now)
        if any(isinstance(o, gfx.Light) for o in added):
            return False
        known = {id(o) for o in self._nodes}
        for obj in added:
            if id(obj) not in known:
                self._nodes.append(obj)
                self._node_worlds.append(obj.world)
                self._node_children.append(list(obj.world.children))
        return 2 * self._taken_out <= len(self._nodes)

    # --- each frame ------------------------------------------------------------------
    def _before_render(self, event: Any) -> None:
        self.update()

    def head(self) -> Head:
        """This frame's head: the camera's world position, −Z and +Y axes, and the gaze.
        The camera unmoved (its world ``last_modified``) and no app gaze: last frame's
        head (a ``Head`` is a value). A camera whose parent's world is the identity (the
        scene's root, unmoved) and whose own rotation is a unit quaternion with a positive
        scale gives its head from its local position and quaternion (pygfx's own values:
        no matrix made); any other from its world matrix's axes."""
        camera = self.camera
        world = camera.world
        gaze = self._app_gaze()
        stamp = world.last_modified
        if gaze is None and stamp == self._head_stamp:
            return self._head
        try:
            head = self._local_head(camera, gaze)
            if head is None:
                r0, r1, r2, _ = world.matrix.tolist()
                if not math.isfinite(sum(r0) + sum(r1) + sum(r2)):
                    raise ValueError("has a zero or non-finite pose")
                head = Head.looking((r0[3], r1[3], r2[3]), (-r0[2], -r1[2], -r2[2]),
                                    (r0[1], r1[1], r2[1]), gaze)
        except ValueError as exc:
            raise ValueError(f"lightamp: camera: {exc}") from None
        self._head, self._head_stamp = head, (stamp if gaze is None else None)
        return head

    def _local_head(self, camera: gfx.WorldObject, gaze: ArrayLike | None) -> Head | None:
        """The head from the camera's local transform where that is its world (see
        :meth:`head`), else ``None``."""
        pw = camera.world.parent                     # the parent's world transform
        if pw is not None:
            if pw is not self._parent_seen or pw.last_modified != self._parent_stamp:
                self._parent_seen, self._parent_stamp = pw, pw.last_modified
                self._parent_identity = bool(np.array_equal(pw.matrix, _IDENTITY))
            if not self._parent_identity:
                return None
        position, rotation, scale = camera.local.components
        x, y, z, w = rotation.tolist()
        sx, sy, sz = scale.tolist()
        if not (abs(x * x + y * y + z * z + w * w - 1.0) <= 1e-12
                and sx > 0 and sy > 0 and sz > 0):
            return None                              # (NaN too: the matrix path says it)
        px, py, pz = position.tolist()
        if gaze is None and math.isfinite(px + py + pz):   # the quaternion: finite above
            return Head._trusted(px, py, pz, x, y, z, w)
        return Head((px, py, pz), (x, y, z, w), gaze)

    def _read_geometry(self) -> bool:
        """World positions and directions, computed only where they changed (see
        :class:`_WorldPoints`); whether any did."""
        if not self._points.update():
            return False                             # (a light on a camera moves with it)
        for i in self._on_camera:                    # pygfx: follows the camera's view
            self._direction[i] = -self.lights_found[i].parent.world.matrix[:3, 2]
        return True

    def update(self, dt: float | None = None) -> NDArray[np.float64]:
        """Read the lights and camera, amplify once, write the intensities (the
        ``before_render`` hook calls this; call it yourself without a renderer).
        ``dt`` defaults to the wall time since the last update (for adaptation)."""
        now = time.perf_counter()
        if dt is None:
            dt = 0.0 if self._last_time is None else now - self._last_time
        self._last_time = now
        self._rescan_step()
        return self._frame(dt)

    def _rescan_step(self) -> None:
        """The rescan, spread: each update compares the next ``1 / rescan_frames`` of the
        scene's objects' children lists with their copies (so every object is looked at
        once in ``rescan_frames`` updates, and no frame pays for all of them); any that
        differs, or a light refused for its values that is usable now (looked at once a
        cycle), or a light whose uniform record is not the one written to (the same share
        of the lights each update), makes a full :meth:`refresh`."""
        nodes, at = self._node_worlds, self._scan_at
        end = at + -(-len(nodes) // self.rescan_frames)
        if (list(map(_CHILDREN, nodes[at:end])) != self._node_children[at:end]
                and not self._regrown(at, end)):
            self.refresh()
            return
        self._scan_at = end if end < len(nodes) else 0
        share = -(-len(self._records) // self.rescan_frames)
        at = self._since_scan * share
        if any(map(operator.is_not, map(_RECORD, self.lights_found[at:at + share]),
                   self._records[at:at + share])):
            self.refresh()                           # a light given another record
            return
        self._since_scan += 1
        if self._since_scan >= self.rescan_frames:
            self._since_scan = 0
            if any(_values_refused(obj.uniform_buffer.data, obj.intensity) is None
                   for obj in self._value_refused):
                self.refresh()

    def _frame(self, dt: float) -> NDArray[np.float64]:
        """:meth:`update` after the rescan: read, amplify, write."""
        if self._read_geometry():                    # else the set already holds them
            self.lights.place(self._position, self._direction)
        factor = self._amplify(dt)
        if factor is None:
            return self.factor
        if self._write(factor):                      # the app set some: its new bases
            if not self._take_app_intensities(self._changed[:self._app].tolist()):
                return self._frame(dt)              # (refreshed: this frame for the new set)
            self._write(factor)
        self.factor = factor
        self.frames += 1
        if self._beams:
            index = {id(light): i for i, light in enumerate(self.lights_found)}
            for mesh, light, rgba in self._beams:
                i = index.get(id(light))
                self._scale_beam(mesh, rgba, 1.0 if i is None else float(factor[i]))
                if i is not None:
                    place_beam(mesh, self._position[i], self._direction[i])
        return factor

    def _write(self, factor: Array) -> int:
        """``base × factor`` into the records of the lights whose factor changed, one
        compiled pass per table of records; how many lights the app set meanwhile (listed
        in ``_changed``, left as the app set them)."""
        app = 0
        for column, rows, lights in self._groups:
            app = engine_kernels.record_intensities(column, rows, lights, self._base, factor,
                                                    self._written_factor, self._written,
                                                    self._changed, app)[1]
        self._app = app
        return app

    def _take_app_intensities(self, lights: list[int]) -> bool:
        """The app set these lights' intensities while attached: each value is the
        light's new base (written again at this update), or refuses it: then a full
        refresh, and ``False``."""
        for i in lights:
            light = self.lights_found[i]
            value = light.intensity
            if _values_refused(light.uniform_buffer.data, value) is not None:
                self.refresh()
                return False
            self._known[id(light)] = (light, value)
            self._base[i] = value
            self._written[i] = value
            self._written_factor[i] = math.nan
        return True

    # --- beams and detaching -----------------------------------------------------------
    def add_beam(self, light: gfx.SpotLight, *, length: float = 30.0,
                 radius: float | None = None, alpha: float = 0.25,
                 segments: int = 24, rings: int = 8) -> gfx.Mesh:
        """A visible beam on a spot (see :func:`beam`) whose brightness follows the
        light's effective/base each frame; added to the scene."""
        mesh = beam(light, length=length, radius=radius, alpha=alpha, segments=segments,
                    rings=rings)
        self.scene.add(mesh)
        rgba = mesh.geometry.colors.data.copy()
        self._beams.append((mesh, light, rgba))
        return mesh

    @staticmethod
    def _scale_beam(mesh: gfx.Mesh, rgba: NDArray[np.float32], f: float) -> None:
        colours = mesh.geometry.colors
        colours.data[:, :3] = rgba[:, :3] * np.float32(f)
        colours.update_full()

    def detach(self) -> None:
        """Stop amplifying and set every light's base intensity back exactly."""
        if not self.attached:
            return
        if self.renderer is not None:
            self.renderer.remove_event_handler(self._before_render, "before_render")
        for light, _record in list(self._original.values()):
            self._release(light)
        for light, base in self._known.values():
            light.intensity = base
        for mesh, _light, rgba in self._beams:
            self._scale_beam(mesh, rgba, 1.0)
        self.attached = False


def _in_scene(obj: gfx.WorldObject, scene: gfx.WorldObject) -> bool:
    """Whether ``obj`` is ``scene`` or hangs under it."""
    while obj is not None and obj is not scene:
        obj = obj.parent
    return obj is scene


def _values_refused(record: Any, intensity: float) -> str | None:
    """Why a light's ``intensity`` (its base) or colour (in its uniform ``record``, as
    ``light.color.rgb`` reads it) is refused, or ``None``."""
    if not (math.isfinite(intensity) and intensity >= 0):
        return f"intensity must be finite and ≥ 0, got {intensity}"
    rgb = tuple(record["color"].tolist()[:3])
    if not all(math.isfinite(c) and c >= 0 for c in rgb):
        return f"colour must be finite and ≥ 0, got {rgb}"
    return None


def _usable_record(data: Any, dtypes: dict[str, np.dtype], kind: str) -> bool:
    """Whether a light's uniform record is one pygfx makes: a 0-d structured array with a
    native float32 ``intensity`` and a ``color``, of the same type as the other lights of
    its ``kind`` (noted in ``dtypes``)."""
    if not (isinstance(data, np.ndarray) and data.shape == () and data.dtype.fields
            and "color" in data.dtype.fields):
        return False
    field = data.dtype.fields.get("intensity")
    if field is None or field[0] != np.dtype(np.float32) or not field[0].isnative:
        return False
    return dtypes.setdefault(kind, data.dtype) == data.dtype


_RECORD = operator.attrgetter("uniform_buffer.data")
_CHILDREN = operator.attrgetter("children")
_POSITION = operator.attrgetter("position")
_NO_POINTS = np.zeros((0, 3))
_MAX_TABLES = 9                                  # tables of records before a fresh start


class _WorldPoints:
    """The world positions of some pygfx objects (the lights, then their targets) and the
    lights' directions toward their targets, kept up to date at the cost of one stamp
    read per object while nothing moves.

    An object's world moves when its own local transform does, when its parent's world
    does (pygfx pushes every change down to the descendants' world stamps, so a parent's
    stamp covers all its ancestors), or when it is given another parent (pygfx's ``add`` /
    ``remove``, which change the old parent's ``world.children``). So each update reads
    each object's *local* stamp, and each parent's world stamp and children list (compared
    with a copy: pointers only); an object without a parent has its world stamp read
    instead (being given one moves it). A moved object's world position is its parent's
    world matrix (made here from the parent's components, cached by its world stamp)
    times its local position, read again only where the object's own stamp moved: objects
    carried by a moving parent cost one matrix of the parent and a compiled pass, not a
    world matrix each (pygfx makes those in Python; its renderer makes them when it draws).
    """

    def __init__(self, objects: list[gfx.WorldObject], light_at: list[int],
                 target_at: list[int], lights: int) -> None:
        n = len(objects)
        self.worlds = [o.world for o in objects]     # kept: pygfx never swaps them
        self.locals = [o.local for o in objects]
        self.local = np.zeros((n, 4))                # local positions, homogeneous
        self.local[:, 3] = 1.0
        self.position = np.zeros((n, 3))
        self.direction = np.zeros((lights, 3))       # target − light (unnormalised)
        self.light_at = np.array(light_at, np.intp).reshape(-1)
        self.target_at = np.array(target_at, np.intp).reshape(-1)
        #: per object: its parent's world transform (``None``: none) and its slot in
        #: ``matrices`` (slot 0: the identity, no parent), the transform whose stamp is
        #: read (its local one; its world one without a parent), the stamps last read
        #: (a list: "nothing moved" in one compare) and as the kernel saw them
        self.parents: list[Any] = [None] * n
        self.slot = np.zeros(n, np.intp)
        self.readers: list[Any] = list(self.worlds)
        self.stamps: list[int] = [-1] * n
        self.seen = np.full(n, -1, np.int64)
        #: per slot: the parent's world transform, its stamp, a copy of its children
        #: list, whether it moved / must have its children's parents read (work flags)
        self.slot_of: dict[int, int] = {}
        self.slot_parents: list[Any] = [None]
        self.slot_stamps: list[int | None] = [None]
        self.slot_children: list[list[Any] | None] = [None]
        self.slot_moved = np.zeros(1, bool)
        self.slot_check = np.ones(1, bool)           # slot 0: objects whose stamp moved
        self.matrices = np.eye(4)[None].copy()
        self._cache: dict[int, tuple[Any, int, Array]] = {}   # world matrices by stamp
        self._moved, self._own, self._check = (np.zeros(n, np.intp) for _ in range(3))
        self._regroup(np.arange(n))
        self.stamps = [-1] * n                       # the first update places every one
        self.seen[:] = -1

    def update(self) -> bool:
        """Recompute what moved; whether anything did."""
        stamps = list(map(_LAST_MODIFIED, self.readers))
        parents = self.slot_parents
        moved_slots, regrouped = [], []
        for j in range(1, len(parents)):
            parent = parents[j]
            if parent.last_modified != self.slot_stamps[j]:
                moved_slots.append(j)
            if parent.children != self.slot_children[j]:
                regrouped.append(j)
        same = stamps == self.stamps
        if same and not moved_slots and not regrouped:
            return False
        if not same:
            self.stamps = stamps
        stamp = self.seen if same else np.array(stamps, np.int64).reshape(-1)
        for j in moved_slots:
            self.slot_stamps[j] = parents[j].last_modified
            self.matrices[j] = self._world_matrix(parents[j])
            self.slot_moved[j] = True
        for j in regrouped:
            self.slot_check[j] = True
        km, ko, kc = pygfx_kernels.moved(stamp, self.seen, self.slot, self.slot_moved,
                                         self.slot_check, self._moved, self._own,
                                         self._check)
        for j in moved_slots:
            self.slot_moved[j] = False
        for j in regrouped:
            self.slot_check[j] = False
            self.slot_children[j] = list(parents[j].children)
        if kc and self._regroup(self._check[:kc]):   # given other parents: all again
            km = ko = len(self.worlds)
            self._moved[:] = self._own[:] = np.arange(km)
        fresh = _NO_POINTS
        if ko:
            at = self._own[:ko].tolist()
            pick = operator.itemgetter(*at) if ko > 1 else (lambda seq: (seq[at[0]],))
            fresh = np.array(list(map(_POSITION, pick(self.locals))), np.float64
                             ).reshape(ko, 3)
        pygfx_kernels.carry(self.position, self.local, fresh, self._own, ko, self.matrices,
                            self.slot, self._moved, km, self.light_at, self.target_at,
                            self.direction)
        return True

    def _regroup(self, idx: NDArray[np.intp]) -> bool:
        """Read these objects' parents again; whether any has another one (its slot,
        stamp reader and stamp updated)."""
        again = False
        for i in idx.tolist():
            parent = self.worlds[i].parent
            if parent is self.parents[i] and self.stamps[i] != -1:
                continue
            self.parents[i] = parent
            self.slot[i] = 0 if parent is None else self._slot(parent)
            self.readers[i] = self.worlds[i] if parent is None else self.locals[i]
            self.stamps[i] = self.readers[i].last_modified
            self.seen[i] = self.stamps[i]
            again = True
        return again

    def _slot(self, parent: Any) -> int:
        j = self.slot_of.get(id(parent))
        if j is None or self.slot_parents[j] is not parent:
            j = len(self.slot_parents)
            self.slot_of[id(parent)] = j
            self.slot_parents.append(parent)
            self.slot_stamps.append(parent.last_modified)
            self.slot_children.append(list(parent.children))
            self.slot_moved = np.append(self.slot_moved, False)
            self.slot_check = np.append(self.slot_check, False)
            self.matrices = np.concatenate([self.matrices, self._world_matrix(parent)[None]])
        return j

    def _world_matrix(self, world: Any) -> Array:
        """A world transform's matrix, from its parent's (recursively) and its own
        components (pylinalg's composition, compiled), cached by its world stamp."""
        stamp = world.last_modified
        entry = self._cache.get(id(world))
        if entry is not None and entry[0] is world and entry[1] == stamp:
            return entry[2]
        parent = world.parent
        above = _IDENTITY if parent is None else self._world_matrix(parent)
        own = world.own
        out = np.empty((4, 4))
        if own.state_basis == "components":
            pygfx_kernels.compose(above, *own.components, out)
        else:
            np.matmul(above, own.matrix, out=out)
        self._cache[id(world)] = (world, stamp, out)
        return out


def beam(light: gfx.SpotLight, *, length: float = 30.0, radius: float | None = None,
         alpha: float = 0.25, segments: int = 24, rings: int = 8) -> gfx.Mesh:
    """An additive cone from a spot's position toward its target: depth-tested without
    depth writes, fading from ``alpha`` at the lamp to 0 at ``length`` (metres); ``radius``
    at the far end defaults to ``length · tan(angle)``. Its vertex colours are the light's
    colour × ``alpha`` with alpha falling from 1 to 0 (the additive blend multiplies them),
    so :meth:`PygfxAmplification.add_beam` can brighten it up to ``1 / alpha`` times (4×
    at 0.25) before pygfx clamps colours to 1. Its geometry runs along its local −Z; it is
    placed on the light now (:func:`place_beam`), and every frame by ``add_beam``."""
    if not isinstance(light, gfx.SpotLight):
        raise ValueError(f"lightamp: beam needs a SpotLight, got {type(light).__name__} "
                         f"{light.name!r}")
    if not (length > 0 and math.isfinite(length)):
        raise ValueError(f"lightamp: beam length must be > 0, got {length}")
    if radius is None:
        radius = length * math.tan(light.angle)
    t = np.repeat(np.linspace(0, 1, rings + 1), segments)
    a = np.tile(np.linspace(0, 2 * np.pi, segments, endpoint=False), rings + 1)
    local = np.stack([radius * t * np.cos(a), radius * t * np.sin(a), -length * t], axis=1)
    faces = []
    for r in range(rings):
        for s in range(segments):
            i, j = r * segments + s, r * segments + (s + 1) % segments
            faces += [(i, j, i + segments), (j, j + segments, i + segments)]
    rgb = np.asarray(light.color.rgba[:3], np.float32)
    rgb = rgb / max(float(rgb.max()), 1e-9)
    colours = np.empty((len(local), 4), np.float32)
    colours[:, :3] = rgb * alpha                   # headroom: pygfx clamps colours to 1
    colours[:, 3] = 1 - t
    geometry = gfx.Geometry(positions=local.astype(np.float32),
                            indices=np.array(faces, np.int32), colors=colours)
    material = gfx.MeshBasicMaterial(color_mode="vertex", alpha_mode="add",
                                     depth_write=False, depth_test=True, side="both")
    mesh = gfx.Mesh(geometry, material)
    place_beam(mesh, light.world.position,
               light.target.world.position - light.world.position)
    return mesh


def place_beam(mesh: gfx.Mesh, position: ArrayLike, direction: ArrayLike) -> None:
    """Put a beam's apex at ``position`` (world) with its axis along ``direction``."""
    d = np.asarray(direction, np.float64)
    n = float(np.linalg.norm(d))
    if not (math.isfinite(n) and n > 1e-12):
        return                                     # no direction this frame: leave it
    mesh.local.position = position
    mesh.local.rotation = la.quat_from_vecs((0.0, 0.0, -1.0), d / n)


def attach(scene: gfx.WorldObject, camera: gfx.WorldObject, *, renderer: Any = None,
           amplifier: Amplifier | None = None, gains: Mapping[str, LightGains] | None = None,
           rescan_frames: int = 30,
           gaze: ArrayLike | Callable[[], ArrayLike] | None = None) -> PygfxAmplification:
    """Attach light amplification to a pygfx scene viewed by ``camera`` (the head); with
    ``renderer`` it runs on each frame's ``before_render`` (see the module docstring)."""
    return PygfxAmplification(scene, camera, amplifier, gains, renderer, rescan_frames, gaze)
