"""GPU resources: no leaks over 200 renderers, shaders rebuilt only when needed, errors."""

import ctypes
import ctypes.util
import gc
import subprocess
import sys

import numpy as np
import pytest
from numpy.testing import assert_array_equal

import lightamp.render.renderer as renderer_module
from lightamp.core import PROFILES, Beam, DirectionalLight, Head, PointLight, SpotLight
from lightamp.outputs import OffscreenTarget, render_image
from lightamp.render import Renderer, RenderError
from lightamp.scene import LightNode, Material, MeshNode, Scene, box, sphere

V8 = PROFILES["v8"]

def flat_image(renderer, scene, view):
    """``render_flat`` of one view, read back."""
    with OffscreenTarget.for_renderer(renderer) as target:
        renderer.render_flat(scene, view, target)
        return target.read()

def _scene(n_lights=2):
    scene = Scene()
    scene.add(MeshNode("b", box()))
    scene.add(MeshNode("s", sphere(0.3, segments=8, rings=4), translation=(1, 0, 0)))
    for k in range(n_lights - 1):
        scene.add(LightNode(PointLight(position=(k, 1, 2))))
    scene.add(LightNode(SpotLight(position=(0, 2, -1), direction=(0, -1, 0), beam=Beam())))
    scene.update(0, 0)
    return scene


def _gl_is():
    """glIs* functions of the current context, looked up through EGL."""
    egl = ctypes.CDLL(ctypes.util.find_library("EGL") or "libEGL.so.1")
    egl.eglGetProcAddress.restype = ctypes.c_void_p
    egl.eglGetProcAddress.argtypes = [ctypes.c_char_p]
    kinds = {"Buffer": "glIsBuffer", "Texture": "glIsTexture", "Program": "glIsProgram",
             "VertexArray": "glIsVertexArray", "Framebuffer": "glIsFramebuffer",
             "Renderbuffer": "glIsRenderbuffer"}
    out = {}
    for kind, name in kinds.items():
        addr = egl.eglGetProcAddress(name.encode())
        assert addr, name
        out[kind] = ctypes.CFUNCTYPE(ctypes.c_ubyte, ctypes.c_uint)(addr)
    get_program = ctypes.CFUNCTYPE(None, ctypes.c_uint, ctypes.c_uint,
                                   ctypes.POINTER(ctypes.c_int))(
        egl.eglGetProcAddress(b"glGetProgramiv"))
    is_program = out["Program"]

    def program_alive(name):
        # A deleted program that is still current only has GL_DELETE_STATUS set (GL spec).
        if not is_program(name):
            return False
        status = ctypes.c_int(0)
        get_program(name, 0x8B80, ctypes.byref(status))  # GL_DELETE_STATUS
        return not status.value

    out["Program"] = program_alive
    return out


def _rss_mb():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def test_close_deletes_every_gl_object(gl_ctx):
    is_ = _gl_is()
    r = Renderer(32, 32, ctx=gl_ctx, mode="hdr", samples=2)
    render_image(r, _scene(), V8.view(Head((0, 0, 4))))
    flat_image(r, _scene(), V8.view(Head((0, 0, 4))))
    objs = r.gl_objects()
    kinds = {k for k, _ in objs}
    assert {"Buffer", "Texture", "Program", "VertexArray", "Framebuffer",
            "Renderbuffer"} <= kinds
    assert all(is_[k](glo) for k, glo in objs if k in is_)
    r.close()
    still = [(k, glo) for k, glo in objs if k in is_ and is_[k](glo)]
    assert still == []
    with pytest.raises(RenderError, match="closed"):
        render_image(r, _scene(), V8.view(Head()))


def test_two_hundred_renderers_leak_nothing(gl_ctx):
    scene, view = _scene(), V8.view(Head((0, 0, 4)))
    for _ in range(5):  # warm up allocator and shader cache
        with Renderer(128, 128, ctx=gl_ctx, mode="hdr") as r:
            render_image(r, scene, view)
    before = _rss_mb()
    for _ in range(200):
        with Renderer(128, 128, ctx=gl_ctx, mode="hdr") as r:  # ≈ 0.6 MB of targets each
            img = render_image(r, scene, view)
    grown = _rss_mb() - before
    assert img.mean() > 0
    assert grown < 30, f"RSS grew {grown:.1f} MB over 200 renderers"


def test_owned_contexts_are_released():
    before = None
    for k in range(12):
        with Renderer(64, 64) as r:
            render_image(r, _scene(), V8.view(Head((0, 0, 4))))
        if k == 1:
            before = _rss_mb()
    assert _rss_mb() - before < 30


def test_a_closed_renderer_with_its_own_context_says_so():
    r = Renderer(16, 16)
    r.close()
    for call, args in ((r.render, (V8.views(Head()), None)), (r.render_linear, (V8.view(Head()),)),
                       (r.render_flat, (V8.view(Head()), None))):
        with pytest.raises(RenderError, match="closed"):
            call(_scene(), *args)


def test_renderers_with_their_own_contexts_do_not_draw_into_each_other():
    # moderngl sends GL calls to whichever context is current: each renderer must make
    # its own current, or the one made last receives the other's draws and read-backs.
    scene, view = _scene(3), V8.view(Head((0, 0.5, 4)))
    views = V8.views(Head((0, 0.5, 4)))
    with Renderer(48, 32) as solo:
        expected_ldr = render_image(solo, scene, view)
    with Renderer(40, 24, mode="hdr") as solo:
        expected_hdr = render_image(solo, scene, views)
    with Renderer(48, 32) as ldr, Renderer(40, 24, mode="hdr") as hdr:
        for _ in range(2):  # interleaved, each after the other has drawn
            assert np.array_equal(render_image(ldr, scene, view), expected_ldr)
            np.testing.assert_allclose(render_image(hdr, scene, views), expected_hdr,
                                       atol=1e-6)
        ldr.close()  # closing one leaves the other working
        np.testing.assert_allclose(render_image(hdr, scene, views), expected_hdr, atol=1e-6)


def test_a_renderer_collected_mid_frame_leaves_the_others_context_current():
    scene, view = _scene(3), V8.view(Head((0, 0.5, 4)))
    with Renderer(48, 32) as kept:
        forgotten = Renderer(24, 24)
        render_image(forgotten, scene, view)
        with OffscreenTarget.for_renderer(kept) as target:
            kept.render(scene, view, target)
            image = target.read()
            del forgotten
            gc.collect()  # its close runs here, as it might between two of kept's GL calls
            # a raw read of kept's target, no renderer or target call to make its
            # context current
            raw = np.frombuffer(target.framebuffer.read(components=3, alignment=1), np.uint8)
            assert np.array_equal(raw.reshape(32, 48, 3)[::-1], image)


def test_shader_rebuilt_only_when_light_capacity_changes(make_renderer, monkeypatch):
    # forward shading throughout: deferred lighting adds its own variants (per tile kind)
    monkeypatch.setattr(renderer_module, "DEFERRED_FROM_LIGHTS", float("inf"))
    r = make_renderer(16, 16)
    view = V8.view(Head((0, 0, 4)))
    for n in (1, 3, 8, 2):
        render_image(r, _scene(n), view)
    assert r.stats["shader_builds"] == 1           # all fit the 8-light build
    render_image(r, _scene(9), view)
    render_image(r, _scene(64), view)
    render_image(r, _scene(16), view)
    assert r.stats["shader_builds"] == 3           # 16 and 64 slots, reused
    with pytest.raises(ValueError, match="at most"):
        render_image(r, _scene(r.max_lights + 1), view)


@pytest.mark.parametrize("deferred", [False, True])
def test_shader_variants_are_built_once_each(make_renderer, monkeypatch, deferred):
    """Programs are keyed by what they are compiled for: light capacity, directional
    count, tile size, whether the material (forward) or any material drawn (deferred)
    has specular and a texture."""
    monkeypatch.setattr(renderer_module, "DEFERRED_FROM_LIGHTS", 0.0)
    r = make_renderer(16, 16, deferred=deferred)
    view = V8.view(Head((0, 0, 4)))
    scene = _scene(3)
    render_image(r, scene, view)
    assert r.stats["shader_builds"] == 1
    scene.add(MeshNode("shiny", box(), Material(specular=(0.5, 0.5, 0.5), shininess=8),
                       translation=(0, 1, 0)))
    scene.add(MeshNode("tex", box(), Material(texture=np.full((4, 4, 3), 200, np.uint8)),
                       translation=(0, -1, 0)))
    scene.update(0, 0)
    for _ in range(3):
        render_image(r, scene, view)
    # forward: + specular, + textured; deferred: one program for both
    assert r.stats["shader_builds"] == (2 if deferred else 3)
    scene.add(LightNode(DirectionalLight(direction=(0, -1, 0))))
    scene.update(0, 0)
    for _ in range(2):
        render_image(r, scene, view)
    # each again with one directional light
    assert r.stats["shader_builds"] == (3 if deferred else 6)


def test_mesh_cache_follows_mesh_identity(make_renderer):
    r = make_renderer(16, 16)
    scene, view = _scene(), V8.view(Head((0, 0, 4)))
    node = scene.find("b")
    render_image(r, scene, view)
    n = len(r.gl_objects())
    for _ in range(3):
        render_image(r, scene, view)
    assert len(r.gl_objects()) == n
    before = render_image(r, scene, view)
    node.mesh = box((2, 2, 2))
    after = render_image(r, scene, view)
    assert after.shape == (16, 16, 3)
    assert (after.max(axis=2) > 0).sum() > (before.max(axis=2) > 0).sum()   # the new, bigger box
    from lightamp.render.renderer import _EVICT_AFTER

    for _ in range(_EVICT_AFTER + 65):          # eviction runs every 64 renders
        render_image(r, scene, view)
    assert len(r.gl_objects()) == n              # the old box's buffers were released


def test_missing_egl_gives_one_clear_error():
    code = ("from lightamp.render import context as c\n"
            "import moderngl\n"
            "orig = moderngl.create_context\n"
            "try:\n"
            "    c.create_headless_context(libegl='/nonexistent/libEGL.so.1')\n"
            "except c.RenderError as e:\n"
            "    print('ERR', e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=60)
    assert "ERR" in out.stdout, out.stderr
    assert "libegl1 libegl-mesa0 libgl1-mesa-dri" in out.stdout
    assert np.char.count(out.stdout, "ERR") == 1


def test_the_framebuffer_into_a_targets_texture_is_kept_while_the_texture_lives(
        make_renderer):
    """Drawing straight into a target's 8-bit texture uses one framebuffer per texture,
    kept from frame to frame (no GL object made per frame), and let go on the next render
    once the target's owner released the texture; the images are the copied path's."""
    r = make_renderer(16, 16)
    scene, view = _scene(), V8.view(Head((0, 0, 4)))
    a = OffscreenTarget.for_renderer(r)
    r.render(scene, view, a)
    n = len(r.gl_objects())
    first = a.read()
    for _ in range(3):
        r.render(scene, view, a)
        assert len(r.gl_objects()) == n
        assert r.stats["direct"]
    assert_array_equal(a.read(), first)
    a.release()
    b = OffscreenTarget.for_renderer(r)
    r.render(scene, view, b)
    assert len(r.gl_objects()) == n           # a's framebuffer released, b's kept
    assert_array_equal(b.read(), first)
    wide = OffscreenTarget.for_renderer(r, 2)  # a viewport of a wider target: copied
    r.render(scene, view.with_viewport((16, 0, 16, 16)), wide)
    assert not r.stats["direct"]
    assert_array_equal(wide.read()[:, 16:], first)
