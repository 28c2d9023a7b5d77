"""The head: what the amplifier reads each frame (docs/method.md: the frame loop).

A :class:`Head` is the cyclopean head pose in world coordinates and, with an eye tracker,
the gaze. It says nothing about a display: views (eyes, fields of view) are made from it by
an HMD profile or a stereo rig (:mod:`lightamp.core.view`).
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .checks import finite_vector
from .pose import Pose
from .transforms import look_rotation, look_rows, quat_from_matrix, quat_from_rows, rigid_matrix

Array = NDArray[np.float64]


def _floats(value: ArrayLike, n: int, item: str, name: str) -> tuple[float, ...]:
    """``value`` as ``n`` finite Python floats, with :func:`finite_vector`'s errors.

    Plain floats: a head is built every frame, and numpy's per-call cost on a 3-vector
    (``isfinite``, ``norm``) is many times the arithmetic."""
    try:
        if type(value) is tuple or type(value) is list:
            v = tuple(map(float, value))
        elif isinstance(value, np.ndarray) and value.shape == (n,):
            v = tuple(value.astype(np.float64, copy=False).tolist())
        else:
            v = tuple(finite_vector(value, n, item, name).tolist())
    except (TypeError, ValueError):
        v = tuple(finite_vector(value, n, item, name).tolist())  # its error, or its reading
    if len(v) != n:
        v = tuple(finite_vector(value, n, item, name).tolist())  # its error
    if not math.isfinite(sum(v)):                 # one test; a finite sum: all finite
        for c in v:
            if not math.isfinite(c):
                raise ValueError(f"{item}: {name} must be finite, got {v}")
    return v


def _normalised4(x: float, y: float, z: float, w: float,
                 min_norm: float) -> tuple[float, float, float, float] | None:
    """Finite ``(x, y, z, w)`` scaled to unit length (by the largest component first, so
    any finite magnitude normalises), or ``None`` if its norm is below ``min_norm``."""
    m = max(abs(x), abs(y), abs(z), abs(w))
    if m > 0.0:
        x, y, z, w = x / m, y / m, z / m, w / m
        norm_w = math.sqrt(x * x + y * y + z * z + w * w)
        if m * norm_w >= min_norm:
            return (x / norm_w, y / norm_w, z / norm_w, w / norm_w)
    return None


def _unit(value: ArrayLike, n: int, item: str, name: str, what: str,
          min_norm: float) -> tuple[float, ...]:
    """:func:`~lightamp.core.checks.unit_vector` in plain floats: scaled by the largest
    component first, so any finite magnitude normalises; its errors."""
    v = _floats(value, n, item, name)
    if n == 4:                                    # written out: a head is built every frame
        q = _normalised4(*v, min_norm)
        if q is not None:
            return q
    elif n == 3:
        x, y, z = v
        m = max(abs(x), abs(y), abs(z))
        if m > 0.0:
            x, y, z = x / m, y / m, z / m
            norm_w = math.sqrt(x * x + y * y + z * z)
            if m * norm_w >= min_norm:
                return (x / norm_w, y / norm_w, z / norm_w)
    else:
        m = max(map(abs, v))
        if m > 0.0:
            w_ = [c / m for c in v]
            norm_w = math.sqrt(sum([c * c for c in w_]))
            if m * norm_w >= min_norm:
                return tuple([c / norm_w for c in w_])
    raise ValueError(f"{item}: {name} must be a non-zero {what}, got {v}")


def _unit_quaternion(value: ArrayLike, item: str, name: str) -> tuple[float, ...]:
    return _unit(value, 4, item, name, "quaternion (x, y, z, w)", 1e-9)


def _unit_direction(value: ArrayLike, item: str, name: str) -> tuple[float, ...]:
    return _unit(value, 3, item, name, "direction", 1e-12)


def _rotation(x: float, y: float, z: float, w: float) -> tuple[tuple[float, ...], ...]:
    """Rows of the rotation matrix of the unit quaternion ``(x, y, z, w)``."""
    xx, yy, zz, xy, xz, yz = x * x, y * y, z * z, x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    return ((1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)),
            (2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)),
            (2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)))


_PACK16, _PACK19 = struct.Struct("=16d").pack, struct.Struct("=19d").pack


def _frozen(values: object) -> Array:
    a = np.array(values, dtype=np.float64)
    a.setflags(write=False)
    return a


def unit_quaternion(value: ArrayLike, item: str, name: str) -> Array:
    """``value`` as a unit quaternion ``(x, y, z, w)``; ``ValueError`` naming ``name``
    for anything that is not four finite numbers of non-zero length (any magnitude
    normalises: see :func:`~lightamp.core.checks.unit_vector`)."""
    return np.array(_unit_quaternion(value, item, name))


def unit_direction(value: ArrayLike, item: str, name: str) -> Array:
    """``value`` as a unit 3-vector; ``ValueError`` naming ``name`` if it is not three
    finite numbers of non-zero length."""
    return np.array(_unit_direction(value, item, name))


@dataclass(frozen=True, eq=False)
class Head:
    """The head (cyclopean eye) pose in world coordinates, and an optional tracked gaze.

    A head is a value (its arrays are read-only): build a new one for a new pose. Bad
    input raises ``ValueError`` naming the field.

    Parameters
    ----------
    position
        head position, world, metres, ``(3,)``.
    orientation
        head-to-world rotation, a quaternion ``(x, y, z, w)`` (normalised here);
        the head looks down its local −Z with +Y up.
    gaze
        eye-tracker gaze, a unit direction in *world* coordinates, or ``None`` for the
        head's forward axis (the screen centre), as the paper does.
    """

    position: Array = field(default_factory=lambda: np.zeros(3))
    orientation: Array = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    gaze: Array | None = None
    rotation: Array = field(init=False, repr=False)

    def __post_init__(self) -> None:
        position = _floats(self.position, 3, "head", "position")
        x, y, z, w = _unit_quaternion(self.orientation, "head", "orientation")
        self._fill(position, x, y, z, w)

    @classmethod
    def _trusted(cls, px: float, py: float, pz: float, qx: float, qy: float, qz: float,
                 qw: float) -> Head:
        """The head ``Head((px, py, pz), (qx, qy, qz, qw))`` without its input checks, bit
        for bit, for callers that read the floats from an engine and checked them
        (integrations): all seven finite Python floats. A quaternion too short to
        normalise goes through the checks (their error)."""
        q = _normalised4(qx, qy, qz, qw, 1e-9)
        if q is None:
            return cls((px, py, pz), (qx, qy, qz, qw))
        x, y, z, w = q
        head = object.__new__(cls)
        d = head.__dict__
        d["gaze"] = None
        # the arrays are made when first read (__getattr__): the amplifier reads only the
        # floats; the forward axis is _rotation's third column, negated, the same operations
        d["_lazy"] = ((px, py, pz), q)
        d["_eye_gaze"] = (((px, py, pz), (-(2 * (x * z + w * y)), -(2 * (y * z - w * x)),
                                          -(1 - 2 * (x * x + y * y)))), None, None, None)
        return head

    def __getattr__(self, name: str) -> Array:
        """A trusted head's arrays, made on first read (see :meth:`_trusted`)."""
        lazy = self.__dict__.get("_lazy")
        if lazy is None or name not in ("position", "orientation", "rotation"):
            raise AttributeError(f"'{type(self).__name__}' object has no attribute '{name}'")
        self._fill(lazy[0], *lazy[1])                 # (kept: a second thread may fill too)
        return self.__dict__[name]

    def _fill(self, position: tuple[float, ...], x: float, y: float, z: float,
              w: float) -> None:
        """Set the arrays from a checked position and unit quaternion (and ``self.gaze``,
        ``None`` or still to check)."""
        set_ = object.__setattr__
        rows = _rotation(x, y, z, w)
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rows
        gaze = (-r02, -r12, -r22)                            # the forward axis
        # one read-only array, viewed as the three (one array call, not three)
        # (numpy over packed bytes: read-only, as a head's arrays are, in one call)
        if self.gaze is None:
            values = np.frombuffer(_PACK16(*position, x, y, z, w, r00, r01, r02, r10, r11,
                                           r12, r20, r21, r22))
        else:
            gaze = _unit_direction(self.gaze, "head", "gaze")
            values = np.frombuffer(_PACK19(*position, x, y, z, w, r00, r01, r02, r10, r11,
                                           r12, r20, r21, r22, *gaze))
            set_(self, "gaze", values[16:19])
        set_(self, "position", values[0:3])
        set_(self, "orientation", values[3:7])
        set_(self, "rotation", values[7:16].reshape(3, 3))
        #: ``position`` and ``gaze_direction`` as plain floats (what the amplifier reads),
        #: with the arrays they are of (a head's arrays are replaced, never changed).
        set_(self, "_eye_gaze", ((position, gaze), self.position, self.rotation, self.gaze))

    @classmethod
    def looking(cls, position: ArrayLike, forward: ArrayLike,
                up: ArrayLike = (0.0, 1.0, 0.0), gaze: ArrayLike | None = None) -> Head:
        """A head at ``position`` looking along ``forward`` with ``up`` as near to its +Y
        as it can be (world directions; ``up`` parallel to ``forward`` picks another)."""
        f = _unit_direction(forward, "head", "forward")
        u = _floats(up, 3, "head", "up")
        return cls(position, quat_from_rows(look_rows(f, u)), gaze)

    @classmethod
    def from_pose(cls, pose: Pose) -> Head:
        """The head of a tracker sample: its pose, and its gaze (head coordinates) turned
        into world."""
        if pose.gaze is None:
            return cls(pose.position, pose.orientation)
        rows = _rotation(*_unit_quaternion(pose.orientation, "head", "orientation"))
        g = _floats(pose.gaze, 3, "head", "gaze")
        return cls(pose.position, pose.orientation,
                   tuple(r[0] * g[0] + r[1] * g[1] + r[2] * g[2] for r in rows))

    @classmethod
    def from_matrix(cls, matrix: ArrayLike, gaze: ArrayLike | None = None) -> Head:
        """A head from a 4×4 head-to-world matrix (its rotation part re-orthonormalised
        through its forward and up axes)."""
        m = np.asarray(matrix, dtype=np.float64)
        if m.shape != (4, 4) or not np.all(np.isfinite(m)):
            raise ValueError(f"head: matrix must be a finite 4×4 array, got shape {m.shape}")
        return cls(m[:3, 3], quat_from_matrix(look_rotation(-m[:3, 2], m[:3, 1])), gaze)

    @property
    def forward(self) -> Array:
        """The head's forward axis (world, unit): its local −Z."""
        return -self.rotation[:, 2]

    @property
    def up(self) -> Array:
        """The head's up axis (world, unit): its local +Y."""
        return self.rotation[:, 1]

    @property
    def right(self) -> Array:
        """The head's right axis (world, unit): its local +X; the eyes sit along it."""
        return self.rotation[:, 0]

    @property
    def gaze_direction(self) -> Array:
        """The direction the amplifier uses: the tracked gaze, else the head's forward axis."""
        return self.forward if self.gaze is None else self.gaze

    def matrix(self) -> Array:
        """4×4 head-to-world matrix."""
        return rigid_matrix(self.rotation, self.position)

    def __repr__(self) -> str:
        gaze = None if self.gaze is None else tuple(np.round(self.gaze, 6).tolist())
        return (f"Head(position={tuple(np.round(self.position, 6).tolist())}, "
                f"orientation={tuple(np.round(self.orientation, 6).tolist())}, gaze={gaze})")
