"""The terms picture in docs/method.md: curves from the core's term functions, and its PNG."""

import math

import numpy as np
from PIL import Image

from lightamp.tools.plots import plot_terms, term_curves


def _at(curves, x_key, y_key, x):
    i = int(np.argmin(np.abs(curves[x_key] - x)))
    assert abs(curves[x_key][i] - x) < 1e-9
    return curves[y_key][i]


def test_the_curves_are_the_method_s_terms():
    c = term_curves()
    s_f = math.tan(math.radians(7.5))
    assert _at(c, "angle_deg", "A", 0.0) == 1.0
    assert math.isclose(_at(c, "angle_deg", "A", 60.0), 0.5, abs_tol=1e-12)
    assert _at(c, "angle_deg", "D_screen", 5.0) == 1.0            # inside the fovea
    assert math.isclose(_at(c, "angle_deg", "D_screen", 30.0),
                        s_f / math.tan(math.radians(30.0)), rel_tol=1e-9)
    assert _at(c, "dist_m", "D_beam", 0.5) == 1.0
    assert math.isclose(_at(c, "dist_m", "D_beam", 5.5), 0.5, abs_tol=1e-12)
    assert _at(c, "dist_m", "D_beam", 11.0) == 0.0
    # the paper's helicopter lamp: 16 into the eyes, 7.5 and 5 across the view
    assert math.isclose(_at(c, "dist_m", "helicopter_into", 0.5), 16.0, abs_tol=1e-9)
    assert math.isclose(_at(c, "dist_m", "helicopter_across", 5.5), 7.5, abs_tol=1e-9)
    assert math.isclose(_at(c, "dist_m", "helicopter_across", 12.0), 5.0, abs_tol=1e-9)


def test_plot_terms_writes_a_png(tmp_path):
    path = plot_terms(tmp_path / "terms.png")
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == (900, 360)
        pixels = np.asarray(im.convert("RGB"))
    assert pixels.std() > 10                                       # not a blank image
