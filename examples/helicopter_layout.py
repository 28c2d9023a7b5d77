"""The helicopter searchlight scene both engine examples build (lightamp's frame: +Y up,
metres): a street of blocks at night, a viewer at a window, a helicopter crossing with its
searchlight sweeping the street and, at ``T_EYES`` seconds, into the viewer's eyes."""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from lightamp.scene import Mesh, box, merge, plane, sphere

EYE = np.array([0.0, 1.7, 0.0])
T_EYES = 4.0            # seconds: the beam is in the viewer's eyes
DURATION = 8.0
LAMP_BASE = 5.0         # the paper's c0: the lamp's base intensity (colour × 5)


def arguments(argv: list[str] | None, description: str) -> argparse.Namespace:
    """The engine examples' command line (both take the same); ``size`` is ``(w, h)``."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--screenshot", type=Path, help="render headless and write this PNG")
    ap.add_argument("--time", type=float, default=T_EYES,
                    help="scene time of the screenshot, seconds (default: beam in the eyes)")
    ap.add_argument("--size", type=_size, default=(640, 480), metavar="WxH", help="pixels")
    ap.add_argument("--no-amplify", action="store_true", help="standard lighting only")
    return ap.parse_args(argv)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        w = h = 0
    if w <= 0 or h <= 0:
        raise argparse.ArgumentTypeError(f"expected WxH in pixels, e.g. 640x480, got {text!r}")
    return w, h


def searchlight_line(t: float, factor: float) -> str:
    """What the screenshot run prints: the searchlight's effective/base at ``t`` seconds."""
    return (f"t = {t:.2f} s: searchlight effective/base {factor:.3f} "
            f"(paper: {LAMP_BASE * factor:.2f} of 16 at most)")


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
