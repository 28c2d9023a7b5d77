"""The demo: Figure 3, the helicopter video and per-frame metrics, written headless.

:func:`run_demo` writes into ``out_dir``:

- ``figure3.png``: the paper's Figure 3 from the viewer's place, three labelled panels
  (beam pointing away, standard lighting; beam into the camera, standard lighting; the
  same with amplification);
- ``helicopter.mp4``: the pass with the scripted head motion (H.264, mono or side-by-side
  stereo), ``round(duration · fps)`` frames;
- ``metrics.csv``: one row per video frame (see :data:`CSV_COLUMNS`);
- ``metrics.png``: the metrics over time.

Files are rendered into a hidden staging folder inside ``out_dir`` and moved into place
only when all of them are complete, so a failed run leaves no half-written output.
"""

from __future__ import annotations

import csv
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from lightamp.core.terms import beam_line_term, orientation_term
from lightamp.core.transforms import ypr_deg_from_quat
from lightamp.render import Renderer, to_uint8
from lightamp.scene.frame import FrameState
from lightamp.tools.figure import compose_panels, save_image
from lightamp.tools.metrics import foveal_mask, image_metrics
from lightamp.tools.plots import plot_metrics

from .config import ScenarioConfig, ScenarioError
from .scenario import HelicopterScenario, build_scenario

#: Half-width (m) of the glow sprite the renderer draws at the searchlight: large enough
#: that its amplified core reads as glare at the helicopter's distance (~25 m).
GLOW_SIZE_M = 4.0

FIGURE = "figure3.png"
VIDEO = "helicopter.mp4"
CSV_FILE = "metrics.csv"
PLOT = "metrics.png"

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
    "lum_fovea", "lum_periphery", "saturated",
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
            images[key] = _display(renderer.render(scenario.scene, scenario.views()[0]))
            intensity[key] = scenario.lamp.effective
    return Figure3(images, intensity)


@contextmanager
def _staging(out_dir: Path) -> Iterator[Path]:
    """A hidden folder inside ``out_dir`` for the files being written (removed after)."""
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        stage = Path(tempfile.mkdtemp(prefix=".lightamp-demo-", dir=out_dir))
    except OSError as exc:
        raise ScenarioError(f"output folder {out_dir} is not writable: "
                            f"{exc.strerror or exc}", key="out_dir") from None
    try:
        yield stage
    finally:
        shutil.rmtree(stage, ignore_errors=True)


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
        "D_beam": float(beam_line_term(p[None], d[None], v.position, beam.d_min,
                                       beam.d_max)[0]),
        "A": float(orientation_term(d[None], g)[0]),
        "head_x": v.position[0], "head_y": v.position[1], "head_z": v.position[2],
        "head_qx": q[0], "head_qy": q[1], "head_qz": q[2], "head_qw": q[3],
        "head_yaw": ypr[0], "head_pitch": ypr[1], "head_roll": ypr[2],
        "gaze_x": g[0], "gaze_y": g[1], "gaze_z": g[2],
        "lamp_x": p[0], "lamp_y": p[1], "lamp_z": p[2],
        "lamp_dx": d[0], "lamp_dy": d[1], "lamp_dz": d[2],
        **metrics,
    }


def _write_csv(rows: list[dict[str, float]], path: Path) -> None:
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for r in rows:
            w.writerow([r["frame"] if k == "frame" else repr(float(r[k])) for k in CSV_COLUMNS])


def _even(img: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Pad to even width and height (H.264 in yuv420p needs them)."""
    h, w = img.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return img
    return np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


def render_video(scenario: HelicopterScenario, renderer: Renderer, path: Path, *,
                 stereo: bool, pose_source=None, progress: bool = True
                 ) -> list[dict[str, float]]:
    """Render the pass into an H.264 file at ``path``; returns the per-frame metric rows."""
    import imageio.v2 as imageio
    from tqdm import tqdm

    cfg = scenario.config
    fps, n = cfg.video.fps, cfg.frame_count
    source = scenario.head_motion() if pose_source is None else pose_source
    loop = scenario.frame_loop(amplified=True, pose_source=source)
    w, h = cfg.resolution
    fixed = [foveal_mask(h, w, v, cfg.viewer.fovea) for v in scenario.views(stereo=stereo)]
    rows: list[dict[str, float]] = []
    writer = imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                                quality=8, pixelformat="yuv420p", macro_block_size=1,
                                ffmpeg_log_level="error")
    try:
        with tqdm(total=n, desc="rendering helicopter.mp4", unit="frame",
                  disable=not progress) as bar:
            for k in range(n):
                state = loop.step(k / fps, 1.0 / fps)
                pack = renderer.pack(scenario.scene)
                eyes = scenario.views(state.head, stereo=stereo)
                views = [_display(renderer.render(scenario.scene, v, lights=pack)) for v in eyes]
                # With a tracked gaze the fovea moves on the screen: its mask follows it.
                masks = fixed if state.head.gaze is None else [
                    foveal_mask(h, w, v, cfg.viewer.fovea, gaze=state.head.gaze) for v in eyes]
                m = [image_metrics(img, mask) for img, mask in zip(views, masks, strict=True)]
                metrics = {key: float(np.mean([x[key] for x in m])) for key in m[0]}
                rows.append(_row(state, scenario, metrics))
                writer.append_data(_even(np.concatenate(views, axis=1)))
                bar.update(1)
    finally:
        writer.close()
    return rows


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
        the files written: figure3.png, helicopter.mp4, metrics.csv, metrics.png.
    """
    out_dir = Path(out_dir)
    stereo = config.display.stereo if stereo is None else bool(stereo)
    with _staging(out_dir) as stage:
        scenario = build_scenario(config)
        with make_renderer(config) as renderer:
            fig = render_figure3(scenario, renderer)
            image, _ = fig.compose()
            save_image(image, stage / FIGURE)
            rows = render_video(scenario, renderer, stage / VIDEO, stereo=stereo,
                                pose_source=pose_source, progress=progress)
        _write_csv(rows, stage / CSV_FILE)
        plot_metrics(rows, stage / PLOT, fovea_deg=config.viewer.fovea)
        written = []
        for name in (FIGURE, VIDEO, CSV_FILE, PLOT):
            os.replace(stage / name, out_dir / name)
            written.append(out_dir / name)
    return written


def read_metrics(path: Path) -> list[dict[str, float]]:
    """Read a ``metrics.csv`` back as rows of floats (``frame`` as int)."""
    with Path(path).open(newline="", encoding="utf-8") as f:
        return [{k: int(v) if k == "frame" else float(v) for k, v in r.items()}
                for r in csv.DictReader(f)]


__all__ = ["CSV_COLUMNS", "Figure3", "make_renderer", "read_metrics", "render_figure3",
           "render_video", "run_demo"]
