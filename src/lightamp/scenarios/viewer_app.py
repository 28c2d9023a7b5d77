"""``lightamp view``: the helicopter scenario in an interactive window (glfw + moderngl).

Controls: mouse-look (the cursor is captured), ``W A S D`` move the head, ``R``/``F`` up
and down, ``Space`` toggles amplification, ``T`` stereo (side by side), ``H`` LDR/HDR,
``P`` pauses the helicopter, ``Esc`` quits (as does closing the window). With a pose
source (OpenTrack) the head follows it and the cursor stays free. Without a display it
raises :class:`NoDisplayError` before opening anything.

For tests and recordings :func:`run_viewer` can stop after ``max_frames``, save the last
frame read back from the window (``screenshot``), step the scene by a fixed ``time_step``
and take scripted key presses (``keys``).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lightamp.core.pose import Pose
from lightamp.core.transforms import (
    quat_from_ypr_deg,
    quat_multiply,
    quat_to_matrix,
    ypr_deg_from_quat,
)
from lightamp.core.view import side_by_side
from lightamp.outputs import OffscreenTarget
from lightamp.render import Renderer
from lightamp.safety.governor import GovernedAmplifier, governed

from .config import ScenarioConfig
from .demo import GLOW_SIZE_M
from .motion import WINDOW_FACING, look_quat
from .scenario import build_scenario
from .user_scene import build_user_scenario

#: Scripted input for :func:`run_viewer`: a glfw key code (a tap) or ``(code, action)``.
KeyInput = int | tuple[int, int]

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
        """Walk along the horizontal forward and right of the head (``dt`` seconds)."""
        m = quat_to_matrix(quat_multiply(WINDOW_FACING, quat_from_ypr_deg(self.yaw, 0.0, 0.0)))
        f, r = -m[:, 2], m[:, 0]                              # the head looks down local −z
        self.position += MOVE_SPEED * dt * (forward * f + right * r + up * np.array([0, 1, 0]))

    def sample(self, t: float) -> Pose:
        return Pose.make(t, self.position, self.orientation())


def _yaw_pitch_towards(eye: np.ndarray, target: np.ndarray) -> tuple[float, float]:
    """:class:`_Head` yaw and pitch (degrees, relative to ``WINDOW_FACING``) to look at
    ``target`` from ``eye``."""
    yaw, pitch, _ = ypr_deg_from_quat(look_quat(eye, target))
    return (float(yaw) - 180.0 + 180.0) % 360.0 - 180.0, float(pitch)


class _Clocked:
    """A pose source read at the wall-clock time, whatever the scene's (paused) time."""

    def __init__(self, source, t: float) -> None:  # noqa: ANN001 - any pose source
        self.source, self.t = source, t

    def sample(self, t: float) -> Pose | None:
        return self.source.sample(self.t)


@dataclass(frozen=True)
class ViewerResult:
    """What a :func:`run_viewer` session ended with.

    ``frames``: frames rendered; ``closed``: ended by ``Esc`` or the window's close button
    (else ``max_frames`` ran out); ``amplified``, ``stereo``, ``mode``: the toggles' final
    states; ``lamp_intensity``: the searchlight's effective intensity in the last frame;
    ``head_position`` (world, metres) and ``head_yaw_pitch`` (degrees, relative to the
    window's normal): the mouse-and-keys head at the end; ``screenshot``: the PNG
    written, if one was asked for.
    """

    frames: int
    closed: bool
    amplified: bool
    stereo: bool
    mode: str
    lamp_intensity: float
    head_position: tuple[float, float, float]
    head_yaw_pitch: tuple[float, float]
    screenshot: Path | None


def run_viewer(config: ScenarioConfig, *, pose_source=None,  # noqa: ANN001 - any pose source
               max_frames: int | None = None, screenshot: str | os.PathLike[str] | None = None,
               time_step: float | None = None, keys: Mapping[int, Sequence[KeyInput]] | None = None,
               vsync: bool = True, scene_path: str | os.PathLike[str] | None = None,
               light_scale: float = 1.0) -> ViewerResult:
    """Open a window on the scenario and run until it is closed (or ``Esc``).

    Parameters
    ----------
    config
        the scenario (``display.width/height`` per eye; the window is twice as wide).
    pose_source
        any ``sample(t) -> Pose | None`` (e.g. an OpenTrack receiver) that drives
        the head instead of mouse and keys; ``t`` is seconds since the window opened. The
        caller keeps ownership of the source (and closes it). The cursor is captured only
        without one.
    max_frames
        stop after this many frames (``None``: run until closed).
    screenshot
        write the last frame shown, read back from the window, to this PNG.
    time_step
        advance the scene (and the pose source's clock) by this many seconds per
        frame instead of by the wall clock; for reproducible runs.
    keys
        scripted input, ``{frame index: [key, ...]}``, queued before that frame
        renders and handled like real keys: a ``glfw.KEY_*`` code is a tap (press and
        release), a ``(code, glfw.PRESS | glfw.RELEASE)`` pair one event (hold ``W`` from
        one frame to another).
    vsync
        swap at the display's refresh rate.
    scene_path
        a glTF 2.0 file to view instead of the helicopter scenario (its
        ``KHR_lights_punctual`` lights amplified; see :mod:`lightamp.scene.gltf`), with
        ``light_scale`` multiplying its light intensities.

    Raises
    ------
    NoDisplayError
        no display, or no OpenGL 3.3 core window can be opened on it.
    ValueError
        ``max_frames`` < 1, ``time_step`` ≤ 0 or not finite, or a bad ``keys``.
    """
    if max_frames is not None and max_frames < 1:
        raise ValueError(f"run_viewer: max_frames must be ≥ 1, got {max_frames}")
    if time_step is not None and not (math.isfinite(time_step) and time_step > 0):
        raise ValueError(f"run_viewer: time_step must be a finite number > 0, got {time_step}")
    script = _check_keys(keys)
    scenario = (None if scene_path is None else
                build_user_scenario(config, scene_path, scale=light_scale))
    if not has_display():
        raise _no_display("DISPLAY and WAYLAND_DISPLAY are not set")

    from lightamp.outputs import Window
    from lightamp.render import RenderError

    w, h = config.resolution
    try:
        title = "lightamp: " + ("helicopter searchlight" if scene_path is None
                                else Path(scene_path).name)
        win = Window(2 * w, h, title, vsync=vsync)
    except RenderError as exc:
        raise _no_display(str(exc)) from None
    with win:
        return _loop(config, win, pose_source, max_frames=max_frames,
                     screenshot=None if screenshot is None else Path(screenshot),
                     time_step=time_step, script=script, scenario=scenario)


def _check_keys(keys: Mapping[int, Sequence[KeyInput]] | None
                ) -> dict[int, list[tuple[int, int]]]:
    """``keys`` as ``{frame: [(code, action), ...]}`` (a tap is press then release)."""
    if not keys:
        return {}
    import glfw

    out: dict[int, list[tuple[int, int]]] = {}
    actions = (glfw.PRESS, glfw.RELEASE)
    for frame, items in keys.items():
        if isinstance(frame, bool) or not isinstance(frame, int) or frame < 0:
            raise ValueError(f"run_viewer: keys: frame index must be an int ≥ 0, got {frame!r}")
        if isinstance(items, int | str | tuple):
            raise ValueError(f"run_viewer: keys[{frame}] must be a list, got {items!r}")
        events: list[tuple[int, int]] = []
        for item in items:
            if isinstance(item, int) and not isinstance(item, bool):
                events += [(item, glfw.PRESS), (item, glfw.RELEASE)]
            elif (isinstance(item, tuple) and len(item) == 2
                  and all(isinstance(v, int) for v in item) and item[1] in actions):
                events.append((item[0], item[1]))
            else:
                raise ValueError(f"run_viewer: keys[{frame}]: {item!r} is neither a glfw key "
                                 f"code nor a (code, glfw.PRESS | glfw.RELEASE) pair")
        out[frame] = events
    return out


class ViewerSession:
    """The viewer's state and per-frame work, independent of the window (testable headless).

    Parameters
    ----------
    config
        the scenario.
    ctx
        the moderngl context to render with (the window's, or a headless one).
    pose_source
        drives the head instead of mouse and keys, if given.
    target
        where frames go (``2W × H``; a window's :class:`~lightamp.outputs.WindowTarget`);
        ``None``: an offscreen image of the session's own, read with :meth:`image`.
    scenario
        what to view (default: the helicopter scenario built from ``config``;
        :func:`~lightamp.scenarios.user_scene.build_user_scenario` makes one from a file).
    """

    def __init__(self, config: ScenarioConfig, ctx, pose_source=None,  # noqa: ANN001
                 target: OffscreenTarget | None = None,
                 scenario=None) -> None:  # noqa: ANN001 - HelicopterScenario | UserScenario
        self.config, self.ctx, self.pose_source = config, ctx, pose_source
        w, h = config.resolution
        self._owns_target = target is None
        self.target = OffscreenTarget(ctx, 2 * w, h) if target is None else target
        self.scenario = build_scenario(config) if scenario is None else scenario
        self.head = _Head(self.scenario.eye, *_yaw_pitch_towards(
            self.scenario.eye, self.scenario.lamp_position(config.helicopter.front_time)))
        self.amplified, self.stereo = True, config.display.stereo
        self.mode, self.paused = config.display.mode, False
        self.t = 0.0
        self._renderers: dict[str, Renderer] = {}
        # One frame loop for the session; per frame only its amplifier (the Space toggle)
        # and the wall-clock time a pose source is read at change.
        self._clock = None if pose_source is None else _Clocked(pose_source, 0.0)
        self.loop = self.scenario.frame_loop(
            amplified=True, pose_source=self.head if self._clock is None else self._clock)
        # The flash governor (``safety.governor``, on by default) sees every frame shown.
        self.amplifier = governed(self.scenario.amplifier, config.flash_limit,
                                  view=self.scenario.profile)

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
              move: tuple[float, float, float] = (0, 0, 0)) -> None:
        """Advance ``dt`` seconds and render into :attr:`target` (``2W × H``): stereo side
        by side, or mono centred on black. ``look`` is the mouse motion in pixels, ``move``
        (forward, right, up) in [-1, 1]; ``wall_t`` is the time a pose source is read at."""
        if not self.paused:
            self.t += dt
        self.head.yaw -= look[0] * MOUSE_DEG
        self.head.pitch = float(np.clip(self.head.pitch - look[1] * MOUSE_DEG, -89.0, 89.0))
        self.head.move(*move, dt)
        if self._clock is not None:
            self._clock.t = wall_t
        sc = self.scenario
        self.loop.amplifier = self.amplifier if self.amplified else None
        self.loop.step(self.t, dt)
        r = self._renderer()
        w, h = self.config.resolution
        if self.stereo:
            views = side_by_side(sc.views(stereo=True), w, h)
        else:
            self.target.clear()
            views = (sc.views()[0].with_viewport((w // 2, 0, w, h)),)
        r.render(sc.scene, views, self.target)
        if self.amplified and isinstance(self.amplifier, GovernedAmplifier):
            x0 = 0 if self.stereo else w // 2
            self.amplifier.observe(self.target.read()[:, x0:x0 + w])

    def image(self) -> np.ndarray:
        """The last frame, ``(H, 2W, 3)`` uint8, row 0 at the top."""
        return self.target.read()

    def title(self) -> str:
        return (f"lightamp  |  amplification {'ON' if self.amplified else 'off'} (Space)  |  "
                f"{'stereo' if self.stereo else 'mono'} (T)  |  {self.mode.upper()} (H)  |  "
                f"lamp {self.scenario.lamp.effective:.1f}  |  t {self.t:.0f} s")

    def close(self) -> None:
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
        if self._owns_target:
            self.target.release()


_KEYS = {"KEY_SPACE": "amplified", "KEY_T": "stereo", "KEY_H": "mode", "KEY_P": "paused"}


def _loop(config: ScenarioConfig, win, pose_source, *, max_frames: int | None,  # noqa: ANN001
          screenshot: Path | None, time_step: float | None,
          script: dict[int, list[tuple[int, int]]], scenario=None) -> ViewerResult:  # noqa: ANN001
    import glfw

    toggles = {getattr(glfw, name): what for name, what in _KEYS.items()}
    from lightamp.outputs import WindowTarget

    w, h = config.resolution
    target = WindowTarget(win, 2 * w, h)
    session = ViewerSession(config, win.ctx, pose_source, target, scenario)
    if pose_source is None:
        win.capture_cursor()

    def held(k: int) -> float:
        return 1.0 if win.is_held(k) else 0.0

    win.poll()
    cursor = win.cursor_pos()
    start = last = time.perf_counter()
    frames = 0
    try:
        while max_frames is None or frames < max_frames:
            for key, action in script.get(frames, ()):
                win.inject_key(key, action)
            for key, action in win.key_events():
                if action != glfw.PRESS:
                    continue
                if key == glfw.KEY_ESCAPE:
                    win.request_close()
                elif key in toggles:
                    session.toggle(toggles[key])
            if win.should_close:
                break
            now = time.perf_counter()
            if time_step is None:
                dt, wall_t = now - last, now - start
            else:
                dt, wall_t = time_step, frames * time_step
            cx, cy = win.cursor_pos()
            move = (held(glfw.KEY_W) - held(glfw.KEY_S), held(glfw.KEY_D) - held(glfw.KEY_A),
                    held(glfw.KEY_R) - held(glfw.KEY_F))
            session.frame(dt, wall_t=wall_t, look=(cx - cursor[0], cy - cursor[1]), move=move)
            cursor, last = (cx, cy), now
            win.set_title(session.title())
            target.present()     # draw scaled, swap, poll events
            frames += 1
        shot = None
        if screenshot is not None and frames:
            from lightamp.render import save_png

            win.draw(target.texture)  # the last frame again, into the back buffer, read back
            shot = save_png(win.read(), screenshot)
        return ViewerResult(frames=frames, closed=win.should_close,
                            amplified=session.amplified, stereo=session.stereo,
                            mode=session.mode, lamp_intensity=session.scenario.lamp.effective,
                            head_position=tuple(float(v) for v in session.head.position),
                            head_yaw_pitch=(session.head.yaw, session.head.pitch),
                            screenshot=shot)
    finally:
        session.close()
        target.release()
