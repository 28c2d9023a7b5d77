"""Light sources as plain data, each kind's fields declared once.

A light holds what the scene author set (the *base* intensity among it). The amplifier
computes an *effective* intensity each frame from the base; it never writes the base.
All vectors are in world coordinates (a scene graph writes them each frame).

**One field list per kind.** A kind is a dataclass whose fields carry a :class:`Spec`
(``dataclasses.field(metadata=...)``): how the field is checked, how wide it is, whether it
is world geometry, and what it becomes in the renderer's GPU record. Everything else is
generated from these lists: validation, the columns of
:class:`~lightamp.core.light_table.LightTable`, the homogeneous geometry of
:class:`~lightamp.core.light_arrays.AmplifierLights`, and the renderer's std140 block and
GLSL struct (``lightamp.render.lightpack``). A field a kind lacks is 0 in every array;
which kind a light is, and so which fields apply, is said by its kind code and by the
flags of :func:`kind_has` — never by a special value.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Literal

import numpy as np
from numpy.typing import NDArray

from .checks import finite_vector, unit_vector

if TYPE_CHECKING:
    from .head import Head

#: Kind codes (a light's ``kind_code``; the index of its class in :data:`KINDS`).
DIRECTIONAL, POINT, SPOT = 0, 1, 2

#: ``(light, head, dt) -> effective intensity``: a light's own update (paper §4).
UpdateFn = Callable[[Any, "Head", float], float]


@dataclass(frozen=True)
class Spec:
    """How one light field is checked, stored as arrays and sent to the GPU.

    Attributes
    ----------
    size
        floats per light: 1 (scalar) or 3 (vector).
    lo, hi, lo_open
        a scalar's range (``lo < x`` with ``lo_open``), or every component's lower bound
        for a vector (``lo=None``: any sign).
    unit
        a vector normalised to unit length (and not zero).
    optional
        the field may be ``None``; arrays then keep a flag ``has_<name>``.
    boolean
        a truth value (stored as 0/1).
    place
        ``"point"`` or ``"vector"``: world geometry that a scene graph writes every frame
        (``LightTable.place``); it goes to the homogeneous geometry, not the table's
        fields, and into view space once per view on the GPU.
    gpu
        its name in the GPU record (``""``: not sent).
    gpu_doc
        what the GPU value is (the comment in the generated GLSL struct).
    to_gpu
        ``(N,)``/``(N, 3)`` field values → GPU values (e.g. degrees to a cosine).
    times_effective
        the GPU value is the field times this frame's effective intensity.
    flag
        the name of a GPU 0/1 flag that is 1 for the kinds that have this field.
    flag_doc
        what that flag says.
    """

    size: int = 1
    lo: float | None = 0.0
    hi: float = math.inf
    lo_open: bool = False
    unit: bool = False
    optional: bool = False
    boolean: bool = False
    place: Literal["", "point", "vector"] = ""
    gpu: str = ""
    gpu_doc: str = ""
    to_gpu: Callable[[Any], Any] | None = None
    times_effective: bool = False
    flag: str = ""
    flag_doc: str = ""


def _field(default: Any, spec: Spec) -> Any:
    return dataclasses.field(default=default, metadata={"spec": spec})


def _cos_degrees(x: Any) -> Any:
    return np.cos(np.radians(x))


class _Clock:
    """Ticks on every field assignment of any light or beam; each object keeps the tick of
    its last assignment (``_stamp``), so a cache can tell in O(1) that nothing changed and
    otherwise which objects did (see :class:`~lightamp.core.light_table.LightTable`)."""

    now = 0
    quiet = 0        # > 0 while validating: normalising a field is not a change


class _Stamped:
    """Mixin: assigning any attribute stamps the object with a new tick of :class:`_Clock`
    (kept in a slot, out of the instance ``__dict__`` that holds the fields); fields with a
    :class:`Spec` are checked and normalised by :meth:`validate`."""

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

    def _check(self, label: str, prefix: str = "") -> None:
        for name, spec in specs(type(self)).items():
            value = getattr(self, name)
            if value is None and spec.optional:
                continue
            setattr(self, name, _checked(value, spec, label, prefix + name))


@functools.cache
def specs(cls: type) -> dict[str, Spec]:
    """The fields of a light kind (or :class:`Beam`) that carry a :class:`Spec`, in
    declaration order."""
    return {f.name: f.metadata["spec"] for f in dataclasses.fields(cls)
            if "spec" in f.metadata}


def _checked(value: Any, spec: Spec, label: str, name: str) -> Any:
    if spec.boolean:
        if value not in (True, False):
            raise ValueError(f"{label}: {name} must be true or false, got {value!r}")
        return bool(value)
    if spec.size == 3:
        v = (unit_vector(value, 3, label, name, what="vector") if spec.unit
             else finite_vector(value, 3, label, name))
        if spec.lo is not None and float(v.min()) < spec.lo:
            raise ValueError(f"{label}: {name} must be ≥ {spec.lo}, got {tuple(v.tolist())}")
        return (float(v[0]), float(v[1]), float(v[2]))
    return _scalar(value, label, name, lo=-math.inf if spec.lo is None else spec.lo,
                   lo_open=spec.lo_open, hi=spec.hi)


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


_SCALAR = Spec()
_GAIN = Spec(optional=True)


@dataclass
class Beam(_Stamped):
    """A visible beam on a spot: the amplifier then uses the beam-line term (docs/method.md).

    ``d_min``/``d_max`` (metres): at or nearer than ``d_min`` from the beam ray the term is 1,
    at or beyond ``d_max`` it is 0, linear between. ``length`` and ``radius`` (metres, at the
    far end) shape the visible cone that the renderer draws.
    """

    d_min: float = _field(1.0, _SCALAR)
    d_max: float = _field(10.0, _SCALAR)
    length: float = 30.0
    radius: float | None = None

    def _check(self, label: str = "beam", prefix: str = "beam.") -> None:
        super()._check(label, prefix)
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
    :attr:`stamp`), which lets a light table repack only the lights that changed.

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

    color: tuple[float, float, float] = _field((1.0, 1.0, 1.0), Spec(
        size=3, gpu="diffuse", times_effective=True,
        gpu_doc="colour × effective intensity (GL's diffuse and specular)"))
    ambient: tuple[float, float, float] = _field((0.0, 0.0, 0.0), Spec(
        size=3, gpu="ambient", gpu_doc="the light's ambient colour (not amplified)"))
    intensity: float = _field(1.0, _SCALAR)
    gain_d: float | None = _field(None, _GAIN)
    gain_a: float | None = _field(None, _GAIN)
    update: UpdateFn | None = dataclasses.field(default=None, repr=False, compare=False)
    enabled: bool = _field(True, Spec(boolean=True))
    name: str = ""

    def __post_init__(self) -> None:
        self.validate()

    @property
    def kind(self) -> str:
        """``"directional"``, ``"point"`` or ``"spot"``."""
        return KIND_NAMES[self.kind_code]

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

    def _check(self, label: str, prefix: str = "") -> None:
        super()._check(label, prefix)
        if self.update is not None and not callable(self.update):
            raise ValueError(f"{label}: update must be callable")


_DIRECTION = Spec(size=3, unit=True, lo=None, place="vector", gpu="direction",
                  gpu_doc="unit, eye space: where a directional light travels, a spot's axis")


@dataclass(kw_only=True)
class DirectionalLight(Light):
    """A light at infinity. ``direction`` is the way its light travels (unit, world)."""

    kind_code: ClassVar[int] = DIRECTIONAL
    direction: tuple[float, float, float] = _field((0.0, -1.0, 0.0), _DIRECTION)


@dataclass(kw_only=True)
class PointLight(Light):
    """A positional light radiating in all directions, with GL attenuation ``(kc, kl, kq)``."""

    kind_code: ClassVar[int] = POINT
    position: tuple[float, float, float] = _field((0.0, 0.0, 0.0), Spec(
        size=3, lo=None, place="point", gpu="position", gpu_doc="eye-space position",
        flag="positional", flag_doc="1: a positional light (GL's w), 0: directional"))
    attenuation: tuple[float, float, float] = _field((1.0, 0.0, 0.0), Spec(
        size=3, gpu="attenuation", gpu_doc="constant, linear, quadratic attenuation"))

    def _check(self, label: str, prefix: str = "") -> None:
        super()._check(label, prefix)
        if max(self.attenuation) == 0:
            raise ValueError(f"{label}: attenuation must be ≥ 0 and not all zero, "
                             f"got {self.attenuation}")


@dataclass(kw_only=True)
class SpotLight(PointLight):
    """A positional light limited to a cone about ``direction`` (its axis, unit, world).

    ``cutoff`` is the cone's half-angle in degrees, 0 < cutoff ≤ 90; ``exponent`` ≥ 0 is the
    GL spot exponent. With a :class:`Beam` the amplifier uses the beam-line term.
    """

    kind_code: ClassVar[int] = SPOT
    direction: tuple[float, float, float] = _field((0.0, 0.0, -1.0), _DIRECTION)
    cutoff: float = _field(30.0, Spec(
        lo_open=True, hi=90.0, gpu="cos_cutoff", to_gpu=_cos_degrees,
        gpu_doc="cosine of the cone's half-angle", flag="spot",
        flag_doc="1: a spot (cos_cutoff and exponent apply)"))
    exponent: float = _field(0.0, Spec(gpu="exponent", gpu_doc="GL spot exponent"))
    beam: Beam | None = None

    def _check(self, label: str, prefix: str = "") -> None:
        super()._check(label, prefix)
        if self.beam is not None:
            if not isinstance(self.beam, Beam):
                raise ValueError(f"{label}: beam must be a lightamp.Beam, got {self.beam!r}")
            self.beam._check(label)


#: The light kinds, by kind code: adding one here (a dataclass with its field list) is
#: what the arrays and the GPU record need.
KINDS: tuple[type[Light], ...] = (DirectionalLight, PointLight, SpotLight)
KIND_NAMES: tuple[str, ...] = ("directional", "point", "spot")
if any(k.kind_code != i for i, k in enumerate(KINDS)):
    raise TypeError("a light kind's kind_code must be its index in KINDS")


@functools.cache
def all_specs() -> dict[str, Spec]:
    """Every kind's fields with a :class:`Spec`, each name once, in order of first
    declaration over :data:`KINDS` (the order of the table's columns and the GPU record)."""
    out: dict[str, Spec] = {}
    for kind in KINDS:
        for name, spec in specs(kind).items():
            if out.setdefault(name, spec) != spec:
                raise TypeError(f"light field {name!r} is declared twice, differently")
    return out


@functools.cache
def kind_has(name: str) -> NDArray[np.bool_]:
    """``(len(KINDS),) bool``: which kinds have the field ``name`` (index by kind code;
    read-only)."""
    has = np.array([any(f.name == name for f in dataclasses.fields(kind)) for kind in KINDS])
    has.flags.writeable = False
    return has
