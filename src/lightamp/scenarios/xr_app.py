"""``lightamp view --xr`` and ``lightamp record --source xr``: the scenario on a headset.

One OpenXR frame, in the method's order (docs/method.md): ``xrWaitFrame`` and the head and eyes
located at the predicted display time → the frame loop (pose → scene transforms → the
amplifier, once, for the head) → both eyes rendered with those intensities into the
swapchain images → ``xrEndFrame``. The runtime's ``LOCAL`` space is anchored at the
scenario's eye, facing the window, so a headset user stands where the demo's viewer does.
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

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
    intensity); ``info``: runtime, system, graphics formats."""

    frames: int = 0
    submitted: int = 0
    states: list[str] = field(default_factory=list)
    ended_cleanly: bool = False
    rows: list[dict[str, Any]] = field(default_factory=list)
    info: dict[str, Any] = field(default_factory=dict)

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
                  on_frame: Callable[[int], None] | None = None) -> XrRunResult:
    """Run the scenario in the active OpenXR runtime until it ends (or ``max_frames``).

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
        try:
            for frame in xrs.frames(max_frames):
                head.push(frame.head)
                state = loop.step(frame.t, frame.dt)       # pose → transforms → amplifier
                if frame.should_render:
                    _draw_eyes(xrs, frame, sc.scene, config, renderers)
                result.rows.append(_row(frame, state.head, sc.lamp.effective))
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
        result.states = [s.name for s in xrs.state.history]
        result.ended_cleanly = xrs.state.ended_cleanly
        result.info["dropped_poses"] = head.stats.dropped_total
    return result


def _draw_eyes(xrs: XrSession, frame: Any, scene: Any, config: ScenarioConfig,
               renderers: dict[tuple[int, int], Renderer]) -> None:
    """Both eyes from one light packing, each into its swapchain image."""
    pack = None
    for eye, view in enumerate(frame.views):
        target = frame.eye_target(eye)
        r = renderers.get(target.size)
        if r is None:
            r = renderers[target.size] = Renderer(
                *target.size, mode=config.display.mode, exposure=config.display.exposure,
                glow_size=GLOW_SIZE_M, ctx=xrs.ctx)
        pack = r.pack(scene) if pack is None else pack
        r.render(scene, view, lights=pack, read=False)
        fbo = r.framebuffer
        xrs.present.color(fbo.color_attachments[0], target.framebuffer,
                          decode_srgb=target.decode_srgb)
        if target.depth is not None and fbo.depth_attachment is not None:
            xrs.present.depth(fbo.depth_attachment, target.depth)


def _row(frame: Any, amplified: Any, lamp: float) -> dict[str, Any]:
    def vec(v: Any) -> list[float] | None:
        return None if v is None else [float(x) for x in np.ravel(v)]

    h = frame.head
    return {"t": frame.t, "rendered": bool(frame.should_render),
            "head": None if h is None else {"position": vec(h.position),
                                            "orientation": vec(h.orientation)},
            "amplifier": {"position": vec(amplified.position),
                          "orientation": vec(amplified.orientation)},
            "gaze": vec(amplified.gaze), "lamp": float(lamp)}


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
