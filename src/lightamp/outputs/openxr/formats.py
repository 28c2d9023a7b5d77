"""Which swapchain formats to ask for, and how the renderer's values go into them (pure).

The renderer's images hold *display values*: what fixed-function GL writes to a
framebuffer and a monitor shows as they are (LDR: the clamped colour; HDR: the tone-mapped
colour), i.e. values already in the display's (sRGB) encoding. OpenXR compositors read
an sRGB swapchain image as sRGB-encoded and a UNORM or float one as linear. So:

- an sRGB format (``GL_SRGB8_ALPHA8``, preferred: 8 bits where the eye needs them) gets the
  display values as they are (``GL_FRAMEBUFFER_SRGB`` stays off, so GL does not encode
  them a second time);
- a linear format (``GL_RGBA16F``, ``GL_RGB10_A2``, ``GL_RGBA8``) gets them decoded with
  the sRGB curve first, so the headset shows what a monitor would.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

GL_RGBA8 = 0x8058
GL_RGB10_A2 = 0x8059
GL_RGBA16F = 0x881A
GL_SRGB8 = 0x8C41
GL_SRGB8_ALPHA8 = 0x8C43
GL_DEPTH_COMPONENT16 = 0x81A5
GL_DEPTH_COMPONENT24 = 0x81A6
GL_DEPTH_COMPONENT32F = 0x8CAC
GL_DEPTH24_STENCIL8 = 0x88F0

#: Colour formats in order of preference, with how values are written into them.
COLOR_FORMATS: tuple[tuple[int, Literal["srgb", "linear"]], ...] = (
    (GL_SRGB8_ALPHA8, "srgb"), (GL_SRGB8, "srgb"), (GL_RGBA16F, "linear"),
    (GL_RGB10_A2, "linear"), (GL_RGBA8, "linear"),
)
#: Depth formats in order of preference.
DEPTH_FORMATS: tuple[int, ...] = (GL_DEPTH_COMPONENT24, GL_DEPTH_COMPONENT32F,
                                  GL_DEPTH24_STENCIL8, GL_DEPTH_COMPONENT16)

NAMES = {GL_RGBA8: "RGBA8", GL_RGB10_A2: "RGB10_A2", GL_RGBA16F: "RGBA16F",
         GL_SRGB8: "SRGB8", GL_SRGB8_ALPHA8: "SRGB8_ALPHA8",
         GL_DEPTH_COMPONENT16: "DEPTH_COMPONENT16", GL_DEPTH_COMPONENT24: "DEPTH_COMPONENT24",
         GL_DEPTH_COMPONENT32F: "DEPTH_COMPONENT32F", GL_DEPTH24_STENCIL8: "DEPTH24_STENCIL8"}


def format_name(fmt: int) -> str:
    """``SRGB8_ALPHA8`` for a known GL internal format, else its hex value."""
    return NAMES.get(int(fmt), f"0x{int(fmt):04X}")


def choose_color_format(offered: Sequence[int]) -> tuple[int, Literal["srgb", "linear"]]:
    """The preferred colour format the runtime offers, and the encoding to write in it.

    Raises ``ValueError`` naming what was offered when none is usable."""
    have = {int(f) for f in offered}
    for fmt, encoding in COLOR_FORMATS:
        if fmt in have:
            return fmt, encoding
    names = ", ".join(format_name(f) for f in offered) or "none"
    raise ValueError(f"OpenXR: the runtime offers no colour swapchain format lightamp can "
                     f"write (offered: {names}; usable: "
                     f"{', '.join(format_name(f) for f, _ in COLOR_FORMATS)})")


def choose_depth_format(offered: Sequence[int]) -> int | None:
    """The preferred depth format the runtime offers, or ``None``."""
    have = {int(f) for f in offered}
    return next((f for f in DEPTH_FORMATS if f in have), None)


def srgb_to_linear(c: ArrayLike) -> NDArray[np.float64]:
    """The sRGB decoding curve (IEC 61966-2-1) on values in [0, 1]; the present pass's
    GLSL does the same."""
    c = np.clip(np.asarray(c, np.float64), 0.0, 1.0)
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


__all__ = ["COLOR_FORMATS", "DEPTH_FORMATS", "choose_color_format", "choose_depth_format",
           "format_name", "srgb_to_linear"]
