"""The demo: Figure 3, the helicopter video and per-frame metrics, written headless.

:func:`run_demo` writes into ``out_dir``:

- ``figure3.png``: the paper's Figure 3 from the viewer's place, three labelled panels
  (beam pointing away, standard lighting; beam into the camera, standard lighting; the
  same with amplification);
- ``helicopter.mp4``: the pass with the scripted head motion (H.264, mono or side-by-side
  stereo), ``round(duration · fps)`` frames;
- ``metrics.csv``: one row per video frame (see :data:`CSV_COLUMNS`);
- ``metrics.png``: the metrics over time.

The video's amplifier runs through the flash governor (``safety.governor``, on by
default; :mod:`lightamp.safety.governor`). With ``safety.report`` (the ``flash-test``
scenario) the pass is also rendered without it (``helicopter-ungoverned.mp4``) and the
flash analyser's report on both is written: ``flashes.json``, ``flashes.txt`` and
``flashes.png`` (flashes per second with and without the governor).

The files are written into a staging folder and published as one set
(:mod:`.outputs`: ``out_dir`` is a link swapped in one atomic rename), so a reader sees
all old or all new files; a failed or interrupted run (Ctrl-C; SIGTERM and SIGHUP under
the ``lightamp`` command) leaves the old set, and a killed run's staging folder is swept
by the next run.
"""

from __future__ import annotations

import csv
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lightamp.core.terms import beam_line_term, orientation_term
from lightamp.core.transforms import ypr_deg_from_quat
from lightamp.core.view import side_by_side
from lightamp.outputs import VideoTarget, render_image
from lightamp.render import Renderer, to_uint8
from lightamp.safety.analyser import FlashAnalyser, FlashReport
from lightamp.safety.fields import hmd_fields, tan_extents_of
from lightamp.safety.governor import GovernedAmplifier, governed
from lightamp.safety.report import failing_lines, plot_flashes, summary_line
from lightamp.scene.frame import FrameState
from lightamp.tools.figure import compose_panels, save_image
from lightamp.tools.metrics import foveal_mask, image_metrics
from lightamp.tools.plots import plot_metrics

from .config import ScenarioConfig
from .outputs import output_set, writing
from .scenario import HelicopterScenario, build_scenario

#: Half-width (m) of the glow sprite the renderer draws at the searchlight: large enough
#: that its amplified core reads as glare at the helicopter's distance (~25 m).
GLOW_SIZE_M = 4.0

FIGURE = "figure3.png"
VIDEO = "helicopter.mp4"
CSV_FILE = "metrics.csv"
PLOT = "metrics.png"
UNGOVERNED_VIDEO = "helicopter-ungoverned.mp4"
FLASH_JSON, FLASH_TEXT, FLASH_PLOT = "flashes.json", "flashes.txt", "flashes.png"
#: Files only some runs write: part of the demo's set, never carried over from an old one.
OPTIONAL_FILES = (UNGOVERNED_VIDEO, FLASH_JSON, FLASH_TEXT, FLASH_PLOT)

#: Columns of ``metrics.csv``. Head pose: position (m, world), orientation quaternion
#: ``(x, y, z, w)`` and yaw/pitch/roll (degrees, core convention); gaze: the world
#: direction the amplifier used; lamp: world position and beam axis; luminance: mean
#: relative luminance (Rec. 709, sRGB-decoded) inside / outside the central ``fovea``
#: cone; saturated: share of pixels with a channel ≥ 254/255 (stereo: mean of both eyes).
CSV_COLUMNS = (
    "frame", "t", "lamp_base", "lamp_effective", "D_beam", "A",
    "head_x", "head_y", "head_z", "head_qx", "head_qy", "head_qz", "head_qw",
    "head_yaw", "head_pitch", "head_roll", "gaze_x", "gaze_y", "gaze_z",
    "lamp_x", "lamp_y", "lamp_z", "lamp_dx", "lamp_dy", "lamp_dz",
    "lum_fovea", "lum_periphery", "saturated", "governor_limiting",
)


@dataclass
class Figure3:
    """The panels of Figure 3 (uint8 images) and the lamp intensity in each."""

    images: dict[str, NDArray[np.uint8]]
    intensity: dict[str, float]

    LABELS = {
        "away_standard": "Beam pointing away\nstandard lighting",
        "into_standard": "Beam into the camera\nstandard lighting",
        "into_amplified": "Beam into the camera\nlight amplification",
    }

    def compose(self) -> tuple[NDArray[np.uint8], list[tuple[int, int, int, int]]]:
        """The figure (one row of labelled panels) and the panels' pixel boxes."""
        keys = list(self.LABELS)
        labels = [f"{self.LABELS[k]} (I = {self.intensity[k]:.3g})" for k in keys]
        return compose_panels([self.images[k] for k in keys], labels,
                              title="Blinded by the virtual light: helicopter searchlight, "
                                    "intensity = c0 + c1·D + c2·A")


def make_renderer(config: ScenarioConfig, **kwargs: Any) -> Renderer:
    """A renderer at the scenario's per-eye resolution, display mode and exposure."""
    w, h = config.resolution
    return Renderer(w, h, mode=config.display.mode, exposure=config.display.exposure,
                    glow_size=GLOW_SIZE_M, **kwargs)


def _display(img: NDArray[Any]) -> NDArray[np.uint8]:
    return img if img.dtype == np.uint8 else to_uint8(img)


def render_figure3(scenario: HelicopterScenario, renderer: Renderer,
                   t: float | None = None) -> Figure3:
    """Render the panels from the viewer's place at ``t`` (default: the helicopter in front
    of the window), the head looking at the lamp.

    Keys: ``away_standard`` / ``away_amplified`` (beam aimed at the street, away from the
    viewer), ``into_standard`` / ``into_amplified`` (beam aimed at the viewer's eye);
    "standard" runs the frame without the amplifier (effective = base).
    """
    t = scenario.config.helicopter.front_time if t is None else float(t)
    pose = scenario.look_at_lamp(t)
    images, intensity = {}, {}
    for aim_name, target in (("away", scenario.away_target(t)), ("into", scenario.eye)):
        for amp_name, amplified in (("standard", False), ("amplified", True)):
            scenario.still(t, pose=pose, amplified=amplified, target=target)
            key = f"{aim_name}_{amp_name}"
            images[key] = _display(render_image(renderer, scenario.scene, scenario.views()))
            intensity[key] = scenario.lamp.effective
    return Figure3(images, intensity)


def _row(state: FrameState, scenario: HelicopterScenario, metrics: dict[str, float]
         ) -> dict[str, float]:
    v = state.head
    light = scenario.lamp.light
    p, d = np.asarray(light.position), np.asarray(light.direction)
    g = np.asarray(v.gaze_direction)
    beam = light.beam
    q = np.asarray(v.orientation)
    ypr = ypr_deg_from_quat(q)
    return {
        "frame": state.index, "t": state.t, "lamp_base": scenario.lamp.base,
        "lamp_effective": scenario.lamp.effective,
        "D_beam": 0.0 if beam is None else float(beam_line_term(
            p[None], d[None], v.position, beam.d_min, beam.d_max)[0]),
        "A": float(orientation_term(d[None], g)[0]),
        "head_x": v.position[0], "head_y": v.position[1], "head_z": v.position[2],
        "head_qx": q[0], "head_qy": q[1], "head_qz": q[2], "head_qw": q[3],
        "head_yaw": ypr[0], "head_pitch": ypr[1], "head_roll": ypr[2],
        "gaze_x": g[0], "gaze_y": g[1], "gaze_z": g[2],
        "lamp_x": p[0], "lamp_y": p[1], "lamp_z": p[2],
        "lamp_dx": d[0], "lamp_dy": d[1], "lamp_dz": d[2],
        **metrics,
    }


def write_metrics(rows: list[dict[str, float]], path: Path,
                  columns: Sequence[str] = CSV_COLUMNS) -> None:
    """The metric rows as CSV: ``columns`` in order, counters as integers, the rest as
    exact floats."""
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(columns)
        for r in rows:
            w.writerow([r[k] if k in ("frame", "governor_limiting") else repr(float(r[k]))
                        for k in columns])


def flash_report(scenario: HelicopterScenario) -> tuple[FlashAnalyser, FlashReport]:
    """An analyser (HMD convention, the scenario's headset, one eye's image) and the
    report it fills, for the frames of a video."""
    cfg = scenario.config
    p = scenario.profile
    geometry = hmd_fields(*cfg.resolution, tan_extents_of(p.fov), name=p.name)
    return FlashAnalyser(geometry), FlashReport(float(cfg.video.fps), geometry)


def render_video(scenario: Any, renderer: Renderer, path: Path, *,
                 stereo: bool, pose_source=None, progress: bool = True,
                 governor: bool = True, report: FlashReport | None = None,
                 analyser: FlashAnalyser | None = None,
                 row: Callable[[FrameState, dict[str, float]], dict[str, float]] | None = None,
                 ) -> list[dict[str, float]]:
    """Render the pass into an H.264 file at ``path``; returns the per-frame metric rows.

    ``scenario``: the helicopter's, or any with its ``config``, ``scene``, ``profile``,
    ``views`` and ``frame_loop`` (a user's glTF scene); ``pose_source`` drives the head
    instead of ``scenario.head_motion()``. ``governor``: run the amplifier through the
    flash governor when the scenario has it on (``safety.governor``);
    ``analyser``/``report`` (see :func:`flash_report`): analyse each frame's first eye for
    flashes into ``report``. ``row(state, metrics)``: a frame's metric row (default: the
    helicopter's :data:`CSV_COLUMNS`); ``governor_limiting`` is added to it."""
    from tqdm import tqdm

    cfg = scenario.config
    fps, n = cfg.video.fps, cfg.frame_count
    source = scenario.head_motion() if pose_source is None else pose_source
    loop = scenario.frame_loop(amplified=True, pose_source=source)
    loop.amplifier = governed(loop.amplifier, cfg.flash_limit if governor else None,
                              view=scenario.profile)
    watch = loop.amplifier if isinstance(loop.amplifier, GovernedAmplifier) else None
    if row is None:
        def make_row(state: FrameState, metrics: dict[str, float]) -> dict[str, float]:
            return _row(state, scenario, metrics)
    else:
        make_row = row
    w, h = cfg.resolution
    eyes = 2 if stereo else 1
    fixed = [foveal_mask(h, w, v, cfg.viewer.fovea) for v in scenario.views(stereo=stereo)]
    rows: list[dict[str, float]] = []
    with (VideoTarget(renderer.ctx, path, eyes * w, h, fps=fps) as video,
          tqdm(total=n, desc=f"rendering {path.name}", unit="frame",
               disable=not progress) as bar):
        for k in range(n):
            state = loop.step(k / fps, 1.0 / fps)
            views = side_by_side(scenario.views(state.head, stereo=stereo), w, h)
            renderer.render(scenario.scene, views, video)
            frame = video.write()
            images = [frame[:, e * w:(e + 1) * w] for e in range(eyes)]
            if watch is not None:
                watch.observe(images[0])
            if analyser is not None and report is not None:
                report.frames.append(analyser.push(images[0], state.t))
            # With a tracked gaze the fovea moves on the screen: its mask follows it.
            masks = fixed if state.head.gaze is None else [
                foveal_mask(h, w, v, cfg.viewer.fovea, gaze=state.head.gaze) for v in views]
            m = [image_metrics(img, mask) for img, mask in zip(images, masks, strict=True)]
            metrics = {key: float(np.mean([x[key] for x in m])) for key in m[0]}
            rows.append({**make_row(state, metrics), "governor_limiting":
                         int(watch is not None and watch.governor.limiting)})
            bar.update(1)
    if analyser is not None and report is not None:
        report.general_flashes = int(analyser.total_transitions.max(initial=0)) // 2
        report.red_flashes = int(analyser.total_red_transitions.max(initial=0)) // 2
    return rows


def write_flash_report(reports: dict[str, FlashReport], stage: Path) -> list[str]:
    """``flashes.json``, ``flashes.txt`` and ``flashes.png`` for the labelled reports
    (keys ``governed``, ``ungoverned``); returns the file names."""
    import json

    lines = []
    for label, rep in reports.items():
        lines += [f"[{label}]", *failing_lines(rep), summary_line(rep, label), ""]
    (stage / FLASH_TEXT).write_text("\n".join(lines), encoding="utf-8")
    data = {label: rep.to_dict() for label, rep in reports.items()}
    (stage / FLASH_JSON).write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")
    names = {"governed": "with the governor", "ungoverned": "without the governor"}
    plot_flashes({names.get(k, k): v for k, v in reports.items()}, stage / FLASH_PLOT,
                 title="Flash test: flashes per second in any 10° field of the view")
    return [FLASH_JSON, FLASH_TEXT, FLASH_PLOT]


def run_demo(config: ScenarioConfig, out_dir: Path, *, progress: bool = True,
             stereo: bool | None = None, pose_source=None) -> list[Path]:
    """Write Figure 3, the video, the metrics CSV and plot into ``out_dir``.

    Parameters
    ----------
    config
        the scenario (see :func:`~lightamp.scenarios.load_config`).
    out_dir
        created if missing; an unwritable folder raises :class:`ScenarioError`
        before anything is rendered.
    progress
        show a tqdm progress bar while rendering the video.
    stereo
        side-by-side stereo video; ``None`` takes ``config.display.stereo``.
    pose_source
        any ``sample(t) -> Pose | None`` object to drive the head instead of
        the scripted motion (e.g. a recorded trace).

    Returns
    -------
    list of Path
        the files written: figure3.png, helicopter.mp4, metrics.csv, metrics.png; with
        ``safety.report`` also helicopter-ungoverned.mp4, flashes.json, flashes.txt and
        flashes.png.
    """
    out_dir = Path(out_dir)
    stereo = config.display.stereo if stereo is None else bool(stereo)
    names = [FIGURE, VIDEO, CSV_FILE, PLOT]           # grows with what this run writes
    with output_set(out_dir, names, owned=OPTIONAL_FILES) as stage:
        scenario = build_scenario(config)
        with make_renderer(config) as renderer:
            fig = render_figure3(scenario, renderer)
            image, _ = fig.compose()
            with writing(out_dir / FIGURE):
                save_image(image, stage / FIGURE)
            reports: dict[str, FlashReport] = {}
            runs = [("governed" if config.flash_limit else "ungoverned", VIDEO, True)]
            if config.safety.report and config.flash_limit:
                runs.append(("ungoverned", UNGOVERNED_VIDEO, False))
            for label, name, gov in runs:
                analyser, report = flash_report(scenario) if config.safety.report else (None,
                                                                                       None)
                with writing(out_dir / name):
                    if gov:
                        rows = render_video(scenario, renderer, stage / name, stereo=stereo,
                                            pose_source=pose_source, progress=progress,
                                            analyser=analyser, report=report)
                    else:
                        scenario = build_scenario(config)      # a fresh scene, same script
                        render_video(scenario, renderer, stage / name, stereo=stereo,
                                     pose_source=pose_source, progress=progress,
                                     governor=False, analyser=analyser, report=report)
                        names.append(name)
                if report is not None:
                    reports[label] = report
        with writing(out_dir / CSV_FILE):
            write_metrics(rows, stage / CSV_FILE)
        with writing(out_dir / PLOT):
            plot_metrics(rows, stage / PLOT, fovea_deg=config.viewer.fovea)
        if reports:
            with writing(out_dir / FLASH_JSON):
                names += write_flash_report(reports, stage)
    return [out_dir / name for name in names]


def read_metrics(path: Path) -> list[dict[str, float]]:
    """Read a ``metrics.csv`` back as rows of floats (``frame`` as int)."""
    with Path(path).open(newline="", encoding="utf-8") as f:
        return [{k: int(v) if k == "frame" else float(v) for k, v in r.items()}
                for r in csv.DictReader(f)]


__all__ = ["CSV_COLUMNS", "Figure3", "make_renderer", "read_metrics", "render_figure3",
           "render_video", "run_demo"]
