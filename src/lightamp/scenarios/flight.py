"""The helicopter's flight: a circle about the building, as pure functions of time.

World frame: the building stands on the street (``y = 0``) centred on the ``y`` axis; the
viewer's window faces ``+z``. Azimuth ``φ`` is measured about ``+y`` from ``+z`` (so
``φ = 0`` is straight in front of the viewer's window and ``φ = 90°`` is at ``+x``);
counter-clockwise seen from above is increasing ``φ``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lightamp.core.transforms import (
    look_rotation,
    quat_from_axis_angle,
    quat_from_matrix,
    quat_multiply,
)

Array = NDArray[np.float64]


@dataclass(frozen=True)
class FlightPath:
    """A circular path of ``radius`` (m) at ``altitude`` (m) flown at ``speed`` (m/s),
    passing ``φ = 0`` (in front of the window) at ``front_time`` (s)."""

    radius: float = 30.0
    altitude: float = 12.0
    speed: float = 6.0
    front_time: float = 6.0
    clockwise: bool = False
    bank_deg: float = 8.0
    pitch_deg: float = 4.0

    @property
    def angular_speed(self) -> float:
        """Signed ``dφ/dt``, rad/s."""
        w = self.speed / self.radius
        return -w if self.clockwise else w

    def azimuth(self, t: float) -> float:
        """``φ(t)`` in radians."""
        return self.angular_speed * (float(t) - self.front_time)

    def position(self, t: float) -> Array:
        """World position of the helicopter's centre, ``(3,)`` metres."""
        phi = self.azimuth(t)
        return np.array([self.radius * math.sin(phi), self.altitude,
                         self.radius * math.cos(phi)])

    def heading(self, t: float) -> Array:
        """Unit horizontal direction of travel (toward the building when hovering)."""
        phi = self.azimuth(t)
        if self.speed == 0:
            return -np.array([math.sin(phi), 0.0, math.cos(phi)])
        sign = -1.0 if self.clockwise else 1.0
        return sign * np.array([math.cos(phi), 0.0, -math.sin(phi)])

    def orientation(self, t: float) -> Array:
        """Body-to-world quaternion ``(x, y, z, w)``: nose (local −Z) along the heading,
        pitched nose-down by ``pitch_deg`` and banked into the turn by ``bank_deg``."""
        q_yaw = quat_from_matrix(look_rotation(self.heading(t)))
        if self.speed == 0:
            return q_yaw
        # Turning toward the centre: counter-clockwise flight turns left (roll > 0).
        bank = math.radians(self.bank_deg) * (-1.0 if self.clockwise else 1.0)
        q_pitch = quat_from_axis_angle((1.0, 0.0, 0.0), -math.radians(self.pitch_deg))
        q_roll = quat_from_axis_angle((0.0, 0.0, 1.0), bank)
        return quat_multiply(q_yaw, quat_multiply(q_pitch, q_roll))
