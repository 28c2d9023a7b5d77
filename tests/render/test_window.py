"""The window cannot open here (no display): it must say so clearly."""

import pytest

from lightamp.render import RenderError
from lightamp.render.window import Window


def test_no_display_gives_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RenderError, match="display"):
        Window(64, 48)


def test_demo_scene_writes_a_png_with_a_visible_beam(gl_ctx, tmp_path):
    import numpy as np
    from PIL import Image

    from lightamp.render.demo_scene import main

    out = main([str(tmp_path / "demo.png"), "--size", "160x120", "--samples", "0"])
    img = np.asarray(Image.open(out)).astype(int)
    assert img.shape == (120, 160, 3)
    assert (img.sum(axis=2) >= 3 * 250).mean() > 0.01   # the amplified pool washes out
    assert img.std() > 10
