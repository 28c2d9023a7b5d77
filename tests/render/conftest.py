"""GL fixtures: a real headless EGL context (Mesa llvmpipe here, a GPU elsewhere).

Without OpenGL the GL tests are skipped, unless ``LIGHTAMP_REQUIRE_GL`` is set (CI), where
they fail instead.
"""

import os

import pytest

from lightamp.render import Renderer, RenderError, create_headless_context


@pytest.fixture(scope="session")
def gl_ctx():
    try:
        ctx = create_headless_context()
    except RenderError as exc:
        if os.environ.get("LIGHTAMP_REQUIRE_GL"):
            pytest.fail(f"LIGHTAMP_REQUIRE_GL is set but no OpenGL context: {exc}")
        pytest.skip(f"no OpenGL context: {exc}")
    yield ctx
    ctx.release()


@pytest.fixture
def make_renderer(gl_ctx):
    """``make_renderer(w, h, **kwargs)``: renderers on the shared context, closed after."""
    made = []

    def make(width, height, **kwargs):
        kwargs.setdefault("ctx", gl_ctx)
        r = Renderer(width, height, **kwargs)
        made.append(r)
        return r

    yield make
    for r in made:
        r.close()
