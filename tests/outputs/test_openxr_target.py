"""Drawing into textures someone else owns (as a runtime's swapchain images), on a real
headless GL context: the present pass's encodings, and depth."""

import numpy as np
import pytest

from lightamp.outputs.openxr.formats import srgb_to_linear
from lightamp.outputs.openxr.target import ExternalImages, Present

W, H = 32, 24


def _gradient(ctx):
    """A source image like a renderer's: RGBA8 display values, a horizontal ramp."""
    ramp = np.zeros((H, W, 4), np.uint8)
    ramp[..., 0] = np.linspace(0, 255, W).round().astype(np.uint8)[None, :]
    ramp[..., 1] = 128
    ramp[..., 3] = 255
    return ctx.texture((W, H), 4, ramp.tobytes()), ramp


@pytest.mark.gl
@pytest.mark.parametrize("dtype, decode", [("f1", False), ("f2", True)])
def test_present_writes_display_values_or_decodes_them(gl_ctx, dtype, decode):
    src, ramp = _gradient(gl_ctx)
    owned = gl_ctx.texture((W, H), 4, dtype=dtype)     # "the runtime's" image
    images = ExternalImages(gl_ctx, [owned.glo], (W, H))
    present = Present(gl_ctx)
    try:
        present.color(src, images.framebuffers[0], decode_srgb=decode)
        gl_ctx.finish()
        got = np.frombuffer(owned.read(), np.uint8 if dtype == "f1" else np.float16)
        got = got.reshape(H, W, 4).astype(np.float64)
        want = ramp[..., :3] / 255.0
        if decode:
            np.testing.assert_allclose(got[..., :3], srgb_to_linear(want), atol=2e-3)
        else:
            np.testing.assert_array_equal(got[..., :3], ramp[..., :3])
        assert np.all(got[..., 3] == (255 if dtype == "f1" else 1.0))
    finally:
        present.release()
        images.release()
        owned.release()
        src.release()


@pytest.mark.gl
def test_present_copies_depth_into_an_owned_depth_texture(gl_ctx):
    depth_src = gl_ctx.depth_texture((W, H))
    fbo = gl_ctx.framebuffer(depth_attachment=depth_src)
    fbo.use()
    fbo.clear(depth=0.25)
    depth_src.compare_func = ""
    owned = gl_ctx.depth_texture((W, H))
    images = ExternalImages(gl_ctx, [owned.glo], (W, H), depth=True)
    present = Present(gl_ctx)
    try:
        present.depth(depth_src, images.framebuffers[0])
        gl_ctx.finish()
        got = np.frombuffer(owned.read(), np.float32)
        np.testing.assert_allclose(got, 0.25, atol=1e-6)
    finally:
        present.release()
        images.release()
        owned.release()
        fbo.release()
        depth_src.release()


@pytest.mark.gl
@pytest.mark.parametrize(("dtype", "decode"), [("f1", False), ("f2", True)])
def test_eyes_go_into_the_runtimes_images_as_targets(gl_ctx, dtype, decode):
    """``xr_app._draw_eyes`` on real textures standing for the swapchain images: an sRGB
    format gets the eye drawn straight in (the offscreen pixels exactly), a linear one the
    same decoded; the depth image gets the renderer's depth."""
    from types import SimpleNamespace

    from lightamp.core import PROFILES, Head, PointLight
    from lightamp.outputs import render_image
    from lightamp.outputs.openxr.runtime import EyeTarget
    from lightamp.render import make_current
    from lightamp.scenarios import load_config
    from lightamp.scenarios.xr_app import _draw_eyes
    from lightamp.scene import LightNode, Material, MeshNode, Scene, sphere

    scene = Scene()
    scene.add(MeshNode("ball", sphere(0.6), Material(diffuse=(0.9, 0.5, 0.2)),
                       translation=(0, 1.7, -3)))
    scene.add(LightNode(PointLight(position=(1, 3, -1))))
    scene.update(0.0, 0.0)
    make_current(gl_ctx)       # the "runtime's" textures are made in the renderer's context
    views = [v.with_viewport((0, 0, W, H))
             for v in PROFILES["quest3"].views(Head.looking((0, 1.7, 0), (0, 0, -1)))]
    owned = [gl_ctx.texture((W, H), 4, dtype=dtype) for _ in views]
    depths = [gl_ctx.depth_texture((W, H)) for _ in views]
    colour = ExternalImages(gl_ctx, [t.glo for t in owned], (W, H))
    depth = ExternalImages(gl_ctx, [t.glo for t in depths], (W, H), depth=True)
    present = Present(gl_ctx)
    targets = [EyeTarget(k, v, colour.framebuffers[k], depth.framebuffers[k], (W, H),
                         decode) for k, v in enumerate(views)]
    frame = SimpleNamespace(views=views, eye_target=lambda k: targets[k])
    xrs = SimpleNamespace(ctx=gl_ctx, present=present)
    renderers = {}
    try:
        kept = []
        stats = _draw_eyes(xrs, frame, scene, load_config(), renderers, measure=True,
                           keep=kept)
        (r,) = renderers.values()
        assert len(stats) == len(kept) == 2 and all(e["std"] > 1 for e in stats)
        assert all(e["as_drawn"] for e in stats) if not decode else "as_drawn" not in stats[0]
        assert r.stats["direct"]        # into the runtime's image, or into ours to decode
        for k, view in enumerate(views):
            want = render_image(r, scene, view)
            got = np.frombuffer(owned[k].read(), np.uint8 if dtype == "f1" else np.float16)
            got = got.reshape(H, W, 4)[::-1, :, :3].astype(np.float64)
            np.testing.assert_array_equal(kept[k], want)      # what went to the runtime
            if decode:
                np.testing.assert_allclose(got, srgb_to_linear(want / 255.0), atol=2e-3)
            else:
                np.testing.assert_array_equal(got, want)
            assert want.std() > 5
            z = np.frombuffer(depths[k].read(), np.float32).reshape(H, W)
            assert 0.0 < z.min() < 1.0 and z.max() == 1.0       # the ball, and the sky
    finally:
        for r in renderers.values():
            r.close()
        present.release()
        colour.release()
        depth.release()
        for t in (*owned, *depths):
            t.release()
