"""OpenXR poses and views as lightamp's: pure maths, no pyopenxr needed.

OpenXR's conventions are lightamp's: right-handed, +Y up, −Z forward, metres,
quaternions ``(x, y, z, w)``. So an ``XrPosef`` maps over unchanged, component by
component; what is added here is the **anchor**, the rigid transform that places the
runtime's reference space (``LOCAL``: origin at the head's position when the session
started, −Z its forward, +Y up) in the scene's world::

    p_world = R_anchor · p_xr + t_anchor,     q_world = q_anchor ⊗ q_xr

Per frame the runtime gives, at the predicted display time, the head (the ``VIEW``
space: the cyclopean eye) and one pose plus ``XrFovf`` per eye. From them:
:func:`head_pose` (what the amplifier reads, once per frame) and :func:`eye_views`
(what the renderer draws, one :class:`View` per eye, with the OpenXR projection).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lightamp.core.pose import Pose
from lightamp.core.transforms import normalize, quat_multiply, quat_slerp, quat_to_matrix
from lightamp.core.view import Fov, View

Array = NDArray[np.float64]


def pose_from_posef(posef: Any) -> tuple[Array, Array]:
    """``(position (3,), orientation (4,) x y z w)`` of an ``XrPosef`` (or anything with
    ``.position.x/y/z`` and ``.orientation.x/y/z/w``), unchanged: OpenXR and lightamp share
    axes and quaternion order."""
    p, q = posef.position, posef.orientation
    return (np.array([p.x, p.y, p.z], np.float64), np.array([q.x, q.y, q.z, q.w], np.float64))


def posef_from_pose(position: ArrayLike, orientation: ArrayLike) -> Any:
    """An ``xr.Posef`` from a position and a quaternion ``(x, y, z, w)`` (needs pyopenxr)."""
    import xr

    p = np.asarray(position, np.float64).reshape(3)
    q = normalize(np.asarray(orientation, np.float64).reshape(4))
    return xr.Posef(orientation=xr.Quaternionf(*(float(v) for v in q)),
                    position=xr.Vector3f(*(float(v) for v in p)))


def fov_from_xr(fov: Any) -> Fov:
    """A :class:`Fov` from an ``XrFovf`` (``angle_left``, ``angle_right``, ``angle_up``,
    ``angle_down``, radians)."""
    return Fov(float(fov.angle_left), float(fov.angle_right), float(fov.angle_up),
               float(fov.angle_down))


@dataclass(frozen=True)
class Anchor:
    """Where the runtime's reference space sits in the scene: its origin (world, metres)
    and its orientation (quaternion ``(x, y, z, w)``, reference-to-world)."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def apply(self, position: ArrayLike, orientation: ArrayLike) -> tuple[Array, Array]:
        """A pose in the reference space → the same pose in the world."""
        r = quat_to_matrix(np.asarray(self.orientation, np.float64))
        p = r @ np.asarray(position, np.float64) + np.asarray(self.position, np.float64)
        q = normalize(quat_multiply(self.orientation, orientation))
        return p, q

    def direction(self, d: ArrayLike) -> Array:
        """A direction in the reference space → world."""
        return quat_to_matrix(np.asarray(self.orientation, np.float64)) @ np.asarray(d, float)


def head_pose(t: float, position: ArrayLike, orientation: ArrayLike, anchor: Anchor,
              gaze: ArrayLike | None = None) -> Pose:
    """The amplifier's head for time ``t`` (seconds): the ``VIEW`` space's pose in the
    reference space, placed by ``anchor``; ``gaze`` in head coordinates (``None``: the
    head's forward axis). Raises ``ValueError`` naming a non-finite field."""
    p, q = anchor.apply(position, orientation)
    return Pose.make(t, p, q, gaze)


def head_from_eyes(eyes: Sequence[tuple[ArrayLike, ArrayLike]]) -> tuple[Array, Array]:
    """The cyclopean head from the eyes' poses when the ``VIEW`` space cannot be located:
    the eyes' mean position and the halfway rotation of the first and the last."""
    ps = np.array([np.asarray(p, np.float64) for p, _ in eyes])
    q0, q1 = (np.asarray(eyes[0][1], np.float64), np.asarray(eyes[-1][1], np.float64))
    return ps.mean(axis=0), normalize(quat_slerp(q0, q1, 0.5))


def eye_views(eyes: Sequence[tuple[ArrayLike, ArrayLike, Fov]], anchor: Anchor, *,
              near: float, far: float,
              sizes: Sequence[tuple[int, int]]) -> list[View]:
    """One :class:`View` per eye: each eye's pose (reference space) placed by ``anchor``,
    its own asymmetric field of view, clip planes in metres, the full swapchain image of
    ``sizes[i]`` (width, height) pixels as its viewport."""
    out = []
    for (p, q, fov), (w, h) in zip(eyes, sizes, strict=True):
        wp, wq = anchor.apply(p, q)
        out.append(View(position=wp, orientation=wq, fov=fov, near=near, far=far,
                        viewport=(0, 0, int(w), int(h))))
    return out


def gaze_in_head(orientation: ArrayLike) -> Array:
    """Eye-gaze direction (unit, head coordinates) from the gaze pose's orientation
    located in the ``VIEW`` space: the pose looks down its local −Z."""
    return quat_to_matrix(normalize(np.asarray(orientation, np.float64))) @ np.array(
        [0.0, 0.0, -1.0])


__all__ = ["Anchor", "Fov", "View", "eye_views", "fov_from_xr", "gaze_in_head",
           "head_from_eyes", "head_pose", "pose_from_posef", "posef_from_pose"]
