"""The amplification terms of SPEC §3 as pure, vectorised functions.

Every function takes lights along the leading axis (``(N, 3)`` arrays) and one viewer
(``eye (3,)``, ``gaze (3,)`` unit). Each result is finite and in its stated range for any
finite input: degenerate cases (light at the eye, behind the viewer, on the gaze axis)
have defined values.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Default fovea: the high-acuity area, 15° across (the paper's "full moon").
FOVEA_DEG = 15.0


def fovea_radius(fovea_deg: float = FOVEA_DEG) -> float:
    """``s_f = tan(fovea/2)``: the fovea's radius on an image plane at unit distance."""
    if not 0 < fovea_deg < 180:
        raise ValueError(f"fovea_deg must be in (0, 180), got {fovea_deg}")
    return math.tan(math.radians(fovea_deg) / 2)


def orientation_term(direction: ArrayLike, gaze: ArrayLike) -> Array:
    """``A = clamp(−d · g, 0, 1)``, shape ``(N,)``.

    1 when a light points straight back along the gaze (into the eyes), falling as the
    cosine of the angle between ``−d`` and ``g``.
    """
    return np.clip(-(np.asarray(direction) @ np.asarray(gaze)), 0.0, 1.0)


def inverse_screen_distance(position: ArrayLike, eye: ArrayLike, gaze: ArrayLike,
                            s_f: float) -> Array:
    """``1 / max(s, s_f)`` with ``s = tan θ``, or 0 where the light is not visible.

    ``θ`` is the angle between the gaze and ``p − e``; ``s`` is where the light lands on an
    image plane at unit distance, measured from the screen centre. ``θ ≥ 90°`` or ``p = e``
    is not visible. Result in ``[0, 1/s_f]``, shape ``(N,)``.

    Notes
    -----
    With ``v = p − e``, ``c = v·g`` and ``r = |v × g|``: ``s = r / c``, so
    ``1/max(s, s_f) = min(c / r, 1 / s_f)``; computed without dividing by zero.
    """
    v = np.asarray(position, dtype=np.float64) - np.asarray(eye, dtype=np.float64)
    g = np.asarray(gaze, dtype=np.float64)
    c = v @ g
    r = np.linalg.norm(np.cross(v, g), axis=-1)
    visible = c > 0
    # c / r ≥ 1/s_f  ⇔  r ≤ s_f·c: inside the fovea the term saturates.
    inside = r <= s_f * c
    safe_r = np.where(inside | ~visible, 1.0, r)
    return np.where(visible, np.where(inside, 1.0 / s_f, c / safe_r), 0.0)


def screen_center_term(position: ArrayLike, eye: ArrayLike, gaze: ArrayLike,
                       fovea_deg: float = FOVEA_DEG) -> Array:
    """``D_screen = min(1, s_f / s)`` (SPEC §3), in ``[0, 1]``, shape ``(N,)``.

    The paper's ``1 / distance_to_screen_center`` regularised to saturate at 1 inside
    the fovea; 0 for lights behind the viewer or at the eye.
    """
    s_f = fovea_radius(fovea_deg)
    return np.minimum(s_f * inverse_screen_distance(position, eye, gaze, s_f), 1.0)


def beam_distance(position: ArrayLike, direction: ArrayLike, eye: ArrayLike) -> Array:
    """Distance from ``eye`` to each beam ray ``p + t·d, t ≥ 0`` (metres), shape ``(N,)``.

    Behind the lamp (``t < 0``) the nearest point is the lamp itself.
    """
    w = np.asarray(eye, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    d = np.asarray(direction, dtype=np.float64)
    t = np.maximum(np.einsum("...i,...i->...", w, d), 0.0)
    return np.linalg.norm(w - t[..., None] * d, axis=-1)


def beam_line_term(position: ArrayLike, direction: ArrayLike, eye: ArrayLike,
                   d_min: ArrayLike = 1.0, d_max: ArrayLike = 10.0) -> Array:
    """``D_beam`` (paper Figure 2): 1 within ``d_min`` of the beam ray, 0 beyond ``d_max``,
    linear between; in ``[0, 1]``, shape ``(N,)``. Requires ``d_min < d_max``.
    """
    dist = beam_distance(position, direction, eye)
    d_min, d_max = np.asarray(d_min, np.float64), np.asarray(d_max, np.float64)
    return np.clip((d_max - dist) / (d_max - d_min), 0.0, 1.0)
