"""`lightamp view my_scene.glb`: a user's glTF scene in the viewer, its lights amplified."""

import math

import numpy as np
import pygltflib
import pytest
import trimesh

from lightamp.scenarios.user_scene import build_user_scenario


def write_scene(path):
    """A floor (trimesh's exporter) and two lights (pygltflib): a spot hanging 3 m above
    it, pointing down, the brightest; a dim point light at the side."""
    floor = trimesh.creation.box((8.0, 0.1, 8.0))
    trimesh.Scene(floor).export(str(path))
    doc = pygltflib.GLTF2().load(str(path))
    doc.extensionsUsed = [*(doc.extensionsUsed or []), "KHR_lights_punctual"]
    doc.extensions = {"KHR_lights_punctual": {"lights": [
        {"type": "spot", "name": "lamp", "intensity": 6.0,
         "spot": {"outerConeAngle": 0.6, "innerConeAngle": 0.3}, "extras": {"gain_d": 2.0}},
        {"type": "point", "name": "side", "intensity": 0.5},
    ]}}
    s = math.sqrt(0.5)
    first = len(doc.nodes)
    doc.nodes += [
        pygltflib.Node(name="lamp", translation=[0, 3, 0], rotation=[-s, 0, 0, s],
                       extensions={"KHR_lights_punctual": {"light": 0}}),
        pygltflib.Node(name="side", translation=[3, 1, 0],
                       extensions={"KHR_lights_punctual": {"light": 1}}),
    ]
    doc.scenes[doc.scene or 0].nodes += [first, first + 1]
    doc.save(str(path))
    return path


def test_session_views_a_gltf_scene_with_its_lights_amplified(gl, small_config, tmp_path):
    from lightamp.render import create_headless_context
    from lightamp.scenarios.viewer_app import ViewerSession

    scenario = build_user_scenario(small_config, write_scene(tmp_path / "room.glb"))
    assert scenario.lamp.name == "lamp"
    ctx = create_headless_context()
    session = ViewerSession(small_config, ctx, scenario=scenario)
    try:
        session.frame(1 / 30)
        amplified = session.image()
        assert amplified.max() > 0
        lamp = scenario.lamp
        gaze = np.array([0.0, 3.0, 0.0]) - scenario.eye
        a = max(0.0, float(np.array([0.0, 1.0, 0.0]) @ gaze / np.linalg.norm(gaze)))
        assert a > 0                                   # it shines down; we look up at it
        assert lamp.effective == pytest.approx(6.0 * (1 + 2.0 * 1.0 + a), rel=1e-6)  # D = 1
        session.toggle("amplified")
        session.frame(1 / 30)
        plain = session.image()
        assert lamp.effective == 6.0
        assert amplified.astype(float).mean() > plain.astype(float).mean()
    finally:
        session.close()
        ctx.release()


def test_a_scene_without_lights_is_a_clear_error(small_config, tmp_path):
    path = tmp_path / "dark.glb"
    trimesh.Scene(trimesh.creation.box()).export(str(path))
    with pytest.raises(ValueError, match="no KHR_lights_punctual lights"):
        build_user_scenario(small_config, path)


def test_cli_view_names_a_bad_scene_file(tmp_path):
    from click.testing import CliRunner

    from lightamp.cli import main

    bad = tmp_path / "broken.glb"
    bad.write_bytes(b"nope")
    result = CliRunner().invoke(main, ["view", str(bad)])
    assert result.exit_code != 0
    assert "broken.glb" in result.output and "Traceback" not in result.output


def test_render_scene_renders_a_gltf_scene_headless(gl, tmp_path):
    """``lightamp render-scene out.png --scene room.glb``: the file's lamp amplified when
    looked at, at its base when looked away from."""
    import re

    from click.testing import CliRunner
    from PIL import Image

    from lightamp.cli import main

    scene = write_scene(tmp_path / "room.glb")
    effective = {}
    for gaze in ("lamp", "away"):
        out = tmp_path / f"{gaze}.png"
        result = CliRunner().invoke(main, ["render-scene", str(out), "--scene", str(scene),
                                           "--size", "64x48", "--samples", "0",
                                           "--gaze", gaze])
        assert result.exit_code == 0, result.output
        assert Image.open(out).size == (64, 48)
        effective[gaze] = float(re.search(r"lamp=([0-9.]+)", result.output).group(1))
    assert effective["lamp"] > 3 * 6.0 and effective["away"] == 6.0
    bad = CliRunner().invoke(main, ["render-scene", str(tmp_path / "x.png"), "--scene",
                                    str(tmp_path / "missing.glb")])
    assert bad.exit_code != 0 and "missing.glb" in bad.output and "Traceback" not in bad.output


def test_demo_on_a_users_scene_writes_its_outputs_for_its_lights(gl, tmp_path):
    """``lightamp demo --scene room.glb``: the figure, the video, and per-frame metrics for
    the file's own lights, the head turning across its lamp (on it at the start and half
    way, 40° aside at a quarter)."""
    import csv

    from click.testing import CliRunner
    from PIL import Image

    from lightamp.cli import main

    scene = write_scene(tmp_path / "room.glb")
    out = tmp_path / "out"
    result = CliRunner().invoke(main, [
        "demo", "--scene", str(scene), "--out", str(out), "--no-progress",
        "--set", "display.width=96", "--set", "display.height=72",
        "--set", "video.duration=1.0", "--set", "video.fps=8"])
    assert result.exit_code == 0, result.output
    for name in ("room-figure.png", "room.mp4", "room-metrics.csv", "room-metrics.png"):
        assert (out / name).stat().st_size > 0, name
    assert Image.open(out / "room-figure.png").size[0] > 3 * 96      # three panels
    with (out / "room-metrics.csv").open(newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8
    assert {"lamp:base", "lamp:effective", "side:base", "side:effective"} <= set(rows[0])
    lamp, eye = np.array([0.0, 3.0, 0.0]), None
    for row in rows:
        assert float(row["lamp:base"]) == 6.0 and float(row["side:base"]) == 0.5
        assert float(row["lamp_effective"]) == float(row["lamp:effective"])
        eye = np.array([float(row[k]) for k in ("head_x", "head_y", "head_z")])
    to_lamp = (lamp - eye) / np.linalg.norm(lamp - eye)

    def gaze(row):
        return np.array([float(row[k]) for k in ("gaze_x", "gaze_y", "gaze_z")])

    for k in (0, 4):                                   # on the lamp: D = 1, A by hand
        assert gaze(rows[k]) @ to_lamp == pytest.approx(1.0, abs=1e-6)
        a = max(0.0, float(np.array([0.0, 1.0, 0.0]) @ gaze(rows[k])))
        if rows[k]["governor_limiting"] == "0":
            assert float(rows[k]["lamp:effective"]) == pytest.approx(6.0 * (1 + 2.0 + a),
                                                                     rel=1e-6)
    assert math.degrees(math.acos(gaze(rows[2]) @ to_lamp)) == pytest.approx(40.0, abs=0.5)
    assert float(rows[2]["lamp:effective"]) < float(rows[0]["lamp:effective"])


def test_demo_scene_errors_are_one_line(tmp_path):
    from click.testing import CliRunner

    from lightamp.cli import main

    missing = CliRunner().invoke(main, ["demo", "--scene", str(tmp_path / "none.glb"),
                                        "--out", str(tmp_path / "o")])
    assert missing.exit_code == 1 and "none.glb" in missing.output
    assert "Traceback" not in missing.output
    both = CliRunner().invoke(main, ["demo", "--scene", "x.glb", "--scenario", "flash-test"])
    assert both.exit_code == 2 and "--scenario or --scene" in both.output
