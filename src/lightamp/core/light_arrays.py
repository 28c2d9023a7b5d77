"""Lights as bare arrays: what the vectorised amplifier reads (thousands to millions).

The homogeneous geometry's rows come from the light kinds' field lists
(:mod:`lightamp.core.lights`): the fields placed as world vectors, then those placed as
points, then ``w`` (1 for the kinds with a position, 0 for the others: OpenGL's
homogeneous light position).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .lights import KINDS, Light, all_specs, kind_has


def _geometry_rows() -> tuple[dict[str, slice], int]:
    rows: dict[str, slice] = {}
    at = 0
    for place in ("vector", "point"):
        for name, spec in all_specs().items():
            if spec.place == place:
                rows[name] = slice(at, at + spec.size)
                at += spec.size
    return rows, at


#: Rows of :attr:`AmplifierLights.geometry` per placed field, and the ``w`` row.
GEOMETRY_ROWS, W_ROW = _geometry_rows()
DIRECTION_ROWS, POSITION_ROWS = GEOMETRY_ROWS["direction"], GEOMETRY_ROWS["position"]
if (DIRECTION_ROWS, POSITION_ROWS, W_ROW) != (slice(0, 3), slice(3, 6), 6):
    raise TypeError("the amplifier's gaze-frame product is written for the geometry rows "
                    "dx, dy, dz, x, y, z, w")
#: By kind code: which kinds have a position (``w``), a direction, a beam.
POSITIONAL, ORIENTED, BEAMED = kind_has("position"), kind_has("direction"), kind_has("beam")


_ZERO = (0.0, 0.0, 0.0)


@dataclass
class AmplifierLights:
    """Lights as bare arrays (struct of arrays): what :class:`~lightamp.core.Amplifier`
    reads. Built from arrays alone (millions of lights, no objects), from light objects
    (:meth:`from_lights`), or kept in step with objects by a
    :class:`~lightamp.core.light_table.LightTable`.

    Shapes: ``kind (N,) int8`` (kind codes: DIRECTIONAL/POINT/SPOT), ``position (N, 3)``,
    ``direction (N, 3)`` unit, ``intensity (N,)`` base. ``gain_d``/``gain_a`` ``(N,)`` or
    ``None`` (the amplifier's gains). ``beam`` ``(N,) bool`` marks beam lamps, with
    ``d_min``/``d_max`` ``(N,)`` read where it is set. Positions of directional lights and
    directions of point lights are not used; validation sets them to zero.

    ``lights`` optionally holds the objects the set was packed from (in order; see
    :meth:`from_lights` and :class:`~lightamp.core.light_table.LightTable`): the amplifier
    then calls their custom ``update`` functions and keys adaptation state on them, as for
    a list of lights.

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
        self._beam_cache: tuple[tuple[Any, ...], Any] | None = None
        self._pack(np.asarray(self.position, np.float64).reshape(n, 3),
                   np.asarray(self.direction, np.float64).reshape(n, 3))
        self.intensity = np.asarray(self.intensity, dtype=np.float64).reshape(n)
        if self.lights is not None and len(self.lights) != n:
            raise ValueError(f"AmplifierLights: {len(self.lights)} source lights for {n} lights")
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

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _ARRAYS:
            if self.__dict__.get("_frozen") is not None:
                raise AttributeError(f"AmplifierLights: {name} of a light table's set is "
                                     f"written through the table: assign the light's field")
            self.__dict__.pop("_inputs", None)
        object.__setattr__(self, name, value)

    def freeze(self) -> None:
        """Make the arrays read-only and not reassignable: for a set that a
        :class:`~lightamp.core.light_table.LightTable` keeps in step with light objects,
        so that no write reaches the amplifier without a light's stamp (the table writes
        through :meth:`_assign` and the private ``_geometry``)."""
        self.kind.flags.writeable = False
        view = self._geometry.view()
        view.flags.writeable = False
        self.__dict__["_frozen"] = view
        self._pack(self.position, self.direction)

    def _assign(self, name: str, value: Any) -> None:
        """Replace an array, also when frozen (for the owner)."""
        self.__dict__.pop("_inputs", None)
        object.__setattr__(self, name, value)

    def _amplifier_inputs(self) -> tuple[Any, ...]:
        """What the amplifier's kernel reads, as C-contiguous arrays: ``geometry``,
        ``intensity``, :attr:`lit_intensity`, ``gain_d``, ``gain_a`` (``None``: the
        amplifier's) and :attr:`beam_lamps`' three arrays. Kept until an array is replaced
        or :meth:`validate` runs; a writable array that had to be copied (a strided view
        one may write in place) is copied afresh each time."""
        inputs = self.__dict__.get("_inputs")
        if inputs is None:
            arrays = (self.intensity, self.lit_intensity, self.gain_d, self.gain_a,
                      *self.beam_lamps)
            inputs = (self.geometry, *(None if v is None else np.ascontiguousarray(v)
                                       for v in arrays))
            if all(v is None or v.flags.c_contiguous or not v.flags.writeable
                   for v in arrays):
                self.__dict__["_inputs"] = inputs
        return inputs

    def _pack(self, position: NDArray[np.float64], direction: NDArray[np.float64]) -> None:
        g = self._geometry
        g[POSITION_ROWS], g[DIRECTION_ROWS] = position.T, direction.T
        g[W_ROW] = POSITIONAL[self.kind]
        shown = self.__dict__.get("_frozen", g)  # a frozen set shows a read-only view
        self._assign("position", shown[POSITION_ROWS].T)
        self._assign("direction", shown[DIRECTION_ROWS].T)

    @property
    def geometry(self) -> NDArray[np.float64]:
        """The ``(7, N)`` rows ``dx, dy, dz, x, y, z, w`` that ``position`` and
        ``direction`` view (repacked first if either was replaced by a new array)."""
        frozen = self.__dict__.get("_frozen")
        return self._repacked() if frozen is None else frozen

    def _repacked(self) -> NDArray[np.float64]:
        """The (writable) geometry array, repacked first if ``position`` or ``direction``
        was replaced by a new array."""
        g = self._geometry
        if self.position.base is not g or self.direction.base is not g:
            n = len(self)
            self._pack(np.asarray(self.position, np.float64).reshape(n, 3),
                       np.asarray(self.direction, np.float64).reshape(n, 3))
        return g

    @property
    def lit_intensity(self) -> NDArray[np.float64]:
        """``intensity`` where ``enabled`` (every light if ``None``), 0 elsewhere; cached,
        and recomputed when either array is replaced."""
        key = (self.intensity, self.enabled)
        cache = self.__dict__.get("_lit_cache")
        if cache is None or cache[0][0] is not key[0] or cache[0][1] is not key[1]:
            lit = (self.intensity if self.enabled is None
                   else np.where(self.enabled, self.intensity, 0.0))
            cache = self.__dict__["_lit_cache"] = (key, lit)
        return cache[1]

    @property
    def beam_lamps(self) -> tuple[NDArray[np.intp], NDArray[np.float64], NDArray[np.float64]]:
        """The beam lamps' indices, ``d_max`` and ``1 / (d_max − d_min)``; cached, and
        recomputed when ``d_min``/``d_max`` are replaced or :meth:`validate` runs."""
        cache = self._beam_cache
        if (cache is None or cache[0][0] is not self.beam_indices
                or cache[0][1] is not self.d_min or cache[0][2] is not self.d_max):
            idx = self.beam_indices
            if idx.size:
                d_max = np.asarray(self.d_max)[idx]
                inv_span = 1.0 / (d_max - np.asarray(self.d_min)[idx])
            else:
                d_max = inv_span = np.empty(0)
            cache = self._beam_cache = ((idx, self.d_min, self.d_max), (idx, d_max, inv_span))
        return cache[1]

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first bad light (by index) and field."""
        self.__dict__.pop("_inputs", None)
        kind = self.kind
        last = len(KINDS) - 1
        if kind.size and not (0 <= int(kind.min()) and int(kind.max()) <= last):
            i = int(np.flatnonzero((kind < 0) | (kind > last))[0])
            raise ValueError(f"light {i}: kind must be a kind code, 0 to {last}")
        g = self._repacked()
        # Derived from kind and beam (hence: validate again after changing those).
        positional, oriented = POSITIONAL[kind], ORIENTED[kind]
        g[W_ROW] = positional
        beam = self.beam
        self.beam_indices = (np.flatnonzero(beam & BEAMED[kind]) if beam is not None
                             else np.empty(0, np.intp))
        # Fields a kind does not use are zeroed, so no stale value can reach a result.
        g[POSITION_ROWS, ~positional] = 0.0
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
                raise ValueError("AmplifierLights: beam lamps need d_min and d_max arrays")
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
                    gain_a: float = 1.0) -> AmplifierLights:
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
                0.0 if b is None else b.d_min, 0.0 if b is None else b.d_max,
                *getattr(light, "position", _ZERO), *getattr(light, "direction", _ZERO),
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


#: The arrays of :class:`AmplifierLights` (what :meth:`AmplifierLights.freeze` guards).
_ARRAYS = frozenset(f.name for f in fields(AmplifierLights))
