"""The trainee's scripted head motion: look around the room, catch the beam, turn away.

Directions are given as ``(yaw, pitch)`` in degrees relative to the window's normal
(``+z``, straight out of the window): positive yaw turns left, positive pitch looks up
(the core's ``quat_from_ypr_deg`` convention).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lightamp.core.pose import Pose
from lightamp.core.transforms import (
    look_rotation,
    quat_from_matrix,
    quat_from_ypr_deg,
    quat_multiply,
    quat_slerp,
)
from lightamp.tracking.scripted import ScriptedMotion, look_around

from .config import HeadMotionConfig

Array = NDArray[np.float64]

#: Head-to-world rotation of "looking straight out of the window" (yaw 180° about +y).
WINDOW_FACING = quat_from_ypr_deg(180.0, 0.0, 0.0)

#: Seconds the head stays locked on the helicopter around the pass, and to blend in/out.
HOLD_S, BLEND_S = 0.9, 1.3


def look_quat(eye: ArrayLike, target: ArrayLike) -> Array:
    """Head-to-world quaternion looking from ``eye`` at ``target``, no roll."""
    d = np.asarray(target, np.float64) - np.asarray(eye, np.float64)
    return quat_from_matrix(look_rotation(d))


def relative_ypr(eye: ArrayLike, target: ArrayLike) -> tuple[float, float]:
    """``(yaw, pitch)`` in degrees of the direction ``eye → target``, relative to +z.

    Yaw is positive to the left as seen by a head facing +z (toward +x), as in the core.
    """
    d = np.asarray(target, np.float64) - np.asarray(eye, np.float64)
    d = d / np.linalg.norm(d)
    yaw = math.degrees(math.atan2(d[0], d[2]))    # 0 along +z, positive toward +x (left)
    return yaw, math.degrees(math.asin(float(np.clip(d[1], -1.0, 1.0))))


class CatchTheBeam:
    """A pose source: scripted looking around, locked on the searchlight near the pass.

    The head stands at ``eye``. Away from ``front_time`` it plays a
    :func:`~lightamp.tracking.scripted.look_around` script (into the room, along the
    street, up); within ``HOLD_S`` of ``front_time`` it looks straight at the lamp (the
    beam in the eyes); between, it slerps smoothly from one to the other. ``kind`` =
    ``"follow"`` always looks at the lamp, ``"fixed"`` stares out of the window at the
    helicopter's height, ``"sweep"`` turns the head back and forth across the lamp
    (yaw ``amplitude · sin(2π · sweep_hz · t)`` about the direction to it; the flash test).

    Parameters
    ----------
    lamp_position
        ``f(t) -> (3,)`` world position of the searchlight.
    """

    def __init__(self, cfg: HeadMotionConfig, eye: ArrayLike, lamp_position: Callable[[float],
                 Array], *, front_time: float, duration: float) -> None:
        self.kind = cfg.kind
        self.amplitude, self.sweep_hz = cfg.amplitude, cfg.sweep_hz
        self.eye = np.asarray(eye, np.float64).copy()
        self.lamp_position = lamp_position
        self.front_time = float(front_time)
        a = cfg.amplitude
        _, pitch_front = relative_ypr(self.eye, lamp_position(front_time))
        self.fixed_q = quat_multiply(WINDOW_FACING, quat_from_ypr_deg(0.0, pitch_front, 0.0))
        # Looking around: into the room on the left, along the street to the right, up at
        # the sky, down at the street; later turning away from the glare.
        end = max(duration, front_time + HOLD_S + BLEND_S + 2.0, 1.0)
        targets = [(0.0, 0.55 * a, -14.0), (0.22 * end, -0.8 * a, -4.0),
                   (0.42 * end, 0.3 * a, 10.0), (0.62 * end, 0.95 * a, -18.0),
                   (0.82 * end, -0.5 * a, -10.0), (end, 0.2 * a, 0.0)]
        self.scan: ScriptedMotion = look_around(targets, position=self.eye,
                                                base_orientation=WINDOW_FACING)

    def weight(self, t: float) -> float:
        """How much the head looks at the lamp (1) rather than the script (0) at ``t``."""
        if self.kind in ("follow", "sweep"):
            return 1.0
        if self.kind == "fixed":
            return 0.0
        off = abs(t - self.front_time) - HOLD_S
        if off <= 0:
            return 1.0
        u = min(off / BLEND_S, 1.0)
        return 1.0 - u * u * (3.0 - 2.0 * u)

    def sample(self, t: float) -> Pose:
        """The head pose at ``t`` (seconds); always a pose, a pure function of time."""
        t = float(t)
        if self.kind == "fixed":
            return Pose.make(t, self.eye, self.fixed_q)
        if self.kind == "sweep":
            yaw = self.amplitude * math.sin(2 * math.pi * self.sweep_hz * t)
            q = quat_multiply(look_quat(self.eye, self.lamp_position(t)),
                              quat_from_ypr_deg(yaw, 0.0, 0.0))
            return Pose.make(t, self.eye, q)
        w = self.weight(t)
        base = self.scan.sample(t).orientation
        if w > 0:
            q = quat_slerp(base, look_quat(self.eye, self.lamp_position(t)), w)
        else:
            q = base
        return Pose.make(t, self.eye, q)
