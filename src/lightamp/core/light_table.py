"""Light objects and all their fields as arrays, kept in step with the objects by stamps.

The columns are generated from the light kinds' field lists (:mod:`lightamp.core.lights`):
``kind``, then every field that is not world geometry, in order of declaration, each 1 or 3
columns wide (a field a kind lacks is 0 there), ``has_<name>`` after an optional field (1
where the light sets it), and ``beam`` (1 for a spot with a :class:`~lightamp.core.Beam`)
followed by the beam's fields. World geometry goes to the
:class:`~lightamp.core.light_arrays.AmplifierLights` geometry instead.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from collections.abc import Sequence
from itertools import chain
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .light_arrays import (
    BEAMED,
    DIRECTION_ROWS,
    GEOMETRY_ROWS,
    ORIENTED,
    POSITION_ROWS,
    POSITIONAL,
    AmplifierLights,
)
from .lights import KINDS, Beam, Light, _Clock, all_specs, kind_has, specs


def _layout() -> tuple[dict[str, int | slice], int, int]:
    """The table's columns, its width, and the record width (fields, then geometry)."""
    cols: dict[str, int | slice] = {"kind": 0}
    at = 1

    def put(name: str, size: int) -> None:
        nonlocal at
        cols[name] = at if size == 1 else slice(at, at + size)
        at += size

    for name, spec in all_specs().items():
        if not spec.place:
            put(name, spec.size)
            if spec.optional:
                put(f"has_{name}", 1)
    put("beam", 1)
    for name, spec in specs(Beam).items():
        put(name, spec.size)
    width = at
    return cols, width, width + max(s.stop for s in GEOMETRY_ROWS.values())


#: Columns of :attr:`LightTable.fields` (one row per light).
TABLE_COLUMNS, _WIDTH, _RECORD = _layout()
_GEOMETRY = slice(_WIDTH, _RECORD)    # a record: the fields, then the geometry rows' values
_BOOLEAN = frozenset(["beam", *(n for n, s in all_specs().items() if s.boolean)])


def _recorder(kind: type[Light]) -> list[tuple[str, str, int]]:
    """How a light of ``kind`` fills a record: ``(how, attribute, width)`` in column order."""
    have = specs(kind)
    plan: list[tuple[str, str, int]] = []
    for name, spec in all_specs().items():
        if spec.place:
            continue
        if name not in have:
            plan.append(("zero", name, spec.size + spec.optional))
        elif spec.optional:
            plan.append(("optional", name, 1))
        else:
            plan.append(("vector" if spec.size == 3 else "scalar", name, spec.size))
    plan.append(("beam" if BEAMED[kind.kind_code] else "zero", "beam", 1 + len(specs(Beam))))
    for name, spec in sorted(((n, s) for n, s in all_specs().items() if s.place),
                             key=lambda item: GEOMETRY_ROWS[item[0]].start):
        plan.append(("vector" if name in have else "zero", name, spec.size))
    return plan


_PLANS = {kind: _recorder(kind) for kind in KINDS}
#: By kind code: the placed fields a kind has and their first geometry row.
_PLACED = [[(name, rows.start) for name, rows in GEOMETRY_ROWS.items() if name in specs(kind)]
           for kind in KINDS]
_BEAM_FIELDS = tuple(specs(Beam))


def _record(light: Light) -> list[float]:
    """One light's row of :attr:`LightTable.fields`, then its geometry."""
    out: list[float] = [light.kind_code]
    put = out.extend
    for how, name, width in _PLANS[type(light)]:
        if how == "scalar":
            out.append(getattr(light, name))
        elif how == "vector":
            put(getattr(light, name))
        elif how == "optional":
            v = getattr(light, name)
            put((0.0, 0.0) if v is None else (v, 1.0))
        elif how == "beam":
            b = light.beam                                  # type: ignore[attr-defined]
            put((0.0,) * width if b is None else (1.0, *map(b.__getattribute__, _BEAM_FIELDS)))
        else:
            put((0.0,) * width)
    return out


def _records(lights: Sequence[Light]) -> NDArray[np.float64]:
    return np.fromiter(chain.from_iterable(map(_record, lights)), np.float64,
                       _RECORD * len(lights)).reshape(-1, _RECORD)


class _Column:
    """A read-only view of one field's columns of :attr:`LightTable.fields`."""

    def __init__(self, name: str) -> None:
        self.at = TABLE_COLUMNS[name]
        self.__doc__ = f"``{name}`` of every light, a view of its columns of ``fields``."

    def __get__(self, table: LightTable, owner: type) -> NDArray[np.float64]:
        return table.fields[:, self.at]


class LightTable:
    """Light objects and all their fields as arrays, kept in step with the objects at a
    small cost per frame: what a frame loop hands the amplifier (an
    :class:`~lightamp.core.light_arrays.AmplifierLights`) and the renderer (the columns,
    and this frame's :attr:`effective` intensities).

    Each frame, :meth:`sync` with the frame's lights (the same objects, in order) costs
    O(1) when no light or beam field was assigned anywhere since the last sync; otherwise
    only the lights whose fields were assigned are validated (``ValueError`` naming light,
    index and field) and repacked. Other objects, or another order, rebuild the table.
    Geometry that moves every frame is written in one vectorised step by :meth:`place`
    (a scene graph's world transforms), not tracked per field.

    Attributes
    ----------
    lights
        the objects, in table order.
    fields
        ``(N, W)`` read-only float64, columns named by :data:`TABLE_COLUMNS`; the
        properties named after the columns are views of it (``table.color``). A field a
        light's kind lacks is 0; ``has_gain_d``/``has_gain_a`` say which lights set their
        own gains.
    effective
        ``(N,)`` this frame's effective intensities (see :meth:`set_effective`): the base
        intensity, 0 when disabled, until a frame loop writes the amplifier's. Not a light
        field: it is computed every frame and carries no stamp.
    """

    def __init__(self, lights: Sequence[Light] = ()) -> None:
        self.lights: tuple[Light, ...] = ()
        self._rebuild(lights)

    def __len__(self) -> int:
        return len(self.lights)

    @property
    def enabled(self) -> NDArray[np.bool_]:
        """``(N,) bool``, read-only."""
        return self._set.enabled  # type: ignore[return-value]

    @property
    def beam(self) -> NDArray[np.bool_]:
        """``(N,) bool``: spots with a :class:`Beam`, read-only."""
        return self._set.beam  # type: ignore[return-value]

    @property
    def position(self) -> NDArray[np.float64]:
        """``(N, 3)`` world positions, read-only (0 for the kinds without one)."""
        return self._set.position

    @property
    def direction(self) -> NDArray[np.float64]:
        """``(N, 3)`` unit world directions, read-only (0 for the kinds without one)."""
        return self._set.direction

    def has(self, name: str) -> NDArray[np.bool_]:
        """``(N,) bool``: which lights' kinds have the field ``name`` (read-only)."""
        has = self._has.get(name)
        if has is None:
            has = self._has[name] = kind_has(name)[self._kind]
            has.flags.writeable = False
        return has

    def set_effective(self, values: ArrayLike, *, checked: bool = False) -> None:
        """Write this frame's effective intensities (``(N,)``, in table order) in one step;
        ``ValueError`` naming the light (its index also in the error's ``index``) if one is
        negative or not finite (nothing is written then). ``checked``: ``values`` is an
        :class:`~lightamp.core.Amplifier`'s output for this table (``(N,)`` float64, each
        finite and ≥ 0: it raises otherwise), written without another pass."""
        if checked:
            self.effective[:] = values
            return
        v = np.asarray(values, np.float64).reshape(len(self.lights))
        if not (np.minimum.reduce(v, initial=0.0) >= 0.0          # NaN fails too
                and np.maximum.reduce(v, initial=0.0) < math.inf):
            i = int(np.flatnonzero(~(np.isfinite(v) & (v >= 0)))[0])
            err = ValueError(f"{self.lights[i].label(i)}: effective intensity must be "
                             f"finite and ≥ 0, got {v[i]!r}")
            err.index = i                         # type: ignore[attr-defined]
            raise err
        self.effective[:] = v

    def sync(self, lights: Sequence[Light]) -> bool:
        """Bring the table in step with ``lights``; ``True`` if anything was repacked.
        Given :attr:`lights` itself (a tuple), the objects are known to be the same."""
        if lights is not self.lights and (len(lights) != len(self.lights) or not all(
                map(operator.is_, lights, self.lights))):
            self._rebuild(lights)
            return True
        if _Clock.now == self._seen:
            return False
        seen = self._seen
        changed = {i for i, light in enumerate(self.lights) if light._stamp > seen}
        changed.update(i for i, b in self._beams if b._stamp > seen)
        if changed:
            self._repack(sorted(changed))
        self._seen = _Clock.now
        return bool(changed)

    def place(self, position: ArrayLike, direction: ArrayLike) -> None:
        """Write every light's world ``position`` and ``direction`` (``(N, 3)`` each; rows a
        light's kind lacks are ignored) into the light set, and into the light objects that
        moved, in one step. Directions are normalised. Placing is not editing: it does not
        mark the lights changed. ``ValueError`` naming the light (its table index also in
        the error's ``index``) if a used row is not finite or a direction is zero."""
        n = len(self.lights)
        p = np.asarray(position, np.float64).reshape(n, 3)
        d = np.asarray(direction, np.float64).reshape(n, 3)
        norm2 = np.einsum("ij,ij->i", d, d)
        if not (math.isfinite(float(np.add.reduce(p, axis=None)) + float(norm2.sum()))
                and norm2.min(initial=1.0) > 1e-24):
            self._check_placement(p, d, norm2)    # raises if a row that is used is bad
        q = np.empty((6, n))                      # rows as in AmplifierLights.geometry
        with np.errstate(invalid="ignore", divide="ignore"):
            np.divide(d.T, np.sqrt(norm2), out=q[DIRECTION_ROWS])
        q[POSITION_ROWS] = p.T
        np.copyto(q[DIRECTION_ROWS], 0.0, where=~self._oriented)
        np.copyto(q[POSITION_ROWS], 0.0, where=~self._positional)
        g = self._set._geometry                   # the table writes the frozen set
        moved = np.flatnonzero((q != g[:6]).any(axis=0))
        g[:6] = q
        if moved.size:                            # the objects follow their table rows
            self.geometry_stamp += 1
            rows = q[:, moved].T.tolist()
            for i, r in zip(moved.tolist(), rows, strict=True):
                dct = self._dicts[i]
                for name, at in _PLACED[self._kinds[i]]:
                    dct[name] = (r[at], r[at + 1], r[at + 2])

    def _check_placement(self, p: NDArray[np.float64], d: NDArray[np.float64],
                         norm2: NDArray[np.float64]) -> None:
        with np.errstate(invalid="ignore"):
            bad_p = ~np.isfinite(p).all(axis=1) & self._positional
            bad_d = ~(np.isfinite(norm2) & (norm2 > 1e-24)) & self._oriented
        if bad_p.any() or bad_d.any():
            i = int(np.flatnonzero(bad_p | bad_d)[0])
            what = ("position must be finite" if bad_p[i]
                    else "direction must be a finite non-zero vector")
            err = ValueError(f"{self.lights[i].label(i)}: {what}, got "
                             f"{tuple((p if bad_p[i] else d)[i].tolist())}")
            err.index = i                         # type: ignore[attr-defined]
            raise err

    def amplifier_lights(self, gain_d: float = 1.0, gain_a: float = 1.0) -> AmplifierLights:
        """The :class:`~lightamp.core.light_arrays.AmplifierLights` the amplifier reads: one
        object while the lights stay the same (its arrays are replaced when a field
        changes); ``position``/``direction`` are the lights' (world) geometry. Lights
        without their own gains take ``gain_d``/``gain_a`` (give the amplifier's); if no
        light has its own, the set's gains are ``None``, so the amplifier folds its
        scalars into one matrix."""
        ls = self._set
        key = (gain_d, gain_a)                    # reset whenever the fields change
        if key != self._gains_key:
            for name, default in (("gain_d", gain_d), ("gain_a", gain_a)):
                own = self.fields[:, TABLE_COLUMNS[f"has_{name}"]] != 0
                v = (np.where(own, self.fields[:, TABLE_COLUMNS[name]], default)
                     if own.any() else None)
                if v is not None:
                    v.flags.writeable = False
                ls._assign(name, v)
            self._gains_key = key
        return ls

    # --- internals ----------------------------------------------------------------------
    def _rebuild(self, lights: Sequence[Light]) -> None:
        lights = lights if isinstance(lights, tuple) else tuple(lights)
        for i, light in enumerate(lights):
            if not isinstance(light, Light):
                raise ValueError(f"light {i}: expected a lightamp light, got {type(light)!r}")
            light.validate(i)
        rec = _records(lights)
        kind = rec[:, 0].astype(np.int8)
        geometry = rec[:, _GEOMETRY].T
        self.lights = lights
        self._kind, self._has = kind, {}
        self._set_fields(rec[:, :_WIDTH].copy())
        self._set = AmplifierLights(kind, geometry[POSITION_ROWS].T, geometry[DIRECTION_ROWS].T,
                                    **self._arrays(), lights=lights)
        self._set.freeze()
        self._positional, self._oriented = POSITIONAL[kind], ORIENTED[kind]
        self.effective = np.where(self.enabled, self.fields[:, TABLE_COLUMNS["intensity"]],
                                  0.0)
        self._dicts = [x.__dict__ for x in lights]
        self._kinds = kind.tolist()
        self._seen = _Clock.now
        #: Ticks whenever a light's world position or direction changes (or the table is
        #: rebuilt or repacked), so what is derived from the geometry can be kept.
        self.geometry_stamp = getattr(self, "geometry_stamp", 0) + 1

    def _repack(self, changed: list[int]) -> None:
        lights = [self.lights[i] for i in changed]
        for i, light in zip(changed, lights, strict=True):
            light.validate(i)                     # raises naming light, index and field
        rec = _records(lights)
        fields = self.fields.copy()               # copy on write: views handed out stay
        fields[changed] = rec[:, :_WIDTH]
        self._set_fields(fields)
        ls = self._set
        for name, v in self._arrays().items():
            ls._assign(name, v)
        ls._geometry[:_RECORD - _WIDTH, changed] = rec[:, _GEOMETRY].T
        ls.validate()
        self.geometry_stamp += 1

    def _set_fields(self, fields: NDArray[np.float64]) -> None:
        fields.flags.writeable = False
        self.fields = fields
        self._gains_key: tuple[Any, ...] | None = None
        beam = fields[:, TABLE_COLUMNS["beam"]]
        self._beams = [(i, self.lights[i].beam) for i in np.flatnonzero(beam).tolist()]

    def _arrays(self) -> dict[str, Any]:
        """The :class:`~lightamp.core.light_arrays.AmplifierLights` arrays that are columns
        here (gains: see :meth:`amplifier_lights`)."""
        f = self.fields
        out: dict[str, Any] = {}
        for k in _SET_COLUMNS:
            v = f[:, TABLE_COLUMNS[k]]
            if k in _BOOLEAN:
                v = v != 0
                v.flags.writeable = False
            out[k] = v
        out["gain_d"] = out["gain_a"] = None
        return out


_SET_COLUMNS = tuple(f.name for f in dataclasses.fields(AmplifierLights)
                     if f.name in TABLE_COLUMNS and f.name not in ("kind", "gain_d", "gain_a"))
for _name in TABLE_COLUMNS:                     # a read-only view per column: table.color
    if not hasattr(LightTable, _name):
        setattr(LightTable, _name, _Column(_name))
