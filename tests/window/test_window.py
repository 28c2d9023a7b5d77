"""outputs.Window on a real X server (Xvfb, Mesa llvmpipe through GLX)."""

import os
import time

import glfw
import moderngl
import numpy as np
import pytest

from lightamp.outputs import Window, letterbox
from lightamp.render import RenderError


def _poll_until(win, done, timeout_s=3.0):
    deadline = time.monotonic() + timeout_s
    while not done() and time.monotonic() < deadline:
        win.poll()
        time.sleep(0.01)
    return done()


def test_context_is_opengl_33_core_or_newer(display):
    with Window(64, 48, vsync=False) as win:
        assert win.ctx.version_code >= 330
        assert win.size == (64, 48) == win.window_size


def test_an_image_round_trips_through_the_window(display):
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, (48, 64, 3), dtype=np.uint8)
    with Window(64, 48, vsync=False) as win:
        win.draw(img)
        back = win.read()
    assert back.shape == img.shape
    assert np.abs(back.astype(int) - img).max() <= 1          # row 0 at the top, 1:1


def test_resized_window_scales_to_the_framebuffer_with_bars(display):
    img = np.zeros((48, 64, 3), np.uint8)
    img[:, :32] = (255, 0, 0)                                  # left red, right blue
    img[:, 32:] = (0, 0, 255)
    with Window(64, 48, vsync=False) as win:
        glfw.set_window_size(win.handle, 256, 96)
        assert _poll_until(win, lambda: win.size == (256, 96))
        win.show(img)            # Mesa takes the new drawable size at a swap, as in a loop
        win.draw(img)
        back = win.read().astype(int)
    x, y, w, h = letterbox((64, 48), (256, 96))
    assert (x, y, w, h) == (64, 0, 128, 96)                    # scaled ×2, bars left and right
    assert back[:, :60].max() == 0 and back[:, 196:].max() == 0
    assert (back[:, 68:124] == (255, 0, 0)).all() and (back[:, 132:188] == (0, 0, 255)).all()


def test_a_framebuffer_is_shown_resolved_and_upright(display):
    with Window(64, 48, vsync=False) as win:
        ctx = win.ctx
        rb = ctx.renderbuffer((64, 48), 4, samples=4)
        fbo = ctx.framebuffer(color_attachments=[rb])
        fbo.use()
        fbo.clear(0.0, 1.0, 0.0, 1.0)
        fbo.clear(1.0, 1.0, 1.0, 1.0, viewport=(0, 0, 64, 8))  # GL rows 0–7: the bottom
        win.draw(fbo)
        back = win.read().astype(int)
        fbo.release()
        rb.release()
    assert (back[:40] == (0, 255, 0)).all() and (back[40:] == 255).all()


def test_x_server_key_events_reach_the_queue(display, xinput):
    with Window(64, 48, vsync=False) as win:
        assert xinput.wait_for_focus(5.0)
        win.poll()
        win.key_events()
        xinput.key("space", True)
        assert _poll_until(win, lambda: win.is_held(glfw.KEY_SPACE))
        xinput.key("space", False)
        assert _poll_until(win, lambda: not win.is_held(glfw.KEY_SPACE))
        events = win.key_events()
    assert events == [(glfw.KEY_SPACE, glfw.PRESS), (glfw.KEY_SPACE, glfw.RELEASE)]


def test_injected_keys_share_the_queue_and_bad_images_are_refused(display):
    with Window(32, 24, vsync=False) as win:
        win.inject_key(glfw.KEY_W)
        assert win.is_held(glfw.KEY_W)
        win.inject_key(glfw.KEY_W, glfw.RELEASE)
        assert not win.is_held(glfw.KEY_W)
        assert win.key_events() == [(glfw.KEY_W, glfw.PRESS), (glfw.KEY_W, glfw.RELEASE)]
        assert win.key_events() == []
        with pytest.raises(ValueError, match=r"\(H, W, 3\) uint8"):
            win.draw(np.zeros((24, 32, 3), np.float32))
        win.request_close()
        assert win.should_close


def unserved_display() -> str:
    """A display number no X server listens on here."""
    n = next(i for i in range(500, 1000) if not os.path.exists(f"/tmp/.X11-unix/X{i}")
             and not os.path.exists(f"/tmp/.X{i}-lock"))
    return f":{n}"


def test_an_unreachable_display_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("DISPLAY", unserved_display())
    with pytest.raises(RenderError, match="Failed to open display"):
        Window(32, 24)


def test_close_frees_and_is_idempotent(display):
    win = Window(32, 24, vsync=False)
    win.draw(np.zeros((24, 32, 3), np.uint8))
    assert isinstance(win.ctx, moderngl.Context)
    win.close()
    win.close()
    assert win.handle is None
