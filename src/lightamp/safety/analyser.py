"""The flash analyser: WCAG 2.x / IRIS transitions and flashes in every 10° field.

:class:`FlashAnalyser` takes frames one at a time (``push``), so the same code checks a
recorded video (:func:`analyse_frames`) and watches a live view (the governor). Per
frame and per field (see :mod:`lightamp.safety.fields`):

1. the field's mean luminance ``M`` and mean red value (solid-angle weighted), and the
   share of its samples whose value changed since the last frame;
2. the change of the mean counts only when that share exceeds 25 % (IRIS's area rule);
3. changes of one sign accumulate (over at most the last second, as IRIS); a change of
   the other sign starts a new accumulation;
4. a transition is counted once per accumulation, when it reaches 0.1 (red: 20) and, for
   luminance, the darker state (``min(M, M − acc)``) is below 0.8;
5. the transitions of the last second are counted per field; the frame's count is the
   largest over all fields. More than 6 (3 flashes) fails.

Times are the frames' own (``k / fps`` for a video), so 30 and 60 fps give the same answer.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from . import rules
from .fields import FieldGeometry

Array = NDArray[np.float64]

#: Per-frame results: pass, IRIS's pass-with-warning (≥ 4 transitions in the last second),
#: extended (sustained 4–6 transitions), fail (> 6).
FRAME_RESULTS = ("pass", "warning", "extended", "fail")


class _Channels:
    """Accumulation and counting over every field, for both quantities at once: row 0
    luminance (step 0.1, darker state below 0.8), row 1 red (step 20, no dark limit)."""

    def __init__(self, n: int) -> None:
        self.step = np.array([[rules.LUMINANCE_STEP], [rules.RED_STEP]]) - 1e-12
        self.dark = np.array([[rules.DARK_LIMIT], [math.inf]])
        self.mean = np.zeros((2, n))
        self.acc = np.zeros((2, n))
        self.counted = np.zeros((2, n), bool)
        self.run_start = np.full((2, n), -math.inf)
        self.count = np.zeros((2, n), np.int32)
        self.changes: deque[tuple[float, Array]] = deque()       # (t, dM) per frame
        self.transitions: deque[tuple[float, NDArray[np.bool_]]] = deque()

    def update(self, t: float, mean: Array, share: Array) -> NDArray[np.bool_]:
        """Advance to the frame at ``t`` (``mean``, ``share``: ``(2, n)``); returns this
        frame's transitions ``(2, n)``."""
        d = mean - self.mean
        d[share <= rules.AREA_SHARE] = 0.0
        self.mean = mean
        # Changes older than the accumulation window drop out of the running sums.
        horizon = t - rules.ACCUMULATION_S + 1e-9
        while self.changes and self.changes[0][0] <= horizon:
            t_old, d_old = self.changes.popleft()
            self.acc -= np.where(self.run_start <= t_old, d_old, 0.0)
        # A change of the other sign than the accumulation (or onto none) starts a new one.
        new_run = (np.signbit(d) != np.signbit(self.acc)) | (self.acc == 0.0)
        new_run &= d != 0.0
        self.acc = np.where(new_run, d, self.acc + d)
        self.counted &= ~new_run
        self.run_start[new_run] = t
        self.changes.append((t, d))
        hit = np.abs(self.acc) >= self.step
        hit &= ~self.counted
        hit &= np.minimum(mean, mean - self.acc) < self.dark
        self.counted |= hit
        # Transitions of the last second, per field.
        window = t - rules.WINDOW_S + 1e-9
        while self.transitions and self.transitions[0][0] <= window:
            self.count -= self.transitions.popleft()[1]
        if hit.any():
            self.transitions.append((t, hit))
            self.count += hit
        return hit


@dataclass(frozen=True)
class FrameFlash:
    """One frame's result.

    ``t``: time (s); ``area``, ``red_area``: the largest share of a field whose samples
    changed; ``luminance_acc``, ``red_acc``: the accumulated change of the field with the
    most transitions (the largest magnitude on a tie); ``transitions``,
    ``red_transitions``: the most transitions any field had in the last second (a flash
    is two); ``new_transitions``, ``new_red_transitions``: fields that had one this frame;
    ``result``: one of :data:`FRAME_RESULTS`.
    """

    index: int
    t: float
    area: float
    luminance_acc: float
    transitions: int
    red_area: float
    red_acc: float
    red_transitions: int
    new_transitions: int
    new_red_transitions: int
    result: str

    @property
    def flashes(self) -> float:
        """General flashes in the last second (transitions / 2)."""
        return self.transitions / 2

    @property
    def red_flashes(self) -> float:
        return self.red_transitions / 2


class FlashAnalyser:
    """Incremental flash analysis over the fields of one :class:`FieldGeometry`.

    ``push(frame, t)`` takes a ``(H, W, 3|4)`` frame (uint8, or float sRGB values in
    ``[0, 1]``) of the geometry's size and returns its :class:`FrameFlash`.
    """

    def __init__(self, geometry: FieldGeometry) -> None:
        self.geometry = geometry
        n = geometry.n_fields
        self.channels = _Channels(n)
        self._prev: Array | None = None
        self._w = geometry.weights
        self._epsilon = np.array([rules.LUMINANCE_EPSILON, rules.RED_EPSILON])[:, None, None]
        self._planes = np.empty((4, *geometry.grid_shape))
        self._extended: deque[tuple[float, float, bool, bool]] = deque()
        self._extended_span = [0.0, 0.0]
        self._last_t: float | None = None
        self.index = 0
        self.totals = np.zeros((2, n), np.int64)

    @property
    def total_transitions(self) -> NDArray[np.int64]:
        """General transitions so far, per field."""
        return self.totals[0]

    @property
    def total_red_transitions(self) -> NDArray[np.int64]:
        return self.totals[1]

    def push(self, frame: NDArray, t: float, *, detail: bool = True) -> FrameFlash:
        """Analyse the next frame, shown at ``t`` seconds (increasing).

        ``detail=False`` (the governor) counts transitions only: ``area``, ``red_area``,
        the accumulations and the result are left at 0, 0 and ``""``."""
        g = self.geometry
        a = np.asarray(frame)
        if a.ndim != 3 or a.shape[2] not in (3, 4) or (a.shape[1], a.shape[0]) != g.frame_size:
            raise ValueError(f"frame {self.index}: expected {g.frame_size[0]}×"
                             f"{g.frame_size[1]}×3, got shape {a.shape}")
        t = float(t)
        if self._last_t is not None and not t > self._last_t:
            raise ValueError(f"frame {self.index}: time {t} is not after {self._last_t}")
        values = rules.luminance_and_red(g.sample(a)[..., :3])    # (2, gh, gw)
        first = self._prev is None
        p = self._planes
        np.multiply(values, self._w, out=p[:2])
        if first:
            p[2:] = 0.0
        else:
            np.multiply(np.abs(values - self._prev) > self._epsilon, self._w, out=p[2:])
        self._prev = values
        sums = g.box_sums(p)
        sums /= g.field_weight
        ch = self.channels
        if first:
            ch.mean = sums[:2].copy()
            hit = np.zeros((2, g.n_fields), bool)
        else:
            hit = ch.update(t, sums[:2], sums[2:])
        self.totals += hit
        top = ch.count.max(axis=1)
        general, red = int(top[0]), int(top[1])
        new = hit.sum(axis=1)
        if detail:
            acc = _worst(ch.count, ch.acc, top)
            area = sums[2:].max(axis=1)
            out = FrameFlash(
                index=self.index, t=t, area=float(area[0]), luminance_acc=acc[0],
                transitions=general, red_area=float(area[1]), red_acc=acc[1],
                red_transitions=red, new_transitions=int(new[0]),
                new_red_transitions=int(new[1]), result=self._result(t, general, red))
        else:
            out = FrameFlash(self.index, t, 0.0, 0.0, general, 0.0, 0.0, red, int(new[0]),
                             int(new[1]), "")
        self._last_t = t
        self.index += 1
        return out

    def _result(self, t: float, general: int, red: int) -> str:
        """This frame's result, with IRIS's extended-failure bookkeeping (a 5 s window of
        frames with 4–6 transitions, weighted by their duration)."""
        dt = 0.0 if self._last_t is None else t - self._last_t
        lo, hi = rules.EXTENDED_MIN_TRANSITIONS, rules.MAX_TRANSITIONS
        entry = (t, dt, lo <= general <= hi, lo <= red <= hi)
        self._extended.append(entry)
        span = self._extended_span
        span[0] += dt * entry[2]
        span[1] += dt * entry[3]
        while self._extended[0][0] <= t - rules.EXTENDED_WINDOW_S + 1e-9:
            _, old_dt, g, r = self._extended.popleft()
            span[0] -= old_dt * g
            span[1] -= old_dt * r
        if max(general, red) > hi:
            return "fail"
        if max(general, red) < lo:
            return "pass"
        need = rules.EXTENDED_SECONDS - 1e-9
        if (general >= lo and span[0] >= need) or (red >= lo and span[1] >= need):
            return "extended"
        return "warning"


def _worst(count: NDArray[np.int32], acc: Array, top: NDArray) -> list[float]:
    """Per row, the accumulation of the field with the most transitions (the largest
    magnitude on a tie)."""
    score = np.where(count == top[:, None], np.abs(acc), -1.0)
    i = score.argmax(axis=1)
    return [float(acc[0, i[0]]), float(acc[1, i[1]])]


@dataclass
class FlashReport:
    """The analysis of a whole stream of frames.

    ``verdict``: ``"fail"`` when some second has more than 3 general or 3 red flashes;
    ``extended_warning``: IRIS's sustained 2–3 flashes per second over 5 s;
    ``general_flashes``, ``red_flashes``: flashes (transition pairs) over the whole
    stream in the field that had the most; ``failing_seconds``: whole seconds
    (``floor(t)``) in which some frame failed.
    """

    fps: float
    geometry: FieldGeometry
    frames: list[FrameFlash] = field(default_factory=list)
    general_flashes: int = 0
    red_flashes: int = 0

    @property
    def verdict(self) -> str:
        return "fail" if any(f.result == "fail" for f in self.frames) else "pass"

    @property
    def extended_warning(self) -> bool:
        return any(f.result == "extended" for f in self.frames)

    @property
    def convention(self) -> str:
        return self.geometry.convention

    @property
    def max_flashes_per_second(self) -> float:
        return max((max(f.flashes, f.red_flashes) for f in self.frames), default=0.0)

    @property
    def max_general_flashes_per_second(self) -> float:
        return max((f.flashes for f in self.frames), default=0.0)

    @property
    def max_red_flashes_per_second(self) -> float:
        return max((f.red_flashes for f in self.frames), default=0.0)

    @property
    def duration_s(self) -> float:
        return len(self.frames) / self.fps if self.fps > 0 else 0.0

    @property
    def failing_seconds(self) -> list[int]:
        return sorted({int(math.floor(f.t + 1e-9)) for f in self.frames if f.result == "fail"})

    def seconds(self) -> list[dict[str, float]]:
        """Per whole second: the worst general and red flashes per second in it and
        whether it failed."""
        out: dict[int, dict[str, float]] = {}
        for f in self.frames:
            s = int(math.floor(f.t + 1e-9))
            row = out.setdefault(s, {"second": s, "flashes": 0.0, "red_flashes": 0.0,
                                     "area": 0.0, "fail": False})
            row["flashes"] = max(row["flashes"], f.flashes)
            row["red_flashes"] = max(row["red_flashes"], f.red_flashes)
            row["area"] = max(row["area"], f.area)
            row["fail"] = row["fail"] or f.result == "fail"
        return [out[k] for k in sorted(out)]

    def to_dict(self) -> dict:
        """The JSON summary."""
        return {
            "verdict": self.verdict,
            "max_flashes_per_second": self.max_flashes_per_second,
            "max_general_flashes_per_second": self.max_general_flashes_per_second,
            "max_red_flashes_per_second": self.max_red_flashes_per_second,
            "general_flashes": self.general_flashes,
            "red_flashes": self.red_flashes,
            "extended_warning": self.extended_warning,
            "convention": self.convention,
            "field": self.geometry.description,
            "failing_seconds": self.failing_seconds,
            "frames": len(self.frames),
            "fps": self.fps,
            "duration_s": self.duration_s,
            "limit_flashes_per_second": rules.MAX_FLASHES,
        }


def analyse_frames(frames: Iterable[NDArray], fps: float, geometry: FieldGeometry | None = None,
                   *, on_frame=None) -> FlashReport:  # noqa: ANN001 - any callback
    """Analyse a stream of frames shown at ``fps``; frame ``k`` is at ``k / fps``.

    ``geometry`` defaults to the flat convention at the first frame's size.
    ``on_frame(FrameFlash)`` is called after each frame (a progress bar, say).
    """
    fps = float(fps)
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a finite number > 0, got {fps!r}")
    it: Iterator[NDArray] = iter(frames)
    report: FlashReport | None = None
    analyser: FlashAnalyser | None = None
    for k, frame in enumerate(it):
        if analyser is None:
            from .fields import flat_fields

            a = np.asarray(frame)
            if a.ndim != 3:
                raise ValueError(f"frame 0: expected (H, W, 3), got shape {a.shape}")
            geometry = geometry or flat_fields(a.shape[1], a.shape[0])
            analyser = FlashAnalyser(geometry)
            report = FlashReport(fps, geometry)
        result = analyser.push(frame, k / fps)
        report.frames.append(result)
        if on_frame is not None:
            on_frame(result)
    if report is None:
        raise ValueError("no frames to analyse")
    report.general_flashes = int(analyser.total_transitions.max(initial=0)) // 2
    report.red_flashes = int(analyser.total_red_transitions.max(initial=0)) // 2
    return report
