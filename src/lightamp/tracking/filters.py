"""The One Euro filter (Casiez, Roussel & Vogel, CHI 2012) for head orientation and gaze.

A first-order low-pass whose cutoff rises with speed: at rest it smooths hard (little
jitter), when the head turns it opens up (little lag). Each step, with ``dt`` from the
samples' own time stamps (so it does not depend on the frame rate)::

    α(fc)  = 1 / (1 + 1 / (2π·fc·dt))
    v      = δ(x_prev, x) / dt,       v̂ = v̂_prev + α(d_cutoff)·(v − v̂_prev)
    fc     = min_cutoff + beta·|v̂|
    x̂      = blend(x̂_prev, x, α(fc))

where ``x_prev`` is the previous *raw* sample, as in the authors' reference code
(``OneEuroFilter.cc``: ``(value − lastRawValue)·freq``). For positions ``δ`` is the
difference vector and ``blend`` linear interpolation; for orientations ``δ`` is the
rotation vector (axis × angle, radians, world frame) from ``x_prev`` to ``x`` and
``blend`` slerp along the shortest arc (so the filter never crosses the quaternion
hemisphere and stays unit); for gaze ``δ`` is the rotation vector between the unit
directions and ``blend`` great-circle interpolation. The velocity is filtered as a vector,
as the paper filters each coordinate, so zero-mean jitter averages out of the speed
estimate instead of raising the cutoff.

Parameters (the paper's names):

- ``min_cutoff`` (Hz, > 0): cutoff at rest. Lower = less jitter, more lag when slow.
- ``beta`` (Hz per unit/s, ≥ 0; for rotations per rad/s): how fast the cutoff rises with
  speed. Higher = less lag when moving fast.
- ``d_cutoff`` (Hz, > 0): cutoff of the speed estimate; 1 Hz as in the paper.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core import Pose
from ..core.transforms import quat_multiply
from .base import PoseSource, SourceWrapper, safe_unit
from .interp import slerp_direction, slerp_quat

Array = NDArray[np.float64]

#: Defaults tuned for head tracking at 30–120 Hz (see docs/tracking.md).
log = logging.getLogger("lightamp.tracking")
MIN_CUTOFF_HZ = 0.5
BETA = 2.0
D_CUTOFF_HZ = 1.0


def smoothing_factor(dt: float, cutoff_hz: float) -> float:
    """Exponential-smoothing weight ``α`` of a first-order low-pass with cutoff
    ``cutoff_hz`` for a step of ``dt`` seconds."""
    r = 2.0 * math.pi * cutoff_hz * dt
    return r / (r + 1.0)


def _param(value: float, name: str, *, zero_ok: bool) -> float:
    v = float(value)
    if not math.isfinite(v) or v < 0 or (v == 0 and not zero_ok):
        need = "≥ 0" if zero_ok else "> 0"
        raise ValueError(f"One Euro filter: {name} must be finite and {need}, got {value!r}")
    return v


class OneEuroFilter:
    """One Euro filter on vectors (e.g. positions, metres), batched over one sample.

    ``filter(t, x)`` takes the sample time (seconds) and the value; the first call returns
    the value unchanged. A sample whose time is not later than the previous one returns
    the previous output.
    """

    def __init__(self, min_cutoff: float = MIN_CUTOFF_HZ, beta: float = BETA,
                 d_cutoff: float = D_CUTOFF_HZ) -> None:
        self.min_cutoff = _param(min_cutoff, "min_cutoff", zero_ok=False)
        self.beta = _param(beta, "beta", zero_ok=True)
        self.d_cutoff = _param(d_cutoff, "d_cutoff", zero_ok=False)
        self.reset()

    def reset(self) -> None:
        """Forget the past: the next sample passes through unchanged."""
        self._t: float | None = None
        self._x: Array | None = None
        self._raw: Array | None = None
        self._velocity: Array | None = None

    # The three operations that differ between vectors, rotations and directions.
    def _prepare(self, x: ArrayLike) -> Array:
        return np.asarray(x, dtype=np.float64).copy()

    def _delta(self, a: Array, b: Array) -> Array:
        return b - a

    def _blend(self, a: Array, b: Array, alpha: float) -> Array:
        return a + alpha * (b - a)

    @property
    def value(self) -> Array | None:
        """The last output (``None`` before the first sample)."""
        return None if self._x is None else self._x.copy()

    def filter(self, t: float, x: ArrayLike) -> Array:
        """Filter one sample taken at time ``t`` (seconds)."""
        x = self._prepare(x)
        t = float(t)
        if self._x is None or self._raw is None or self._t is None:
            self._t, self._x, self._raw = t, x, x
            return x.copy()
        dt = t - self._t
        if not dt > 0:
            return self._x.copy()
        v = self._delta(self._raw, x) / dt
        if self._velocity is None:
            self._velocity = np.zeros_like(v)
        self._velocity += smoothing_factor(dt, self.d_cutoff) * (v - self._velocity)
        cutoff = self.min_cutoff + self.beta * float(np.linalg.norm(self._velocity))
        self._x = self._blend(self._x, x, smoothing_factor(dt, cutoff))
        self._t, self._raw = t, x
        return self._x.copy()


class OneEuroRotation(OneEuroFilter):
    """One Euro filter on unit quaternions ``(x, y, z, w)``: geodesic speed (rad/s) and
    shortest-arc slerp, so ``q`` and ``−q`` filter alike and the output stays unit."""

    def _prepare(self, x: ArrayLike) -> Array:
        q = safe_unit(x)
        if q is None:
            raise ValueError(f"OneEuroRotation: not a usable quaternion: {x!r}")
        return q

    def _delta(self, a: Array, b: Array) -> Array:
        d = quat_multiply(b, a * (-1.0, -1.0, -1.0, 1.0))
        if d[3] < 0:
            d = -d
        s = float(np.linalg.norm(d[:3]))
        if s < 1e-15:
            return np.zeros(3)
        return d[:3] / s * (2.0 * math.atan2(s, d[3]))

    def _blend(self, a: Array, b: Array, alpha: float) -> Array:
        return slerp_quat(a, b, alpha)


class OneEuroDirection(OneEuroFilter):
    """One Euro filter on unit 3-vectors (gaze): angular speed (rad/s) and great-circle
    interpolation, so the output stays unit."""

    def _prepare(self, x: ArrayLike) -> Array:
        d = safe_unit(x)
        if d is None:
            raise ValueError(f"OneEuroDirection: not a usable direction: {x!r}")
        return d

    def _delta(self, a: Array, b: Array) -> Array:
        axis = np.cross(a, b)
        s = float(np.linalg.norm(axis))
        if s < 1e-15:
            return np.zeros(3)
        return axis / s * math.atan2(s, float(np.dot(a, b)))

    def _blend(self, a: Array, b: Array, alpha: float) -> Array:
        return slerp_direction(a, b, alpha)


class FilteredSource(SourceWrapper):
    """Wraps any source and One-Euro-filters its orientation and gaze (and, optionally,
    its position), using the poses' own time stamps.

    When the source has nothing new (``None``, or a sample at the last sample's time)
    this returns ``None`` too (``repeats`` counts the latter); when the gaze disappears
    (``None``) its filter restarts with the next gaze sample. When the source's clock
    goes back (a tracker or a replay restarted), the filter starts over from that sample
    (counted in ``restarts``, logged once per restart).

    Parameters
    ----------
    source
        the source to filter.
    min_cutoff, beta, d_cutoff
        filter parameters for orientation and gaze (module
        docstring; ``beta`` per rad/s).
    position
        also filter the position; ``None`` (default) passes it through, or give
        ``(min_cutoff, beta)`` with ``beta`` per m/s.
    """

    def __init__(self, source: PoseSource, *, min_cutoff: float = MIN_CUTOFF_HZ,
                 beta: float = BETA, d_cutoff: float = D_CUTOFF_HZ,
                 position: tuple[float, float] | None = None) -> None:
        self.source = source
        self.orientation_filter = OneEuroRotation(min_cutoff, beta, d_cutoff)
        self.gaze_filter = OneEuroDirection(min_cutoff, beta, d_cutoff)
        self.position_filter = (None if position is None
                                else OneEuroFilter(position[0], position[1], d_cutoff))
        self._last_t: float | None = None
        #: Samples whose time went back (the filter restarted) / repeated the last one.
        self.restarts = 0
        self.repeats = 0

    @property
    def stats(self) -> object:
        """The wrapped source's statistics, if it keeps any."""
        return getattr(self.source, "stats", None)

    def reset(self) -> None:
        self.orientation_filter.reset()
        self.gaze_filter.reset()
        if self.position_filter is not None:
            self.position_filter.reset()
        self._last_t = None

    def sample(self, t: float) -> Pose | None:
        pose = self.source.sample(t)
        if pose is None:
            return None
        if self._last_t is not None and not pose.t > self._last_t:
            if pose.t == self._last_t:
                self.repeats += 1                 # the same sample again: nothing new
                return None
            # The source's clock went back (a tracker or replay restarted): the filter's
            # history is from another timeline. Start over from this sample.
            self.restarts += 1
            log.warning("One Euro filter: the source's clock went back from t=%.6g to "
                        "t=%.6g (restarted?): filtering starts over", self._last_t, pose.t)
            self.reset()
        self._last_t = pose.t
        q = self.orientation_filter.filter(pose.t, pose.orientation)
        if pose.gaze is None:
            self.gaze_filter.reset()
            g = None
        else:
            g = self.gaze_filter.filter(pose.t, pose.gaze)
        p = np.asarray(pose.position, dtype=np.float64)
        if self.position_filter is not None:
            p = self.position_filter.filter(pose.t, p)
        return Pose(pose.t, p, q, g)

