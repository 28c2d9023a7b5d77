"""Image measurements: luminance in the fovea and around it, and saturated pixels.

Pure numpy functions on rendered images, ``(H, W, 3)`` with row 0 at the top (as images are
stored and as the renderer returns them).

Conventions
-----------
- Pixel values are **display values**: uint8 ``0…255`` or float ``0…1`` (an LDR frame, or an
  HDR frame after tone mapping). By default they are taken as sRGB-encoded (what a display
  shows) and decoded with the sRGB transfer function before weighting; pass
  ``encoding="linear"`` for values that are already linear.
- Relative luminance uses the Rec. 709 / sRGB primaries:
  ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` on linear values, so ``Y`` is in ``[0, 1]``.
- The fovea is a cone of ``fovea_deg`` (full angle, default 15°) about the gaze, mapped
  through the eye's projection: a pixel is foveal when the ray through its centre is within
  ``fovea_deg / 2`` of the gaze direction. It is not a pixel radius; with non-square angular
  pixels it is an ellipse on the screen.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lightamp.core.head import Head
from lightamp.core.hmd import HMDProfile, get_profile
from lightamp.core.terms import FOVEA_DEG
from lightamp.core.view import View

Array = NDArray[np.float64]
Encoding = Literal["srgb", "linear"]

#: Rec. 709 luminance weights for linear R, G, B.
REC709 = np.array([0.2126, 0.7152, 0.0722])

#: A channel at or above this display value (of full scale 1) counts as saturated.
SATURATION_LEVEL = 254.0 / 255.0


def _unit_float(image: ArrayLike) -> Array:
    """Display values in ``[0, 1]`` as float64, ``(H, W, 3)`` (alpha dropped)."""
    a = np.asarray(image)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"image must be (H, W, 3|4), got shape {a.shape}")
    a = a[..., :3]
    if a.dtype == np.uint8:
        return a.astype(np.float64) / 255.0
    if not np.issubdtype(a.dtype, np.floating):
        raise ValueError(f"image must be uint8 or float, got {a.dtype}")
    f = a.astype(np.float64)
    if not np.all(np.isfinite(f)):
        raise ValueError("image must be finite")
    return np.clip(f, 0.0, 1.0)


def srgb_to_linear(values: ArrayLike) -> Array:
    """The sRGB decoding (IEC 61966-2-1) of values in ``[0, 1]``."""
    v = np.asarray(values, dtype=np.float64)
    return np.where(v <= 0.04045, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def relative_luminance(image: ArrayLike, *, encoding: Encoding = "srgb") -> Array:
    """Relative luminance ``Y`` (Rec. 709 weights on linear RGB), ``(H, W)`` in ``[0, 1]``.

    ``encoding="srgb"`` decodes the display values first; ``"linear"`` uses them as they are.
    """
    if encoding not in ("srgb", "linear"):
        raise ValueError(f"encoding must be 'srgb' or 'linear', got {encoding!r}")
    rgb = _unit_float(image)
    if encoding == "srgb":
        rgb = srgb_to_linear(rgb)
    return rgb @ REC709


def eye_pixel_directions(height: int, width: int, projection: ArrayLike) -> Array:
    """Unit eye-space directions through the pixel centres, ``(H, W, 3)``, row 0 at the top.

    ``projection`` is the eye's 4×4 OpenGL projection (symmetric or off-axis); the image
    spans normalised device coordinates ``[-1, 1]²`` whatever its size in pixels.
    """
    if int(height) < 1 or int(width) < 1:
        raise ValueError(f"image size must be ≥ 1×1, got {width}×{height}")
    p = np.asarray(projection, dtype=np.float64).reshape(4, 4)
    x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
    y = 1.0 - (np.arange(height) + 0.5) / height * 2.0
    xx, yy = np.meshgrid(x, y, indexing="xy")
    ndc = np.stack([xx, yy, -np.ones_like(xx), np.ones_like(xx)], -1)  # near plane
    eye = ndc @ np.linalg.inv(p).T
    d = eye[..., :3] / eye[..., 3:4]
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def foveal_mask(height: int, width: int, view: View | HMDProfile | str | None = None,
                fovea_deg: float = FOVEA_DEG, *, gaze: ArrayLike | None = None
                ) -> NDArray[np.bool_]:
    """Pixels within the foveal cone, ``(H, W)`` bool.

    Parameters
    ----------
    height, width
        image size in pixels (one view's image).
    view
        a :class:`~lightamp.core.View` (its projection), or an HMD profile / profile
        name (its symmetric frustum). ``None`` is the V8.
    fovea_deg
        full angle of the cone, degrees, in ``(0, 180)``.
    gaze
        a tracked gaze, a world direction (:attr:`lightamp.core.Head.gaze`), with a
        ``view``; ``None`` is the view's axis, the screen centre.

    Notes
    -----
    A pixel is foveal when ``angle(ray, gaze) ≤ fovea_deg / 2``, with ``ray`` the
    eye-space direction through its centre and ``gaze`` the eye-space gaze (``(0, 0, -1)``
    without an eye tracker, the screen centre).
    """
    if not (math.isfinite(fovea_deg) and 0 < fovea_deg < 180):
        raise ValueError(f"fovea_deg must be in (0, 180), got {fovea_deg!r}")
    eye_gaze = np.array([0.0, 0.0, -1.0])
    if not isinstance(view, View):
        if gaze is not None:
            raise ValueError("foveal_mask: a gaze needs a View (to turn it into eye space)")
        view = get_profile(view).view(Head())
    elif gaze is not None:
        g = np.asarray(gaze, dtype=np.float64).reshape(3)
        n = float(np.linalg.norm(g))
        if not (math.isfinite(n) and n > 0):
            raise ValueError(f"foveal_mask: gaze must be a finite non-zero direction, got {g}")
        eye_gaze = view.rotation.T @ (g / n)
    rays = eye_pixel_directions(height, width, view.projection())
    return rays @ eye_gaze >= math.cos(math.radians(fovea_deg) / 2)


def region_luminance(image: ArrayLike, mask: ArrayLike, *,
                     encoding: Encoding = "srgb") -> tuple[float, float]:
    """Mean relative luminance inside and outside ``mask``: ``(fovea, periphery)``.

    An empty region gives ``nan`` for its mean.
    """
    y = relative_luminance(image, encoding=encoding)
    m = np.asarray(mask, dtype=bool)
    if m.shape != y.shape:
        raise ValueError(f"mask shape {m.shape} does not match image {y.shape}")
    inside = float(y[m].mean()) if m.any() else math.nan
    outside = float(y[~m].mean()) if (~m).any() else math.nan
    return inside, outside


def saturated_share(image: ArrayLike, *, level: float = SATURATION_LEVEL,
                    mask: ArrayLike | None = None) -> float:
    """Share of pixels (in ``mask``, default all) with any channel ≥ ``level`` (display
    value, full scale 1), in ``[0, 1]``: the washed-out, clipped part of the image."""
    rgb = _unit_float(image)
    sat = np.any(rgb >= level, axis=-1)
    if mask is not None:
        m = np.asarray(mask, dtype=bool)
        if m.shape != sat.shape:
            raise ValueError(f"mask shape {m.shape} does not match image {sat.shape}")
        sat = sat[m]
    return float(sat.mean()) if sat.size else 0.0


def image_metrics(image: ArrayLike, mask: ArrayLike, *,
                  encoding: Encoding = "srgb") -> dict[str, float]:
    """``lum_fovea``, ``lum_periphery`` and ``saturated`` (whole image) for one eye image."""
    fov, per = region_luminance(image, mask, encoding=encoding)
    return {"lum_fovea": fov, "lum_periphery": per, "saturated": saturated_share(image)}
