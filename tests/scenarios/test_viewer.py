"""The interactive viewer cannot run here; without a display it must say so clearly."""

import numpy as np
import pytest

from lightamp.scenarios import NoDisplayError, load_config, run_viewer


def test_no_display_is_a_clear_error(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(NoDisplayError, match="needs a display, and there is none"):
        run_viewer(load_config(None))


@pytest.fixture
def session(gl, small_config):
    from lightamp.render import create_headless_context
    from lightamp.scenarios.viewer_app import ViewerSession

    ctx = create_headless_context()
    s = ViewerSession(small_config, ctx)
    yield s
    s.close()
    ctx.release()


def test_session_renders_and_toggles(session):
    # The session starts looking at where the helicopter passes; step to the pass.
    f = session.config.helicopter.front_time
    session.frame(f)
    mono = session.image()
    assert mono.shape == (120, 320, 3) and mono.dtype == np.uint8
    assert mono[:, :40].max() == 0 and mono[:, 40:280].max() > 0      # mono, centred
    lit = session.scenario.lamp.effective
    session.toggle("amplified")
    session.frame(0.0)
    assert session.scenario.lamp.effective == 5.0 < lit
    session.toggle("stereo")
    session.frame(0.0)
    stereo = session.image()
    assert stereo[:, :160].max() > 0 and stereo[:, 160:].max() > 0
    session.toggle("mode")
    session.frame(0.0)
    assert session.mode == "hdr" and session.image().dtype == np.uint8
    session.toggle("paused")
    t = session.t
    session.frame(0.5)
    assert session.t == t
    assert "amplification off" in session.title()
    with pytest.raises(ValueError, match="unknown"):
        session.toggle("fog")


def test_session_mouse_and_keys_move_the_head(session):
    yaw, pitch = session.head.yaw, session.head.pitch
    pos = session.head.position.copy()
    session.frame(1.0, look=(100.0, -50.0), move=(1.0, 0.0, 0.0))
    assert session.head.yaw < yaw and session.head.pitch > pitch     # right and up
    assert np.linalg.norm(session.head.position - pos) == pytest.approx(1.5)
    assert session.scenario.head.position == pytest.approx(session.head.position)
