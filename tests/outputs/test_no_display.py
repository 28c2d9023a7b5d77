"""The window cannot open here (no display): it must say so clearly."""

import pytest

from lightamp.outputs import Window
from lightamp.render import RenderError


def test_no_display_gives_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RenderError, match="display"):
        Window(64, 48)
