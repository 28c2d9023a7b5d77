"""Outputs: where rendered views go, and the poses that come back with them (a headset).

Targets a :class:`~lightamp.render.Renderer` draws into:

- :class:`OffscreenTarget`: an image in GPU memory, read back as numpy
  (:func:`render_image` for a still);
- :class:`WindowTarget`: the image shown in a glfw :class:`Window`;
- :class:`VideoTarget`: frames appended to an H.264 file;
- :class:`TextureTarget`: a GL texture someone else owns (another engine's colour buffer,
  an OpenXR swapchain image).

Each has a ``framebuffer`` in the renderer's context (the
:class:`~lightamp.render.target.Target` interface); ``renderer.render(scene, views,
target)`` writes each view into its viewport there.

:mod:`lightamp.outputs.openxr` (an OpenXR session: views and head poses from the runtime,
eyes into its swapchain images) needs the optional extra ``lightamp[xr]`` (pyopenxr) only
when a session is opened.
"""

from .offscreen import OffscreenTarget, render_image
from .texture import TextureTarget
from .video import VideoTarget
from .window import Window, WindowTarget, letterbox

__all__ = ["OffscreenTarget", "TextureTarget", "VideoTarget", "Window", "WindowTarget",
           "letterbox", "render_image"]
