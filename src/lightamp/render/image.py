"""Images to files: PNG through Pillow."""

from __future__ import annotations

from os import PathLike
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.checks import naming_path


def to_uint8(image: ArrayLike) -> NDArray[np.uint8]:
    """``(H, W, 3|4)`` uint8 from uint8 (unchanged) or float in [0, 1] (clamped, rounded)."""
    a = np.asarray(image)
    if a.ndim != 3 or a.shape[2] not in (3, 4):
        raise ValueError(f"image must be (H, W, 3) or (H, W, 4), got shape {a.shape}")
    if a.dtype == np.uint8:
        return a
    if not np.issubdtype(a.dtype, np.floating):
        raise ValueError(f"image must be uint8 or float, got {a.dtype}")
    if not np.all(np.isfinite(a)):
        raise ValueError("image has non-finite values")
    return np.round(np.clip(a, 0.0, 1.0) * 255.0).astype(np.uint8)


def save_png(image: ArrayLike, path: str | PathLike[str]) -> Path:
    """Write an image (row 0 at the top) as PNG; float images are taken as [0, 1].

    Atomic: the PNG goes to a temporary file beside ``path``, renamed over it when whole.
    """
    import os
    import tempfile

    from PIL import Image

    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    pixels = Image.fromarray(to_uint8(image))
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", suffix=".tmp", dir=out.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            pixels.save(f, format="PNG")
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, out)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise naming_path(exc, out) from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return out
