"""OpenXR end to end: the one-line errors (always), and `lightamp view --xr` and
`lightamp record --source xr` against a real runtime whenever ``XR_RUNTIME_JSON`` names one.

Locally: Monado's null compositor with its simulated HMD (``XRT_COMPOSITOR_NULL=1``,
``SIMULATED_ENABLE=1``, ``XR_RUNTIME_JSON=…/openxr_monado-dev.json``); see the README.
"""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from lightamp.core.transforms import quat_to_matrix
from lightamp.outputs.openxr import runtime

LIGHTAMP = [sys.executable, "-m", "lightamp.cli"]


def _run(args, env, timeout=240):
    return subprocess.run(LIGHTAMP + args, env=env, capture_output=True, text=True,
                          timeout=timeout)


def test_no_runtime_is_one_line_saying_what_to_install(tmp_path):
    env = dict(os.environ, XR_RUNTIME_JSON=str(tmp_path / "missing.json"))
    env.pop("XR_LOADER_DEBUG", None)
    done = _run(["view", "--xr", "--frames", "2"], env, timeout=60)
    assert done.returncode == 1
    lines = [ln for ln in done.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("Error: no OpenXR runtime is installed or active")
    assert "missing.json, which does not exist" in lines[0]
    assert "Monado" in lines[0] and "XR_RUNTIME_JSON" in lines[0]


def test_without_pyopenxr_it_says_which_extra_to_install(monkeypatch):
    monkeypatch.setitem(sys.modules, "xr", None)
    with pytest.raises(runtime.XrError, match=r"pip install 'lightamp\[xr\]'"):
        runtime.runtime_extensions()


def test_failed_calls_are_one_line_naming_what_was_going_on():
    import xr

    lost = runtime._failed(xr.SessionLostError(), "running frames")
    assert "session was lost while running frames" in str(lost) and "headset" in str(lost)
    other = runtime._failed(xr.ValidationFailureError(), "opening the session")
    assert str(other).startswith("OpenXR: the runtime refused a call while opening the "
                                 "session (ValidationFailureError")
    assert "\n" not in str(lost) + str(other)


def test_bad_option_mixes_are_refused():
    done = _run(["view", "--xr", "--opentrack"], dict(os.environ), timeout=60)
    assert done.returncode == 2 and "--xr takes the head from the headset" in done.stderr
    done = _run(["view", "--report", "r.json"], dict(os.environ), timeout=60)
    assert done.returncode == 2 and "--report goes with --xr" in done.stderr


def _same_rotation(q0, q1):
    return np.allclose(quat_to_matrix(np.asarray(q0)), quat_to_matrix(np.asarray(q1)),
                       atol=1e-9)


def test_view_and_record_in_a_real_runtime(tmp_path):
    manifest = os.environ.get("XR_RUNTIME_JSON")
    if not manifest or not os.path.isfile(manifest):
        pytest.skip("no OpenXR runtime")
    env = dict(os.environ)
    frames = 12
    report = tmp_path / "xr.json"
    shot = tmp_path / "eyes.png"
    done = _run(["view", "--xr", "--frames", str(frames), "--report", str(report),
                 "--screenshot", str(shot)], env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "session ended cleanly" in done.stdout
    r = json.loads(report.read_text())
    from PIL import Image

    eyes = np.asarray(Image.open(shot).convert("RGB"))
    (w, h), _ = r["info"]["eye_sizes"]
    assert eyes.shape == (h, 2 * w, 3) and eyes.std() > 5.0
    # frames were submitted: every frame the runtime said to render went in with a layer
    assert r["frames"] == frames == len(r["rows"])
    rendered = sum(row["rendered"] for row in r["rows"])
    assert r["submitted"] == rendered >= frames // 2
    # the session ran through the lifecycle and ended cleanly
    assert r["ended_cleanly"] and r["states"][-1] == "EXITING"
    for state in ("READY", "SYNCHRONIZED", "VISIBLE", "STOPPING", "IDLE"):
        assert state in r["states"]
    # the amplifier saw the runtime's head pose, frame by frame, at increasing times
    heads = [row for row in r["rows"] if row["head"] is not None]
    assert len(heads) == frames
    for row in heads:
        assert np.allclose(row["amplifier"]["position"], row["head"]["position"], atol=1e-9)
        assert _same_rotation(row["amplifier"]["orientation"], row["head"]["orientation"])
        assert np.isfinite(row["lamp"]) and row["lamp"] >= 5.0   # the lamp's base is 5
    # what went into the runtime's images is the scene (a night, not a blank image), and
    # in an sRGB swapchain exactly the renderer's image
    srgb = r["info"]["encoding"] == "srgb"
    for row in r["rows"]:
        if row["rendered"]:
            assert len(row["images"]) == 2
            for img in row["images"]:
                assert img["std"] > 5.0 and img["max"] > 100 and img["mean"] < 128, img
                assert img.get("as_drawn") is (True if srgb else None)
    ts = [row["t"] for row in r["rows"]]
    assert ts[0] == 0.0 and all(b > a for a, b in zip(ts, ts[1:], strict=False))
    assert r["info"]["color_format"] is not None and r["info"]["dropped_poses"] == 0
    if r["info"]["depth_format"] is not None:      # XR_KHR_composition_layer_depth
        assert r["info"]["frames_with_depth"] == r["submitted"]
    # recording: the same head, as a trace the demo can replay
    trace = tmp_path / "head.csv"
    done = _run(["record", str(trace), "--source", "xr", "--duration", "0.5"], env)
    assert done.returncode == 0, done.stderr[-2000:]
    from lightamp.tracking import read_trace

    poses = read_trace(trace)
    assert len(poses) >= 3 and poses[-1].t >= 0.5
    eye = np.array(heads[0]["head"]["position"])
    assert all(np.linalg.norm(p.position - eye) < 0.5 for p in poses)  # anchored alike
    # OpenGL on GLX too, where there is a display (SteamVR offers only this one)
    if os.environ.get("DISPLAY"):
        done = _run(["view", "--xr", "--frames", "4", "--xr-graphics", "glx"], env)
        assert done.returncode == 0, done.stderr[-2000:]
        assert "session ended cleanly" in done.stdout
