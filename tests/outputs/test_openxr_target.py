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
