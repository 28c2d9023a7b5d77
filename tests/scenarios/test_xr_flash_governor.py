"""``lightamp view --xr`` runs the flash governor as the window does: the viewer's headset
frames (:class:`XrViewerFrames`) driven without a runtime, by frames whose eyes are real
textures standing for the swapchain images, the head sweeping across the lamp at 5 Hz."""

from types import SimpleNamespace

import numpy as np
import pytest

from lightamp.core import Head
from lightamp.outputs.openxr.runtime import EyeTarget
from lightamp.outputs.openxr.target import ExternalImages, Present
from lightamp.render import make_current
from lightamp.safety import analyse_frames, hmd_fields
from lightamp.safety.fields import tan_extents_of
from lightamp.safety.governor import GovernedAmplifier
from lightamp.scenarios import build_scenario, load_config
from lightamp.scenarios.config import scenario_path
from lightamp.scenarios.xr_app import XrViewerFrames

W, H, FPS, FRAMES = 64, 48, 30, 45


def _run(gl_ctx, **sets):
    """45 headset frames of the flash test; returns the frames object, its rows and the
    first eye's images as they went to "the runtime"."""
    cfg = load_config(scenario_path("flash-test"), {
        "display.width": W, "display.height": H, "video.duration": FRAMES / FPS, **sets})
    sc = build_scenario(cfg)
    make_current(gl_ctx)
    owned = [gl_ctx.texture((W, H), 4, dtype="f1") for _ in range(2)]
    colour = ExternalImages(gl_ctx, [t.glo for t in owned], (W, H))
    xrs = SimpleNamespace(ctx=gl_ctx, present=Present(gl_ctx))
    kept: list[np.ndarray] = []
    frames = XrViewerFrames(sc, cfg, xrs, keep=kept)
    motion = sc.head_motion()                   # the sweep, as a headset would report it
    rows, images = [], []
    try:
        for k in range(FRAMES):
            pose = motion.sample(k / FPS)
            views = [v.with_viewport((0, 0, W, H)) for v in sc.profile.views(
                Head.from_pose(pose))]
            targets = [EyeTarget(e, v, colour.framebuffers[e], None, (W, H), False)
                       for e, v in enumerate(views)]
            frame = SimpleNamespace(t=k / FPS, dt=0.0 if k == 0 else 1 / FPS, head=pose,
                                    should_render=True, views=views,
                                    eye_target=lambda e, targets=targets: targets[e])
            rows.append(frames.step(frame))
            images.append(kept[0].copy())
    finally:
        frames.close()
        xrs.present.release()
        colour.release()
        for t in owned:
            t.release()
    return frames, rows, images, views[0].fov


@pytest.mark.gl
def test_xr_viewer_governs_by_default_and_only_when_asked_not(gl_ctx):
    governed, rows, images, fov = _run(gl_ctx)
    free, free_rows, free_images, _ = _run(gl_ctx, **{"safety.governor": False})
    assert isinstance(governed.loop.amplifier, GovernedAmplifier)
    assert free.governor is None and not isinstance(free.loop.amplifier, GovernedAmplifier)
    gov = governed.governor
    # It saw every eye image sent, with 10° fields from the runtime's eye, and acted.
    assert gov._analyser.index == FRAMES and gov.tan_extents == tan_extents_of(fov)
    assert gov.limited_frames > 0 and any(r["flash_limited"] for r in rows)
    assert not any(r["flash_limited"] for r in free_rows)
    lamp = np.array([r["lamp"] for r in rows])
    assert np.all(np.isfinite(lamp)) and lamp.min() >= 0
    # What went to the headset, checked by the analyser (HMD convention, the eye's FOV).
    fields = hmd_fields(W, H, tan_extents_of(fov))
    without = analyse_frames(free_images, FPS, fields)
    with_governor = analyse_frames(images, FPS, fields)
    assert without.verdict == "fail" and without.max_flashes_per_second > 3
    assert with_governor.verdict == "pass" and with_governor.max_flashes_per_second <= 3
