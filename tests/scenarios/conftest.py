"""Fixtures: a check that headless OpenGL works, and one small demo run shared by tests.

Without OpenGL the GL tests are skipped, unless ``LIGHTAMP_REQUIRE_GL`` is set (CI), where
they fail instead.
"""

import os

import pytest

from lightamp.render import RenderError, create_headless_context
from lightamp.scenarios import load_config

#: The reduced demo the tests run: 160×120 per eye, 1 s at 10 fps, the pass at 0.5 s.
SMALL = {"display.width": 160, "display.height": 120, "video.duration": 1.0,
         "video.fps": 10, "helicopter.front_time": 0.5}


@pytest.fixture(scope="session")
def gl():
    """Skips (or fails, with LIGHTAMP_REQUIRE_GL) when no OpenGL context can be made."""
    try:
        ctx = create_headless_context()
    except RenderError as exc:
        if os.environ.get("LIGHTAMP_REQUIRE_GL"):
            pytest.fail(f"LIGHTAMP_REQUIRE_GL is set but no OpenGL context: {exc}")
        pytest.skip(f"no OpenGL context: {exc}")
    ctx.release()
    return True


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
