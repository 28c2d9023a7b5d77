"""Swapchain formats: which one is asked for, and how display values go into it."""

import numpy as np
import pytest
from numpy.testing import assert_allclose

from lightamp.outputs.openxr.formats import (
    GL_DEPTH24_STENCIL8,
    GL_DEPTH_COMPONENT16,
    GL_DEPTH_COMPONENT24,
    GL_DEPTH_COMPONENT32F,
    GL_RGBA8,
    GL_RGBA16F,
    GL_SRGB8_ALPHA8,
    choose_color_format,
    choose_depth_format,
    format_name,
    srgb_to_linear,
)

#: What Monado's null compositor (v25.1) offered an OpenGL session here, in its order:
#: RGBA16, RGBA16F, SRGB8_ALPHA8, RGBA8, then depth 32F, 16, 24+S8, 32F+S8.
MONADO = [0x805B, GL_RGBA16F, GL_SRGB8_ALPHA8, GL_RGBA8, GL_DEPTH_COMPONENT32F,
          GL_DEPTH_COMPONENT16, GL_DEPTH24_STENCIL8, 0x8CAD]


def test_srgb_is_preferred_and_written_as_is():
    assert choose_color_format(MONADO) == (GL_SRGB8_ALPHA8, "srgb")


def test_linear_formats_get_decoded_values():
    assert choose_color_format([GL_RGBA8, GL_RGBA16F]) == (GL_RGBA16F, "linear")
    assert choose_color_format([GL_RGBA8]) == (GL_RGBA8, "linear")


def test_no_usable_format_names_what_was_offered():
    with pytest.raises(ValueError, match=r"offered: 0x1234, DEPTH_COMPONENT16"):
        choose_color_format([0x1234, GL_DEPTH_COMPONENT16])


def test_depth_preference():
    assert choose_depth_format(MONADO) == GL_DEPTH_COMPONENT32F   # no 24-bit offered there
    assert choose_depth_format([GL_DEPTH_COMPONENT16, GL_DEPTH_COMPONENT24]) == \
        GL_DEPTH_COMPONENT24
    assert choose_depth_format([GL_RGBA8]) is None
    assert format_name(GL_SRGB8_ALPHA8) == "SRGB8_ALPHA8"


def test_srgb_curve():
    # IEC 61966-2-1: 0.5 encoded is 0.2140 linear; the toe is linear below 0.04045
    assert_allclose(srgb_to_linear([0.0, 0.04045, 0.5, 1.0]),
                    [0.0, 0.04045 / 12.92, 0.21404114, 1.0], rtol=1e-6)
    x = np.linspace(0, 1, 101)
    assert np.all(np.diff(srgb_to_linear(x)) > 0)
