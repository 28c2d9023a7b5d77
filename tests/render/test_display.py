"""LDR clamping, HDR tone mapping (against the numpy formulas), PNG output."""

import numpy as np
import pytest
from PIL import Image

from lightamp.core import PROFILES, DirectionalLight, Head
from lightamp.outputs import render_image
from lightamp.render import save_png
from lightamp.render.reference import tonemap
from lightamp.scene import LightNode, Material, MeshNode, Scene, plane

V8 = PROFILES["v8"]
W, H = 32, 24
TOP = dict(position=(0, 5, 0), forward=(0, -1, 0), up=(0, 0, -1))


def _scene(intensity):
    scene = Scene(global_ambient=(0, 0, 0))
    scene.add(MeshNode("floor", plane(20, 20), Material(ambient=(0, 0, 0),
                                                       diffuse=(1.0, 0.5, 0.25))))
    scene.add(LightNode(DirectionalLight(direction=(0, -1, 0), intensity=intensity)))
    scene.update(0, 0)
    return scene


def test_ldr_clamps_per_channel(make_renderer):
    img = render_image(make_renderer(W, H), _scene(3.0), V8.view(Head.looking(**TOP)))
    assert img.dtype == np.uint8 and img.shape == (H, W, 3)
    # 3 × (1, 0.5, 0.25) = (3, 1.5, 0.75): red and green clip, blue keeps its value.
    np.testing.assert_array_equal(img[H // 2, W // 2], [255, 255, round(0.75 * 255)])


@pytest.mark.parametrize("op", ["aces", "reinhard"])
@pytest.mark.parametrize("exposure", [0.5, 2.0])
def test_hdr_tonemaps_the_linear_colour(make_renderer, op, exposure):
    r = make_renderer(W, H, mode="hdr", tonemap=op, exposure=exposure)
    scene, view = _scene(3.0), V8.view(Head.looking(**TOP))
    lin = r.render_linear(scene, view)
    np.testing.assert_allclose(lin[H // 2, W // 2], [3.0, 1.5, 0.75], rtol=1e-5)  # unclamped
    out = render_image(r, scene, view)
    assert out.dtype == np.float32 and out.shape == (H, W, 3)
    np.testing.assert_allclose(out, tonemap(lin, op, exposure), atol=2e-5)
    assert 0.0 <= out.min() and out.max() <= 1.0


def test_tonemap_formulas():
    x = np.array([[0.0, 0.18, 1.0], [4.0, 16.0, 100.0]])
    np.testing.assert_allclose(tonemap(x, "reinhard"), x / (1 + x))
    aces = tonemap(np.full(3, 0.18), "aces")
    assert 0.1 < aces.mean() < 0.35 and np.all(tonemap(np.full(3, 1e3), "aces") > 0.99)
    grey = tonemap(np.linspace(0, 20, 50)[:, None].repeat(3, 1), "aces")[:, 0]
    assert np.all(np.diff(grey) >= 0)  # monotonic
    with pytest.raises(ValueError, match="operator"):
        tonemap(x, "filmic")


def test_png_round_trip(make_renderer, tmp_path):
    img = render_image(make_renderer(W, H), _scene(0.6), V8.view(Head.looking(**TOP)))
    path = save_png(img, tmp_path / "sub" / "frame.png")
    np.testing.assert_array_equal(np.asarray(Image.open(path)), img)
    hdr = render_image(make_renderer(W, H, mode="hdr"), _scene(0.6), V8.view(Head.looking(**TOP)))
    back = np.asarray(Image.open(save_png(hdr, tmp_path / "hdr.png"))).astype(float) / 255
    np.testing.assert_allclose(back, hdr, atol=0.5 / 255 + 1e-6)


def test_msaa_resolves(make_renderer):
    a = render_image(make_renderer(W, H, samples=4), _scene(0.6), V8.view(Head.looking(**TOP)))
    b = render_image(make_renderer(W, H), _scene(0.6), V8.view(Head.looking(**TOP)))
    assert np.abs(a.astype(int) - b).max() <= 1


def test_bad_renderer_arguments(gl_ctx):
    from lightamp.render import Renderer

    for kwargs, field in [({"mode": "srgb"}, "mode"), ({"tonemap": "x"}, "tonemap"),
                          ({"exposure": -1.0}, "exposure"), ({"samples": -2}, "samples")]:
        with pytest.raises(ValueError, match=field):
            Renderer(8, 8, ctx=gl_ctx, **kwargs)
    with pytest.raises(ValueError, match="width"):
        Renderer(0, 8, ctx=gl_ctx)


def test_save_png_is_atomic_with_the_usual_mode(tmp_path):
    import os
    import stat

    import numpy as np
    import pytest

    from lightamp.render import save_png

    path = tmp_path / "img.png"
    umask = os.umask(0o022)
    try:
        save_png(np.zeros((4, 4, 3), np.uint8), path)
        with pytest.raises((ValueError, TypeError)):
            save_png(np.zeros((4, 4, 7), np.float32), path)      # not an image
    finally:
        os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o644
    assert [p.name for p in tmp_path.iterdir()] == ["img.png"]  # no temporary left
