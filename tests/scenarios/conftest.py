"""Fixtures: headless OpenGL available (``gl``), and one small demo run shared by tests."""

import pytest

from lightamp.scenarios import load_config

#: The reduced demo the tests run: 160×120 per eye, 1 s at 10 fps, the pass at 0.5 s.
SMALL = {"display.width": 160, "display.height": 120, "video.duration": 1.0,
         "video.fps": 10, "helicopter.front_time": 0.5}


@pytest.fixture(scope="session")
def gl(gl_ctx):
    """The shared headless context; fails, saying what to install, when none can be made."""
    return gl_ctx


@pytest.fixture(scope="session")
def small_config():
    return load_config(None, SMALL)


@pytest.fixture(scope="session")
def demo_run(gl, small_config, tmp_path_factory):
    """``(out_dir, paths)`` of one reduced demo run."""
    from lightamp.scenarios.demo import run_demo

    out = tmp_path_factory.mktemp("demo") / "out"
    paths = run_demo(small_config, out, progress=False)
    return out, paths
