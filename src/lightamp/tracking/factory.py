"""Pose sources from one-line specs (for the CLI), and recording a session to a trace.

Specs accepted by :func:`open_source`:

=================================  ==================================================
``trace:FILE`` or ``FILE.csv``     replay a trace file (:class:`TraceSource`)
``opentrack``                      OpenTrack UDP on 127.0.0.1:4242
``opentrack:PORT``                 … on 127.0.0.1:PORT
``opentrack:HOST:PORT``            … on HOST:PORT (``0.0.0.0`` listens on all
                                   interfaces: only do that on a trusted network)
``still``                          a head at rest at standing eye height, looking −Z
``look-around``                    the demo's scripted "look around, catch the beam"
=================================  ==================================================
"""

from __future__ import annotations

import logging
import math
import os
import time
from collections.abc import Callable
from pathlib import Path

from numpy.typing import ArrayLike

from .base import PoseSource, SourceStats
from .filters import BETA, D_CUTOFF_HZ, MIN_CUTOFF_HZ, FilteredSource
from .opentrack import OpenTrackReceiver, parse_address
from .scripted import Keyframe, ScriptedMotion, look_around
from .trace import TraceRecorder, TraceSource

log = logging.getLogger("lightamp.tracking")

#: The demo's head motion: (t s, yaw °, pitch °): glance left, up at the sky, then right.
LOOK_AROUND_TARGETS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0), (2.0, 35.0, 5.0), (4.0, 10.0, 25.0), (6.0, -30.0, 15.0),
    (8.0, -5.0, 30.0), (10.0, 0.0, 0.0),
)


def open_source(spec: str, *, filter: bool = False, min_cutoff: float = MIN_CUTOFF_HZ,
                beta: float = BETA, d_cutoff: float = D_CUTOFF_HZ,
                origin: ArrayLike = (0.0, 1.7, 0.0)) -> PoseSource:
    """Open a pose source from a spec string (table in the module docstring).

    Parameters
    ----------
    spec
        what to open.
    filter
        wrap it in a One Euro :class:`FilteredSource` with ``min_cutoff``, ``beta``,
        ``d_cutoff``.
    origin
        head position (world metres) for ``opentrack`` (the tracker's zero),
        ``still`` and ``look-around``.

    Raises
    ------
    ValueError
        An unknown spec, a bad address, or a malformed trace (:class:`TraceError`).
    OSError
        The OpenTrack port cannot be opened.
    """
    if not isinstance(spec, str) or not spec.strip():
        raise ValueError(f"pose source: empty spec {spec!r}; use trace:FILE, "
                         f"opentrack[:HOST:PORT], still or look-around")
    kind, _, rest = spec.strip().partition(":")
    source: PoseSource
    if kind == "trace":
        if not rest:
            raise ValueError("pose source 'trace:': give a file, e.g. trace:session.csv")
        source = TraceSource(rest)
    elif kind == "opentrack":
        host, port = parse_address(rest or None)
        source = OpenTrackReceiver(host, port, origin=origin)
    elif kind == "still" and not rest:
        source = ScriptedMotion([Keyframe(t=0.0, position=origin,
                                          orientation=(0.0, 0.0, 0.0, 1.0))])
    elif kind == "look-around" and not rest:
        source = look_around(LOOK_AROUND_TARGETS, position=origin, dwell_s=0.5)
    elif spec.lower().endswith(".csv") or os.path.isfile(spec):
        source = TraceSource(spec)
    else:
        raise ValueError(f"pose source {spec!r}: unknown; use trace:FILE, "
                         f"opentrack[:HOST:PORT], still or look-around")
    if filter:
        source = FilteredSource(source, min_cutoff=min_cutoff, beta=beta, d_cutoff=d_cutoff)
    return source


#: Most poses one recording may hold: they are kept in memory until saved, about 0.5 KiB
#: each (a million is 4.6 hours at 60 Hz, about 0.5 GiB).
MAX_RECORD_FRAMES = 1_000_000


def record_frames(duration_s: float, rate_hz: float) -> int:
    """How many frames :func:`record_session` samples: ``0, 1/rate, …`` up to ``duration``.

    ``ValueError`` naming the field for a non-finite or non-positive value, or for more
    than :data:`MAX_RECORD_FRAMES` frames."""
    for name, value in (("duration_s", duration_s), ("rate_hz", rate_hz)):
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise ValueError(f"record: {name} must be a finite number > 0, got {value!r}")
    frames = math.floor(duration_s * rate_hz + 1e-9) + 1
    if frames > MAX_RECORD_FRAMES:
        raise ValueError(f"record: duration × rate is {frames:,} poses; allowed: at most "
                         f"{MAX_RECORD_FRAMES:,} per recording")
    return frames


def record_session(source: PoseSource, path: str | os.PathLike[str], *, duration_s: float,
                   rate_hz: float = 60.0, realtime: bool = True,
                   clock: Callable[[], float] = time.monotonic,
                   sleep: Callable[[float], None] = time.sleep,
                   on_frame: Callable[[float, int], None] | None = None) -> int:
    """Sample ``source`` at ``rate_hz`` for ``duration_s`` seconds and save a trace.

    Frame times start at 0. With ``realtime`` the loop paces itself on ``clock`` (for a
    live tracker); without, it samples at exact multiples of ``1/rate_hz`` as fast as it
    can (for scripted or replayed sources: deterministic). The trace is written
    atomically at the end, also when interrupted (Ctrl-C) after at least one pose; the
    source is not closed. Returns the number of rows written.

    ``on_frame(t, frame)`` is called after each frame (progress display).
    """
    frames = record_frames(duration_s, rate_hz)
    folder = Path(path).parent
    if not (folder.is_dir() and os.access(folder, os.W_OK)):
        raise OSError(f"record: cannot write into {folder} (missing or read-only); "
                      f"nothing was recorded")
    recorder = TraceRecorder(source)
    start = clock()
    try:
        for k in range(frames):
            t = k / rate_hz
            if realtime:
                wait = start + t - clock()
                if wait > 0:
                    sleep(wait)
            recorder.sample(t)
            if on_frame is not None:
                on_frame(t, k)
    except KeyboardInterrupt:
        log.info("record: interrupted after %d frames", len(recorder.poses))
    stats = recorder.stats
    if isinstance(stats, SourceStats):
        stats.log_summary()
    return recorder.save(path)


__all__ = ["LOOK_AROUND_TARGETS", "open_source", "record_frames", "record_session"]
