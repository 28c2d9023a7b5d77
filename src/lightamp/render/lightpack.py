"""GPU packing of lights: world-space arrays once per frame, eye-space std140 once per eye.

The GPU record of one light, :data:`LIGHT_RECORD`, is generated from the light kinds'
field lists (:mod:`lightamp.core.lights`: each field's :class:`~lightamp.core.lights.Spec`
says whether it is sent, under which name, and how it is derived): the fields sent, then
a 0/1 flag per field that marks kinds (``positional``, ``spot``). From that one list come
the std140 layout (:data:`LIGHT_DTYPE`, a numpy structured type with GL's offsets), the
GLSL ``struct Light`` that ``shaders/lit.frag`` includes (:data:`LIGHT_GLSL`), the
world-space arrays of :class:`FrameLights` and the per-eye block of
:func:`eye_space_block`. A field a kind lacks is 0 in the record. In the block the
directional lights come first (the shader evaluates them at every pixel), then the
positional ones (reached through the tile lists of :mod:`.tiling`), each group in scene
order.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.light_table import LightTable
from ..core.lights import all_specs
from ..scene.nodes import LightNode, Scene


@dataclass(frozen=True)
class RecordField:
    """One member of the GPU record: ``name`` and ``glsl`` type (``vec3`` or ``float``) at
    byte ``offset`` (std140), taken from the light field ``source``; ``role`` is ``"value"``
    (the field, through ``to_gpu`` and times the effective intensity where
    ``times_effective``), ``"point"``/``"vector"`` (world geometry, moved into view space
    per eye), or ``"flag"`` (1 for the kinds that have ``source``)."""

    name: str
    glsl: str
    offset: int
    source: str
    role: str
    doc: str
    to_gpu: Callable[[Any], Any] | None = None
    times_effective: bool = False

    @property
    def size(self) -> int:
        return 3 if self.glsl == "vec3" else 1


def _record() -> tuple[tuple[RecordField, ...], int]:
    """The record's members in std140 order and its size in bytes: each vec3 (16-byte
    aligned) followed by a float where one is left, so the record has no holes."""
    vectors: list[dict[str, Any]] = []
    scalars: list[dict[str, Any]] = []
    for name, spec in all_specs().items():
        if spec.gpu:
            (vectors if spec.size == 3 else scalars).append(dict(
                name=spec.gpu, glsl="vec3" if spec.size == 3 else "float", source=name,
                role=spec.place or "value", doc=spec.gpu_doc, to_gpu=spec.to_gpu,
                times_effective=spec.times_effective))
        if spec.flag:
            scalars.append(dict(name=spec.flag, glsl="float", source=name, role="flag",
                                doc=spec.flag_doc))
    order: list[dict[str, Any]] = []
    for v in vectors:
        order.append(v)
        if scalars:
            order.append(scalars.pop(0))
    order += scalars
    fields, at = [], 0
    for f in order:
        if f["glsl"] == "vec3":
            at = -(-at // 16) * 16
        fields.append(RecordField(offset=at, **f))
        at += 12 if f["glsl"] == "vec3" else 4
    return tuple(fields), -(-at // 16) * 16


#: The members of one light's GPU record, in block order.
LIGHT_RECORD, LIGHT_BYTES = _record()
#: Floats per light in the uniform block.
LIGHT_FLOATS = LIGHT_BYTES // 4
#: One record as numpy sees it: float32 members at their std140 offsets.
LIGHT_DTYPE = np.dtype({"names": [f.name for f in LIGHT_RECORD],
                        "formats": [("<f4", (3,)) if f.size == 3 else "<f4"
                                    for f in LIGHT_RECORD],
                        "offsets": [f.offset for f in LIGHT_RECORD],
                        "itemsize": LIGHT_BYTES})
#: ``struct Light`` for GLSL, generated (``#include "light_struct"`` in ``lit.frag``).
LIGHT_GLSL = "struct Light {\n" + "".join(
    f"    {f'{f.glsl} {f.name};':<23}// {f.doc}\n" for f in LIGHT_RECORD) + "};\n"
#: What the renderer's shaders may include.
SHADER_INCLUDES = {"light_struct": LIGHT_GLSL}

#: The flag member that marks the kinds having a field, by field name; the point members.
_FLAG_OF = {f.source: f.name for f in LIGHT_RECORD if f.role == "flag"}
_COLUMNS = {f.name: slice(f.offset // 4, f.offset // 4 + f.size) for f in LIGHT_RECORD}
_POINT_COLUMNS = frozenset(_COLUMNS[f.name].start for f in LIGHT_RECORD if f.role == "point")
#: A geometry member of the records: its columns, the rows that have it, world values.
_Geometry = tuple[slice, "slice | NDArray[np.intp]", NDArray[np.float64]]


class FrameLights:
    """One frame's enabled, visible lights in world coordinates, the renderer's input
    (rows in scene order): one array per member of :data:`LIGHT_RECORD`, as attributes —
    ``(N, 3)`` for vectors, ``(N,)`` for scalars, ``(N,) bool`` for the flags. So
    ``position``/``direction`` are world geometry (``direction`` is the way a directional
    light travels, a spot's axis), ``diffuse`` = colour × effective, ``cos_cutoff`` and
    ``exponent`` apply where ``spot``, ``attenuation`` where ``positional``; each is 0
    where the kind lacks the field. ``beams`` lists the beam lamps as ``(node, ratio)``
    with ``ratio = effective / base``.
    """

    def __init__(self, arrays: dict[str, NDArray[Any]],
                 beams: list[tuple[LightNode, float]], packed: _Packed | None = None) -> None:
        self.arrays = arrays
        self.beams = beams
        self._records: tuple[NDArray[np.float32], list[_Geometry]] | None = None
        self._packed = packed   # what pack_lights kept: the records but the scaled members

    @classmethod
    def empty(cls) -> FrameLights:
        """No lights."""
        return cls({f.name: np.zeros((0, 3) if f.size == 3 else 0,
                                     bool if f.role == "flag" else np.float64)
                    for f in LIGHT_RECORD}, [])

    def __getattr__(self, name: str) -> NDArray[Any]:
        try:
            return self.__dict__["arrays"][name]
        except KeyError:
            raise AttributeError(name) from None

    def __len__(self) -> int:
        n = self.__dict__.get("_len")
        if n is None:
            n = self.__dict__["_len"] = int(self.arrays["positional"].shape[0])
        return n

    @property
    def num_directional(self) -> int:
        """How many of the lights are directional (the first slots of the block)."""
        return len(self) - self.n_positional

    @property
    def n_positional(self) -> int:
        """How many of the lights are positional (counted once)."""
        n = self.__dict__.get("_n_positional")
        if n is None:
            packed = self._packed
            if packed is not None and packed.counts is not None:
                n = packed.counts[0]
            else:
                n = int(np.count_nonzero(self.positional))
            self.__dict__["_n_positional"] = n
        return n

    @property
    def positional_ambient(self) -> bool:
        """Whether a positional light has an ambient colour (found once)."""
        a = self.__dict__.get("_positional_ambient")
        if a is None:
            packed = self._packed
            if packed is None or packed.counts is None:
                a = bool(self.ambient[self.positional].any())
                if packed is not None:            # the same for every frame of the pack
                    packed.counts = (self.n_positional, a)
            else:
                a = packed.counts[1]
            self.__dict__["_positional_ambient"] = a
        return a

    def block_order(self) -> NDArray[np.intp]:
        """Rows in block order: directional lights first, then positional ones."""
        packed = self._packed
        if packed is not None and packed.order is not None:
            return packed.order
        order = np.concatenate([np.flatnonzero(~self.positional),
                                np.flatnonzero(self.positional)])
        if packed is not None:
            packed.order = order
        return order

    def world_records(self) -> tuple[NDArray[np.float32], list[_Geometry]]:
        """The records in block order as float32 rows of :data:`LIGHT_FLOATS` (a
        :data:`LIGHT_DTYPE` each), with every member that does not depend on the view, and
        per geometry member its columns, the rows of the kinds that have it and their
        world values (``(k, 3)``). Made once per frame, on the first eye's block."""
        if self._records is None:
            packed = self._packed
            if packed is None:
                self._records = self._world_records(LIGHT_RECORD)
            else:                    # the kept members from the pack, the scaled ones anew
                if packed.records is None:
                    packed.records = self._world_records(LIGHT_RECORD)
                template, geometry = packed.records
                records = template.copy()
                o = self.block_order()
                for name, _, size in packed.scaled:
                    records[:, _COLUMNS[name]] = self.arrays[name][o].reshape(len(o), size)
                self._records = records, geometry
        return self._records

    def geometry(self) -> list[_Geometry]:
        """:meth:`world_records`' geometry members (for a kept packing, the pack's: a
        frame's geometry is its packing's, so no records are made for it)."""
        packed = self._packed
        if packed is None:
            return self.world_records()[1]
        if packed.records is None:
            packed.records = self._world_records(LIGHT_RECORD)
        return packed.records[1]

    def world_geometry(self) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """:meth:`world_records`' geometry in one stack: ``(k, 4)`` homogeneous world
        values (``w`` 1 for a point, 0 for a vector) and ``(k, 3)`` their flat indices in
        a block of records, so that an eye moves them all with one product."""
        geometry = self.geometry()
        stack = self.__dict__.get("_stack")
        if stack is None:
            packed = self._packed
            kept = None if packed is None else packed.stack
            if kept is not None and kept[0] is geometry:
                stack = kept[1]
            else:
                stack = _stack_geometry(geometry, len(self))
                if packed is not None:
                    packed.stack = (geometry, stack)
            self.__dict__["_stack"] = stack
        return stack

    def _world_records(self, members: tuple[RecordField, ...]
                       ) -> tuple[NDArray[np.float32], list[_Geometry]]:
        o = self.block_order()
        records = np.zeros((len(o), LIGHT_FLOATS), np.float32)
        geometry = []
        for f in members:
            v = self.arrays[f.name][o]
            cols = _COLUMNS[f.name]
            if f.role in ("point", "vector"):
                flag = _FLAG_OF.get(f.source)
                rows = (slice(None) if flag is None else
                        _rows(np.flatnonzero(self.arrays[flag][o]), len(o)))
                geometry.append((cols, rows, v[rows]))
            else:
                records[:, cols] = v.reshape(len(o), f.size)
        return records, geometry


def _rows(rows: NDArray[np.intp], n: int) -> slice | NDArray[np.intp]:
    """``rows`` as a slice where they are contiguous (positional lights are, in block
    order)."""
    if rows.size == n:
        return slice(None)
    if rows.size == 0 or rows[-1] - rows[0] + 1 == rows.size:
        return slice(int(rows[0]) if rows.size else 0, int(rows[-1]) + 1 if rows.size else 0)
    return rows


def _stack_geometry(geometry: list[_Geometry], n: int
                    ) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """:meth:`FrameLights.world_geometry` of ``geometry`` for ``n`` records."""
    worlds, dests = [np.zeros((0, 4))], [np.zeros((0, 3), np.intp)]
    for cols, rows, world in geometry:
        w = 1.0 if cols.start in _POINT_COLUMNS else 0.0
        worlds.append(np.concatenate([world, np.full((len(world), 1), w)], axis=1))
        r = np.arange(n)[rows]
        dests.append(r[:, None] * LIGHT_FLOATS + np.arange(cols.start, cols.stop))
    return np.concatenate(worlds), np.concatenate(dests)


class _Packed:
    """What :func:`pack_lights` keeps of a light table between frames: everything but
    the effective intensities, for one set of lights drawn (``key``)."""

    def __init__(self, table: LightTable, keep: NDArray[np.bool_], key: tuple[Any, ...]
                 ) -> None:
        self.key = key
        #: The scene's visibility mask (:meth:`~lightamp.scene.Scene.lights_shown`) last
        #: found to give ``key``.
        self.shown: NDArray[np.bool_] | None = None
        self.idx = idx = np.flatnonzero(keep)
        self.beam_rows = np.flatnonzero(keep & table.beam).tolist()
        self.arrays: dict[str, NDArray[Any]] = {}
        self.scaled: list[tuple[str, NDArray[Any], int]] = []   # × effective, per frame
        for f in LIGHT_RECORD:
            if f.role == "flag":
                self.arrays[f.name] = table.has(f.source)[idx]
                continue
            v = getattr(table, f.source)[idx]
            if f.to_gpu is not None:
                v = f.to_gpu(v)
                v[~table.has(f.source)[idx]] = 0.0
            if f.times_effective:
                self.scaled.append((f.name, v, f.size))
            else:
                self.arrays[f.name] = v
        for v in self.arrays.values():       # shared by the frames: read-only
            v.flags.writeable = False
        self.records: tuple[NDArray[np.float32], list[_Geometry]] | None = None
        self.order: NDArray[np.intp] | None = None
        #: The positional lights' number and whether one has an ambient colour.
        self.counts: tuple[int, bool] | None = None
        #: :meth:`FrameLights.world_geometry`, with the geometry list it was made from.
        self.stack: tuple[list[_Geometry], tuple[Any, Any]] | None = None
        self._blocks: dict[tuple[int, int, int], tuple[NDArray[np.float32], Any]] = {}

    def blocks(self, lights: FrameLights, eyes: int, capacity: int, stride: int
               ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """A kept ``(eyes, stride)`` float32 array for :func:`eye_space_blocks`, the
        records that no frame changes written, and its ``(eyes, capacity, LIGHT_FLOATS)``
        view of the slots."""
        key = (eyes, capacity, stride)
        hit = self._blocks.get(key)
        if hit is None:
            if len(self._blocks) >= 4:
                self._blocks.clear()
            template, _ = lights.world_records()
            out = np.zeros((eyes, stride), np.float32)
            out[:, :template.size] = template.reshape(1, -1)
            slots = out[:, :capacity * LIGHT_FLOATS].reshape(eyes, capacity, LIGHT_FLOATS)
            assert np.shares_memory(slots, out)
            hit = self._blocks[key] = (out, slots)
        return hit


#: Per light table, what :func:`pack_lights` made last.
_PACKED: weakref.WeakKeyDictionary[LightTable, _Packed] = weakref.WeakKeyDictionary()


def pack_lights(scene: Scene) -> FrameLights:
    """Pack the scene's enabled, visible lights (call after ``Scene.update`` and the
    amplifier) from the scene's light table: its columns and its ``effective`` array
    (what the frame loop wrote there from the amplifier), in array gathers; nothing is
    read from the light objects, so a field reaches the GPU only through the table (a
    light's stamp). The gathers are kept while the table's fields, geometry and the set
    of lights drawn stay the same: a frame then only scales the colours by ``effective``.
    """
    table = scene.light_table()
    nodes = scene.light_nodes()
    shown = scene.lights_shown()
    packed = _PACKED.get(table)
    # The same fields (so the same ``enabled``), geometry and visibility mask object: the
    # same lights drawn, without comparing masks.
    if (packed is None or packed.key[0] is not table.fields
            or packed.key[1] != table.geometry_stamp or packed.shown is not shown):
        keep = shown & table.enabled
        key = (table.fields, table.geometry_stamp, keep.tobytes())
        if packed is None or packed.key[0] is not key[0] or packed.key[1:] != key[1:]:
            packed = _PACKED[table] = _Packed(table, keep, key)
        packed.shown = shown
    idx = packed.idx
    e = table.effective[idx]
    if not (np.minimum.reduce(e, initial=0.0) >= 0.0          # NaN fails too
            and np.maximum.reduce(e, initial=0.0) < np.inf):
        i = int(idx[np.flatnonzero(~(np.isfinite(e) & (e >= 0)))[0]])
        raise ValueError(f"{nodes[i]._label()}: effective intensity must be finite, ≥ 0")
    arrays = dict(packed.arrays)
    for name, v, size in packed.scaled:
        arrays[name] = v * (e[:, None] if size == 3 else e)
    base = table.intensity
    effective = table.effective
    beams = [(nodes[i], float(effective[i] / base[i]) if base[i] > 0 else 0.0)
             for i in packed.beam_rows]
    return FrameLights(arrays, beams, packed)


def eye_space_block(lights: FrameLights, view: NDArray[np.float64], capacity: int) -> bytes:
    """The ``Lights`` uniform block for one eye: ``capacity`` records of
    :data:`LIGHT_DTYPE`, the first ``len(lights)`` filled in
    :meth:`FrameLights.block_order`, the geometry moved into eye space (a positional
    light's position, every direction; a member a kind lacks stays 0)."""
    return eye_space_blocks(lights, np.asarray(view, np.float64)[None], capacity)


def eye_space_blocks(lights: FrameLights, views: NDArray[np.float64], capacity: int,
                     stride: int | None = None) -> bytes:
    """:func:`eye_space_block` of every view matrix of ``views`` ``(E, 4, 4)`` in one
    buffer, each eye's block ``stride`` bytes after the one before (default: the block's
    size; larger for a buffer offset's alignment, the gap zero): one write for a stereo
    frame, every eye's geometry moved in one product (the same values as eye by eye).
    For a packing that :func:`pack_lights` keeps, the blocks' array is kept too: a frame
    writes only the colours scaled by ``effective`` and the geometry into it."""
    n = len(lights)
    if n > capacity:
        raise ValueError(f"{n} lights do not fit a block of {capacity}")
    size = capacity * LIGHT_FLOATS
    stride_floats = size if stride is None else stride // 4
    if stride_floats < size or (stride is not None and stride % 4):
        raise ValueError(f"a stride of {stride} bytes does not hold a block of {capacity}")
    packed = lights._packed
    if packed is None:
        records, _ = lights.world_records()
        out = np.zeros((len(views), stride_floats), np.float32)
        out[:, :n * LIGHT_FLOATS] = records.reshape(1, -1)
        world, dest = lights.world_geometry()
        if len(dest):
            out[:, dest] = world @ views[:, :3].transpose(0, 2, 1)
        return out.tobytes()
    out, slots = packed.blocks(lights, len(views), capacity, stride_floats)
    live = slots[:, :n]
    o = lights.block_order()
    for name, _, _ in packed.scaled:
        live[:, :, _COLUMNS[name]] = lights.arrays[name][o]
    world, _ = lights.world_geometry()
    if len(world):
        moved = world @ views[:, :3].transpose(0, 2, 1)   # one product, as above
        at = 0
        for cols, rows, values in lights.geometry():
            live[:, rows, cols] = moved[:, at:at + len(values)]
            at += len(values)
    return out.tobytes()
