"""The three terms of docs/method.md, checked against values worked out by hand."""

import math

import numpy as np
from numpy.testing import assert_allclose

from lightamp.core import terms

EYE = np.zeros(3)
GAZE = np.array([0.0, 0.0, -1.0])


def test_fovea_radius_default():
    assert_allclose(terms.fovea_radius(), 0.13165, atol=1e-5)


def test_orientation_term_cosine_and_clamp():
    d = np.array([[0, 0, 1.0], [0, 0, -1.0], [0, math.sin(0.5), math.cos(0.5)]])
    assert_allclose(terms.orientation_term(d, GAZE), [1.0, 0.0, math.cos(0.5)])


def test_screen_center_term_regularised():
    s_f = terms.fovea_radius()
    # On the axis, inside the fovea, at its edge, at 2·s_f, at 89°, behind, at the eye.
    p = np.array([
        [0, 0, -5.0],
        [0.5 * s_f, 0, -1.0],
        [s_f, 0, -1.0],
        [2 * s_f, 0, -1.0],
        [math.tan(math.radians(89)), 0, -1.0],
        [0, 1, 3.0],
        [0, 0, 0.0],
        [1, 0, 0.0],
    ])
    expected = [1, 1, 1, 0.5, s_f / math.tan(math.radians(89)), 0, 0, 0]
    assert_allclose(terms.screen_center_term(p, EYE, GAZE), expected, atol=1e-12)


def test_screen_center_term_depends_on_angle_not_distance():
    near = terms.screen_center_term([[0.3, 0, -1.0]], EYE, GAZE)
    far = terms.screen_center_term([[30.0, 0, -100.0]], EYE, GAZE)
    assert_allclose(near, far)


def test_inverse_screen_distance_caps_at_fovea():
    s_f = terms.fovea_radius()
    got = terms.inverse_screen_distance([[0, 0, -1.0], [0.5, 0, -1.0]], EYE, GAZE, s_f)
    assert_allclose(got, [1 / s_f, 2.0])


def test_beam_line_term_linear_between_dmin_dmax():
    # Beam along +X from the origin; eye at height h above it.
    p = np.zeros((5, 3))
    d = np.tile([1.0, 0, 0], (5, 1))
    heights = [0.5, 1.0, 5.5, 10.0, 20.0]
    got = [terms.beam_line_term(p[:1], d[:1], [3.0, h, 0.0])[0] for h in heights]
    assert_allclose(got, [1.0, 1.0, 0.5, 0.0, 0.0])


def test_beam_distance_behind_lamp_is_distance_to_lamp():
    got = terms.beam_distance([[0, 0, 0.0]], [[1.0, 0, 0]], [-3.0, 4.0, 0.0])
    assert_allclose(got, [5.0])
