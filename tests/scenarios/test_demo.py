"""The reduced demo: real files, real GL renders, measured on the written images."""

import imageio.v2 as imageio
import numpy as np
import pytest
from PIL import Image

from lightamp.core.terms import beam_line_term, orientation_term
from lightamp.core.transforms import quat_to_matrix
from lightamp.scenarios.demo import (
    CSV_COLUMNS,
    Figure3,
    make_renderer,
    read_metrics,
    render_figure3,
    run_demo,
)
from lightamp.scenarios.outputs import OutputError, container_of
from lightamp.scenarios.scenario import build_scenario
from lightamp.tools.figure import label_height_for, panel_boxes
from lightamp.tools.metrics import foveal_mask, region_luminance, saturated_share


def test_writes_the_four_files(demo_run):
    out, paths = demo_run
    assert [p.name for p in paths] == ["figure3.png", "helicopter.mp4", "metrics.csv",
                                       "metrics.png"]
    assert all(p.parent == out and p.stat().st_size > 0 for p in paths)
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in paths)
    with Image.open(out / "metrics.png") as im:
        im.verify()


def test_video_decodes_with_fps_times_duration_frames(demo_run, small_config):
    out, _ = demo_run
    reader = imageio.get_reader(out / "helicopter.mp4")
    try:
        frames = [f for f in reader]
        assert reader.get_meta_data()["fps"] == pytest.approx(10.0)
    finally:
        reader.close()
    assert len(frames) == small_config.frame_count == 10
    assert frames[0].shape == (120, 160, 3)
    # Frames differ: the helicopter flies and the head moves.
    assert np.abs(frames[0].astype(int) - frames[-1].astype(int)).mean() > 1.0


def _figure_panels(out, w=160, h=120):
    with Image.open(out / "figure3.png") as im:
        fig = np.asarray(im.convert("RGB"))
    boxes = panel_boxes(3, w, h, label_height=label_height_for(w))
    return [fig[top:bottom, left:right] for left, top, right, bottom in boxes]


def test_figure_amplified_panel_is_blinding(demo_run, small_config):
    out, _ = demo_run
    away, standard, amplified = _figure_panels(out)
    mask = foveal_mask(120, 160, small_config.viewer.hmd, small_config.viewer.fovea)
    fov_std, _ = region_luminance(standard, mask)
    fov_amp, _ = region_luminance(amplified, mask)
    assert fov_amp > 1.5 * fov_std and fov_amp - fov_std > 0.1
    assert saturated_share(amplified) > saturated_share(standard) + 0.01
    # The standard panels differ only by the beam's aim, not in brightness class.
    assert abs(region_luminance(away, mask)[0] - fov_std) < 0.15


def test_figure_panels_follow_the_lamp_rule(gl, small_config):
    scenario = build_scenario(small_config)
    with make_renderer(small_config) as r:
        fig = render_figure3(scenario, r)
    assert isinstance(fig, Figure3)
    i = fig.intensity
    assert i["away_standard"] == i["into_standard"] == i["away_amplified"] == 5.0
    assert i["into_amplified"] == pytest.approx(16.0)        # 5 + 5·1 + 6·1
    # Beam pointing away: amplification changes (almost) nothing in the image.
    a = fig.images["away_standard"].astype(float)
    b = fig.images["away_amplified"].astype(float)
    assert np.abs(a - b).mean() < 0.5
    mask = foveal_mask(120, 160, small_config.viewer.hmd)
    assert abs(region_luminance(a.astype(np.uint8), mask)[0]
               - region_luminance(b.astype(np.uint8), mask)[0]) < 0.01


def test_csv_intensity_is_the_helicopter_formula(demo_run, small_config):
    out, _ = demo_run
    rows = read_metrics(out / "metrics.csv")
    assert len(rows) == small_config.frame_count
    assert list(rows[0]) == list(CSV_COLUMNS)
    lamp = small_config.lamp
    hit = False
    for r in rows:
        head = np.array([r["head_x"], r["head_y"], r["head_z"]])
        q = np.array([r["head_qx"], r["head_qy"], r["head_qz"], r["head_qw"]])
        gaze = -quat_to_matrix(q)[:, 2]                        # head forward, no tracker
        p = np.array([[r["lamp_x"], r["lamp_y"], r["lamp_z"]]])
        d = np.array([[r["lamp_dx"], r["lamp_dy"], r["lamp_dz"]]])
        D = beam_line_term(p, d, head, lamp.d_min, lamp.d_max)[0]
        A = orientation_term(d, gaze)[0]
        expected = lamp.c0 + lamp.c1 * D + lamp.c2 * A
        assert r["lamp_effective"] == pytest.approx(expected, abs=1e-6)
        assert r["lamp_base"] == lamp.c0
        hit |= D > 0.9 and A > 0.9
        for k in ("lum_fovea", "lum_periphery", "saturated"):
            assert 0.0 <= r[k] <= 1.0
    assert hit, "the scripted head never caught the beam"
    # Caught by the beam, the centre of the view is far brighter than when looking away.
    lit = max(rows, key=lambda r: r["lamp_effective"])
    dark = min(rows, key=lambda r: r["lamp_effective"])
    assert lit["lum_fovea"] > dark["lum_fovea"]


def test_stereo_video_is_side_by_side(gl, small_config, tmp_path):
    cfg = small_config.model_copy(update={"video": small_config.video.model_copy(
        update={"duration": 0.3})})
    paths = run_demo(cfg, tmp_path / "st", progress=False, stereo=True)
    reader = imageio.get_reader(paths[1])
    try:
        frames = [f for f in reader]
    finally:
        reader.close()
    assert len(frames) == 3 and frames[0].shape == (120, 320, 3)


def test_unwritable_output_folder_is_reported_first(small_config, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    with pytest.raises(OutputError, match="output folder .*a_file/out.* not writable"):
        run_demo(small_config, blocker / "out", progress=False)


class _FailingSource:
    """A pose source that breaks mid-run (a tracker that dies)."""

    def sample(self, t):
        if t > 0.25:
            raise RuntimeError("tracker lost")
        return None


def test_a_failed_run_leaves_nothing_half_written(gl, small_config, tmp_path):
    out = tmp_path / "out"
    with pytest.raises(RuntimeError, match="tracker lost"):
        run_demo(small_config, out, progress=False, pose_source=_FailingSource())
    assert not out.exists()
    assert [p.name for p in container_of(out).iterdir()] == []
