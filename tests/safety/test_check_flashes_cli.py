"""`lightamp check-flashes`: exit 0 pass, 1 fail, 2 bad input in one line; CSV, JSON, plot."""

import csv
import json

import imageio.v2 as imageio
import numpy as np
import pytest
from click.testing import CliRunner

from lightamp.cli import main

from .conftest import frames, square, uniform


def run(*args):
    return CliRunner().invoke(main, ["check-flashes", *map(str, args)],
                              catch_exceptions=False)


def flicker(hz):
    return lambda t: uniform(255 if square(hz, t) else 0)


def test_pass_and_fail_exit_status(mp4_file):
    ok = run(mp4_file(frames(flicker(2), 30), 30, "ok.mp4"))
    assert ok.exit_code == 0, ok.output
    assert "PASS" in ok.output and "convention flat" in ok.output
    bad = run(mp4_file(frames(flicker(4), 30), 30, "bad.mp4"))
    assert bad.exit_code == 1
    lines = bad.output.strip().splitlines()
    assert [ln.split(":")[0] for ln in lines[:3]] == ["second 0", "second 1", "second 2"]
    assert "FAIL" in lines[-1] and "4 general" in lines[-1]


def test_csv_json_and_plot(png_folder, tmp_path):
    folder = png_folder(frames(flicker(4), 30, 2.0))
    out = tmp_path / "o"
    out.mkdir()
    result = run(folder, "--fps", 30, "--hmd", "v8", "--csv", out / "f.csv",
                 "--json", out / "f.json", "--plot", out / "f.png")
    assert result.exit_code == 1
    data = json.loads((out / "f.json").read_text())
    assert data["verdict"] == "fail" and data["convention"] == "hmd"
    assert data["max_flashes_per_second"] == 4.0
    assert data["general_flashes"] == 7 and data["red_flashes"] == 0    # 15 transitions
    assert data["failing_seconds"] == [0, 1]
    with (out / "f.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 60
    assert set(rows[0]) >= {"t", "flash_area", "luminance_acc", "transitions",
                            "red_transitions", "result"}
    last = rows[-1]
    assert float(last["t"]) == pytest.approx(59 / 30)
    assert int(last["transitions"]) == 8 and last["result"] == "fail"
    assert float(rows[4]["flash_area"]) == 1.0                # the full field changed
    plot = imageio.imread(out / "f.png")
    assert plot.ndim == 3 and plot.shape[0] > 100 and plot.std() > 10


@pytest.mark.parametrize("case", ["unreadable", "zero_fps", "no_fps", "empty_folder",
                                  "absurd_fov", "tiny_fov", "unknown_hmd", "missing"])
def test_bad_input_is_one_line_and_exit_2(case, png_folder, tmp_path):
    folder = png_folder(frames(flicker(2), 30, 0.5))
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video at all" * 10)
    (tmp_path / "empty").mkdir()
    args, named = {
        "unreadable": ([junk], "junk.mp4"),
        "zero_fps": ([folder, "--fps", 0], "frame rate"),
        "no_fps": ([folder], "--fps"),
        "empty_folder": ([tmp_path / "empty", "--fps", 30], "no PNG frames"),
        "absurd_fov": ([folder, "--fps", 30, "--fov-deg", 500, 40], "field of view"),
        "tiny_fov": ([folder, "--fps", 30, "--fov-deg", 5, 4], "field of view"),
        "unknown_hmd": ([folder, "--fps", 30, "--hmd", "holodeck"], "holodeck"),
        "missing": ([tmp_path / "nope.mp4"], "no such file"),
    }[case]
    result = run(*args)
    assert result.exit_code == 2
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error:") and named in lines[0]
    assert "Traceback" not in result.output


def test_frames_of_different_sizes_are_named(tmp_path):
    folder = tmp_path / "mixed"
    folder.mkdir()
    imageio.imwrite(folder / "f0.png", np.zeros((48, 64, 3), np.uint8))
    imageio.imwrite(folder / "f1.png", np.zeros((40, 64, 3), np.uint8))
    result = run(folder, "--fps", 30)
    assert result.exit_code == 2 and "f1.png" in result.output and "64×40" in result.output
