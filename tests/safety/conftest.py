"""Synthetic videos with known answers, written as real files (PNG folders, MP4)."""

import imageio.v2 as imageio
import numpy as np
import pytest

from lightamp.safety.rules import SRGB_LUT

#: Tiny frames with the V8's 4:3 aspect.
W, H = 64, 48


def grey(y: float) -> int:
    """The 8-bit sRGB code whose relative luminance is closest to ``y``."""
    return int(np.argmin(np.abs(SRGB_LUT - y)))


def square(hz: float, t: float) -> int:
    """0 then 1, alternating every half period of a ``hz`` square wave."""
    return int(np.floor(2 * hz * t + 1e-9)) % 2


def frames(content, fps: float, seconds: float = 3.0):
    """``content(t) -> (H, W, 3) uint8`` at ``k / fps`` for ``seconds``."""
    return [content(k / fps) for k in range(round(fps * seconds))]


def uniform(code, size=(W, H)):
    c = np.broadcast_to(np.asarray(code, np.uint8), (3,))
    return np.broadcast_to(c, (size[1], size[0], 3)).copy()


@pytest.fixture
def png_folder(tmp_path):
    """``png_folder(frames) -> path`` of a folder of PNG frames f0.png, f1.png, …"""
    count = [0]

    def write(images):
        count[0] += 1
        folder = tmp_path / f"frames{count[0]}"
        folder.mkdir()
        for k, img in enumerate(images):
            imageio.imwrite(folder / f"f{k}.png", img)
        return folder

    return write


@pytest.fixture
def mp4_file(tmp_path):
    """``mp4_file(frames, fps) -> path`` of an H.264 video."""

    def write(images, fps, name="clip.mp4"):
        path = tmp_path / name
        w = imageio.get_writer(path, format="FFMPEG", mode="I", fps=fps, codec="libx264",
                               quality=9, pixelformat="yuv420p", macro_block_size=1,
                               ffmpeg_log_level="error")
        for img in images:
            w.append_data(img)
        w.close()
        return path

    return write
