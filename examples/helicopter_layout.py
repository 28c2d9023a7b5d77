"""The helicopter searchlight scene both engine examples build (lightamp's frame: +Y up,
metres): a street of blocks at night, a viewer at a window, a helicopter crossing with its
searchlight sweeping the street and, at ``T_EYES`` seconds, into the viewer's eyes."""

from __future__ import annotations

import math

import numpy as np

from lightamp.scene import Mesh, box, merge, plane, sphere

EYE = np.array([0.0, 1.7, 0.0])
T_EYES = 4.0            # seconds: the beam is in the viewer's eyes
DURATION = 8.0
LAMP_BASE = 5.0         # the paper's c0: the lamp's base intensity (colour × 5)


def helicopter_position(t: float) -> np.ndarray:
    """A straight pass 25 m out, 15 m up, crossing the view from left to right."""
    return np.array([-30.0 + 7.5 * t, 15.0, -25.0])


def beam_target(t: float) -> np.ndarray:
    """Sweeps the street, and is on the viewer's eye at ``T_EYES``."""
    s = max(0.0, 1.0 - abs(t - T_EYES) / 2.5)          # 1 at T_EYES, 0 far from it
    street = np.array([8.0 * math.sin(0.9 * t), 0.0, -12.0 + 4 * math.cos(0.7 * t)])
    return (1 - s) * street + s * EYE


def ground() -> Mesh:
    """The street: finely tessellated (fixed-function lighting is per vertex)."""
    return plane(80.0, 80.0, subdivisions=120).transformed(_translate(0, 0, -20))


def blocks() -> Mesh:
    rng = np.random.default_rng(7)
    parts = []
    for side in (-1, 1):
        for k in range(6):
            h = float(rng.uniform(6, 16))
            parts.append(box((8.0, h, 8.0)).transformed(
                _translate(side * 16.0, h / 2, -6.0 - 11.0 * k)))
    return merge(parts)


def helicopter_body() -> Mesh:
    hull = sphere(1.0, segments=20, rings=10).transformed(np.diag([1.4, 1.0, 2.6, 1.0]))
    tail = box((0.3, 0.3, 4.0)).transformed(_translate(0, 0.2, 3.6))
    rotor = box((7.0, 0.05, 0.3)).transformed(_translate(0, 1.2, 0))
    return merge([hull, tail, rotor])


def street_lamps() -> list[np.ndarray]:
    return [np.array([x, 4.0, -8.0 - 14.0 * k]) for k in range(3) for x in (-9.0, 9.0)]


def _translate(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m
