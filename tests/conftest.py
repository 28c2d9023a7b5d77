"""Shared fixtures: a real headless OpenGL context (EGL; Mesa llvmpipe here, a GPU elsewhere).

Without OpenGL the GL tests are skipped, unless ``LIGHTAMP_REQUIRE_GL`` is set (CI), where
they fail instead: CI must never pass with its GL tests skipped.
"""

import os

import pytest

from lightamp.render import RenderError, create_headless_context


@pytest.fixture(scope="session")
def gl_ctx():
    """One moderngl context for the whole session, released at its end."""
    try:
        ctx = create_headless_context()
    except RenderError as exc:
        if os.environ.get("LIGHTAMP_REQUIRE_GL"):
            pytest.fail(f"LIGHTAMP_REQUIRE_GL is set but no OpenGL context: {exc}")
        pytest.skip(f"no OpenGL context: {exc}")
    yield ctx
    ctx.release()


def pytest_collection_modifyitems(config, items):
    """Run the window tests (GLX on Xvfb) before anything makes an EGL context.

    With Mesa, a GLX context made after an EGL one in the same process fails
    (``X_GLXMakeCurrent: BadAccess``, and Xlib then exits the process); GLX first, then
    EGL, works. A real ``lightamp view`` makes only its window's context.
    """
    items.sort(key=lambda item: "tests/window/" not in item.nodeid.replace("\\", "/"))
