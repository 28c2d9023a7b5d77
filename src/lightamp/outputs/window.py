"""A minimal glfw window whose moderngl context a :class:`Renderer` can draw with, and
its target (:class:`WindowTarget`: the image the renderer draws, shown in the window).

    with Window(1280, 720, "lightamp") as win:
        renderer = Renderer(640, 480, ctx=win.ctx)
        target = WindowTarget(win, 640, 480)
        while not win.should_close:
            for key, action in win.key_events():
                ...                              # react to glfw.KEY_* presses
            ...                                  # FrameLoop.step, renderer.render(scene,
            target.present()                     #   views, target); draw scaled, swap, poll

Images and framebuffers are drawn scaled to the window's *framebuffer* size (which differs
from the window size on HiDPI screens), keeping their aspect ratio (black bars). Key
events come from glfw's key callback into a queue, which :meth:`Window.inject_key` also
feeds (scripted input for tests and recordings).
"""

from __future__ import annotations

import os
import warnings
from collections import deque

import moderngl
import numpy as np
from numpy.typing import NDArray

from ..render.context import RenderError
from .offscreen import OffscreenTarget

_BLIT_VERT = """#version 330 core
uniform bool top_down;   // an uploaded image's row 0 is its top, a framebuffer's its bottom
out vec2 uv;
void main() {
    vec2 p = vec2(gl_VertexID & 1, gl_VertexID >> 1);   // (0,0) (1,0) (0,1) (1,1)
    uv = vec2(p.x, top_down ? 1.0 - p.y : p.y);
    gl_Position = vec4(2.0 * p - 1.0, 0.0, 1.0);
}
"""
_BLIT_FRAG = """#version 330 core
uniform sampler2D image;
in vec2 uv;
out vec4 colour;
void main() { colour = vec4(texture(image, uv).rgb, 1.0); }
"""


def letterbox(image_size: tuple[int, int], target_size: tuple[int, int]
              ) -> tuple[int, int, int, int]:
    """The viewport ``(x, y, w, h)`` (pixels, origin bottom-left) that shows an image of
    ``image_size`` (w, h) as large as fits in ``target_size`` with its aspect ratio kept."""
    (iw, ih), (tw, th) = image_size, target_size
    scale = min(tw / iw, th / ih)
    w, h = max(1, round(iw * scale)), max(1, round(ih * scale))
    return (tw - w) // 2, (th - h) // 2, w, h


def _glfw_call(fn, *args: object) -> tuple[object, str]:  # noqa: ANN001
    """``fn(*args)`` with glfw's error warnings caught: (result, their text joined)."""
    import glfw

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", glfw.GLFWError)
        result = fn(*args)
    return result, "; ".join(str(w.message) for w in caught)


class Window:
    """An OpenGL 3.3 core window (glfw) with a moderngl context on it.

    Parameters
    ----------
    width, height
        window size in screen coordinates (the framebuffer may be larger).
    title
        window title.
    vsync
        swap at the display's refresh rate.

    Raises
    ------
    RenderError
        no display, or glfw cannot create the window or the context.
    """

    def __init__(self, width: int = 1280, height: int = 720, title: str = "lightamp", *,
                 vsync: bool = True) -> None:
        if width < 1 or height < 1:
            raise ValueError(f"Window: width and height must be ≥ 1, got {width}×{height}")
        if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
                or os.name == "nt" or os.uname().sysname == "Darwin"):
            raise RenderError("no display: DISPLAY / WAYLAND_DISPLAY is not set. Run with a "
                              "desktop session (or Xvfb), or render headless with Renderer().")
        import glfw

        ok, why = _glfw_call(glfw.init)
        if not ok:
            raise RenderError(f"glfw could not initialise ({why or 'no windowing system'}); "
                              f"render headless with Renderer() instead.")
        self._glfw = glfw
        glfw.default_window_hints()
        glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
        glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
        glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
        glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
        glfw.window_hint(glfw.DEPTH_BITS, 0)          # the renderer draws into its own FBOs
        self.handle, why = _glfw_call(glfw.create_window, int(width), int(height), title,
                                      None, None)
        if not self.handle:
            glfw.terminate()
            raise RenderError(f"glfw could not create an OpenGL 3.3 core window "
                              f"({why or 'unknown reason'})")
        glfw.make_context_current(self.handle)
        glfw.swap_interval(1 if vsync else 0)
        try:
            self.ctx = moderngl.create_context(require=330)
        except Exception as exc:  # moderngl raises plain Exceptions
            self.close()
            raise RenderError(f"moderngl cannot use the window's OpenGL context: {exc}") from exc
        self._events: deque[tuple[int, int]] = deque()
        self._held: set[int] = set()
        glfw.set_key_callback(self.handle, self._on_key)
        self._program = self.ctx.program(vertex_shader=_BLIT_VERT, fragment_shader=_BLIT_FRAG)
        self._quad = self.ctx.vertex_array(self._program, [])
        self._texture: moderngl.Texture | None = None
        self._copy: moderngl.Framebuffer | None = None   # holds a framebuffer being shown

    # --- size, title, cursor -------------------------------------------------------------
    @property
    def size(self) -> tuple[int, int]:
        """Framebuffer size in pixels (may differ from the window size on HiDPI screens)."""
        w, h = self._glfw.get_framebuffer_size(self.handle)
        return int(w), int(h)

    @property
    def window_size(self) -> tuple[int, int]:
        """Window size in screen coordinates (what the cursor position is measured in)."""
        w, h = self._glfw.get_window_size(self.handle)
        return int(w), int(h)

    @property
    def should_close(self) -> bool:
        """Whether the user closed the window (or :meth:`request_close` was called)."""
        return bool(self._glfw.window_should_close(self.handle))

    def request_close(self) -> None:
        """Ask the loop to end: :attr:`should_close` becomes true."""
        self._glfw.set_window_should_close(self.handle, True)

    def set_title(self, title: str) -> None:
        self._glfw.set_window_title(self.handle, title)

    def capture_cursor(self, capture: bool = True) -> None:
        """Hide the cursor and report unbounded motion (mouse-look); raw motion if offered."""
        glfw = self._glfw
        glfw.set_input_mode(self.handle, glfw.CURSOR,
                            glfw.CURSOR_DISABLED if capture else glfw.CURSOR_NORMAL)
        if glfw.raw_mouse_motion_supported():
            glfw.set_input_mode(self.handle, glfw.RAW_MOUSE_MOTION, bool(capture))

    def cursor_pos(self) -> tuple[float, float]:
        """Cursor position in screen coordinates (unbounded while captured)."""
        x, y = self._glfw.get_cursor_pos(self.handle)
        return float(x), float(y)

    # --- keys ----------------------------------------------------------------------------
    def _on_key(self, handle, key: int, scancode: int, action: int, mods: int) -> None:  # noqa: ANN001
        self._record(key, action)

    def _record(self, key: int, action: int) -> None:
        glfw = self._glfw
        if action == glfw.PRESS:
            self._held.add(key)
        elif action == glfw.RELEASE:
            self._held.discard(key)
        self._events.append((key, action))

    def inject_key(self, key: int, action: int | None = None) -> None:
        """Queue a key event as if glfw had reported it: ``key`` a ``glfw.KEY_*`` code,
        ``action`` ``glfw.PRESS`` (default), ``glfw.RELEASE`` or ``glfw.REPEAT``."""
        self._record(int(key), self._glfw.PRESS if action is None else int(action))

    def key_events(self) -> list[tuple[int, int]]:
        """The ``(key, action)`` events since the last call (real and injected), oldest
        first; glfw reports real ones during :meth:`poll` (or :meth:`show`)."""
        events = list(self._events)
        self._events.clear()
        return events

    def is_held(self, key: int) -> bool:
        """Whether ``key`` is down (pressed and not yet released)."""
        return key in self._held

    # --- drawing -------------------------------------------------------------------------
    def _image_texture(self, width: int, height: int) -> moderngl.Texture:
        if self._texture is None or self._texture.size != (width, height):
            if self._copy is not None:
                self._copy.release()
                self._copy = None
            if self._texture is not None:
                self._texture.release()
            self._texture = self.ctx.texture((width, height), 3, alignment=1)
            self._texture.filter = moderngl.LINEAR, moderngl.LINEAR
        return self._texture

    def draw(self, source: NDArray[np.uint8] | moderngl.Framebuffer | moderngl.Texture
             ) -> None:
        """Draw an image (``(H, W, 3)`` uint8, row 0 at the top), a texture of this
        context or a framebuffer's colour to the window's back buffer, scaled to fit its
        framebuffer, aspect kept."""
        ctx = self.ctx
        if isinstance(source, moderngl.Texture):
            texture = source
            w, h = source.size
            texture.filter = moderngl.LINEAR, moderngl.LINEAR
            top_down = False
        elif isinstance(source, moderngl.Framebuffer):
            w, h = source.size
            texture = self._image_texture(w, h)
            if self._copy is None:
                self._copy = ctx.framebuffer(color_attachments=[texture])
            ctx.copy_framebuffer(self._copy, source)   # resolves multisampling too
            top_down = False
        else:
            img = np.asarray(source)
            if img.ndim != 3 or img.shape[2] != 3 or img.dtype != np.uint8:
                raise ValueError(f"Window.draw: image must be (H, W, 3) uint8, got "
                                 f"{img.shape} {img.dtype}")
            h, w = img.shape[:2]
            texture = self._image_texture(w, h)
            texture.write(np.ascontiguousarray(img).tobytes())
            top_down = True
        screen = ctx.screen
        screen.use()
        fw, fh = self.size       # moderngl's screen keeps the size it had at creation
        screen.clear(0.0, 0.0, 0.0, 1.0, viewport=(0, 0, fw, fh))
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        ctx.viewport = letterbox((w, h), (fw, fh))
        self._program["image"] = 0
        self._program["top_down"] = top_down
        texture.use(0)
        self._quad.render(moderngl.TRIANGLE_STRIP, vertices=4)

    def read(self) -> NDArray[np.uint8]:
        """The window's back buffer (what :meth:`draw` left there, before the swap) as
        ``(H, W, 3)`` uint8, row 0 at the top, at the framebuffer size."""
        fw, fh = self.size
        data = self.ctx.screen.read(viewport=(0, 0, fw, fh), components=3, alignment=1)
        return np.frombuffer(data, np.uint8).reshape(fh, fw, 3)[::-1].copy()

    def swap(self) -> None:
        self._glfw.swap_buffers(self.handle)

    def poll(self) -> None:
        """Process pending window events (keys, cursor, close) without waiting."""
        self._glfw.poll_events()

    def show(self, source: NDArray[np.uint8] | moderngl.Framebuffer | moderngl.Texture
             ) -> None:
        """:meth:`draw` ``source``, swap buffers and poll events."""
        self.draw(source)
        self.swap()
        self.poll()

    def close(self) -> None:
        """Free the GL objects, destroy the window and end glfw (idempotent)."""
        if self.handle:
            self._glfw.make_context_current(self.handle)
            for name in ("_copy", "_texture", "_quad", "_program"):
                obj = getattr(self, name, None)
                if obj is not None:
                    obj.release()
                    setattr(self, name, None)
            self._glfw.destroy_window(self.handle)
            self.handle = None
            self._glfw.terminate()

    def __enter__(self) -> Window:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class WindowTarget(OffscreenTarget):
    """The image shown in a :class:`Window`: a renderer draws its views into it (an 8-bit
    offscreen image in the window's context, ``width × height``), :meth:`present` shows
    it scaled to the window (aspect kept), swaps and polls events."""

    def __init__(self, window: Window, width: int, height: int) -> None:
        super().__init__(window.ctx, width, height, dtype="f1")
        self.window = window

    def present(self) -> None:
        self.window.show(self.texture)
