"""The OpenGL renderer (moderngl): fixed-function lighting per pixel, beams, LDR/HDR,
stereo, headless through EGL or in a window.
"""

from .context import RenderError, create_headless_context
from .image import save_png, to_uint8
from .lightpack import FrameLights, pack_lights
from .renderer import Renderer

__all__ = ["FrameLights", "RenderError", "Renderer", "create_headless_context", "pack_lights",
           "save_png", "to_uint8"]
