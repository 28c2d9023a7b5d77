"""Real engines, headless: one Panda3D ShowBase (offscreen buffer on Mesa llvmpipe through
EGL, fixed-function lighting) and pygfx's offscreen canvas (wgpu on Mesa lavapipe)."""

import numpy as np
import pytest

PANDA_SIZE = (96, 64)


@pytest.fixture(scope="session")
def showbase():
    """One ShowBase for the session (Panda3D allows one per process), rendering into an
    offscreen buffer whose colour is copied to RAM each frame (``base.shot()``)."""
    from panda3d.core import GraphicsOutput, Texture, loadPrcFileData

    loadPrcFileData("lightamp-tests", "\n".join([
        "window-type offscreen", f"win-size {PANDA_SIZE[0]} {PANDA_SIZE[1]}",
        "load-display p3headlessgl", "audio-library-name null", "framebuffer-multisample 0",
        "sync-video false", "notify-level warning", "notify-level-device fatal",
        "default-directnotify-level warning"]))
    from direct.showbase.ShowBase import ShowBase

    base = ShowBase()
    tex = Texture("shot")
    base.win.addRenderTexture(tex, GraphicsOutput.RTM_copy_ram)

    def shot() -> np.ndarray:
        """The last rendered frame as ``(H, W, 3)`` uint8 RGB, top row first."""
        img = np.frombuffer(tex.getRamImageAs("RGB"), np.uint8)
        return img.reshape(tex.getYSize(), tex.getXSize(), 3)[::-1].copy()

    base.shot = shot
    base.setBackgroundColor(0, 0, 0, 1)
    yield base
    base.destroy()


@pytest.fixture(autouse=True)
def session_gl_context_current_again(gl_ctx):
    """Panda3D draws with an OpenGL context of its own, and wgpu makes an EGL context
    while it looks for adapters: either leaves its context current on this thread. After
    each test here the session's moderngl context is made current again, as the GL tests
    that use it directly expect (without this, their float and depth textures fail)."""
    yield
    gl_ctx.__enter__()


@pytest.fixture
def panda_root(showbase):
    """A fresh subgraph under ``render`` for one test (lights cleared afterwards)."""
    root = showbase.render.attachNewNode("test-root")
    yield root
    showbase.render.clearLight()
    root.removeNode()
    showbase.cam.reparentTo(showbase.camera)
    showbase.cam.clearTransform()
    showbase.camera.clearTransform()


@pytest.fixture(scope="session")
def gfx_canvas():
    """pygfx's offscreen canvas and renderer (wgpu on Mesa lavapipe); ``shot(scene,
    camera)`` renders one frame and returns ``(H, W, 3)`` uint8 sRGB."""
    import pygfx as gfx
    from rendercanvas.offscreen import RenderCanvas

    canvas = RenderCanvas(size=PANDA_SIZE, pixel_ratio=1)
    renderer = gfx.WgpuRenderer(canvas, pixel_scale=1, ppaa="none")   # pixels as lit

    def shot(draw):
        canvas.request_draw(draw)
        return np.asarray(canvas.draw())[:, :, :3].astype(np.int32)

    return canvas, renderer, shot
