"""The viewer: head pose, gaze, and the per-eye view and projection of an HMD."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .checks import finite_vector, number, unit_vector
from .hmd import HMDProfile, get_profile
from .pose import Pose
from .transforms import frustum, invert_rigid, look_rotation, quat_from_matrix, quat_to_matrix

Eye = Literal["center", "left", "right"]
_EYE_SIGN = {"center": 0.0, "left": -1.0, "right": 1.0}


def _finite3(value: ArrayLike, name: str) -> NDArray[np.float64]:
    return finite_vector(value, 3, "viewer", name)


@dataclass(kw_only=True)
class Viewer:
    """The head (cyclopean eye) pose, an optional tracked gaze, and the HMD.

    Parameters
    ----------
    position : head position in world coordinates, metres.
    forward, up : head orientation as a forward axis and an approximate up (world).
    orientation : head orientation as a quaternion ``(x, y, z, w)`` or a 3×3 matrix,
        instead of ``forward``/``up``; local −Z is forward, +Y up.
    gaze : eye-tracker gaze, a unit direction in world coordinates; ``None`` uses the
        head's forward axis (the screen centre), as the paper does.
    hmd : profile name (see :data:`lightamp.core.hmd.PROFILES`) or an :class:`HMDProfile`.
    ipd_m : interpupillary distance in metres; ``None`` takes the profile's.
    convergence_m : distance of the zero-disparity plane for off-axis stereo frusta;
        ``None`` puts it at infinity (parallel, symmetric frusta).
    """

    position: ArrayLike = (0.0, 0.0, 0.0)
    forward: ArrayLike | None = None
    up: ArrayLike = (0.0, 1.0, 0.0)
    orientation: ArrayLike | None = None
    gaze: ArrayLike | None = None
    hmd: str | HMDProfile | None = "v8"
    ipd_m: float | None = None
    convergence_m: float | None = None
    rotation: NDArray[np.float64] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        self.profile: HMDProfile = get_profile(self.hmd)
        self.set_pose(self.position, forward=self.forward, up=self.up,
                      orientation=self.orientation)
        self.set_gaze(self.gaze)
        if self.ipd_m is None:
            self.ipd_m = self.profile.ipd_m
        self.ipd_m = number(self.ipd_m, "viewer", "ipd_m")
        if not (np.isfinite(self.ipd_m) and 0 <= self.ipd_m < 1):
            raise ValueError(f"viewer: ipd_m must be in [0, 1) metres, got {self.ipd_m}")
        if self.convergence_m is not None:
            self.convergence_m = number(self.convergence_m, "viewer", "convergence_m")
            if not (np.isfinite(self.convergence_m) and self.convergence_m > 0):
                raise ValueError(f"viewer: convergence_m must be > 0, got {self.convergence_m}")

    # --- pose -----------------------------------------------------------------------
    def set_pose(self, position: ArrayLike, *, forward: ArrayLike | None = None,
                 up: ArrayLike = (0.0, 1.0, 0.0), orientation: ArrayLike | None = None) -> None:
        """Set the head pose (validated: a non-finite value raises, naming the field)."""
        self.position = _finite3(position, "position")
        if orientation is not None:
            try:
                o = np.array(orientation, dtype=np.float64)
            except (TypeError, ValueError):
                raise ValueError(f"viewer: orientation must be a quaternion (4,) or a 3×3 "
                                 f"matrix of numbers, got {orientation!r}") from None
            if not np.all(np.isfinite(o)):
                raise ValueError("viewer: orientation must be finite")
            if o.shape == (4,):
                self.rotation = quat_to_matrix(unit_vector(o, 4, "viewer", "orientation",
                                                           what="quaternion", min_norm=1e-9))
            elif o.shape == (3, 3):
                self.rotation = look_rotation(-o[:, 2], o[:, 1])
            else:
                raise ValueError(f"viewer: orientation must be a quaternion (4,) or a 3×3 "
                                 f"matrix, got shape {o.shape}")
        else:
            f = unit_vector((0.0, 0.0, -1.0) if forward is None else forward, 3, "viewer",
                            "forward", what="vector")
            self.rotation = look_rotation(f, unit_vector(up, 3, "viewer", "up", what="vector"))
        self.forward = -self.rotation[:, 2]
        self.up = self.rotation[:, 1]
        self.orientation = quat_from_matrix(self.rotation)

    def set_gaze(self, gaze: ArrayLike | None) -> None:
        """Set the tracked gaze (world direction), or ``None`` for the head's forward axis."""
        if gaze is None:
            self.gaze = None
            return
        self.gaze = unit_vector(gaze, 3, "viewer", "gaze")

    def apply(self, pose: Pose) -> None:
        """Take a tracker sample: head pose, and gaze (head coordinates) turned into world."""
        self.set_pose(pose.position, orientation=pose.orientation)
        self.set_gaze(None if pose.gaze is None else self.rotation @ pose.gaze)

    @property
    def right(self) -> NDArray[np.float64]:
        return self.rotation[:, 0]

    @property
    def gaze_direction(self) -> NDArray[np.float64]:
        """The direction the amplifier uses: tracked gaze, else the head's forward axis."""
        return self.forward if self.gaze is None else self.gaze

    def head_matrix(self) -> NDArray[np.float64]:
        """4×4 head-to-world matrix."""
        m = np.eye(4)
        m[:3, :3] = self.rotation
        m[:3, 3] = self.position
        return m

    # --- eyes -----------------------------------------------------------------------
    def eye_position(self, eye: Eye = "center") -> NDArray[np.float64]:
        """World position of an eye: ± IPD/2 along the head's right axis."""
        return self.position + _EYE_SIGN[eye] * 0.5 * self.ipd_m * self.right

    def view_matrix(self, eye: Eye = "center") -> NDArray[np.float64]:
        """4×4 world-to-eye matrix; the eyes' axes are parallel to the head's."""
        m = self.head_matrix()
        m[:3, 3] = self.eye_position(eye)
        return invert_rigid(m)

    def projection_matrix(self, eye: Eye = "center", *, near: float | None = None,
                          far: float | None = None) -> NDArray[np.float64]:
        """4×4 OpenGL projection for one eye, from the profile's per-eye FOV.

        With ``convergence_m`` set, each eye's frustum is shifted toward the other
        (off-axis) so that points at that distance have zero disparity.
        """
        n = self.profile.near_m if near is None else near
        f = self.profile.far_m if far is None else far
        tx, ty = self.profile.tan_half_fov
        shift = 0.0
        if self.convergence_m is not None:
            shift = -_EYE_SIGN[eye] * 0.5 * self.ipd_m / self.convergence_m
        return frustum(n * (-tx + shift), n * (tx + shift), -n * ty, n * ty, n, f)
