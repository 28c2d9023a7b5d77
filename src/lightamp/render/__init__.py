"""The OpenGL renderer (moderngl): fixed-function lighting per pixel, beams, LDR/HDR,
any number of views, headless through EGL or on another context (a window's); it draws
into targets it is handed (:mod:`.target`; concrete ones in :mod:`lightamp.outputs`).
"""

from .context import RenderError, create_headless_context
from .image import save_png, to_uint8
from .lightpack import FrameLights, pack_lights
from .options import RenderOptions
from .renderer import Renderer, make_current
from .target import Target

__all__ = ["FrameLights", "RenderError", "RenderOptions", "Renderer", "Target",
           "create_headless_context", "make_current", "pack_lights", "save_png", "to_uint8"]
