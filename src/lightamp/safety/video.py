"""Frames from a video file (anything ffmpeg reads) or a folder of PNG frames, and the
analysis of them with the convention a user asks for.

Every problem with the input (missing or unreadable file, no frames, no or zero fps,
frames of different sizes, a field of view no 10° field fits in) raises one
:class:`FlashInputError` whose message names the item and the problem.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from lightamp.core.hmd import get_profile

from .analyser import FlashReport, FrameFlash, analyse_frames
from .fields import (
    FieldError,
    FieldGeometry,
    flat_fields,
    hmd_fields,
    tan_extents_from_fov,
    tan_extents_of,
)


class FlashInputError(ValueError):
    """Bad input to the analyser; the message is one line naming the problem."""


@dataclass
class FrameSource:
    """An opened input: ``frames`` (an iterator of ``(H, W, 3)`` arrays), ``fps``,
    ``count`` (frames, if known) and ``size`` ``(width, height)``."""

    path: Path
    frames: Iterator[NDArray]
    fps: float
    count: int | None
    size: tuple[int, int]


def _check_fps(fps: float | None, path: Path) -> float:
    try:
        value = float(fps)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise FlashInputError(f"{path}: frame rate {fps!r} is not a number") from None
    if not (math.isfinite(value) and value > 0):
        raise FlashInputError(f"{path}: frame rate must be a finite number > 0, got {fps!r}")
    return value


def _rgb(frame: NDArray, where: str) -> NDArray:
    """A frame as ``(H, W, 3)`` uint8 or float: grey expanded, alpha dropped."""
    a = np.asarray(frame)
    if a.ndim == 2:
        a = np.repeat(a[..., None], 3, axis=2)
    if a.ndim != 3 or a.shape[2] not in (1, 3, 4):
        raise FlashInputError(f"{where}: not an RGB image (shape {a.shape})")
    if a.shape[2] == 1:
        a = np.repeat(a, 3, axis=2)
    a = a[..., :3]
    if a.dtype == np.uint8:
        return a
    if a.dtype == np.uint16:
        return a.astype(np.float64) / 65535.0
    if np.issubdtype(a.dtype, np.floating):
        if not np.isfinite(a).all():
            raise FlashInputError(f"{where}: non-finite pixel values")
        return a
    raise FlashInputError(f"{where}: unsupported pixel type {a.dtype}")


def _natural_key(p: Path) -> list:
    return [int(s) if s.isdigit() else s for s in re.split(r"(\d+)", p.name)]


def open_frames(path: str | Path, fps: float | None = None) -> FrameSource:
    """Open a video file or a folder of ``*.png`` frames (sorted by name, numbers
    numerically; ``fps`` required). For a video, ``fps`` overrides its own rate."""
    path = Path(path)
    if path.is_dir():
        files = sorted((p for p in path.iterdir() if p.suffix.lower() == ".png"),
                       key=_natural_key)
        if not files:
            raise FlashInputError(f"{path}: folder has no PNG frames")
        if fps is None:
            raise FlashInputError(f"{path}: a folder of PNG frames needs its frame rate "
                                  f"(--fps)")
        rate = _check_fps(fps, path)
        first = _read_png(files[0])
        size = (first.shape[1], first.shape[0])

        def frames() -> Iterator[NDArray]:
            yield first
            for f in files[1:]:
                img = _read_png(f)
                if (img.shape[1], img.shape[0]) != size:
                    raise FlashInputError(f"{f}: frame is {img.shape[1]}×{img.shape[0]}, "
                                          f"the first was {size[0]}×{size[1]}")
                yield img

        return FrameSource(path, frames(), rate, len(files), size)
    if not path.exists():
        raise FlashInputError(f"{path}: no such file or folder")
    return _open_video(path, fps)


def _open_video(path: Path, fps: float | None) -> FrameSource:
    """A video through ffmpeg (imageio-ffmpeg's ``read_frames``): raw ``rgb24`` frames
    at full resolution on a pipe, each viewed in place as an ``(H, W, 3)`` array.

    ffmpeg decodes in its own process (its own threads), so decoding overlaps the
    analysis. Full resolution on purpose: asking ffmpeg for the sampling grid alone
    changes the pixels (its scaler converts colour by another path) and saves no time,
    the decoder being the bottleneck (docs/safety.md, "Reading video")."""
    import imageio_ffmpeg

    try:
        stream = imageio_ffmpeg.read_frames(str(path), pix_fmt="rgb24")
        meta = next(stream)
        width, height = (int(v) for v in meta["size"])
        first = next(stream, None)
    except Exception as exc:  # noqa: BLE001 - ffmpeg's failures come as many kinds
        raise FlashInputError(f"{path}: cannot read as a video: {_ffmpeg_reason(exc)}"
                              ) from None
    try:
        if first is None:
            raise FlashInputError(f"{path}: video has no frames")
        rate = _check_fps(meta.get("fps") if fps is None else fps, path)
    except FlashInputError:
        stream.close()                                     # ffmpeg ends now, not at exit
        raise
    duration = meta.get("duration")
    count = None
    if isinstance(duration, int | float) and math.isfinite(duration) and duration > 0:
        count = max(1, round(duration * float(meta.get("fps") or rate)))

    def frames() -> Iterator[NDArray]:
        k = 0
        try:
            data: bytes | None = first
            while data is not None:
                if len(data) != width * height * 3:
                    raise FlashInputError(f"{path}: frame {k} is cut short "
                                          f"({len(data)} bytes)")
                yield np.frombuffer(data, np.uint8).reshape(height, width, 3)
                k += 1
                try:
                    data = next(stream, None)
                except Exception as exc:  # noqa: BLE001
                    raise FlashInputError(f"{path}: frame {k} cannot be decoded: "
                                          f"{_ffmpeg_reason(exc)}") from None
        finally:
            stream.close()

    return FrameSource(path, frames(), rate, count, (width, height))


def _ffmpeg_reason(exc: BaseException) -> str:
    """One line from an imageio-ffmpeg error: ffmpeg's own last message, where it gave one."""
    head, _, log = str(exc).partition("=== stderr ===")
    lines = [ln.strip() for ln in log.splitlines() if ln.strip()]
    reason = re.sub(r"^\[[^\]]*\]\s*", "", lines[-1]) if lines else _first_sentence(head)
    return reason[:200] or type(exc).__name__


def _first_sentence(text: str) -> str:
    line = text.strip().splitlines()[0] if text.strip() else ""
    head, dot, _ = line.partition(". ")
    return (head + dot.strip()) if dot else line


def _read_png(path: Path) -> NDArray:
    import imageio.v2 as imageio

    try:
        return _rgb(imageio.imread(path), str(path))
    except FlashInputError:
        raise
    except Exception as exc:  # noqa: BLE001
        raise FlashInputError(f"{path}: cannot read PNG: {str(exc).strip()[:120]}") from None


def field_geometry(width: int, height: int, *, fov_deg: tuple[float, float] | None = None,
                   hmd: str | None = None, stride: int | None = None) -> FieldGeometry:
    """The 10° fields for frames of ``width × height``: the HMD convention from
    ``fov_deg`` (horizontal, vertical degrees) or an HMD profile name, else flat."""
    if fov_deg is not None and hmd is not None:
        raise FlashInputError("give a field of view or an HMD profile, not both")
    try:
        if hmd is not None:
            try:
                p = get_profile(hmd)
            except ValueError as exc:
                raise FlashInputError(f"--hmd: {exc}") from None
            return hmd_fields(width, height, tan_extents_of(p.fov), stride=stride,
                              name=p.name)
        if fov_deg is not None:
            h, v = fov_deg
            return hmd_fields(width, height, tan_extents_from_fov(h, v), stride=stride)
        return flat_fields(width, height, stride=stride)
    except FieldError as exc:
        raise FlashInputError(f"field of view: {exc}") from None


def analyse_video(path: str | Path, *, fps: float | None = None,
                  fov_deg: tuple[float, float] | None = None, hmd: str | None = None,
                  stride: int | None = None,
                  on_frame: Callable[[FrameFlash], None] | None = None,
                  on_open: Callable[[FrameSource], None] | None = None) -> FlashReport:
    """Open ``path`` (see :func:`open_frames`) and analyse it (see :func:`field_geometry`
    for the convention). ``on_open(source)`` is called once opened (to size a progress
    bar), ``on_frame(result)`` after each frame."""
    source = open_frames(path, fps)
    geometry = field_geometry(*source.size, fov_deg=fov_deg, hmd=hmd, stride=stride)
    if on_open is not None:
        on_open(source)
    return analyse_frames(source.frames, source.fps, geometry, on_frame=on_frame)
