"""A minimal glfw window whose moderngl context a :class:`Renderer` can draw with.

    with Window(1280, 720, "lightamp") as win:
        renderer = Renderer(*win.size, ctx=win.ctx)
        while not win.should_close:
            ...                                  # FrameLoop.step, renderer.render(read=False)
            win.show(renderer.framebuffer)       # blit and swap
"""

from __future__ import annotations

import os

import moderngl

from .context import RenderError


class Window:
    """An OpenGL 3.3 core window (glfw). ``RenderError`` when no display is available."""

    def __init__(self, width: int = 1280, height: int = 720, title: str = "lightamp", *,
                 vsync: bool = True) -> None:
        import glfw

        if width < 1 or height < 1:
            raise ValueError(f"Window: width and height must be ≥ 1, got {width}×{height}")
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
                or os.name == "nt" or os.uname().sysname == "Darwin"):
            raise RenderError("no display: DISPLAY / WAYLAND_DISPLAY is not set. Run with a "
                              "desktop session, or render headless with Renderer().")
        if not glfw.init():
            raise RenderError("glfw could not initialise (no display or no windowing "
                              "system); render headless with Renderer() instead.")
        self._glfw = glfw
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        self.handle = glfw.create_window(int(width), int(height), title, None, None)
        if not self.handle:
            glfw.terminate()
            raise RenderError("glfw could not create an OpenGL 3.3 core window")
        glfw.make_context_current(self.handle)
        glfw.swap_interval(1 if vsync else 0)
        self.ctx = moderngl.create_context(require=330)

    @property
    def size(self) -> tuple[int, int]:
        """Framebuffer size in pixels (may differ from the window size on HiDPI screens)."""
        return tuple(self._glfw.get_framebuffer_size(self.handle))  # type: ignore[return-value]

    @property
    def should_close(self) -> bool:
        return bool(self._glfw.window_should_close(self.handle))

    def show(self, framebuffer: moderngl.Framebuffer) -> None:
        """Copy ``framebuffer`` to the window, swap buffers and poll events."""
        self.ctx.copy_framebuffer(self.ctx.screen, framebuffer)
        self._glfw.swap_buffers(self.handle)
        self._glfw.poll_events()

    def close(self) -> None:
        if self.handle:
            self._glfw.destroy_window(self.handle)
            self.handle = None
            self._glfw.terminate()

    def __enter__(self) -> Window:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
