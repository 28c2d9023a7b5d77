"""Views: what a renderer draws, one per eye or camera (docs/method.md: headsets and stereo).

A :class:`View` is an eye pose, a field of view given as four angles as OpenXR gives them
(:class:`Fov`, OpenXR's ``XrFovf``), near/far planes and a viewport. HMD profiles
(:meth:`lightamp.core.HMDProfile.views`), the stereo rig here (:func:`stereo_views`), an
OpenXR runtime or another engine's camera all make views; the renderer reads nothing else.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from .head import _PACK16, Head, _floats, _rotation, _unit_quaternion
from .transforms import rigid_matrix

Array = NDArray[np.float64]
#: ``(x, y, width, height)`` in pixels, origin at the target's lower left (GL).
Viewport = tuple[int, int, int, int]

_HALF_PI = math.pi / 2


@dataclass(frozen=True)
class Fov:
    """A field of view as four angles in radians, as OpenXR's ``XrFovf``: the angles of the
    left, right, top and bottom edges of the image from the view axis (−Z), positive to the
    right and up. A symmetric view has ``left = −right`` and ``down = −up``; a headset's eye
    usually does not (its left and right angles differ). Each angle lies in (−π/2, π/2),
    ``left < right`` and ``down < up``."""

    left: float
    right: float
    up: float
    down: float

    def __post_init__(self) -> None:
        for name in ("left", "right", "up", "down"):
            value = getattr(self, name)
            try:
                x = float(value)
            except (TypeError, ValueError):
                raise ValueError(f"fov: {name} must be a number (radians), got {value!r}") from None
            if not (math.isfinite(x) and -_HALF_PI < x < _HALF_PI):
                raise ValueError(f"fov: {name} must be a finite angle in (−π/2, π/2) radians, "
                                 f"got {value!r}")
            object.__setattr__(self, name, x)
        if not self.left < self.right:
            raise ValueError(f"fov: left ({self.left}) must be less than right ({self.right})")
        if not self.down < self.up:
            raise ValueError(f"fov: down ({self.down}) must be less than up ({self.up})")

    @classmethod
    def from_tangents(cls, left: float, right: float, up: float, down: float) -> Fov:
        """A field of view from the image edges on a plane at unit distance (``tan`` of
        each angle), as glFrustum's edges divided by ``near``."""
        return cls(math.atan(left), math.atan(right), math.atan(up), math.atan(down))

    @classmethod
    def symmetric(cls, horizontal: float, vertical: float) -> Fov:
        """A symmetric field of view from its full horizontal and vertical angles (radians)."""
        return cls(-horizontal / 2, horizontal / 2, vertical / 2, -vertical / 2)

    @cached_property
    def tangents(self) -> tuple[float, float, float, float]:
        """``(tan left, tan right, tan up, tan down)``: the image edges at unit distance."""
        return (math.tan(self.left), math.tan(self.right), math.tan(self.up),
                math.tan(self.down))

    @property
    def horizontal(self) -> float:
        """Full horizontal angle, radians."""
        return self.right - self.left

    @property
    def vertical(self) -> float:
        """Full vertical angle, radians."""
        return self.up - self.down


def _viewport(value: object) -> Viewport | None:
    if value is None:
        return None
    try:
        items = tuple(value)  # type: ignore[arg-type]
        ints = tuple(int(v) for v in items)
        ok = len(ints) == 4 and all(float(v) == i for v, i in zip(items, ints, strict=True))
    except (TypeError, ValueError):
        ok = False
    if not ok or ints[0] < 0 or ints[1] < 0 or ints[2] <= 0 or ints[3] <= 0:
        raise ValueError(f"view: viewport must be (x, y, width, height) in whole pixels, "
                         f"x, y ≥ 0 and width, height > 0, got {value!r}")
    return ints  # type: ignore[return-value]


@dataclass(frozen=True, eq=False)
class View:
    """One eye or camera: what a renderer draws.

    A view is a value (its arrays are read-only). Bad input raises ``ValueError`` naming
    the field.

    Parameters
    ----------
    position
        eye position, world, metres.
    orientation
        eye-to-world rotation, quaternion ``(x, y, z, w)``; the eye looks down its
        local −Z with +Y up.
    fov
        the (possibly asymmetric) field of view, a :class:`Fov`.
    near, far
        clip distances, metres, ``0 < near < far``.
    viewport
        ``(x, y, width, height)`` pixels in the target (origin lower left), or
        ``None`` for the whole target.
    """

    position: Array
    orientation: Array
    fov: Fov
    near: float = 0.05
    far: float = 500.0
    viewport: Viewport | None = None
    rotation: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        # Plain floats: views are made every frame (two per head), and numpy's per-call
        # cost on a 4-vector is many times the arithmetic. The rotation is that of the
        # quaternion normalised once more (as quat_to_matrix does), bit for bit.
        set_ = object.__setattr__
        position = _floats(self.position, 3, "view", "position")
        q = _unit_quaternion(self.orientation, "view", "orientation")
        if not isinstance(self.fov, Fov):
            raise ValueError(f"view: fov must be a lightamp Fov, got {type(self.fov).__name__}")
        for name in ("near", "far"):
            value = getattr(self, name)
            try:
                set_(self, name, float(value))
            except (TypeError, ValueError):
                raise ValueError(f"view: {name} must be a number (metres), got {value!r}") from None
        if not (0 < self.near < math.inf):
            raise ValueError(f"view: near must be a finite distance > 0, got {self.near}")
        if not (self.near < self.far < math.inf):
            raise ValueError(f"view: far must be finite and greater than near "
                             f"({self.near}), got {self.far}")
        set_(self, "viewport", _viewport(self.viewport))
        rotation = _rotation(*_unit_quaternion(q, "view", "orientation"))
        # the three arrays as views of one read-only array (one numpy call, not three)
        values = np.frombuffer(_PACK16(*position, *q, *rotation[0], *rotation[1],
                                       *rotation[2]))
        set_(self, "position", values[0:3])
        set_(self, "orientation", values[3:7])
        set_(self, "rotation", values[7:16].reshape(3, 3))
        #: The position and the rotation's rows as plain floats (what view_rows reads).
        set_(self, "_pose_floats", (position, rotation))

    def _moved(self, position: tuple[float, float, float], fov: Fov) -> View:
        """This view with its eye at ``position`` (finite floats) and the field of view
        ``fov``, without checking again what it shares (the other eye of a rig: its
        orientation, rotation and planes)."""
        view = object.__new__(View)
        mine = self.__dict__
        view.__dict__.update({name: mine[name] for name in _FIELDS})   # no caches
        at = np.array(position, np.float64)
        at.flags.writeable = False
        view.__dict__["position"], view.__dict__["fov"] = at, fov
        view.__dict__["_pose_floats"] = (tuple(position), mine["_pose_floats"][1])
        return view

    def with_viewport(self, viewport: Viewport | None) -> View:
        """The same view drawn into another part of a target."""
        return replace(self, viewport=viewport)

    def matrix(self) -> Array:
        """4×4 eye-to-world matrix."""
        return rigid_matrix(self.rotation, self.position)

    def view_matrix(self) -> Array:
        """4×4 world-to-eye matrix (:func:`~lightamp.core.transforms.invert_rigid` of
        :meth:`matrix`, without building that first)."""
        return np.array(self.view_rows())

    def view_rows(self) -> tuple[tuple[float, ...], ...]:
        """:meth:`view_matrix` as four rows of floats (a renderer stacks every view's in
        one array): ``Rᵀ`` and ``−Rᵀ·p``, summed in the order of numpy's product."""
        (x, y, z), ((a, b, c), (d, e, f), (g, h, i)) = self._pose_floats
        return ((a, d, g, -(a * x + d * y + g * z)), (b, e, h, -(b * x + e * y + h * z)),
                (c, f, i, -(c * x + f * y + i * z)), (0.0, 0.0, 0.0, 1.0))

    def projection(self) -> Array:
        """4×4 OpenGL projection (clip z in [−w, w]) from the four angles: OpenXR's
        ``XrMatrix4x4f_CreateProjectionFov`` for OpenGL,

        ``P[0,0] = 2/(tan r − tan l)``, ``P[0,2] = (tan r + tan l)/(tan r − tan l)``,
        ``P[1,1] = 2/(tan u − tan d)``, ``P[1,2] = (tan u + tan d)/(tan u − tan d)``,
        ``P[2,2] = −(f + n)/(f − n)``, ``P[2,3] = −2fn/(f − n)``, ``P[3,2] = −1``.
        """
        return np.array(self.projection_rows())

    def projection_rows(self) -> tuple[tuple[float, ...], ...]:
        """:meth:`projection` as four rows of floats."""
        tl, tr, tu, td = self.fov.tangents
        n, f = self.near, self.far
        return ((2.0 / (tr - tl), 0.0, (tr + tl) / (tr - tl), 0.0),
                (0.0, 2.0 / (tu - td), (tu + td) / (tu - td), 0.0),
                (0.0, 0.0, -(f + n) / (f - n), -2.0 * f * n / (f - n)),
                (0.0, 0.0, -1.0, 0.0))

    def clip_from_world(self) -> Array:
        """``projection() @ view_matrix()``."""
        return self.projection() @ self.view_matrix()


#: The fields of a :class:`View`.
_FIELDS = tuple(f.name for f in fields(View))


def mono_view(head: Head, fov: Fov, *, near: float = 0.05, far: float = 500.0,
              viewport: Viewport | None = None) -> View:
    """One view at the head (cyclopean eye): a desktop window, a mono HMD."""
    return View(head.position, head.orientation, fov, near, far, viewport)


def stereo_views(head: Head, fov: Fov, *, ipd_m: float = 0.064,
                 convergence_m: float | None = None, near: float = 0.05, far: float = 500.0,
                 viewport: Viewport | None = None) -> tuple[View, View]:
    """A stereo rig: ``(left, right)`` eyes ± ``ipd_m``/2 along the head's right axis, with
    the head's orientation (parallel axes).

    ``fov`` is the field of view each eye would have with parallel frusta. With
    ``convergence_m`` (metres) each eye's frustum is shifted toward the other (off-axis) so
    that points at that distance have zero disparity; ``None`` keeps them as given, which
    puts zero disparity at infinity, as an HMD's collimated optics do.
    """
    try:
        ipd = float(ipd_m)
    except (TypeError, ValueError):
        ipd = math.nan
    if not (math.isfinite(ipd) and 0 <= ipd < 1):
        raise ValueError(f"stereo rig: ipd_m must be in [0, 1) metres, got {ipd_m!r}")
    if convergence_m is not None:
        try:
            conv = float(convergence_m)
        except (TypeError, ValueError):
            conv = math.nan
        if not (math.isfinite(conv) and conv > 0):
            raise ValueError(f"stereo rig: convergence_m must be > 0 metres, got "
                             f"{convergence_m!r}")
    tl, tr, tu, td = fov.tangents
    (rx, _, _), (ry, _, _), (rz, _, _) = head.rotation.tolist()   # the right axis
    px, py, pz = head.position.tolist()
    views: list[View] = []
    for sign in (-1.0, 1.0):
        eye_fov = fov
        if convergence_m is not None:
            shift = -sign * 0.5 * ipd / conv
            eye_fov = Fov.from_tangents(tl + shift, tr + shift, tu, td)
        k = sign * 0.5 * ipd
        eye = (px + k * rx, py + k * ry, pz + k * rz)
        if not views:
            views.append(View(eye, head.orientation, eye_fov, near, far, viewport))
        elif all(map(math.isfinite, eye)):       # the right eye shares the left's checks
            views.append(views[0]._moved(eye, eye_fov))
        else:
            views.append(View(eye, head.orientation, eye_fov, near, far, viewport))
    return views[0], views[1]


def side_by_side(views: tuple[View, ...] | list[View], width: int,
                 height: int) -> tuple[View, ...]:
    """The views laid out left to right in one target, each ``width × height`` pixels."""
    for name, value in (("width", width), ("height", height)):
        if not isinstance(value, int | np.integer) or isinstance(value, bool) or value < 1:
            raise ValueError(f"side_by_side: {name} must be a whole number of pixels ≥ 1, "
                             f"got {value!r}")
    width, height = int(width), int(height)
    return tuple(v.with_viewport((i * width, 0, width, height)) for i, v in enumerate(views))

