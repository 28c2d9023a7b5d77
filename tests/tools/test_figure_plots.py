"""Figure composition and the metrics plot, as files."""

import numpy as np
import pytest
from PIL import Image

from lightamp.tools.figure import compose_panels, label_height_for, panel_boxes, save_image
from lightamp.tools.plots import plot_metrics


def test_panels_are_placed_exactly_under_labels(tmp_path):
    rng = np.random.default_rng(0)
    panels = [rng.integers(0, 256, (60, 80, 3), dtype=np.uint8) for _ in range(3)]
    image, boxes = compose_panels(panels, ["one", "two\nlines", "three"], title="a title")
    assert boxes == panel_boxes(3, 80, 60, label_height=label_height_for(80))
    for (left, top, right, bottom), p in zip(boxes, panels, strict=True):
        assert np.array_equal(image[top:bottom, left:right], p)
        band = image[top - label_height_for(80) + 2:top - 2, left:right]
        assert (band < 128).any(), "label text is drawn above each panel"
    path = save_image(image, tmp_path / "fig.png")
    with Image.open(path) as im:
        assert im.size == (image.shape[1], image.shape[0])


def test_compose_rejects_mismatched_input():
    p = np.zeros((4, 4, 3), np.uint8)
    with pytest.raises(ValueError, match="labels"):
        compose_panels([p, p], ["only one"])
    with pytest.raises(ValueError, match="panel 1"):
        compose_panels([p, np.zeros((5, 4, 3), np.uint8)], ["a", "b"])


def test_plot_metrics_writes_a_png(tmp_path):
    t = np.linspace(0, 2, 21)
    rows = [{"t": x, "lamp_base": 5.0, "lamp_effective": 5 + 11 * np.exp(-(x - 1) ** 2),
             "lum_fovea": 0.5 * np.exp(-(x - 1) ** 2), "lum_periphery": 0.05,
             "saturated": 0.03 * np.exp(-(x - 1) ** 2)} for x in t]
    path = plot_metrics(rows, tmp_path / "m.png")
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size[0] > 400
        px = np.asarray(im.convert("RGB"))
    assert px.std() > 10       # not a blank canvas
    with pytest.raises(ValueError, match="no rows"):
        plot_metrics([], tmp_path / "empty.png")
