"""The engine examples run headless to a PNG (each in its own process, as a user runs it)."""

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def run(script: str, out: Path, *extra: str) -> str:
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / script), "--screenshot", str(out), "--size", "160x120",
         *extra], capture_output=True, text=True, timeout=300,
        env={**os.environ, "PYTHONUNBUFFERED": "1"})
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout


@pytest.mark.parametrize("script", ["panda3d_helicopter.py", "pygfx_helicopter.py"])
def test_example_renders_the_beam_in_the_eyes(script, tmp_path):
    out = tmp_path / "amplified.png"
    stdout = run(script, out)
    image = np.asarray(Image.open(out).convert("RGB"))
    assert image.shape == (120, 160, 3)
    assert image.max() > 40                        # a lit scene, not a black frame
    factor = float(re.search(r"effective/base ([0-9.]+)", stdout).group(1))
    assert factor == pytest.approx(16 / 5, abs=0.01)   # 5 + 5·D + 6·A with D = A = 1
    if script.startswith("panda3d"):
        base = tmp_path / "base.png"
        run(script, base, "--no-amplify")
        plain = np.asarray(Image.open(base).convert("L"), float)
        assert np.asarray(Image.open(out).convert("L"), float).mean() > 1.3 * plain.mean()


@pytest.mark.parametrize("size", ["640", "0x480", "widexhigh", "3x-1"])
def test_a_bad_size_is_one_line_naming_the_option(size, tmp_path):
    proc = subprocess.run(
        [sys.executable, str(EXAMPLES / "pygfx_helicopter.py"), "--screenshot",
         str(tmp_path / "x.png"), "--size", size], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert "--size" in proc.stderr and repr(size) in proc.stderr
    assert "Traceback" not in proc.stderr
    assert not (tmp_path / "x.png").exists()
