"""Figure composition: labelled image panels side by side (the paper's Figure 3)."""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray
from PIL import Image, ImageDraw, ImageFont

#: Pixels of margin around and between panels.
MARGIN = 12


@lru_cache(maxsize=8)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    """DejaVu Sans as shipped with matplotlib (always installed here), else Pillow's."""
    try:
        from matplotlib import font_manager

        return ImageFont.truetype(font_manager.findfont("DejaVu Sans"), size)
    except Exception:  # a missing font file falls back to Pillow's bundled one
        return ImageFont.load_default(size)


def panel_boxes(n: int, width: int, height: int, *, label_height: int
                ) -> list[tuple[int, int, int, int]]:
    """Pixel boxes ``(left, top, right, bottom)`` of ``n`` panels of ``width×height`` laid
    out in one row under their labels, as :func:`compose_panels` places them."""
    top = MARGIN + label_height
    return [(MARGIN + i * (width + MARGIN), top, MARGIN + i * (width + MARGIN) + width,
             top + height) for i in range(n)]


def label_height_for(width: int) -> int:
    """Height of the label band above panels ``width`` pixels wide (two text lines)."""
    return 2 * _font_size(width) + 14


def _font_size(width: int) -> int:
    return max(10, min(28, width // 24))


def compose_panels(panels: Sequence[ArrayLike], labels: Sequence[str], *,
                   title: str | None = None) -> tuple[NDArray[np.uint8],
                                                      list[tuple[int, int, int, int]]]:
    """Lay ``panels`` (equal-size ``(H, W, 3)`` uint8 images) out in one row, each under its
    label (``"\\n"`` splits lines), with an optional title line at the bottom.

    Returns the composed RGB image and the panels' boxes in it (see :func:`panel_boxes`).
    """
    imgs = [np.asarray(p) for p in panels]
    if not imgs or len(imgs) != len(labels):
        raise ValueError(f"compose_panels: need as many labels as panels, got {len(labels)} "
                         f"for {len(imgs)}")
    h, w = imgs[0].shape[:2]
    for i, im in enumerate(imgs):
        if im.shape != (h, w, 3) or im.dtype != np.uint8:
            raise ValueError(f"compose_panels: panel {i} must be uint8 {(h, w, 3)}, got "
                             f"{im.dtype} {im.shape}")
    fs = _font_size(w)
    lh = label_height_for(w)
    boxes = panel_boxes(len(imgs), w, h, label_height=lh)
    title_h = (fs + 2 * MARGIN) if title else MARGIN
    size = (boxes[-1][2] + MARGIN, boxes[0][3] + title_h)
    canvas = Image.new("RGB", size, (245, 245, 242))
    draw = ImageDraw.Draw(canvas)
    font = _font(fs)
    for (left, top, _, _), im, text in zip(boxes, imgs, labels, strict=True):
        canvas.paste(Image.fromarray(im, "RGB"), (left, top))
        draw.multiline_text((left + w / 2, top - 6), text, fill=(20, 20, 20), font=font,
                            anchor="md", align="center", spacing=4)
    if title:
        draw.text((size[0] / 2, boxes[0][3] + MARGIN), title, fill=(60, 60, 60),
                  font=_font(max(9, fs - 4)), anchor="ma")
    return np.asarray(canvas), boxes


def save_image(image: ArrayLike, path: str | Path) -> Path:
    """Write an RGB uint8 image as PNG; returns the path."""
    path = Path(path)
    Image.fromarray(np.asarray(image, dtype=np.uint8), "RGB").save(path, format="PNG")
    return path
