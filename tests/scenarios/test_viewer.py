"""The interactive viewer cannot run here; without a display it must say so clearly."""

import pytest

from lightamp.scenarios import NoDisplayError, load_config, run_viewer


def test_no_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(NoDisplayError, match="needs a display, and there is none"):
        run_viewer(load_config(None))
