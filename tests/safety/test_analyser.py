"""The analyser's verdicts on synthetic videos with known answers (WCAG 2.x / IRIS)."""

import numpy as np
import pytest

from lightamp.safety import analyse_frames, flat_fields, hmd_fields, tan_extents_from_fov
from lightamp.safety.video import analyse_video

from .conftest import H, W, frames, grey, square, uniform


def flicker(hz, lo=0, hi=255):
    return lambda t: uniform(hi if square(hz, t) else lo)


@pytest.mark.parametrize(("hz", "verdict", "flashes"),
                         [(2, "pass", 2.0), (3, "pass", 3.0), (4, "fail", 4.0),
                          (10, "fail", 10.0)])
def test_full_field_square_wave(png_folder, hz, verdict, flashes):
    report = analyse_video(png_folder(frames(flicker(hz), 30)), fps=30)
    assert report.verdict == verdict
    assert report.max_general_flashes_per_second == flashes
    assert report.max_red_flashes_per_second == 0
    assert report.convention == "flat"
    assert report.failing_seconds == ([] if verdict == "pass" else [0, 1, 2])


@pytest.mark.parametrize("content", ["flicker2", "flicker3", "flicker4", "flicker10", "bright",
                                     "small_change", "ramp", "red", "patch"])
def test_30_and_60_fps_give_the_same_verdict(content):
    gens = {"flicker2": flicker(2), "flicker3": flicker(3), "flicker4": flicker(4),
            "flicker10": flicker(10), "bright": flicker(4, grey(0.85), 255),
            "small_change": flicker(4, grey(0.2), grey(0.28)), "ramp": _triangle(3.75, 0.25),
            "red": _red(4), "patch": _patch(4, 8)}
    geometry = hmd_fields(W, H, tan_extents_from_fov(49.6, 38.2))
    a = analyse_frames(frames(gens[content], 30), 30, geometry)
    b = analyse_frames(frames(gens[content], 60), 60, geometry)
    assert a.verdict == b.verdict
    assert a.max_flashes_per_second == pytest.approx(b.max_flashes_per_second, abs=0.5)


def test_darker_state_above_0_8_passes(png_folder):
    report = analyse_video(png_folder(frames(flicker(4, grey(0.85), 255), 30)), fps=30)
    assert report.verdict == "pass" and report.max_flashes_per_second == 0
    # The same swing with the darker state below 0.8 fails.
    report = analyse_video(png_folder(frames(flicker(4, grey(0.7), grey(0.85)), 30)), fps=30)
    assert report.verdict == "fail"


def test_change_under_0_1_passes(png_folder):
    report = analyse_video(png_folder(frames(flicker(4, grey(0.2), grey(0.28)), 30)), fps=30)
    assert report.verdict == "pass" and report.max_flashes_per_second == 0
    report = analyse_video(png_folder(frames(flicker(4, grey(0.2), grey(0.32)), 30)), fps=30)
    assert report.verdict == "fail"


def _triangle(hz, peak):
    """Luminance ramping 0 → ``peak`` → 0 ``hz`` times a second."""
    def content(t):
        u = (t * hz) % 1.0
        return uniform(grey(peak * (1 - abs(2 * u - 1))))
    return content


def test_slow_ramp_counts_as_accumulated():
    # 3.75 ramps a second at 30 fps: 4 frames up, 4 down, each step 0.0625 < 0.1.
    steps = np.diff([_lum(f) for f in frames(_triangle(3.75, 0.25), 30, 1.0)])
    assert np.abs(steps).max() < 0.1
    report = analyse_frames(frames(_triangle(3.75, 0.25), 30), 30)
    assert report.verdict == "fail" and report.max_general_flashes_per_second == 4.0
    # One ramp from black to 0.5 over 20 frames is one transition, not none.
    one = analyse_frames([uniform(grey(0.5 * min(k, 20) / 20)) for k in range(40)], 30)
    assert max(f.transitions for f in one.frames) == 1
    assert one.frames[20].luminance_acc == pytest.approx(0.5, abs=0.01)
    # Accumulation reaches back one second (IRIS): later, the oldest steps drop out.
    assert one.frames[39].luminance_acc < 0.3


def _lum(frame):
    from lightamp.tools.metrics import relative_luminance
    return float(relative_luminance(frame).mean())


def _red(hz):
    # R at code 128 is saturated red: (R - G - B)·320 = 69 (≥ 20), but Y = 0.046 (< 0.1).
    def content(t):
        f = np.zeros((H, W, 3), np.uint8)
        f[..., 0] = 128 if square(hz, t) else 0
        return f
    return content


def test_red_black_flicker_fails_red_only(png_folder):
    report = analyse_video(png_folder(frames(_red(4), 30)), fps=30)
    assert report.verdict == "fail"
    assert report.max_red_flashes_per_second == 4.0
    assert report.max_general_flashes_per_second == 0.0
    assert report.to_dict()["red_flashes"] == 11           # 23 transitions in 3 s


def _patch(hz, side):
    def content(t):
        f = np.zeros((H, W, 3), np.uint8)
        if square(hz, t):
            f[H // 2 - side // 2:H // 2 + side // 2, W // 2 - side // 2:W // 2 + side // 2] = 255
        return f
    return content


def test_small_patch_fails_on_the_hmd_and_passes_flat(png_folder):
    # 8×8 px of 64×48: 2 % of the frame and 19 % of its flat-screen 10° field
    # (21×16 px), but on a V8 (49.6° wide over 64 px) a 10° field is ~12×12 px: 44 %.
    folder = png_folder(frames(_patch(4, 8), 30))
    hmd = analyse_video(folder, fps=30, hmd="v8")
    flat = analyse_video(folder, fps=30)
    assert (hmd.convention, hmd.verdict) == ("hmd", "fail")
    assert (flat.convention, flat.verdict) == ("flat", "pass")
    assert "v8" in hmd.geometry.description and "341×256" in flat.geometry.description
    # The same patch by field of view in degrees.
    assert analyse_video(folder, fps=30, fov_deg=(49.6, 38.2)).verdict == "fail"


def test_sampling_grid_keeps_the_verdicts():
    """At 192×144 the default grid samples every 3rd pixel (flat) or 2nd (hmd); the
    verdicts are those of every pixel."""
    big = (192, 144)
    cases = [_scaled(flicker(4), big), _scaled(_patch(4, 8), big), _scaled(_patch(4, 16), big),
             _scaled(flicker(4, grey(0.2), grey(0.28)), big)]
    for content in cases:
        for make in (lambda **k: flat_fields(*big, **k),
                     lambda **k: hmd_fields(*big, tan_extents_from_fov(49.6, 38.2), **k)):
            coarse, fine = make(samples_per_field=16), make(stride=1)
            assert coarse.stride > 1
            seq = frames(content, 30, 2.0)
            a, b = analyse_frames(seq, 30, coarse), analyse_frames(seq, 30, fine)
            assert (a.verdict, a.max_flashes_per_second) == (b.verdict, b.max_flashes_per_second)


def _scaled(content, size):
    fy, fx = size[1] // H, size[0] // W
    return lambda t: np.repeat(np.repeat(content(t), fy, axis=0), fx, axis=1)


def test_extended_warning_for_sustained_two_to_three_flashes():
    report = analyse_frames(frames(flicker(2.5), 30, 6.0), 30)
    assert report.verdict == "pass" and report.extended_warning
    assert not analyse_frames(frames(flicker(2.5), 30, 3.0), 30).extended_warning
    assert not analyse_frames(frames(flicker(1), 30, 6.0), 30).extended_warning


def test_steady_and_noisy_content_never_flashes():
    rng = np.random.default_rng(1)
    base = rng.integers(0, 256, (H, W, 3), dtype=np.uint8)
    noisy = [np.clip(base.astype(int) + rng.integers(-2, 3, base.shape), 0, 255)
             .astype(np.uint8) for _ in range(60)]
    report = analyse_frames(noisy, 30)
    assert report.verdict == "pass" and report.max_flashes_per_second == 0


def test_mp4_file_verdicts(mp4_file):
    assert analyse_video(mp4_file(frames(flicker(4), 30), 30)).verdict == "fail"
    report = analyse_video(mp4_file(frames(flicker(2), 30), 30, "slow.mp4"))
    assert report.verdict == "pass" and report.fps == 30 and len(report.frames) == 90


def test_video_frames_are_ffmpegs_full_resolution_frames(mp4_file, tmp_path):
    """The reader (imageio-ffmpeg's pipe) gives the decoded frames at full resolution,
    byte for byte those ffmpeg writes as PNG files, so verdicts on files are those of the
    decoded frames themselves (not of a rescaled copy)."""
    import subprocess

    import imageio.v2 as imageio
    import imageio_ffmpeg

    from lightamp.safety.video import open_frames

    rng = np.random.default_rng(3)
    blocks = np.kron(rng.integers(0, 255, (H // 8, W // 8, 3)), np.ones((8, 8, 1)))
    moving = [np.roll(blocks, 2 * k, axis=1).astype(np.uint8) for k in range(12)]
    path = mp4_file(moving, 30, "moving.mp4")
    source = open_frames(path)
    got = list(source.frames)
    (tmp_path / "png").mkdir()
    subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-i", str(path),
                    "-pix_fmt", "rgb24", str(tmp_path / "png" / "f%02d.png")], check=True)
    want = [imageio.imread(f) for f in sorted((tmp_path / "png").glob("*.png"))]
    assert source.size == (W, H) and source.fps == 30 and len(got) == len(want) == 12
    for a, b in zip(got, want, strict=True):
        np.testing.assert_array_equal(a, b)
    err = [np.abs(got[5].astype(int) - moving[k]).mean() for k in (5, 0)]
    assert err[0] < 8 < err[1]                             # frame 5 decoded, not another
