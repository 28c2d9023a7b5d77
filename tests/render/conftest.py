"""Renderer fixtures on the shared headless context (``gl_ctx``, tests/conftest.py)."""

import pytest

from lightamp.render import Renderer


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
