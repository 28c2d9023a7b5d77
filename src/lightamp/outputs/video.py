"""A video target: each frame the renderer drew, encoded into an H.264 file (imageio with
its ffmpeg)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import moderngl
import numpy as np
from numpy.typing import NDArray

from .offscreen import OffscreenTarget


def even(img: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """Pad to even width and height (H.264 in yuv420p needs them), repeating the edge."""
    h, w = img.shape[:2]
    if h % 2 == 0 and w % 2 == 0:
        return img
    return np.pad(img, ((0, h % 2), (0, w % 2), (0, 0)), mode="edge")


class VideoTarget(OffscreenTarget):
    """An 8-bit offscreen image of ``width × height`` whose contents :meth:`write` appends
    to the video at ``path`` (``fps`` frames per second, H.264, yuv420p; odd sizes are
    padded by one edge pixel). Close it (or use it as a context manager) to finish the
    file.
    """

    def __init__(self, ctx: moderngl.Context, path: Path | str, width: int, height: int, *,
                 fps: float = 30.0, quality: float = 8.0) -> None:
        import imageio.v2 as imageio

        super().__init__(ctx, width, height, dtype="f1")
        self.path = Path(path)
        self.frames = 0
        try:
            self._writer = imageio.get_writer(
                self.path, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                quality=quality, pixelformat="yuv420p", macro_block_size=1,
                ffmpeg_log_level="error")
        except Exception:
            super().release()
            raise

    def write(self) -> NDArray[Any]:
        """Append the current image as the next frame; returns it (``(H, W, 3)`` uint8,
        row 0 at the top), e.g. for measurements."""
        img = self.read()
        self._writer.append_data(even(img))
        self.frames += 1
        return img

    def release(self) -> None:
        """Finish the file and free the GL objects (idempotent)."""
        writer, self._writer = getattr(self, "_writer", None), None
        if writer is not None:
            writer.close()
        super().release()
