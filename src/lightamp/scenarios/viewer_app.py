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
from lightamp.render import Renderer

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
    import moderngl

    if not glfw.init():
        raise _no_display("glfw could not initialise a windowing system")
    try:
        _loop(config, glfw, moderngl, pose_source)
    finally:
        glfw.terminate()


def _loop(config: ScenarioConfig, glfw, moderngl, pose_source) -> None:  # noqa: ANN001
    w, h = config.resolution
    glfw.window_hint(glfw.CONTEXT_VERSION_MAJOR, 3)
    glfw.window_hint(glfw.CONTEXT_VERSION_MINOR, 3)
    glfw.window_hint(glfw.OPENGL_PROFILE, glfw.OPENGL_CORE_PROFILE)
    glfw.window_hint(glfw.OPENGL_FORWARD_COMPAT, True)
    glfw.window_hint(glfw.RESIZABLE, False)
    window = glfw.create_window(2 * w, h, "lightamp: helicopter searchlight", None, None)
    if not window:
        raise _no_display("glfw could not open a window")
    glfw.make_context_current(window)
    glfw.swap_interval(1)
    glfw.set_input_mode(window, glfw.CURSOR, glfw.CURSOR_DISABLED)
    ctx = moderngl.create_context()
    scenario = build_scenario(config)
    yaw, pitch = relative_ypr(scenario.eye, scenario.lamp_position(
        config.helicopter.front_time))
    head = _Head(scenario.eye, yaw, pitch)
    state = {"amplified": True, "stereo": config.display.stereo,
             "mode": config.display.mode, "paused": False}
    renderers: dict[str, Renderer] = {}

    def renderer() -> Renderer:
        mode = state["mode"]
        if mode not in renderers:
            renderers[mode] = Renderer(w, h, mode=mode, exposure=config.display.exposure,
                                       glow_size=GLOW_SIZE_M, ctx=ctx)
        return renderers[mode]

    def on_key(win, key, scancode, action, mods) -> None:  # noqa: ANN001 - glfw callback
        if action != glfw.PRESS:
            return
        if key == glfw.KEY_ESCAPE:
            glfw.set_window_should_close(win, True)
        elif key == glfw.KEY_SPACE:
            state["amplified"] = not state["amplified"]
        elif key == glfw.KEY_T:
            state["stereo"] = not state["stereo"]
        elif key == glfw.KEY_H:
            state["mode"] = "hdr" if state["mode"] == "ldr" else "ldr"
        elif key == glfw.KEY_P:
            state["paused"] = not state["paused"]

    glfw.set_key_callback(window, on_key)
    texture = ctx.texture((2 * w, h), 3)
    blit = ctx.framebuffer(color_attachments=[texture])
    last_cursor = glfw.get_cursor_pos(window)
    start = last = time.perf_counter()
    sim_t = 0.0
    try:
        while not glfw.window_should_close(window):
            glfw.poll_events()
            now = time.perf_counter()
            dt, last = now - last, now
            if not state["paused"]:
                sim_t += dt
            cx, cy = glfw.get_cursor_pos(window)
            head.yaw -= (cx - last_cursor[0]) * MOUSE_DEG
            head.pitch = float(np.clip(head.pitch - (cy - last_cursor[1]) * MOUSE_DEG,
                                       -89.0, 89.0))
            last_cursor = (cx, cy)

            def key(k: int) -> float:
                return 1.0 if glfw.get_key(window, k) == glfw.PRESS else 0.0

            head.move(key(glfw.KEY_W) - key(glfw.KEY_S), key(glfw.KEY_D) - key(glfw.KEY_A),
                      key(glfw.KEY_R) - key(glfw.KEY_F), dt)
            source = head if pose_source is None else _Clocked(pose_source, now - start)
            scenario.frame_loop(amplified=state["amplified"], pose_source=source).step(sim_t, dt)
            r = renderer()
            if state["stereo"]:
                img = r.render_stereo(scenario.scene, scenario.viewer)
            else:
                mono = r.render(scenario.scene, scenario.viewer)
                img = np.zeros((h, 2 * w, 3), mono.dtype)
                img[:, w // 2:w // 2 + w] = mono
            if img.dtype != np.uint8:
                img = (np.clip(img, 0, 1) * 255 + 0.5).astype(np.uint8)
            texture.write(np.ascontiguousarray(img[::-1]).tobytes())
            ctx.copy_framebuffer(ctx.screen, blit)
            glfw.set_window_title(window, (
                f"lightamp  |  amplification {'ON' if state['amplified'] else 'off'} "
                f"(Space)  |  {'stereo' if state['stereo'] else 'mono'} (T)  |  "
                f"{state['mode'].upper()} (H)  |  lamp {scenario.lamp.effective:.1f}  |  "
                f"t {now - start:.0f} s"))
            glfw.swap_buffers(window)
    finally:
        for r in renderers.values():
            r.close()
        blit.release()
        texture.release()
        glfw.destroy_window(window)
