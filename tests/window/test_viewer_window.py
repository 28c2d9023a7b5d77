"""``lightamp view`` (scenarios.viewer_app.run_viewer) in a real window on Xvfb.

Each run renders a few frames at 160×120 per eye (a 320×120 window) with a fixed time step;
the screenshots are read back from the window's own framebuffer. The viewer starts looking
at where the searchlight passes at ``helicopter.front_time`` (0.5 s = FRAMES × STEP), so at
the last frame the lamp projects to the centre of the (mono) eye.
"""

import os
import subprocess
import sys
import threading

import glfw
import numpy as np
import pytest
from PIL import Image

from lightamp.scenarios import NoDisplayError, build_scenario, run_viewer

FRAMES, STEP = 5, 0.1
W, H = 160, 120


def _run(config, tmp_path, name, **kwargs):
    kwargs.setdefault("max_frames", FRAMES)
    shot = tmp_path / f"{name}.png"
    result = run_viewer(config, screenshot=shot, time_step=STEP, vsync=False, **kwargs)
    assert result.screenshot == shot
    return result, np.asarray(Image.open(shot).convert("RGB")).astype(float)


def _saturated(img):
    return img.min(axis=2) >= 250


def test_the_window_shows_the_scene_with_the_lit_searchlight(display, small_config, tmp_path):
    result, img = _run(small_config, tmp_path, "mono")
    assert result.frames == FRAMES and not result.closed
    assert result.amplified and not result.stereo and result.mode == "ldr"
    assert img.shape == (H, 2 * W, 3)
    eye = img[:, W // 2:W // 2 + W]
    assert img[:, :W // 2].max() == 0 and img[:, W // 2 + W:].max() == 0   # mono, centred
    clear = 255 * build_scenario(small_config).scene.background.max()
    assert eye.mean() > clear + 10 and eye.std() > 15                       # a lit scene
    # The amplified lamp washes out at the centre of the eye, where it projects now.
    assert _saturated(eye[H // 2 - 3:H // 2 + 3, W // 2 - 3:W // 2 + 3]).all()
    assert 0.005 < _saturated(eye).mean() < 0.2


def test_space_turns_amplification_off_and_the_glare_down(display, small_config, tmp_path):
    on, img_on = _run(small_config, tmp_path, "on")
    off, img_off = _run(small_config, tmp_path, "off", keys={0: [glfw.KEY_SPACE]})
    assert on.amplified and not off.amplified
    c0 = small_config.lamp.c0
    assert off.lamp_intensity == pytest.approx(c0)          # only the base intensity
    assert on.lamp_intensity > 2.5 * c0                     # the beam is in the eyes
    assert img_off.mean() < img_on.mean() - 2
    assert _saturated(img_off).sum() < 0.2 * _saturated(img_on).sum()
    back, img_back = _run(small_config, tmp_path, "back",
                          keys={0: [glfw.KEY_SPACE], 2: [glfw.KEY_SPACE]})
    assert back.amplified and back.lamp_intensity == pytest.approx(on.lamp_intensity)
    assert np.abs(img_back - img_on).max() <= 1


def test_t_gives_side_by_side_stereo_with_disparity(display, small_config, tmp_path):
    _, mono = _run(small_config, tmp_path, "mono")
    result, img = _run(small_config, tmp_path, "stereo", keys={0: [glfw.KEY_T]})
    assert result.stereo
    left, right = img[:, :W], img[:, W:]
    assert left[:, :8].max() > 0 and right[:, -8:].max() > 0             # no mono bars
    diff = np.abs(left - right).mean()
    assert 0.3 < diff < 0.25 * np.abs(left - left[:, ::-1]).mean()      # alike, not equal
    # Parallel eyes: a distant point sits further right in the left eye than in the right.
    xs = [np.nonzero(_saturated(half))[1].mean() for half in (left, right)]
    assert 0.05 < xs[0] - xs[1] < 2.0
    assert np.abs(left - mono[:, W // 2:W // 2 + W]).mean() < 4 * diff


def test_holding_w_walks_towards_where_the_head_looks(display, small_config, tmp_path):
    keys = {0: [(glfw.KEY_W, glfw.PRESS)], 4: [(glfw.KEY_W, glfw.RELEASE)]}
    result, _ = _run(small_config, tmp_path, "walk", keys=keys)
    sc = build_scenario(small_config)
    step = np.subtract(result.head_position, sc.eye)
    assert np.linalg.norm(step) == pytest.approx(1.5 * 4 * STEP)          # 4 frames held
    ahead = sc.lamp_position(small_config.helicopter.front_time) - sc.eye
    ahead[1] = 0.0
    assert step[1] == pytest.approx(0.0, abs=1e-12)
    assert np.dot(step, ahead) / np.linalg.norm(step) / np.linalg.norm(ahead) > 0.9999


def test_escape_closes_the_window_and_returns(display, small_config, tmp_path):
    result, _ = _run(small_config, tmp_path, "esc", max_frames=50,
                     keys={3: [glfw.KEY_ESCAPE]})
    assert result.closed and result.frames == 3


def test_real_x_input_drives_the_viewer(display, xinput, small_config):
    """Mouse and keys through the X server: look right, Space, then Esc ends the run."""
    errors = []

    def user():
        try:
            # The title changes to the viewer's status once frames run.
            if not xinput.wait_for_title("lightamp  |", 15.0):
                errors.append("the viewer's window never got the focus")
                return
            xinput.move(100, 0)
            xinput.tap("space")
            # A frame rendered after both (the title says so) before Esc ends the loop.
            if not xinput.wait_for_title("amplification off", 15.0):
                errors.append("Space did not reach the viewer")
        except Exception as exc:  # reported in the main thread
            errors.append(repr(exc))
        finally:
            xinput.tap("Escape")

    start_yaw = run_viewer(small_config, max_frames=1, vsync=False).head_yaw_pitch[0]
    thread = threading.Thread(target=user, daemon=True)
    thread.start()
    result = run_viewer(small_config, max_frames=1000, time_step=0.01, vsync=False)
    thread.join(timeout=20)
    assert not errors
    assert result.closed and result.frames < 1000
    assert not result.amplified
    assert result.head_yaw_pitch[0] == pytest.approx(start_yaw - 100 * 0.15, abs=3.0)


def test_the_cli_view_command_runs_until_escape(display, xinput):
    exe = os.path.join(os.path.dirname(sys.executable), "lightamp")
    proc = subprocess.Popen([exe, "view", "--set", "display.width=160",
                             "--set", "display.height=120"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        focused = xinput.wait_for_title("lightamp  |", 20.0)
        if focused:
            xinput.tap("Escape")
        out, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate(timeout=5)
    assert focused, err.decode(errors="replace")
    assert proc.returncode == 0, err.decode(errors="replace")


def test_an_unserved_display_is_a_no_display_error(monkeypatch, small_config):
    n = next(i for i in range(500, 1000) if not os.path.exists(f"/tmp/.X11-unix/X{i}"))
    monkeypatch.setenv("DISPLAY", f":{n}")
    with pytest.raises(NoDisplayError, match="needs a display.*Failed to open display"):
        run_viewer(small_config, max_frames=1)


@pytest.mark.parametrize("kwargs, match", [
    ({"max_frames": 0}, "max_frames"),
    ({"time_step": float("nan")}, "time_step"),
    ({"time_step": 0.0}, "time_step"),
    ({"keys": {-1: [glfw.KEY_T]}}, "frame index"),
    ({"keys": {0: glfw.KEY_T}}, r"keys\[0\] must be a list"),
    ({"keys": {0: [(glfw.KEY_T, 7)]}}, "neither a glfw key"),
])
def test_bad_arguments_are_refused_before_a_window_opens(monkeypatch, small_config, kwargs,
                                                         match):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match=match):
        run_viewer(small_config, **kwargs)


def _view_with_opentrack(tmp_path, sender, yaw_deg: float, name: str) -> np.ndarray:
    """``lightamp view --opentrack`` fed by a loopback tracker; returns the screenshot."""
    shot = tmp_path / f"{name}.png"
    exe = os.path.join(os.path.dirname(sys.executable), "lightamp")
    with sender(yaw=yaw_deg) as port:
        done = subprocess.run([exe, "view", "--opentrack", f"127.0.0.1:{port}", "--frames",
                               "12", "--screenshot", str(shot), "--set", "display.width=160",
                               "--set", "display.height=120"],
                              capture_output=True, timeout=60, env=os.environ.copy())
    assert done.returncode == 0, done.stderr.decode(errors="replace")
    assert f"wrote: {shot}" in done.stdout.decode()
    return np.asarray(Image.open(shot).convert("RGB")).astype(float)


def test_the_cli_view_command_follows_opentrack(display, tmp_path, opentrack_sender):
    ahead = _view_with_opentrack(tmp_path, opentrack_sender, 0.0, "ahead")
    turned = _view_with_opentrack(tmp_path, opentrack_sender, 90.0, "turned")
    assert ahead.shape == turned.shape
    # The head turned a quarter circle with the tracker: another view (two runs at the
    # same yaw differ by ≈ 0.04 levels, from the helicopter's wall-clock time; these ≈ 7).
    assert np.abs(ahead - turned).mean() > 2.0



def test_the_cli_views_a_users_gltf_scene(display, tmp_path):
    """``lightamp view room.glb``: the user's scene in a real window, lit by its own
    KHR_lights_punctual lights, with amplification on."""
    import importlib.util
    from pathlib import Path

    spec = importlib.util.spec_from_file_location(
        "user_scene_file", Path(__file__).resolve().parents[1] / "scenarios" / "test_user_scene.py")
    helper = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(helper)
    scene = helper.write_scene(tmp_path / "room.glb")
    shot = tmp_path / "room.png"
    proc = subprocess.run(
        [sys.executable, "-m", "lightamp.cli", "view", str(scene), "--frames", "3",
         "--screenshot", str(shot), "--set", "display.width=160", "--set",
         "display.height=120"], capture_output=True, text=True, timeout=120,
        env={**os.environ, "DISPLAY": display})
    assert proc.returncode == 0, proc.stderr[-1500:]
    img = np.asarray(Image.open(shot).convert("RGB"))
    assert img.shape == (H, 2 * W, 3) and img.max() > 0
