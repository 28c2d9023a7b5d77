"""The demo on a user's glTF scene: ``lightamp demo --scene my_scene.glb``.

The scene and its ``KHR_lights_punctual`` lights come from :func:`~lightamp.scene.gltf.
load_gltf`; the head stands where :func:`~lightamp.scene.gltf.viewpoint` puts it (outside
the scene, looking at its brightest light, the *lamp*). :func:`run_user_demo` writes, for
``my_scene.glb``, into ``out_dir``:

- ``my_scene-figure.png``: three panels as the paper's Figure 3: looking away from the
  lamp (standard lighting), at it with standard lighting, at it amplified;
- ``my_scene.mp4``: the head path (:class:`SweepAcross`: the gaze on the lamp at the start,
  half way and the end, ``head_motion.amplitude`` degrees to either side between), the
  amplifier through the flash governor as in the helicopter demo;
- ``my_scene-metrics.csv``: one row per frame: the head pose and gaze, the lamp's base and
  effective intensity, the foveal/peripheral luminance and saturation (as the helicopter's
  ``metrics.csv``), and every light's base and effective intensity (columns
  ``<light>:base``, ``<light>:effective``, in the file's units × ``scale``);
- ``my_scene-metrics.png``: the lamp and the luminance over time.

The set is published at once as the helicopter demo's (:mod:`.outputs`); files of other
runs in ``out_dir`` are kept.
"""

from __future__ import annotations

import math
from os import PathLike
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from lightamp.core.pose import Pose
from lightamp.core.transforms import quat_from_ypr_deg, quat_multiply
from lightamp.outputs import render_image
from lightamp.scene.frame import FrameLoop, FrameState
from lightamp.tools.figure import compose_panels, save_image
from lightamp.tools.plots import plot_metrics

from .config import ScenarioConfig
from .demo import _display, make_renderer, render_video, write_metrics
from .motion import look_quat
from .outputs import output_set, writing
from .user_scene import UserScenario, build_user_scenario

Array = NDArray[np.float64]

#: The per-frame columns before the per-light ones (as the helicopter's ``metrics.csv``).
HEAD_COLUMNS = (
    "frame", "t", "lamp_base", "lamp_effective",
    "head_x", "head_y", "head_z", "head_qx", "head_qy", "head_qz", "head_qw",
    "gaze_x", "gaze_y", "gaze_z", "lum_fovea", "lum_periphery", "saturated",
    "governor_limiting",
)


class SweepAcross:
    """A pose source: the head at ``eye`` turning across the lamp, yaw
    ``amplitude · sin(2π t / period)`` degrees about the direction to it (level, no
    roll), so the lamp is at the gaze at ``t = 0``, ``period/2`` and ``period``."""

    def __init__(self, eye: ArrayLike, lamp: ArrayLike, amplitude: float, period: float
                 ) -> None:
        self.eye = np.asarray(eye, np.float64).copy()
        self.at_lamp = look_quat(self.eye, lamp)
        self.amplitude, self.period = float(amplitude), float(period)

    def sample(self, t: float) -> Pose:
        yaw = self.amplitude * math.sin(2 * math.pi * float(t) / self.period)
        return Pose.make(float(t), self.eye,
                         quat_multiply(self.at_lamp, quat_from_ypr_deg(yaw, 0.0, 0.0)))


def light_columns(scenario: UserScenario) -> list[str]:
    """``<light>:base`` and ``<light>:effective`` per light (a repeated name gets ``#k``)."""
    names, seen = [], {}
    for node in scenario.scene.light_nodes():
        name = node.name or "light"
        k = seen.get(name, 0)
        seen[name] = k + 1
        names.append(name if k == 0 else f"{name}#{k}")
    return [f"{n}:{what}" for n in names for what in ("base", "effective")]


def _figure(scenario: UserScenario, renderer, amplitude: float) -> NDArray[np.uint8]:  # noqa: ANN001
    """The three panels (away / at the lamp, standard / amplified), composed."""
    eye, lamp = scenario.eye, scenario.lamp_position(0.0)
    away = SweepAcross(eye, lamp, max(amplitude, 30.0), 4.0).sample(1.0)   # the far side
    at = SweepAcross(eye, lamp, 0.0, 1.0).sample(0.0)
    panels, labels = [], []
    for label, pose, amplified in (("Looking away\nstandard lighting", away, False),
                                   ("At the lamp\nstandard lighting", at, False),
                                   ("At the lamp\nlight amplification", at, True)):
        loop = FrameLoop(scenario.scene, scenario.head_node,
                         scenario.amplifier if amplified else None)
        scenario.head_node.track(pose)
        loop.step(0.0, 0.0)
        panels.append(_display(render_image(renderer, scenario.scene, scenario.views())))
        labels.append(f"{label} (I = {scenario.lamp.effective:.3g})")
    image, _ = compose_panels(panels, labels, title=f"{scenario.lamp.name or 'lamp'}: "
                              f"intensity = c0 + c1·D + c2·A")
    return image


def _video(scenario: UserScenario, renderer, path: Path, *, stereo: bool,  # noqa: ANN001
           pose_source=None, progress: bool = True) -> list[dict[str, float]]:  # noqa: ANN001
    """Render the head path into ``path`` (the helicopter demo's video loop); returns the
    metric rows."""
    cfg = scenario.config
    source = pose_source if pose_source is not None else SweepAcross(
        scenario.eye, scenario.lamp_position(0.0), cfg.head_motion.amplitude,
        cfg.video.duration)
    lights = scenario.scene.light_nodes()
    columns = light_columns(scenario)

    def row(state: FrameState, metrics: dict[str, float]) -> dict[str, float]:
        p, q, g = state.head.position, state.head.orientation, state.head.gaze_direction
        return {"frame": state.index, "t": state.t, "lamp_base": scenario.lamp.base,
                "lamp_effective": scenario.lamp.effective,
                "head_x": p[0], "head_y": p[1], "head_z": p[2], "head_qx": q[0],
                "head_qy": q[1], "head_qz": q[2], "head_qw": q[3],
                "gaze_x": g[0], "gaze_y": g[1], "gaze_z": g[2], **metrics,
                **{key: value for i, node in enumerate(lights)
                   for key, value in ((columns[2 * i], node.base),
                                      (columns[2 * i + 1], node.effective))}}

    return render_video(scenario, renderer, path, stereo=stereo, pose_source=source,
                        progress=progress, row=row)


def run_user_demo(config: ScenarioConfig, scene_path: str | PathLike[str], out_dir: Path, *,
                  scale: float = 1.0, progress: bool = True, stereo: bool | None = None,
                  pose_source=None) -> list[Path]:  # noqa: ANN001 - any pose source
    """Write the figure, video, metrics CSV and plot of ``scene_path`` (see the module
    docstring) into ``out_dir``; ``scale`` multiplies the file's light intensities;
    ``pose_source`` (e.g. a recorded trace) drives the head instead of the sweep.
    Returns the files written."""
    out_dir = Path(out_dir)
    stem = Path(scene_path).stem or "scene"
    stereo = config.display.stereo if stereo is None else bool(stereo)
    scenario = build_user_scenario(config, scene_path, scale=scale)
    figure, video = f"{stem}-figure.png", f"{stem}.mp4"
    table, plot = f"{stem}-metrics.csv", f"{stem}-metrics.png"
    names = [figure, video, table, plot]
    with output_set(out_dir, names) as stage:
        with make_renderer(config) as renderer:
            image = _figure(scenario, renderer, config.head_motion.amplitude)
            with writing(out_dir / figure):
                save_image(image, stage / figure)
            with writing(out_dir / video):
                rows = _video(scenario, renderer, stage / video, stereo=stereo,
                              pose_source=pose_source, progress=progress)
        with writing(out_dir / table):
            write_metrics(rows, stage / table, [*HEAD_COLUMNS, *light_columns(scenario)])
        with writing(out_dir / plot):
            plot_metrics(rows, stage / plot, fovea_deg=config.viewer.fovea,
                         title=f"{Path(scene_path).name}: amplification over time")
    return [out_dir / name for name in names]


__all__ = ["HEAD_COLUMNS", "SweepAcross", "light_columns", "run_user_demo"]
