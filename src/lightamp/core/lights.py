"""Light sources as plain data, and a struct-of-arrays set for thousands of them.

A light holds what the scene author set (the *base* intensity among it). The amplifier
computes an *effective* intensity each frame from the base; it never writes the base.
All vectors are in world coordinates (a scene graph writes them each frame).
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from itertools import chain
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .checks import finite_vector

if TYPE_CHECKING:
    from .head import Head

#: Kind codes used in :class:`LightSet` arrays.
DIRECTIONAL, POINT, SPOT = 0, 1, 2

#: Rows of :attr:`LightSet.geometry`: direction, then the homogeneous position ``(p, w)``.
DIRECTION_ROWS, POSITION_ROWS, W_ROW = slice(0, 3), slice(3, 6), 6

_ORIGIN = (0.0, 0.0, 0.0)
_MINUS_Z = (0.0, 0.0, -1.0)

#: ``(light, head, dt) -> effective intensity``: a light's own update (paper §4).
UpdateFn = Callable[[Any, "Head", float], float]


class _Clock:
    """Ticks on every field assignment of any light or beam; each object keeps the tick of
    its last assignment (``_stamp``), so a cache can tell in O(1) that nothing changed and
    otherwise which objects did (see :class:`LightTable`)."""

    now = 0
    quiet = 0        # > 0 while validating: normalising a field is not a change


class _Stamped:
    """Mixin: assigning any attribute stamps the object with a new tick of :class:`_Clock`
    (kept in a slot, out of the instance ``__dict__`` that holds the fields)."""

    __slots__ = ("_stamp",)

    def __setattr__(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)
        if not _Clock.quiet:
            _Clock.now += 1
            object.__setattr__(self, "_stamp", _Clock.now)

    def validate(self, *args: Any) -> None:
        """Check and normalise every field (``ValueError`` naming the item and field);
        normalising is not a change: it leaves the stamp alone."""
        _Clock.quiet += 1
        try:
            self._check(*args)
        finally:
            _Clock.quiet -= 1

    def _check(self, *args: Any) -> None:
        raise NotImplementedError


def _vec3(value: Any, label: str, fieldname: str, *, unit: bool) -> tuple[float, float, float]:
    v = finite_vector(value, 3, label, fieldname)
    if unit:
        n = float(np.linalg.norm(v))
        if n < 1e-12:
            raise ValueError(f"{label}: {fieldname} must be a non-zero vector, got {tuple(v)}")
        v = v / n
    return (float(v[0]), float(v[1]), float(v[2]))


def _scalar(value: Any, label: str, fieldname: str, *, lo: float = 0.0,
            lo_open: bool = False, hi: float = math.inf) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{label}: {fieldname} must be a number, got {value!r}") from exc
    below = x <= lo if lo_open else x < lo
    if not math.isfinite(x) or below or x > hi:
        bound = f"{'>' if lo_open else '≥'} {lo}" + ("" if hi == math.inf else f" and ≤ {hi}")
        raise ValueError(f"{label}: {fieldname} must be finite and {bound}, got {value!r}")
    return x


@dataclass
class Beam(_Stamped):
    """A visible beam on a spot: the amplifier then uses the beam-line term (docs/method.md).

    ``d_min``/``d_max`` (metres): at or nearer than ``d_min`` from the beam ray the term is 1,
    at or beyond ``d_max`` it is 0, linear between. ``length`` and ``radius`` (metres, at the
    far end) shape the visible cone that the renderer draws.
    """

    d_min: float = 1.0
    d_max: float = 10.0
    length: float = 30.0
    radius: float | None = None

    def _check(self, label: str = "beam") -> None:
        self.d_min = _scalar(self.d_min, label, "beam.d_min")
        self.d_max = _scalar(self.d_max, label, "beam.d_max")
        if self.d_min >= self.d_max:
            raise ValueError(f"{label}: beam.d_min ({self.d_min}) must be < beam.d_max "
                             f"({self.d_max})")
        self.length = _scalar(self.length, label, "beam.length", lo_open=True)
        if self.radius is not None:
            self.radius = _scalar(self.radius, label, "beam.radius", lo_open=True)


@dataclass(kw_only=True)
class Light(_Stamped):
    """Fields common to all lights (OpenGL fixed-function style, docs/method.md).

    Fields are checked by :meth:`validate` (at construction, and whenever a set of lights
    is packed again after a field was assigned), so a bad assignment is reported naming
    the light and the field at the next frame. Every assignment is also recorded (see
    :attr:`stamp`), which lets :class:`LightTable` repack only the lights that changed.

    Attributes
    ----------
    color
        RGB, linear, multiplies diffuse and specular (GL_DIFFUSE/GL_SPECULAR).
    ambient
        RGB ambient colour of the light (GL_AMBIENT); not amplified.
    intensity
        base intensity, ≥ 0, may exceed 1.
    gain_d, gain_a
        per-light gains of the gain rule; ``None`` takes the amplifier's.
    update
        optional ``(light, head, dt) -> effective`` replacing the rule for this light.
    enabled
        a disabled light gets effective intensity 0.
    name
        used in error messages and by the scene graph.
    """

    kind_code: ClassVar[int] = -1

    color: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: tuple[float, float, float] = (0.0, 0.0, 0.0)
    intensity: float = 1.0
    gain_d: float | None = None
    gain_a: float | None = None
    update: UpdateFn | None = field(default=None, repr=False, compare=False)
    enabled: bool = True
    name: str = ""

    def __post_init__(self) -> None:
        self.validate()

    @property
    def kind(self) -> str:
        return {DIRECTIONAL: "directional", POINT: "point", SPOT: "spot"}[self.kind_code]

    @property
    def stamp(self) -> int:
        """A number that grows whenever a field of this light, or of its beam, is assigned
        (one clock for all lights and beams)."""
        b = getattr(self, "beam", None)
        return self._stamp if b is None else max(self._stamp, b._stamp)

    def label(self, index: int | None = None) -> str:
        """How errors name this light: ``light 3 ('lamp')``, or its class without an index."""
        who = f"light {index}" if index is not None else type(self).__name__
        return f"{who} ({self.name!r})" if self.name else who

    def validate(self, index: int | None = None) -> None:
        """Check and normalise every field; raise ``ValueError`` naming the light (with
        ``index``, if given, and name) and the field. Normalising is not a change: it
        leaves :attr:`stamp` alone."""
        super().validate(self.label(index))

    def _check(self, label: str) -> None:
        self.color = _vec3(self.color, label, "color", unit=False)
        self.ambient = _vec3(self.ambient, label, "ambient", unit=False)
        if min(self.color) < 0 or min(self.ambient) < 0:
            raise ValueError(f"{label}: color and ambient must be ≥ 0")
        self.intensity = _scalar(self.intensity, label, "intensity")
        if self.gain_d is not None:
            self.gain_d = _scalar(self.gain_d, label, "gain_d")
        if self.gain_a is not None:
            self.gain_a = _scalar(self.gain_a, label, "gain_a")
        if self.update is not None and not callable(self.update):
            raise ValueError(f"{label}: update must be callable")


@dataclass(kw_only=True)
class DirectionalLight(Light):
    """A light at infinity. ``direction`` is the way its light travels (unit, world)."""

    kind_code: ClassVar[int] = DIRECTIONAL
    direction: tuple[float, float, float] = (0.0, -1.0, 0.0)

    def _check(self, label: str) -> None:
        super()._check(label)
        self.direction = _vec3(self.direction, label, "direction", unit=True)


@dataclass(kw_only=True)
class PointLight(Light):
    """A positional light radiating in all directions, with GL attenuation ``(kc, kl, kq)``."""

    kind_code: ClassVar[int] = POINT
    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    attenuation: tuple[float, float, float] = (1.0, 0.0, 0.0)

    def _check(self, label: str) -> None:
        super()._check(label)
        self.position = _vec3(self.position, label, "position", unit=False)
        self.attenuation = _vec3(self.attenuation, label, "attenuation", unit=False)
        if min(self.attenuation) < 0 or max(self.attenuation) == 0:
            raise ValueError(f"{label}: attenuation must be ≥ 0 and not all zero, "
                             f"got {self.attenuation}")


@dataclass(kw_only=True)
class SpotLight(PointLight):
    """A positional light limited to a cone about ``direction`` (its axis, unit, world).

    ``cutoff`` is the cone's half-angle in degrees, 0 < cutoff ≤ 90; ``exponent`` ≥ 0 is the
    GL spot exponent. With a :class:`Beam` the amplifier uses the beam-line term.
    """

    kind_code: ClassVar[int] = SPOT
    direction: tuple[float, float, float] = (0.0, 0.0, -1.0)
    cutoff: float = 30.0
    exponent: float = 0.0
    beam: Beam | None = None

    def _check(self, label: str) -> None:
        super()._check(label)
        self.direction = _vec3(self.direction, label, "direction", unit=True)
        self.cutoff = _scalar(self.cutoff, label, "cutoff", lo_open=True, hi=90.0)
        self.exponent = _scalar(self.exponent, label, "exponent")
        if self.beam is not None:
            if not isinstance(self.beam, Beam):
                raise ValueError(f"{label}: beam must be a lightamp.Beam, got {self.beam!r}")
            self.beam._check(label)


@dataclass
class LightSet:
    """Struct-of-arrays lights for the vectorised amplifier (thousands to millions).

    Shapes: ``kind (N,) int8`` (DIRECTIONAL/POINT/SPOT), ``position (N, 3)``,
    ``direction (N, 3)`` unit, ``intensity (N,)`` base. ``gain_d``/``gain_a`` ``(N,)`` or
    ``None`` (the amplifier's gains). ``beam`` ``(N,) bool`` marks beam lamps, with
    ``d_min``/``d_max`` ``(N,)`` read where it is set. Positions of directional lights and
    directions of point lights are not used; validation sets them to zero.

    ``lights`` optionally holds the objects the set was packed from (in order; see
    :meth:`from_lights` and :class:`LightTable`): the amplifier then calls their custom
    ``update`` functions and keys adaptation state on them, as for a list of lights.

    ``position`` and ``direction`` are column-major views into one ``(7, N)`` array,
    :attr:`geometry`: rows ``dx, dy, dz, x, y, z, w`` with ``w`` 1 for positional lights and
    0 for directional ones (OpenGL's homogeneous light position), so the amplifier maps
    every light to the gaze frame in one matrix product. Write them in place (or assign
    new arrays: :attr:`geometry` then repacks); call :meth:`validate` after changing
    ``kind`` or ``beam``, or after giving a directional light a position.
    """

    kind: NDArray[np.int8]
    position: NDArray[np.float64]
    direction: NDArray[np.float64]
    intensity: NDArray[np.float64]
    gain_d: NDArray[np.float64] | None = None
    gain_a: NDArray[np.float64] | None = None
    beam: NDArray[np.bool_] | None = None
    d_min: NDArray[np.float64] | None = None
    d_max: NDArray[np.float64] | None = None
    enabled: NDArray[np.bool_] | None = None
    lights: Sequence[Light] | None = field(default=None, repr=False, compare=False)

    def __post_init__(self) -> None:
        self.kind = np.asarray(self.kind, dtype=np.int8)
        n = self.kind.shape[0]
        self._geometry = np.empty((7, n))
        self._beam_cache: tuple[tuple[Any, ...], tuple[Any, ...]] | None = None
        self._pack(np.asarray(self.position, np.float64).reshape(n, 3),
                   np.asarray(self.direction, np.float64).reshape(n, 3))
        self.intensity = np.asarray(self.intensity, dtype=np.float64).reshape(n)
        if self.lights is not None and len(self.lights) != n:
            raise ValueError(f"LightSet: {len(self.lights)} source lights for {n} lights")
        for names, dtype in ((("gain_d", "gain_a", "d_min", "d_max"), np.float64),
                             (("beam", "enabled"), bool)):
            for name in names:
                v = getattr(self, name)
                if v is not None:      # read-only views: replaced, never changed in place
                    v = np.asarray(v, dtype)
                    v = v.view() if v.shape == (n,) else np.broadcast_to(v, (n,))
                    v.flags.writeable = False
                    setattr(self, name, v)
        self.validate()

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def _pack(self, position: NDArray[np.float64], direction: NDArray[np.float64]) -> None:
        g = self._geometry
        g[POSITION_ROWS], g[DIRECTION_ROWS] = position.T, direction.T
        g[W_ROW] = self.kind != DIRECTIONAL
        self.position, self.direction = g[POSITION_ROWS].T, g[DIRECTION_ROWS].T

    @property
    def geometry(self) -> NDArray[np.float64]:
        """The ``(7, N)`` rows ``dx, dy, dz, x, y, z, w`` that ``direction`` and
        ``direction`` view (repacked first if either was replaced by a new array)."""
        g = self._geometry
        if self.position.base is not g or self.direction.base is not g:
            n = len(self)
            self._pack(np.asarray(self.position, np.float64).reshape(n, 3),
                       np.asarray(self.direction, np.float64).reshape(n, 3))
        return g

    @property
    def beam_lamps(self) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
        """The beam lamps' indices, ``d_max`` and ``1 / (d_max − d_min)``; cached, and
        recomputed when ``d_min``/``d_max`` are replaced or :meth:`validate` runs."""
        key = (self.beam_indices, self.d_min, self.d_max)
        cache = self._beam_cache
        if cache is None or any(a is not b for a, b in zip(cache[0], key, strict=True)):
            idx = self.beam_indices
            if idx.size:
                d_max = np.asarray(self.d_max)[idx]
                inv_span = 1.0 / (d_max - np.asarray(self.d_min)[idx])
            else:
                d_max = inv_span = np.empty(0)
            cache = self._beam_cache = (key, (idx, d_max, inv_span))
        return cache[1]

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad light (by index) and field."""
        kind = self.kind
        if kind.size and not (0 <= int(kind.min()) and int(kind.max()) <= SPOT):
            i = int(np.flatnonzero((kind < 0) | (kind > SPOT))[0])
            raise ValueError(f"light {i}: kind must be 0, 1 or 2")
        g = self.geometry
        # Derived from kind and beam (hence: validate again after changing those).
        g[W_ROW] = kind != DIRECTIONAL
        beam = self.beam
        self.beam_indices = (np.flatnonzero(beam & (kind == SPOT)) if beam is not None
                             else np.empty(0, np.intp))
        # Fields a kind does not use are zeroed, so no stale value can reach a result.
        g[POSITION_ROWS, kind == DIRECTIONAL] = 0.0
        oriented = kind != POINT
        g[DIRECTION_ROWS, ~oriented] = 0.0
        src, on = self.lights, self.enabled
        #: Indices of the enabled lights with their own ``update`` function.
        self.custom = (np.empty(0, np.intp) if src is None else np.array(
            [i for i, light in enumerate(src)
             if light.update is not None and (on is None or on[i])], np.intp))
        # One cheap test of everything; only a failure pays for naming the culprit.
        d = g[DIRECTION_ROWS]
        norm2 = np.einsum("ij,ij->j", d, d)
        with np.errstate(invalid="ignore", over="ignore"):
            fine = (np.isfinite(g[POSITION_ROWS]).all()
                    and float(np.abs(norm2 - oriented).max(initial=0.0)) < 1e-6
                    and float(self.intensity.min(initial=0.0)) >= 0.0
                    and np.isfinite(self.intensity).all()
                    and all(v is None or (float(v.min(initial=0.0)) >= 0
                                          and np.isfinite(v).all())
                            for v in (self.gain_d, self.gain_a)))
        if not fine:
            self._name_the_culprit(norm2, oriented)
        if beam is not None and self.beam_indices.size:
            if self.d_min is None or self.d_max is None:
                raise ValueError("LightSet: beam lamps need d_min and d_max arrays")
            lo, hi = self.d_min[self.beam_indices], self.d_max[self.beam_indices]
            bad = ~(np.isfinite(lo) & np.isfinite(hi) & (lo >= 0) & (lo < hi))
            if bad.any():
                i = int(self.beam_indices[np.flatnonzero(bad)[0]])
                raise ValueError(f"light {i}: beam d_min must be finite, ≥ 0 and < d_max")

    def _name_the_culprit(self, norm2: NDArray[np.float64],
                          oriented: NDArray[np.bool_]) -> None:
        def first(mask: NDArray[np.bool_], what: str) -> None:
            if np.any(mask):
                i = int(np.flatnonzero(mask)[0])
                raise ValueError(f"light {i}: {what}")

        first(~(np.isfinite(self.intensity) & (self.intensity >= 0)),
              "intensity must be finite and ≥ 0")
        first(~np.all(np.isfinite(self.position), axis=1), "position must be finite")
        with np.errstate(invalid="ignore"):
            first(oriented & ~(np.abs(norm2 - 1) < 1e-6), "direction must be a finite unit vector")
        for name in ("gain_d", "gain_a"):
            v = getattr(self, name)
            if v is not None:
                first(~(np.isfinite(v) & (v >= 0)), f"{name} must be finite and ≥ 0")

    @classmethod
    def from_lights(cls, lights: Sequence[Light], *, gain_d: float = 1.0,
                    gain_a: float = 1.0) -> LightSet:
        """Pack light objects into arrays, checked in one vectorised pass per frame.

        Per-light gains that are ``None`` take ``gain_d``/``gain_a``. Directions are
        normalised. If anything is wrong, each light's own :meth:`Light.validate` runs to
        raise a ``ValueError`` naming the light (index and name) and the field.
        """
        values: list[Any] = []
        put = values.extend
        for i, light in enumerate(lights):
            if not isinstance(light, Light):
                raise ValueError(f"light {i}: expected a lightamp light, got {type(light)!r}")
            b = getattr(light, "beam", None)
            put((
                light.kind_code, light.intensity,
                gain_d if light.gain_d is None else light.gain_d,
                gain_a if light.gain_a is None else light.gain_a,
                bool(light.enabled), b is not None,
                1.0 if b is None else b.d_min, 10.0 if b is None else b.d_max,
                *getattr(light, "position", _ORIGIN), *getattr(light, "direction", _MINUS_Z),
            ))
        try:
            cols = np.fromiter(values, np.float64, len(values)).reshape(-1, 14).T
            d = cols[11:14].T.copy()
            norm = np.sqrt(np.einsum("ij,ij->i", d, d))
            good = np.isfinite(norm) & (norm > 1e-12)
            d[good] /= norm[good, None]
            return cls(cols[0].astype(np.int8), cols[8:11].T, d, cols[1], cols[2], cols[3],
                       cols[5] != 0, cols[6], cols[7], cols[4] != 0, tuple(lights))
        except (TypeError, ValueError) as exc:
            for i, light in enumerate(lights):
                light.validate(i)                 # raises, naming light and field
            raise ValueError(f"lights: {exc}") from exc


#: Columns of :attr:`LightTable.fields` (one row per light).
TABLE_COLUMNS: dict[str, int | slice] = {
    "kind": 0, "intensity": 1, "gain_d": 2, "gain_a": 3, "enabled": 4, "beam": 5,
    "d_min": 6, "d_max": 7, "color": slice(8, 11), "ambient": slice(11, 14),
    "attenuation": slice(14, 17), "cutoff": 17, "exponent": 18,
}
_WIDTH, _GEOMETRY = 19, slice(19, 25)     # a record: the fields, then direction, position
_NAN = math.nan
_NO_ATTENUATION = (1.0, 0.0, 0.0)


def _record(light: Light) -> tuple[Any, ...]:
    """One light's row of :attr:`LightTable.fields`, then its direction and position."""
    b = getattr(light, "beam", None)
    return (
        light.kind_code, light.intensity,
        _NAN if light.gain_d is None else light.gain_d,
        _NAN if light.gain_a is None else light.gain_a,
        bool(light.enabled), b is not None,
        1.0 if b is None else b.d_min, 10.0 if b is None else b.d_max,
        *light.color, *light.ambient, *getattr(light, "attenuation", _NO_ATTENUATION),
        getattr(light, "cutoff", 180.0), getattr(light, "exponent", 0.0),
        *getattr(light, "direction", _ORIGIN), *getattr(light, "position", _ORIGIN),
    )


class _Column:
    """A read-only view of one field's columns of :attr:`LightTable.fields`."""

    def __init__(self, name: str) -> None:
        self.at = TABLE_COLUMNS[name]
        self.__doc__ = f"``{name}`` of every light, a view of its columns of ``fields``."

    def __get__(self, table: LightTable, owner: type) -> NDArray[np.float64]:
        return table.fields[:, self.at]


class LightTable:
    """Light objects and their fields as arrays, kept in step with the objects at a small
    cost per frame: what a frame loop hands the amplifier and the renderer.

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
        ``(N, 19)`` read-only float64, columns named by :data:`TABLE_COLUMNS`; the
        properties below are views of it. ``gain_d``/``gain_a`` are NaN where the light
        takes the amplifier's gain; ``cutoff`` is 180 (GL's "not a spot") and
        ``attenuation`` (1, 0, 0) for lights without them.
    """

    kind = _Column("kind")
    intensity = _Column("intensity")
    color = _Column("color")
    ambient = _Column("ambient")
    attenuation = _Column("attenuation")
    cutoff = _Column("cutoff")
    exponent = _Column("exponent")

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
        q = np.empty((6, n))                      # rows as in LightSet.geometry
        with np.errstate(invalid="ignore", divide="ignore"):
            np.divide(d.T, np.sqrt(norm2), out=q[DIRECTION_ROWS])
        q[POSITION_ROWS] = p.T
        np.copyto(q[DIRECTION_ROWS], 0.0, where=~self._oriented)
        np.copyto(q[POSITION_ROWS], 0.0, where=~self._positional)
        g = self._set.geometry
        moved = np.flatnonzero((q != g[:6]).any(axis=0))
        g[:6] = q
        if moved.size:                            # the objects follow their table rows
            rows = q[:, moved].T.tolist()
            for i, r in zip(moved.tolist(), rows, strict=True):
                dct, kind = self._dicts[i], self._kinds[i]
                if kind != POINT:
                    dct["direction"] = (r[0], r[1], r[2])
                if kind != DIRECTIONAL:
                    dct["position"] = (r[3], r[4], r[5])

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

    def light_set(self, gain_d: float = 1.0, gain_a: float = 1.0) -> LightSet:
        """The :class:`LightSet` the amplifier reads: one object while the lights stay the
        same (its arrays are replaced when a field changes); ``position``/``direction``
        are the lights' (world) geometry. Lights without their own gains take
        ``gain_d``/``gain_a`` (give the amplifier's); if no light has its own, the set's
        gains are ``None``, so the amplifier folds its scalars into one matrix."""
        ls = self._set
        key = (gain_d, gain_a)                    # reset whenever the fields change
        if key != self._gains_key:
            for name, default in (("gain_d", gain_d), ("gain_a", gain_a)):
                raw = self.fields[:, TABLE_COLUMNS[name]]
                own = ~np.isnan(raw)
                v = np.where(own, raw, default) if own.any() else None
                if v is not None:
                    v.flags.writeable = False
                setattr(ls, name, v)
            self._gains_key = key
        return ls

    # --- internals ----------------------------------------------------------------------
    def _rebuild(self, lights: Sequence[Light]) -> None:
        lights = lights if isinstance(lights, tuple) else tuple(lights)
        for i, light in enumerate(lights):
            if not isinstance(light, Light):
                raise ValueError(f"light {i}: expected a lightamp light, got {type(light)!r}")
            light.validate(i)
        rec = np.fromiter(chain.from_iterable(map(_record, lights)), np.float64,
                          25 * len(lights)).reshape(-1, 25)
        kind = rec[:, 0].astype(np.int8)
        geometry = rec[:, _GEOMETRY]
        self.lights = lights
        self._set_fields(rec[:, :_WIDTH].copy())
        self._set = LightSet(kind, geometry[:, 3:], geometry[:, :3], **self._arrays(),
                             lights=lights)
        self._positional, self._oriented = kind != DIRECTIONAL, kind != POINT
        self._dicts = [x.__dict__ for x in lights]
        self._kinds = kind.tolist()
        self._seen = _Clock.now

    def _repack(self, changed: list[int]) -> None:
        lights = [self.lights[i] for i in changed]
        for i, light in zip(changed, lights, strict=True):
            light.validate(i)                     # raises naming light, index and field
        rec = np.fromiter(chain.from_iterable(map(_record, lights)), np.float64,
                          25 * len(lights)).reshape(-1, 25)
        fields = self.fields.copy()               # copy on write: views handed out stay
        fields[changed] = rec[:, :_WIDTH]
        self._set_fields(fields)
        ls = self._set
        for name, v in self._arrays().items():
            setattr(ls, name, v)
        g, geometry = ls.geometry, rec[:, _GEOMETRY]
        g[DIRECTION_ROWS, changed], g[POSITION_ROWS, changed] = geometry[:, :3].T, geometry[:, 3:].T
        ls.validate()

    def _set_fields(self, fields: NDArray[np.float64]) -> None:
        fields.flags.writeable = False
        self.fields = fields
        self._gains_key: tuple[Any, ...] | None = None
        beam = fields[:, TABLE_COLUMNS["beam"]]
        self._beams = [(i, self.lights[i].beam) for i in np.flatnonzero(beam).tolist()]

    def _arrays(self) -> dict[str, Any]:
        """The :class:`LightSet` arrays from :attr:`fields` (gains: see
        :meth:`light_set`)."""
        f = self.fields
        out: dict[str, Any] = {k: f[:, TABLE_COLUMNS[k]] for k in ("intensity", "d_min",
                                                                   "d_max")}
        for k in ("enabled", "beam"):
            v = f[:, TABLE_COLUMNS[k]] != 0
            v.flags.writeable = False
            out[k] = v
        out["gain_d"] = out["gain_a"] = None
        return out
