"""A headless EGL OpenGL context for an ``XR_MNDX_egl_enable`` session (PyOpenGL's EGL).

Mesa's surfaceless platform (``EGL_PLATFORM_SURFACELESS_MESA``) needs no display or
window; the default display is the fallback. The context is OpenGL 3.3 core (what the
renderer needs), current with no surface: frames go into the runtime's swapchain images.
Has the ``display``, ``config`` and ``context`` that pyopenxr's ``EGLGraphicsBinding``
reads.
"""

from __future__ import annotations

from typing import Any

EGL_PLATFORM_SURFACELESS_MESA = 0x31DD


class EglContext:
    """Create, make current and destroy the context (``RuntimeError`` naming the step)."""

    def __init__(self) -> None:
        from OpenGL import EGL

        self._egl = EGL
        self.display = self._display()
        attrs = [EGL.EGL_RED_SIZE, 8, EGL.EGL_GREEN_SIZE, 8, EGL.EGL_BLUE_SIZE, 8,
                 EGL.EGL_ALPHA_SIZE, 8, EGL.EGL_DEPTH_SIZE, 24,
                 EGL.EGL_RENDERABLE_TYPE, EGL.EGL_OPENGL_BIT,
                 EGL.EGL_SURFACE_TYPE, EGL.EGL_PBUFFER_BIT, EGL.EGL_NONE]
        configs = (EGL.EGLConfig * 1)()
        count = EGL.EGLint()
        if not EGL.eglChooseConfig(self.display, attrs, configs, 1, count) or count.value < 1:
            raise RuntimeError("EGL: no OpenGL config with RGBA8 and a 24-bit depth")
        self.config = configs[0]
        EGL.eglBindAPI(EGL.EGL_OPENGL_API)
        ctx_attrs = [EGL.EGL_CONTEXT_MAJOR_VERSION, 3, EGL.EGL_CONTEXT_MINOR_VERSION, 3,
                     EGL.EGL_CONTEXT_OPENGL_PROFILE_MASK,
                     EGL.EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL.EGL_NONE]
        self.context = EGL.eglCreateContext(self.display, self.config, EGL.EGL_NO_CONTEXT,
                                            ctx_attrs)
        if self.context == EGL.EGL_NO_CONTEXT:
            raise RuntimeError("EGL: cannot create an OpenGL 3.3 core context")

    def _display(self) -> Any:
        EGL = self._egl
        candidates = []
        try:
            candidates.append(EGL.eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA,
                                                        EGL.EGL_DEFAULT_DISPLAY, None))
        except Exception:  # noqa: BLE001 - EGL < 1.5 or no Mesa: try the default display
            pass
        candidates.append(EGL.eglGetDisplay(EGL.EGL_DEFAULT_DISPLAY))
        for display in candidates:
            if display == EGL.EGL_NO_DISPLAY:
                continue
            try:
                if EGL.eglInitialize(display, None, None):
                    return display
            except Exception:  # noqa: BLE001 - PyOpenGL raises EGLError on failure
                continue
        raise RuntimeError("EGL: no display could be initialised (Mesa's EGL: "
                           "apt-get install libegl1 libegl-mesa0 libgl1-mesa-dri)")

    def make_current(self) -> None:
        EGL = self._egl
        if not EGL.eglMakeCurrent(self.display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE,
                                  self.context):
            raise RuntimeError("EGL: cannot make the context current")

    def done_current(self) -> None:
        EGL = self._egl
        EGL.eglMakeCurrent(self.display, EGL.EGL_NO_SURFACE, EGL.EGL_NO_SURFACE,
                           EGL.EGL_NO_CONTEXT)

    def destroy(self) -> None:
        EGL = self._egl
        if self.context is not None:
            self.done_current()
            EGL.eglDestroyContext(self.display, self.context)
            self.context = None
        if self.display is not None:
            EGL.eglTerminate(self.display)
            self.display = None


__all__ = ["EglContext"]
