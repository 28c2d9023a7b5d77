"""``lightamp view --xr`` and ``lightamp record --source xr``: the scenario on a headset.

One OpenXR frame, in the method's order (docs/method.md, "The frame loop"):
``xrWaitFrame`` and the head and eyes located at the predicted display time → the frame
loop (pose → scene transforms → the amplifier, once, for the head) → both eyes rendered
with those intensities into the swapchain images → ``xrEndFrame``. The runtime's ``LOCAL``
space is anchored at the scenario's eye, facing the window, so a headset user stands
where the demo's viewer does.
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
from lightamp.tracking import FilteredSource, TraceRecorder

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
    intensity), ``images`` (with ``measure``: each eye's image as the runtime holds it,
    mean, standard deviation and maximum of its 8-bit values); ``info``: runtime, system,
    graphics formats."""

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
        head = XrHeadSource()
        source = FilteredSource(head) if use_filter else head
        loop = sc.frame_loop(amplified=amplified, pose_source=source)
        renderers: dict[tuple[int, int], Renderer] = {}
        last_eyes: list[np.ndarray] | None = [] if screenshot is not None else None
        try:
            for frame in xrs.frames(max_frames):
                head.push(frame.head)
                state = loop.step(frame.t, frame.dt)       # pose → transforms → amplifier
                images = None
                if frame.should_render:
                    images = _draw_eyes(xrs, frame, sc.scene, config, renderers,
                                        measure=measure, keep=last_eyes)
                result.rows.append(_row(frame, state.head, sc.lamp.effective, images))
                result.frames += 1
                if on_frame is not None:
                    on_frame(result.frames)
        except KeyboardInterrupt:                          # Ctrl-C: end the session cleanly
            xrs.request_exit()
            for _ in xrs.frames():
                pass
        finally:
            for r in renderers.values():
                r.close()
        result.submitted = xrs.frames_submitted
        result.info["frames_with_depth"] = xrs.frames_with_depth
        result.states = [s.name for s in xrs.state.history]
        result.ended_cleanly = xrs.state.ended_cleanly
        result.info["dropped_poses"] = head.stats.dropped_total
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
               keep: list[np.ndarray] | None = None) -> list[dict[str, float]] | None:
    """Both eyes from one light packing, each into its swapchain image. With ``measure``,
    each image is read back from the runtime's texture: its mean and standard deviation
    (8-bit values as stored), its brightest value and, for an sRGB image of an LDR render,
    whether it holds the renderer's image byte for byte. ``keep`` receives the eyes'
    images (row 0 at the top) as they went to the runtime."""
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
        if keep is not None:
            # the runtime's image where it holds display values (sRGB), else the drawn one
            if target.decode_srgb:
                shots.append(_staging(r).read())
            else:
                w, h = target.size
                raw = np.frombuffer(target.framebuffer.read(components=3, dtype="f1"),
                                    np.uint8)
                shots.append(raw.reshape(h, w, 3)[::-1])
    if keep is not None and len(shots) == len(frame.views):
        keep[:] = shots
    return stats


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
    if not (np.isfinite(duration_s) and duration_s > 0):
        raise ValueError(f"record: duration_s must be finite and > 0, got {duration_s!r}")
    folder = Path(out).parent
    if not (folder.is_dir() and os.access(folder, os.W_OK)):
        raise OSError(f"record: cannot write into {folder} (missing or read-only); "
                      f"nothing was recorded")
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


__all__ = ["XrRunResult", "record_xr", "run_xr_viewer", "scenario_anchor"]
