"""The 10° fields: flat convention scaled with the frame, HMD fields in angle."""

import math

import numpy as np
import pytest

from lightamp.core import Fov, Head, get_profile
from lightamp.safety.fields import (
    FieldError,
    flat_fields,
    hmd_fields,
    tan_extents_from_fov,
    tan_extents_from_projection,
    tan_extents_of,
)


def box_sizes(g):
    """``(w, h, x0, y0)`` in grid cells of every field."""
    (y0, y1), (x0, x1) = g.spans()
    return x1 - x0, y1 - y0, x0, y0


def test_flat_field_is_341_by_256_of_1024_by_768_scaled():
    g = flat_fields(1024, 768, stride=1)
    w, h, x0, y0 = box_sizes(g)
    assert set(w) == {341} and set(h) == {256}
    assert x0.min() == 0 and (x0 + w).max() == 1024 and (y0 + h).max() == 768
    g = flat_fields(640, 480, stride=1)
    assert g.field_px == (213, 160) and "213×160 px of 640×480" in g.description


def test_hmd_field_spans_10_degrees_and_grows_toward_the_edges():
    p = get_profile("v8")
    g = hmd_fields(640, 480, tan_extents_from_fov(p.h_fov_deg, p.v_fov_deg), stride=1)
    focal = 320 / math.tan(math.radians(p.h_fov_deg) / 2)          # px per tangent unit
    expected = 2 * focal * math.tan(math.radians(5))
    w, h, x0, _ = box_sizes(g)
    centre = np.argmin(np.abs(x0 + w / 2 - 320) + np.abs(h - h.min()))
    assert w.min() == pytest.approx(expected, abs=1.5)
    assert w.max() > w.min() + 4                    # an edge field covers more pixels
    assert w[centre] == pytest.approx(expected, abs=1.5)
    # Shares are of solid angle: the weights fall toward the corners as cos³.
    wts = g.weights
    assert wts[240, 320] == pytest.approx(1.0, abs=1e-3) and wts[0, 0] < 0.75


def test_extents_from_a_views_projection_match_its_fov():
    head = Head.looking((0, 1.7, 0), (0, 0, -1))
    p = get_profile("5dt800")
    ext = tan_extents_from_projection(p.view(head).projection())
    np.testing.assert_allclose(ext, tan_extents_from_fov(p.h_fov_deg, p.v_fov_deg))
    np.testing.assert_allclose(ext, tan_extents_of(p.fov))
    # Off-axis (converging) eyes: asymmetric extents, same width.
    left_eye = get_profile("v8").views(head, convergence_m=2.0)[0]
    left = tan_extents_from_projection(left_eye.projection())
    assert left[1] - left[0] == pytest.approx(2 * get_profile("v8").tan_half_fov[0])
    assert left[0] != -left[1]
    # An OpenXR-style asymmetric field of view, as four angles.
    fov = Fov(-0.9, 0.75, 0.8, -0.85)
    np.testing.assert_allclose(tan_extents_of(fov), np.tan([-0.9, 0.75, -0.85, 0.8]))
    with pytest.raises(FieldError, match="too small"):
        tan_extents_of(Fov(-0.05, 0.05, 0.5, -0.5))


@pytest.mark.parametrize("fov", [(0.0, 30.0), (9.0, 30.0), (60.0, 180.0), (math.nan, 40.0),
                                 (-30.0, 20.0)])
def test_absurd_fields_of_view_are_refused(fov):
    with pytest.raises(FieldError, match="field of view"):
        tan_extents_from_fov(*fov)


def test_box_sums_are_sums_over_each_field():
    g = flat_fields(96, 72, stride=1)
    rng = np.random.default_rng(0)
    plane = rng.random(g.grid_shape)
    sums = g.box_sums(plane[None])[0]
    w, h, x0, y0 = box_sizes(g)
    direct = [plane[b:b + hh, a:a + ww].sum() for a, b, ww, hh in zip(x0, y0, w, h,
                                                                      strict=True)]
    np.testing.assert_allclose(sums, direct)
