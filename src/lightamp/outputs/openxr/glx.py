"""OpenGL on GLX for an ``XR_KHR_opengl_enable`` session: a hidden glfw window's context
and the ``XrGraphicsBindingOpenGLXlibKHR`` that names it (runtimes without
``XR_MNDX_egl_enable``, such as SteamVR, take this one).

The binding needs the context's framebuffer config and X visual too (Monado checks both);
they are queried from the current context with ``glXQueryContext``.
"""

from __future__ import annotations

import ctypes
from typing import Any

GLX_SCREEN = 0x800C
GLX_FBCONFIG_ID = 0x8013
GLX_VISUAL_ID = 0x800B


class GlxContext:
    """A hidden 1×1 glfw window with an OpenGL 3.3 core context (needs a display)."""

    def __init__(self) -> None:
        import glfw

        self._glfw = glfw
        if not glfw.init():
            raise RuntimeError("GLX: glfw could not initialise (is DISPLAY an X server?)")
        glfw.window_hint(glfw.VISIBLE, glfw.FALSE)
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.CONTEXT_CREATION_API, glfw.NATIVE_CONTEXT_API)
        self.window = glfw.create_window(1, 1, "lightamp OpenXR", None, None)
        if not self.window:
            glfw.terminate()
            raise RuntimeError("GLX: cannot create an OpenGL 3.3 core context")
        self.make_current()
        glfw.swap_interval(0)

    def make_current(self) -> None:
        self._glfw.make_context_current(self.window)

    def done_current(self) -> None:
        self._glfw.make_context_current(None)

    def destroy(self) -> None:
        if self.window is not None:
            self._glfw.destroy_window(self.window)
            self._glfw.terminate()
            self.window = None


class GlxBinding:
    """``XrGraphicsBindingOpenGLXlibKHR`` for the current GLX context (``.pointer`` for
    ``XrSessionCreateInfo.next``)."""

    def __init__(self) -> None:
        import xr
        from OpenGL import GLX

        display = GLX.glXGetCurrentDisplay()
        context = GLX.glXGetCurrentContext()
        drawable = GLX.glXGetCurrentDrawable()
        if not (display and context and drawable):
            raise RuntimeError("GLX: no current context to hand the runtime")
        screen, fb_id, count, visual = (ctypes.c_int() for _ in range(4))
        GLX.glXQueryContext(display, context, GLX_SCREEN, screen)
        GLX.glXQueryContext(display, context, GLX_FBCONFIG_ID, fb_id)
        configs = GLX.glXChooseFBConfig(display, screen.value,
                                        (ctypes.c_int * 3)(GLX_FBCONFIG_ID, fb_id.value, 0),
                                        count)
        if not configs or count.value < 1:
            raise RuntimeError("GLX: the context's framebuffer config cannot be found")
        config = configs[0]
        GLX.glXGetFBConfigAttrib(display, config, GLX_VISUAL_ID, visual)
        self.graphics_binding = xr.GraphicsBindingOpenGLXlibKHR(
            x_display=display, visualid=visual.value, glx_fbconfig=config,
            glx_drawable=drawable, glx_context=context)
        self.pointer: Any = ctypes.cast(ctypes.pointer(self.graphics_binding),
                                        ctypes.c_void_p)


__all__ = ["GlxBinding", "GlxContext"]
