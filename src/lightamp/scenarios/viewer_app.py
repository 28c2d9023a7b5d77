"""``lightamp view``: the helicopter scenario in an interactive window (glfw + moderngl).

Controls: mouse-look (the cursor is captured), ``W A S D`` move the head, ``R``/``F`` up
and down, ``Space`` toggles amplification, ``T`` stereo (side by side), ``H`` LDR/HDR,
``P`` pauses the helicopter, ``Esc`` quits. Without a display it raises
:class:`NoDisplayError` before opening anything.
"""

from __future__ import annotations

import math
import os
import sys
import time

import numpy as np

from lightamp.core.pose import Pose
from lightamp.core.transforms import quat_from_ypr_deg, quat_multiply
from lightamp.render import Renderer, to_uint8

from .config import ScenarioConfig
from .demo import GLOW_SIZE_M
from .motion import WINDOW_FACING, relative_ypr
from .scenario import build_scenario

#: Head speed (m/s) for W A S D and mouse sensitivity (degrees per pixel).
MOVE_SPEED, MOUSE_DEG = 1.5, 0.15


class NoDisplayError(RuntimeError):
    """There is no display to open a window on."""


def has_display() -> bool:
    """Whether a window can be opened: on Linux, ``DISPLAY`` or ``WAYLAND_DISPLAY`` set."""
    if sys.platform.startswith("linux"):
        return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    return True


def _no_display(detail: str) -> NoDisplayError:
    return NoDisplayError(f"lightamp view needs a display, and there is none ({detail}); "
                          f"run `lightamp demo` for headless output (figure, video, metrics)")


class _Head:
    """A mouse-and-keys head: yaw/pitch relative to the window's normal, and a position."""

    def __init__(self, position, yaw: float, pitch: float) -> None:
        self.position = np.asarray(position, np.float64).copy()
        self.yaw, self.pitch = yaw, pitch

    def orientation(self) -> np.ndarray:
        return quat_multiply(WINDOW_FACING, quat_from_ypr_deg(self.yaw, self.pitch, 0.0))

    def move(self, forward: float, right: float, up: float, dt: float) -> None:
        yaw = math.radians(self.yaw)
        f = np.array([-math.sin(yaw), 0.0, math.cos(yaw)])   # window normal +z at yaw 0
        r = np.array([-f[2], 0.0, f[0]])
        self.position += MOVE_SPEED * dt * (forward * f + right * r + up * np.array([0, 1, 0]))

    def sample(self, t: float) -> Pose:
        return Pose.make(t, self.position, self.orientation())


class _Clocked:
    """A pose source read at the wall-clock time, whatever the scene's (paused) time."""

    def __init__(self, source, t: float) -> None:  # noqa: ANN001 - any pose source
        self.source, self.t = source, t

    def sample(self, t: float) -> Pose | None:
        return self.source.sample(self.t)


def run_viewer(config: ScenarioConfig, *, pose_source=None) -> None:
    """Open a window on the scenario and run until it is closed (or ``Esc``).

    ``pose_source`` (any ``sample(t) -> Pose | None``, e.g. an OpenTrack receiver) drives
    the head instead of mouse and keys; ``t`` is seconds since the window opened. The
    caller keeps ownership of the source (and closes it).
    """
    if not has_display():
        raise _no_display("DISPLAY and WAYLAND_DISPLAY are not set")
    import glfw

    from lightamp.render import RenderError
    from lightamp.render.window import Window

    w, _ = config.resolution
    try:
        win = Window(2 * w, config.resolution[1], "lightamp: helicopter searchlight")
    except RenderError as exc:
        raise _no_display(str(exc)) from None
    with win:
        _loop(config, glfw, win, pose_source)


class ViewerSession:
    """The viewer's state and per-frame work, independent of the window (testable headless).

    Parameters
    ----------
    config : the scenario.
    ctx : the moderngl context to render with (the window's, or a headless one).
    pose_source : drives the head instead of mouse and keys, if given.
    """

    def __init__(self, config: ScenarioConfig, ctx, pose_source=None) -> None:  # noqa: ANN001
        self.config, self.ctx, self.pose_source = config, ctx, pose_source
        self.scenario = build_scenario(config)
        yaw, pitch = relative_ypr(self.scenario.eye, self.scenario.lamp_position(
            config.helicopter.front_time))
        self.head = _Head(self.scenario.eye, yaw, pitch)
        self.amplified, self.stereo = True, config.display.stereo
        self.mode, self.paused = config.display.mode, False
        self.t = 0.0
        self._renderers: dict[str, Renderer] = {}

    def toggle(self, what: str) -> None:
        """``"amplified"``, ``"stereo"``, ``"paused"`` flip; ``"mode"`` swaps LDR/HDR."""
        if what == "mode":
            self.mode = "hdr" if self.mode == "ldr" else "ldr"
        elif what in ("amplified", "stereo", "paused"):
            setattr(self, what, not getattr(self, what))
        else:
            raise ValueError(f"ViewerSession.toggle: unknown {what!r}")

    def _renderer(self) -> Renderer:
        if self.mode not in self._renderers:
            w, h = self.config.resolution
            self._renderers[self.mode] = Renderer(w, h, mode=self.mode,
                                                  exposure=self.config.display.exposure,
                                                  glow_size=GLOW_SIZE_M, ctx=self.ctx)
        return self._renderers[self.mode]

    def frame(self, dt: float, *, wall_t: float = 0.0, look: tuple[float, float] = (0, 0),
              move: tuple[float, float, float] = (0, 0, 0)) -> np.ndarray:
        """Advance ``dt`` seconds and render: ``(H, 2W, 3)`` uint8, stereo side by side or
        mono centred. ``look`` is the mouse motion in pixels, ``move`` (forward, right,
        up) in [-1, 1]; ``wall_t`` is the time a pose source is read at."""
        if not self.paused:
            self.t += dt
        self.head.yaw -= look[0] * MOUSE_DEG
        self.head.pitch = float(np.clip(self.head.pitch - look[1] * MOUSE_DEG, -89.0, 89.0))
        self.head.move(*move, dt)
        source = self.head if self.pose_source is None else _Clocked(self.pose_source, wall_t)
        sc = self.scenario
        sc.frame_loop(amplified=self.amplified, pose_source=source).step(self.t, dt)
        r = self._renderer()
        w, h = self.config.resolution
        if self.stereo:
            img = r.render_stereo(sc.scene, sc.viewer)
        else:
            mono = r.render(sc.scene, sc.viewer)
            img = np.zeros((h, 2 * w, 3), mono.dtype)
            img[:, w // 2:w // 2 + w] = mono
        return img if img.dtype == np.uint8 else to_uint8(img)

    def title(self) -> str:
        return (f"lightamp  |  amplification {'ON' if self.amplified else 'off'} (Space)  |  "
                f"{'stereo' if self.stereo else 'mono'} (T)  |  {self.mode.upper()} (H)  |  "
                f"lamp {self.scenario.lamp.effective:.1f}  |  t {self.t:.0f} s")

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()


_KEYS = {"KEY_SPACE": "amplified", "KEY_T": "stereo", "KEY_H": "mode", "KEY_P": "paused"}


def _loop(config: ScenarioConfig, glfw, win, pose_source) -> None:  # noqa: ANN001
    w, h = config.resolution
    window = win.handle
    glfw.set_input_mode(window, glfw.CURSOR, glfw.CURSOR_DISABLED)
    session = ViewerSession(config, win.ctx, pose_source)

    def on_key(handle, key, scancode, action, mods) -> None:  # noqa: ANN001 - glfw callback
        if action != glfw.PRESS:
            return
        if key == glfw.KEY_ESCAPE:
            glfw.set_window_should_close(handle, True)
        for name, what in _KEYS.items():
            if key == getattr(glfw, name):
                session.toggle(what)

    def pressed(k: int) -> float:
        return 1.0 if glfw.get_key(window, k) == glfw.PRESS else 0.0

    glfw.set_key_callback(window, on_key)
    texture = win.ctx.texture((2 * w, h), 3)
    blit = win.ctx.framebuffer(color_attachments=[texture])
    cursor = glfw.get_cursor_pos(window)
    start = last = time.perf_counter()
    try:
        while not glfw.window_should_close(window):
            now = time.perf_counter()
            cx, cy = glfw.get_cursor_pos(window)
            move = (pressed(glfw.KEY_W) - pressed(glfw.KEY_S),
                    pressed(glfw.KEY_D) - pressed(glfw.KEY_A),
                    pressed(glfw.KEY_R) - pressed(glfw.KEY_F))
            img = session.frame(now - last, wall_t=now - start,
                                look=(cx - cursor[0], cy - cursor[1]), move=move)
            cursor, last = (cx, cy), now
            texture.write(np.ascontiguousarray(img[::-1]).tobytes())
            glfw.set_window_title(window, session.title())
            win.show(blit)        # blit, swap, poll events
    finally:
        session.close()
        blit.release()
        texture.release()
