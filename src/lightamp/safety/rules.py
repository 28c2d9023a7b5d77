"""The flash rules' numbers (WCAG 2.x SC 2.3.1, as IRIS applies them) and the per-pixel
quantities they are stated on.

- Relative luminance ``Y = 0.2126 R + 0.7152 G + 0.0722 B`` of sRGB-decoded values.
- A **general transition**: the luminance of a field changes by at least
  :data:`LUMINANCE_STEP` (0.1), accumulated over consecutive frames of the same sign, and
  the darker of the two states is below :data:`DARK_LIMIT` (0.8).
- A **red transition**: the red value ``max(0, R − G − B)·320`` of saturated-red pixels
  (``R/(R+G+B) ≥ 0.8``, 0 elsewhere) changes by at least :data:`RED_STEP` (20).
- A **flash** is a pair of opposing transitions; the limit is 3 flashes in any second, so a
  second with more than :data:`MAX_TRANSITIONS` (6) transitions fails.
- IRIS's **extended** warning: 4–6 transitions per second in frames adding up to at least
  4 s of a 5 s window.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from lightamp.tools.metrics import REC709, srgb_to_linear

LUMINANCE_STEP = 0.1
DARK_LIMIT = 0.8
RED_STEP = 20.0
RED_SATURATION = 0.8
RED_SCALE = 320.0
AREA_SHARE = 0.25
MAX_FLASHES = 3
MAX_TRANSITIONS = 2 * MAX_FLASHES
WINDOW_S = 1.0
#: Accumulation of one transition reaches back at most this far (IRIS: one second).
ACCUMULATION_S = 1.0
EXTENDED_MIN_TRANSITIONS = 4
EXTENDED_WINDOW_S = 5.0
EXTENDED_SECONDS = 4.0
#: A pixel "changes" (for the area rule) when its value moves by more than this between
#: frames: about a quarter of one 8-bit step at mid-grey, above dark-level quantisation.
LUMINANCE_EPSILON = 0.001
RED_EPSILON = LUMINANCE_EPSILON * RED_STEP / LUMINANCE_STEP

#: sRGB decoding of the 256 8-bit codes (IEC 61966-2-1).
SRGB_LUT = srgb_to_linear(np.arange(256) / 255.0)


def linear_rgb(samples: NDArray) -> NDArray[np.float64]:
    """Linear RGB in ``[0, 1]`` of display samples ``(…, 3)``: uint8 codes or floats in
    ``[0, 1]`` (sRGB-encoded)."""
    if samples.dtype == np.uint8:
        return SRGB_LUT[samples]
    return srgb_to_linear(np.clip(samples, 0.0, 1.0))


def luminance_and_red(samples: NDArray) -> NDArray[np.float64]:
    """``(2, …)``: relative luminance ``Y`` in ``[0, 1]`` and the red value
    ``max(0, R − G − B)·320`` where ``R/(R+G+B) ≥ 0.8`` (else 0) of display samples
    ``(…, 3)``, both on linear values."""
    rgb = linear_rgb(samples)
    out = np.empty((2, *rgb.shape[:-1]))
    np.matmul(rgb, REC709, out=out[0])
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    gb = g + b
    red = np.subtract(r, gb, out=out[1])
    # Saturated red, R/(R+G+B) ≥ 0.8, is R ≥ 4·(G+B); elsewhere (and for R ≤ G+B) 0.
    red[r < 4.0 * gb] = 0.0
    red *= RED_SCALE
    np.maximum(red, 0.0, out=red)
    return out
