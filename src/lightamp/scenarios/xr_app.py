"""``lightamp view --xr`` and ``lightamp record --source xr``: the scenario on a headset.

One OpenXR frame, in the method's order (docs/method.md, "The frame loop"):
``xrWaitFrame`` and the head and eyes located at the predicted display time → the frame
loop (pose → scene transforms → the amplifier, once, for the head) → both eyes rendered
with those intensities into the swapchain images → the first eye's image, as it went to
the runtime, handed to the flash governor → ``xrEndFrame``. The runtime's ``LOCAL``
space is anchored at the scenario's eye, facing the window, so a headset user stands
where the demo's viewer does.

The flash governor (:mod:`lightamp.safety.governor`) is on as in the window viewer
(``safety.governor``; ``--set safety.governor=false`` turns it off), its 10° fields from
the runtime's own field of view for the first eye. :class:`XrViewerFrames` is one
frame's work apart from the session, so it runs on frames made without a runtime.
"""

from __future__ import annotations

import json
import os
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from lightamp.outputs import OffscreenTarget
from lightamp.outputs.openxr.runtime import XrSession
from lightamp.outputs.openxr.source import XrHeadSource
from lightamp.outputs.openxr.views import Anchor
from lightamp.render import Renderer
from lightamp.safety.governor import FlashGovernor, GovernedAmplifier, governed
from lightamp.tracking import FilteredSource, TraceRecorder
from lightamp.tracking.factory import check_recording

from .config import ScenarioConfig
from .demo import GLOW_SIZE_M
from .motion import WINDOW_FACING
from .scenario import HelicopterScenario, build_scenario


@dataclass
class XrRunResult:
    """What a headset session did.

    ``frames``: frames run through the frame loop; ``submitted``: frames ended with a
    projection layer; ``states``: the session states in order; ``ended_cleanly``: it
    reached ``EXITING`` without being lost; ``rows``: per frame ``t`` (s), ``head`` (the
    runtime's head, world: position and quaternion), ``amplifier`` (the head the
    amplifier read), ``gaze`` (world, or ``None``), ``lamp`` (the searchlight's effective
    intensity), ``flash_limited`` (the flash governor rate-limited this frame), ``images``
    (with ``measure``: each eye's image as the runtime holds it, mean, standard deviation
    and maximum of its 8-bit values); ``info``: runtime, system, graphics formats, and
    ``flash_governor`` (its limit and the frames it limited; ``None`` when off)."""

    frames: int = 0
    submitted: int = 0
    states: list[str] = field(default_factory=list)
    ended_cleanly: bool = False
    rows: list[dict[str, Any]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)
    screenshot: str | None = None

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write this result as JSON (staged, then moved into place)."""
        path = Path(path)
        tmp = path.with_name(path.name + ".part")
        tmp.write_text(json.dumps(self.__dict__, indent=1), encoding="utf-8")
        tmp.replace(path)
        return path


def scenario_anchor(scenario: HelicopterScenario) -> Anchor:
    """The runtime's ``LOCAL`` space at the scenario's eye, its −Z toward the window."""
    return Anchor(position=tuple(float(v) for v in scenario.eye),
                  orientation=tuple(float(v) for v in WINDOW_FACING))


def _session(scenario: HelicopterScenario, *, render: bool, graphics: str) -> XrSession:
    prof = scenario.profile
    return XrSession(anchor=scenario_anchor(scenario), near=prof.near_m, far=prof.far_m,
                     render=render, graphics=graphics)  # type: ignore[arg-type]


def _info(xrs: XrSession) -> dict[str, Any]:
    from lightamp.outputs.openxr.formats import format_name

    return {"runtime": xrs.runtime_name, "system": xrs.system_name,
            "extensions": xrs.extensions, "eye_sizes": xrs.eye_sizes,
            "color_format": format_name(xrs.color_format) if xrs.color_format else None,
            "encoding": xrs.encoding,
            "offered_formats": [format_name(f) for f in xrs.offered_formats],
            "depth_format": format_name(xrs.depth_format) if xrs.depth_format else None,
            "gaze": xrs.gaze_supported}


class XrViewerFrames:
    """The viewer's work for each headset frame, apart from the session: the head pushed
    to the pose source, the frame loop stepped (pose → transforms → the amplifier, through
    the flash governor unless ``config`` turns it off), both eyes drawn into the frame's
    swapchain images, and the first eye's image as it went to the runtime handed to the
    governor. ``xrs`` gives ``ctx`` and ``present`` (an :class:`XrSession`); a frame gives
    ``t``, ``dt``, ``head``, ``should_render``, ``views`` and ``eye_target(eye)`` (an
    :class:`~lightamp.outputs.openxr.runtime.XrFrame`)."""

    def __init__(self, scenario: HelicopterScenario, config: ScenarioConfig, xrs: Any, *,
                 use_filter: bool = False, amplified: bool = True, measure: bool = False,
                 keep: list[np.ndarray] | None = None) -> None:
        self.scenario, self.config, self.xrs = scenario, config, xrs
        self.measure, self.keep = measure, keep
        self.head = XrHeadSource()
        source = FilteredSource(self.head) if use_filter else self.head
        self.loop = scenario.frame_loop(amplified=amplified, pose_source=source)
        self.loop.amplifier = governed(self.loop.amplifier, config.flash_limit,
                                       view=scenario.profile)
        self.renderers: dict[tuple[int, int], Renderer] = {}
        self._fov_from_runtime = False

    @property
    def governor(self) -> FlashGovernor | None:
        """The flash governor, or ``None`` when it is off (or nothing is amplified)."""
        amp = self.loop.amplifier
        return amp.governor if isinstance(amp, GovernedAmplifier) else None

    def step(self, frame: Any) -> dict[str, Any]:
        """Run one frame; returns its row (see :class:`XrRunResult`)."""
        gov = self.governor
        if gov is not None and frame.views and not self._fov_from_runtime:
            # The 10° fields from the runtime's eye, not the configured profile's.
            self.loop.amplifier.governor = gov = FlashGovernor(      # type: ignore[union-attr]
                gov.flash_limit, view=frame.views[0].fov)
            self._fov_from_runtime = True
        self.head.push(frame.head)
        state = self.loop.step(frame.t, frame.dt)          # pose → transforms → amplifier
        images = None
        if frame.should_render:
            images = _draw_eyes(self.xrs, frame, self.scenario.scene, self.config,
                                self.renderers, measure=self.measure, keep=self.keep,
                                watch=None if gov is None else gov.observe)
        row = _row(frame, state.head, self.scenario.lamp.effective, images)
        row["flash_limited"] = bool(gov is not None and gov.limiting)
        return row

    def close(self) -> None:
        for r in self.renderers.values():
            r.close()
        self.renderers.clear()


def run_xr_viewer(config: ScenarioConfig, *, max_frames: int | None = None,
                  use_filter: bool = False, amplified: bool = True, graphics: str = "auto",
                  measure: bool = False, screenshot: str | os.PathLike[str] | None = None,
                  on_frame: Callable[[int], None] | None = None) -> XrRunResult:
    """Run the scenario in the active OpenXR runtime until it ends (or ``max_frames``).
    ``measure`` reads each eye's image back from the runtime's texture into the rows;
    ``screenshot`` writes the last frame's eyes, side by side, as they went to the
    runtime, to this PNG.

    Raises :class:`~lightamp.outputs.openxr.runtime.XrError` (one line) without pyopenxr,
    a runtime or a headset."""
    sc = build_scenario(config)
    result = XrRunResult()
    with _session(sc, render=True, graphics=graphics) as xrs:
        result.info = _info(xrs)
        last_eyes: list[np.ndarray] | None = [] if screenshot is not None else None
        frames = XrViewerFrames(sc, config, xrs, use_filter=use_filter, amplified=amplified,
                                measure=measure, keep=last_eyes)
        try:
            for frame in xrs.frames(max_frames):
                result.rows.append(frames.step(frame))
                result.frames += 1
                if on_frame is not None:
                    on_frame(result.frames)
        except KeyboardInterrupt:                          # Ctrl-C: end the session cleanly
            xrs.request_exit()
            for _ in xrs.frames():
                pass
        finally:
            frames.close()
        result.submitted = xrs.frames_submitted
        result.info["frames_with_depth"] = xrs.frames_with_depth
        result.states = [s.name for s in xrs.state.history]
        result.ended_cleanly = xrs.state.ended_cleanly
        result.info["dropped_poses"] = frames.head.stats.dropped_total
        gov = frames.governor
        result.info["flash_governor"] = None if gov is None else {
            "flash_limit": gov.flash_limit, "limited_frames": gov.limited_frames}
    if last_eyes:
        from lightamp.render import save_png

        height = max(img.shape[0] for img in last_eyes)
        result.screenshot = str(save_png(np.concatenate(
            [np.pad(img, ((0, height - img.shape[0]), (0, 0), (0, 0))) for img in last_eyes],
            axis=1), screenshot))
    return result


#: Per renderer, the image an eye is drawn into when the swapchain wants linear values
#: (decoded from it into the swapchain image by ``XrSession.present``).
_STAGING: weakref.WeakKeyDictionary[Renderer, OffscreenTarget] = weakref.WeakKeyDictionary()


def _draw_eyes(xrs: XrSession, frame: Any, scene: Any, config: ScenarioConfig,
               renderers: dict[tuple[int, int], Renderer], *, measure: bool = False,
               keep: list[np.ndarray] | None = None,
               watch: Callable[[np.ndarray], Any] | None = None
               ) -> list[dict[str, float]] | None:
    """Both eyes from one light packing, each into its swapchain image. With ``measure``,
    each image is read back from the runtime's texture: its mean and standard deviation
    (8-bit values as stored), its brightest value and, for an sRGB image of an LDR render,
    whether it holds the renderer's image byte for byte. ``keep`` receives the eyes'
    images (row 0 at the top) as they went to the runtime; ``watch`` (the flash
    governor's ``observe``) is called with the first eye's."""
    pack = None
    stats = [] if measure else None
    shots: list[np.ndarray] = []
    for eye, view in enumerate(frame.views):
        target = frame.eye_target(eye)
        r = renderers.get(target.size)
        if r is None:
            r = renderers[target.size] = Renderer(
                *target.size, mode=config.display.mode, exposure=config.display.exposure,
                glow_size=GLOW_SIZE_M, ctx=xrs.ctx)
        pack = r.pack(scene) if pack is None else pack
        if target.decode_srgb:     # a linear format: the display values decoded on the way
            staging = _staging(r)
            r.render(scene, view.with_viewport(None), staging, lights=pack)
            xrs.present.color(staging.texture, target.framebuffer, decode_srgb=True)
        else:                      # an sRGB format takes them as they are: drawn straight in
            r.render(scene, view, target, lights=pack)
        if target.depth is not None:
            xrs.present.depth(r.depth_texture, target.depth)
            target.depth_written = True
        if stats is not None:
            raw = np.frombuffer(target.framebuffer.read(components=3), np.uint8)
            entry = {"mean": float(raw.mean()), "std": float(raw.std()),
                     "max": float(raw.max())}
            if r.mode == "ldr" and not target.decode_srgb:   # stored as drawn, byte for byte
                mine = _staging(r)
                r.render(scene, view.with_viewport(None), mine, lights=pack)
                drawn = np.frombuffer(mine.framebuffer.read(components=3), np.uint8)
                entry["as_drawn"] = bool(np.array_equal(raw, drawn))
            stats.append(entry)
        if keep is not None or (watch is not None and eye == 0):
            shown = _shown(r, target)
            if keep is not None:
                shots.append(shown)
            if watch is not None and eye == 0:
                watch(shown)
    if keep is not None and len(shots) == len(frame.views):
        keep[:] = shots
    return stats


def _shown(renderer: Renderer, target: Any) -> np.ndarray:
    """An eye's image as it went to the runtime, ``(H, W, 3)`` uint8 display values, row 0
    at the top: read from the runtime's image where it holds display values (sRGB), else
    the drawn one it was decoded from."""
    if target.decode_srgb:
        return _staging(renderer).read()
    w, h = target.size
    raw = np.frombuffer(target.framebuffer.read(components=3, dtype="f1"), np.uint8)
    return raw.reshape(h, w, 3)[::-1]


def _staging(renderer: Renderer) -> OffscreenTarget:
    """The renderer's image of ours (8-bit, its size), made on first use."""
    staging = _STAGING.get(renderer)
    if staging is None:
        staging = _STAGING[renderer] = OffscreenTarget.for_renderer(renderer)
    return staging


def _row(frame: Any, amplified: Any, lamp: float,
         images: list[dict[str, float]] | None) -> dict[str, Any]:
    def vec(v: Any) -> list[float] | None:
        return None if v is None else [float(x) for x in np.ravel(v)]

    h = frame.head
    return {"t": frame.t, "rendered": bool(frame.should_render),
            "head": None if h is None else {"position": vec(h.position),
                                            "orientation": vec(h.orientation)},
            "amplifier": {"position": vec(amplified.position),
                          "orientation": vec(amplified.orientation)},
            "gaze": vec(amplified.gaze), "lamp": float(lamp), "images": images}


def record_xr(out: str | os.PathLike[str], config: ScenarioConfig, *, duration_s: float,
              use_filter: bool = False, graphics: str = "auto",
              on_frame: Callable[[float, int], None] | None = None) -> int:
    """Record the headset's head (and gaze) to a trace CSV for ``duration_s`` seconds of
    predicted display time, in the scenario's world (replay it with ``demo --trace``).
    Frames are ended without layers. Returns the rows written."""
    check_recording(out, duration_s)
    head = XrHeadSource()
    recorder = TraceRecorder(FilteredSource(head) if use_filter else head)
    with _session(build_scenario(config), render=False, graphics=graphics) as xrs:
        try:
            for k, frame in enumerate(xrs.frames()):
                head.push(frame.head)
                recorder.sample(frame.t)
                if on_frame is not None:
                    on_frame(frame.t, k)
                if frame.t >= duration_s:
                    xrs.request_exit()
        except KeyboardInterrupt:
            xrs.request_exit()
            for _ in xrs.frames():
                pass
    return recorder.save(out)


__all__ = ["XrRunResult", "XrViewerFrames", "record_xr", "run_xr_viewer", "scenario_anchor"]
