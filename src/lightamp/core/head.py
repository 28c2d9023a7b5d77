"""The head: what the amplifier reads each frame (docs/method.md: the frame loop).

A :class:`Head` is the cyclopean head pose in world coordinates and, with an eye tracker,
the gaze. It says nothing about a display: views (eyes, fields of view) are made from it by
an HMD profile or a stereo rig (:mod:`lightamp.core.view`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .checks import finite_vector, unit_vector
from .pose import Pose
from .transforms import look_rotation, quat_from_matrix, quat_to_matrix

Array = NDArray[np.float64]


def unit_quaternion(value: ArrayLike, item: str, name: str) -> Array:
    """``value`` as a unit quaternion ``(x, y, z, w)``; ``ValueError`` naming ``name``
    for anything that is not four finite numbers of non-zero length (any magnitude
    normalises: see :func:`~lightamp.core.checks.unit_vector`)."""
    return unit_vector(value, 4, item, name, what="quaternion (x, y, z, w)", min_norm=1e-9)


def unit_direction(value: ArrayLike, item: str, name: str) -> Array:
    """``value`` as a unit 3-vector; ``ValueError`` naming ``name`` if it is not three
    finite numbers of non-zero length."""
    return unit_vector(value, 3, item, name)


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
        set_ = object.__setattr__
        set_(self, "position", finite_vector(self.position, 3, "head", "position"))
        set_(self, "orientation", unit_quaternion(self.orientation, "head", "orientation"))
        if self.gaze is not None:
            set_(self, "gaze", unit_direction(self.gaze, "head", "gaze"))
        set_(self, "rotation", quat_to_matrix(self.orientation))
        for a in (self.position, self.orientation, self.gaze, self.rotation):
            if a is not None:
                a.flags.writeable = False

    @classmethod
    def looking(cls, position: ArrayLike, forward: ArrayLike,
                up: ArrayLike = (0.0, 1.0, 0.0), gaze: ArrayLike | None = None) -> Head:
        """A head at ``position`` looking along ``forward`` with ``up`` as near to its +Y
        as it can be (world directions; ``up`` parallel to ``forward`` picks another)."""
        f = unit_direction(forward, "head", "forward")
        u = finite_vector(up, 3, "head", "up")
        return cls(position, quat_from_matrix(look_rotation(f, u)), gaze)

    @classmethod
    def from_pose(cls, pose: Pose) -> Head:
        """The head of a tracker sample: its pose, and its gaze (head coordinates) turned
        into world."""
        rotation = quat_to_matrix(pose.orientation)
        gaze = None if pose.gaze is None else rotation @ np.asarray(pose.gaze, np.float64)
        return cls(pose.position, pose.orientation, gaze)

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
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.position
        return m

    def __repr__(self) -> str:
        gaze = None if self.gaze is None else tuple(np.round(self.gaze, 6).tolist())
        return (f"Head(position={tuple(np.round(self.position, 6).tolist())}, "
                f"orientation={tuple(np.round(self.orientation, 6).tolist())}, gaze={gaze})")
