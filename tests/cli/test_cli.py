"""The `lightamp` command, end to end through click (real files, real rendering)."""

import csv

import imageio.v2 as imageio
import numpy as np
import pytest
from click.testing import CliRunner

from lightamp.cli import main
from lightamp.scenarios import load_config
from lightamp.scenarios.city import Layout
from lightamp.tracking import read_trace

TINY = ["--set", "display.width=64", "--set", "display.height=48",
        "--set", "video.duration=0.5", "--set", "video.fps=8", "--no-progress"]


def run(*args: str):
    return CliRunner().invoke(main, list(args), catch_exceptions=False)


def test_profiles_lists_paper_hmds():
    result = run("profiles")
    assert result.exit_code == 0
    assert "v8" in result.output and "49.6°" in result.output and "5dt800" in result.output


def test_unknown_scenario_key_is_one_clear_error(tmp_path):
    result = run("demo", "--out", str(tmp_path / "o"), "--set", "lamp.c9=1")
    assert result.exit_code == 1
    assert "Error:" in result.output and "lamp.c9" in result.output
    assert not (tmp_path / "o").exists() or not any((tmp_path / "o").iterdir())


def test_bad_set_syntax():
    result = run("demo", "--set", "novalue")
    assert result.exit_code == 2 and "KEY=VALUE" in result.output


def test_missing_trace_file_named(tmp_path):
    result = run("demo", "--out", str(tmp_path), "--trace", str(tmp_path / "none.csv"))
    assert result.exit_code == 1 and "none.csv" in result.output


def test_record_then_demo_from_trace(tmp_path, gl_ctx):
    trace = tmp_path / "head.csv"
    result = run("record", str(trace), "--source", "look-around", "--duration", "0.5",
                 "--rate", "8")
    assert result.exit_code == 0, result.output
    poses = read_trace(trace)
    assert len(poses) == 5 and poses[-1].t == pytest.approx(0.5)
    # the head stands at the scenario's eye, in its room (not at the world's origin)
    eye = Layout(load_config().building, load_config().viewer).eye
    assert np.allclose([p.position for p in poses], eye) and not np.allclose(eye, (0, 1.7, 0))

    out = tmp_path / "out"
    result = run("demo", "--out", str(out), "--trace", str(trace), *TINY)
    assert result.exit_code == 0, result.output
    for name in ("figure3.png", "helicopter.mp4", "metrics.csv", "metrics.png"):
        assert (out / name).is_file() and str(out / name) in result.output
    with imageio.get_reader(out / "helicopter.mp4", format="FFMPEG") as video:
        assert video.count_frames() == 4         # 0.5 s at 8 fps
    with open(out / "metrics.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 4                       # 0.5 s at 8 fps


def test_record_from_opentrack_over_loopback(tmp_path, opentrack_sender):
    trace = tmp_path / "live.csv"
    with opentrack_sender(yaw=30.0, max_datagrams=200) as port:
        result = run("record", str(trace), "--source", f"opentrack:127.0.0.1:{port}",
                     "--duration", "0.5", "--rate", "20")
    assert result.exit_code == 0, result.output
    poses = read_trace(trace)
    assert len(poses) >= 2
    assert abs(poses[-1].orientation[3]) < np.cos(np.radians(10) / 2)   # turned ~30°


@pytest.mark.parametrize("args", [["--mode", "foo"], ["--gaze", "up"], ["--samples", "x"],
                                  ["--no-such-option"]])
def test_render_scene_bad_argument_is_one_line(tmp_path, args):
    result = run("render-scene", str(tmp_path / "s.png"), *args)
    assert result.exit_code == 1
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: lightamp render-scene: ")
    assert args[0] in lines[0]
    assert not (tmp_path / "s.png").exists()


def test_render_scene_names_every_light_it_reports(tmp_path, gl_ctx):
    result = run("render-scene", str(tmp_path / "s.png"), "--size", "32x24", "--samples", "0")
    assert result.exit_code == 0 and (tmp_path / "s.png").is_file()
    effective = result.output.partition("effective: ")[2].strip().split(", ")
    names = [item.partition("=")[0] for item in effective]
    assert len(names) == 6 and all(names) and len(set(names)) == 6, result.output


@pytest.mark.parametrize("source", ["still", "xr"])
def test_record_into_a_missing_folder_is_refused_before_recording(tmp_path, source):
    out = tmp_path / "missing" / "head.csv"
    result = run("record", str(out), "--source", source, "--duration", "1")
    assert result.exit_code == 1
    assert f"cannot write into {out.parent}" in result.output
    assert "nothing was recorded" in result.output and not out.parent.exists()


def test_record_refuses_a_duration_that_is_not_finite(tmp_path):
    from lightamp.scenarios import load_config
    from lightamp.scenarios.xr_app import record_xr
    from lightamp.tracking import open_source, record_session

    for duration in (float("nan"), float("inf"), 0.0):
        with pytest.raises(ValueError, match="record: duration_s must be a finite number > 0"):
            record_session(open_source("still"), tmp_path / "h.csv", duration_s=duration)
        with pytest.raises(ValueError, match="record: duration_s must be a finite number > 0"):
            record_xr(tmp_path / "h.csv", load_config(None, {}), duration_s=duration)
    assert not (tmp_path / "h.csv").exists()


def test_record_from_a_silent_tracker_says_no_pose_came(tmp_path):
    import socket

    out = tmp_path / "head.csv"
    for _ in range(3):       # a port free a moment ago may be taken by then: another
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        result = run("record", str(out), "--source", f"opentrack:127.0.0.1:{port}",
                     "--duration", "0.2")
        if "cannot listen on" not in result.output:
            break
    assert result.exit_code == 1
    assert "no pose in 0.2 s" in result.output and "nothing was recorded" in result.output
    assert not out.exists()
