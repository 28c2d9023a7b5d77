"""`lightamp demo --scenario flash-test`: the head sweeps across the lamp at 5 Hz; the video
flashes without the governor and not with it (the analyser says so, in the report and on
the written videos)."""

import json

import imageio.v2 as imageio
import pytest
from click.testing import CliRunner

from lightamp.cli import main
from lightamp.safety.video import analyse_video


@pytest.mark.gl
def test_flash_test_report_with_and_without_the_governor(gl_ctx, tmp_path):
    out = tmp_path / "out"
    result = CliRunner().invoke(main, [
        "demo", "--scenario", "flash-test", "--out", str(out), "--no-progress",
        "--set", "display.width=64", "--set", "display.height=48",
        "--set", "video.duration=1.5"], catch_exceptions=False)
    assert result.exit_code == 0, result.output
    for name in ("helicopter.mp4", "helicopter-ungoverned.mp4", "flashes.json",
                 "flashes.txt", "flashes.png", "metrics.csv"):
        assert (out / name).is_file(), name
    report = json.loads((out / "flashes.json").read_text())
    governed, ungoverned = report["governed"], report["ungoverned"]
    assert ungoverned["verdict"] == "fail" and ungoverned["max_flashes_per_second"] > 3
    assert governed["verdict"] == "pass" and governed["max_flashes_per_second"] <= 3
    assert governed["convention"] == "hmd" and "v8" in governed["field"]
    assert governed["frames"] == ungoverned["frames"] == 45
    text = (out / "flashes.txt").read_text()
    assert "governed: PASS" in text and "ungoverned: FAIL" in text
    assert imageio.imread(out / "flashes.png").shape[0] > 100
    # The written (H.264) videos, read back and checked like any video, agree.
    assert analyse_video(out / "helicopter-ungoverned.mp4", hmd="v8").verdict == "fail"
    assert analyse_video(out / "helicopter.mp4", hmd="v8").verdict == "pass"
    # Without the HMD convention the same flashes pass: on a flat screen they are small.
    assert analyse_video(out / "helicopter-ungoverned.mp4").verdict == "pass"
