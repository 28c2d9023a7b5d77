"""Targets: the renderer draws views into framebuffers it is handed (offscreen, a video,
a texture someone else made) and the pixels are the same wherever they land."""

import ctypes

import imageio.v3 as iio
import numpy as np
import pytest

from lightamp.core import PROFILES, Head, PointLight, side_by_side
from lightamp.outputs import OffscreenTarget, TextureTarget, VideoTarget, render_image
from lightamp.render import Renderer, RenderOptions, create_headless_context
from lightamp.scene import LightNode, Material, MeshNode, Scene, box, sphere

V8 = PROFILES["v8"]
W, H = 48, 36
HEAD = Head.looking((0, 0.5, 4), (0, -0.1, -1))


def _scene():
    scene = Scene(global_ambient=(0.05, 0.05, 0.05), background=(0.1, 0.0, 0.2))
    scene.add(MeshNode("ball", sphere(0.6), Material(diffuse=(0.9, 0.4, 0.1),
                                                     specular=(0.5,) * 3, shininess=30),
                       translation=(-0.6, 0.4, 0)))
    scene.add(MeshNode("crate", box((0.8, 0.8, 0.8)), Material(diffuse=(0.2, 0.7, 0.9)),
                       translation=(0.8, 0.2, -0.5)))
    scene.add(LightNode(PointLight(position=(1.5, 2.5, 2.0), intensity=1.4)))
    scene.update(0.0, 0.0)
    return scene


def _offscreen(renderer, scene, view):
    with OffscreenTarget.for_renderer(renderer) as target:
        renderer.render(scene, view, target)
        return target.read()


@pytest.mark.parametrize("mode", ["ldr", "hdr"])
def test_a_texture_of_another_moderngl_object_gets_the_offscreen_pixels(make_renderer,
                                                                         gl_ctx, mode):
    r = make_renderer(W, H, mode=mode)
    scene, view = _scene(), V8.view(HEAD)
    want = _offscreen(r, scene, view)
    assert want.std() > 0.01 * (255 if mode == "ldr" else 1)        # a real picture
    dtype = "f1" if mode == "ldr" else "f4"
    theirs = gl_ctx.texture((W, H), 4, dtype=dtype)                # someone else's texture
    with TextureTarget(gl_ctx, theirs.glo, (W, H), dtype=dtype) as target:
        r.render(scene, view, target)
    data = np.frombuffer(theirs.read(), np.uint8 if mode == "ldr" else np.float32)
    got = data.reshape(H, W, 4)[::-1, :, :3]
    np.testing.assert_array_equal(got, want)
    assert theirs.glo > 0 and theirs.size == (W, H)                # still the owner's
    theirs.release()


def test_a_texture_made_with_raw_gl_gets_the_offscreen_pixels(make_renderer, gl_ctx):
    """An engine or an OpenXR runtime hands over a GL texture name: made here with plain
    OpenGL calls (libGL through ctypes), read back the same way."""
    r = make_renderer(W, H)
    scene, view = _scene(), V8.view(HEAD)
    want = _offscreen(r, scene, view)
    gl = ctypes.CDLL("libGL.so.1")
    texture_2d, rgba8, rgba, ubyte = 0x0DE1, 0x8058, 0x1908, 0x1401
    name = ctypes.c_uint(0)
    with gl_ctx:
        while gl.glGetError():        # errors left by earlier calls are not ours
            pass
        gl.glGenTextures(1, ctypes.byref(name))
        gl.glBindTexture(texture_2d, name)
        gl.glTexImage2D(texture_2d, 0, rgba8, W, H, 0, rgba, ubyte, None)
        gl.glBindTexture(texture_2d, 0)
        assert gl.glGetError() == 0
    assert name.value > 0
    target = TextureTarget(gl_ctx, name.value, (W, H))
    r.render(scene, view, target)
    target.release()
    pixels = (ctypes.c_ubyte * (W * H * 4))()
    with gl_ctx:
        while gl.glGetError():
            pass
        gl.glBindTexture(texture_2d, name)
        gl.glGetTexImage(texture_2d, 0, rgba, ubyte, pixels)
        gl.glBindTexture(texture_2d, 0)
        assert gl.glIsTexture(name) == 1                         # ours to delete, not its
        assert gl.glGetError() == 0
        gl.glDeleteTextures(1, ctypes.byref(name))
    got = np.frombuffer(pixels, np.uint8).reshape(H, W, 4)[::-1, :, :3]
    np.testing.assert_array_equal(got, want)


def test_views_land_in_their_viewports_and_nowhere_else(make_renderer):
    r = make_renderer(W, H)
    scene = _scene()
    left, right = V8.views(HEAD)
    want_left, want_right = _offscreen(r, scene, left), _offscreen(r, scene, right)
    assert r.stats["direct"]                   # a whole 8-bit target: drawn straight in
    with OffscreenTarget(r.ctx, 2 * W + 10, H + 6) as target:
        target.clear((1.0, 0.0, 0.0))
        laid = (left.with_viewport((0, 6, W, H)), right.with_viewport((W + 10, 0, W, H)))
        r.render(scene, laid, target)
        assert not r.stats["direct"]           # part of a target: drawn, then copied
        img = target.read()                    # row 0 at the top: y = 6 is 6 rows up
    np.testing.assert_array_equal(img[:H, :W], want_left)
    np.testing.assert_array_equal(img[6:, W + 10:], want_right)
    red = np.array([255, 0, 0], np.uint8)
    assert (img[H:, :W] == red).all() and (img[:6, W + 10:] == red).all()
    assert (img[:, W:W + 10] == red).all()
    # side by side, as a helper lays them out, is the same as two targets of their own
    np.testing.assert_array_equal(render_image(r, scene, (left, right)),
                                  np.concatenate([want_left, want_right], axis=1))
    assert len(side_by_side((left, right), W, H)) == 2


@pytest.mark.parametrize("samples", [0, 2])
def test_drawn_straight_in_or_copied_the_pixels_are_the_same(make_renderer, samples):
    r = make_renderer(W, H, samples=samples)
    scene, view = _scene(), V8.view(HEAD)
    for draw in (r.render, r.render_flat):
        with OffscreenTarget(r.ctx, W, H) as whole, OffscreenTarget(r.ctx, W, H + 2) as part:
            draw(scene, view, whole)
            assert r.stats["direct"] is (samples == 0)
            draw(scene, view.with_viewport((0, 2, W, H)), part)
            assert not r.stats["direct"]
            np.testing.assert_array_equal(whole.read(), part.read()[:H])
            assert whole.read().std() > 5


def test_bad_targets_and_viewports_are_named(make_renderer, gl_ctx):
    r = make_renderer(W, H)
    scene, view = _scene(), V8.view(HEAD)
    with OffscreenTarget(gl_ctx, W + 1, H) as wrong_size:
        with pytest.raises(ValueError, match=r"view 0's viewport \(0, 0, 49, 36\) is 49×36"):
            r.render(scene, view, wrong_size)
    with OffscreenTarget(gl_ctx, W, H) as target:
        with pytest.raises(ValueError, match=r"view 1's viewport .* does not fit"):
            r.render(scene, (view, view.with_viewport((10, 0, W, H))), target)
        with pytest.raises(ValueError, match="views 0 and 1 overlap in their target"):
            r.render(scene, V8.views(HEAD), target)            # both want the whole target
        with pytest.raises(ValueError, match="2 views but 3 targets"):
            r.render(scene, (view, view), [target] * 3)
        with pytest.raises(ValueError, match="view 0 must be a lightamp View"):
            r.render(scene, ["eye"], target)
    with pytest.raises(ValueError, match="target 0 has no moderngl framebuffer"):
        r.render(scene, view, object())
    other = create_headless_context()
    try:
        with OffscreenTarget(other, W, H) as foreign:
            with pytest.raises(ValueError, match="another GL context"):
                r.render(scene, view, foreign)
    finally:
        other.release()
    with pytest.raises(ValueError, match="options must be a RenderOptions"):
        Renderer(8, 8, ctx=gl_ctx, options={"deferred": False})
    with pytest.raises(ValueError, match="deferred must be True or False"):
        RenderOptions(deferred="no")


def test_a_video_target_encodes_each_frame(make_renderer, tmp_path):
    r = make_renderer(W + 1, H)                   # odd width: padded for yuv420p
    scene = _scene()
    path = tmp_path / "clip.mp4"
    shown = []
    with VideoTarget(r.ctx, path, W + 1, H, fps=10) as video:
        for k in range(4):
            head = Head.looking((0.2 * k, 0.5, 4), (0, -0.1, -1))
            r.render(scene, V8.view(head), video)
            shown.append(video.write())
        assert video.frames == 4
    frames = np.stack(list(iio.imiter(path, plugin="FFMPEG")))
    assert frames.shape == (4, H, W + 2, 3)
    for got, want in zip(frames, shown, strict=True):      # H.264 is lossy: close
        err = np.abs(got[:, :W + 1].astype(int) - want.astype(int))
        assert err.mean() < 4
    assert not np.array_equal(shown[0], shown[3])           # the head moved
