"""Scripted head motion: keyframes of position, orientation and gaze, interpolated smoothly.

Position follows a non-uniform Catmull–Rom spline through the keyframes (at rest at the
first and last). Orientation and gaze move along the shortest great-circle arc between
keyframes (slerp), eased in and out with a smoothstep by default, so the head settles on
each target before turning to the next, as heads do. Outside the keyframes' time range the
motion is clamped to the first / last keyframe.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core import Pose
from ..core.checks import finite_vector
from ..core.transforms import quat_from_ypr_deg, quat_multiply
from .base import SampledTimes, safe_unit
from .interp import (
    as_times,
    bracket,
    catmull_rom_tangents,
    hermite,
    slerp_direction,
    slerp_quat,
    smoothstep,
)

Ease = Literal["smoothstep", "linear"]
Array = NDArray[np.float64]


@dataclass(frozen=True)
class Keyframe:
    """One keyframe of scripted head motion.

    Attributes
    ----------
    t
        time, seconds.
    position
        head position, world, metres.
    orientation
        head-to-world quaternion ``(x, y, z, w)``; or give ``ypr_deg``.
    ypr_deg
        ``(yaw, pitch, roll)`` in degrees (``R = Ry(yaw)·Rx(pitch)·Rz(roll)``,
        positive yaw turns left, positive pitch looks up, positive roll tilts left).
    gaze
        eye gaze in head coordinates (``(0, 0, -1)`` is straight ahead), or ``None``.
    """

    t: float
    position: ArrayLike = (0.0, 1.7, 0.0)
    orientation: ArrayLike | None = None
    ypr_deg: ArrayLike | None = None
    gaze: ArrayLike | None = None

    def quaternion(self, label: str) -> Array:
        """The keyframe's orientation as a unit quaternion; ``ValueError`` names the field."""
        if (self.orientation is None) == (self.ypr_deg is None):
            raise ValueError(f"{label}: give exactly one of orientation (quaternion) "
                             f"or ypr_deg")
        if self.orientation is not None:
            q = finite_vector(self.orientation, 4, label, "orientation")
            qn = safe_unit(q)
            if qn is None:
                raise ValueError(f"{label}: orientation must be a non-zero quaternion, "
                                 f"got {tuple(q)}")
            return qn
        y, p, r = finite_vector(self.ypr_deg, 3, label, "ypr_deg")
        return quat_from_ypr_deg(y, p, r)


def _keyframe(k: Keyframe | Mapping[str, object], label: str) -> Keyframe:
    if isinstance(k, Keyframe):
        return k
    if isinstance(k, Mapping):
        unknown = set(k) - {"t", "position", "orientation", "ypr_deg", "gaze"}
        if unknown:
            raise ValueError(f"{label}: unknown field(s) {sorted(unknown)}")
        if "t" not in k:
            raise ValueError(f"{label}: missing field 't'")
        return Keyframe(**k)  # type: ignore[arg-type]
    raise ValueError(f"{label}: expected a Keyframe or a mapping, got {k!r}")


class ScriptedMotion(SampledTimes):
    """A :class:`~lightamp.tracking.base.PoseSource` that plays keyframed head motion.

    ``sample(t)`` always returns a pose (stamped ``t``): the motion is a pure function of
    time, so the same times give the same poses.

    Parameters
    ----------
    keyframes
        :class:`Keyframe` objects or mappings with the same fields, in strictly
        increasing time order; at least one.
    ease
        ``"smoothstep"`` (default) eases orientation and gaze in and out of every
        keyframe (angular velocity zero at keyframes, continuous everywhere);
        ``"linear"`` is plain slerp at constant angular speed per segment.
    """

    def __init__(self, keyframes: Sequence[Keyframe | Mapping[str, object]], *,
                 ease: Ease = "smoothstep") -> None:
        if ease not in ("smoothstep", "linear"):
            raise ValueError(f"ScriptedMotion: ease must be 'smoothstep' or 'linear', "
                             f"got {ease!r}")
        kfs = [_keyframe(k, f"keyframe {i}") for i, k in enumerate(keyframes)]
        if not kfs:
            raise ValueError("ScriptedMotion: need at least one keyframe")
        self.ease: Ease = ease
        self.times = as_times([k.t for k in kfs], "keyframe")
        self.positions = np.stack([finite_vector(k.position, 3, f"keyframe {i}", "position")
                                   for i, k in enumerate(kfs)])
        self.orientations = np.stack([k.quaternion(f"keyframe {i}")
                                      for i, k in enumerate(kfs)])
        has_gaze = [k.gaze is not None for k in kfs]
        if any(has_gaze) and not all(has_gaze):
            i = has_gaze.index(not has_gaze[0])
            raise ValueError(f"keyframe {i}: gaze must be given on every keyframe or none")
        self.gazes: Array | None = None
        if all(has_gaze):
            gz = []
            for i, k in enumerate(kfs):
                g = safe_unit(finite_vector(k.gaze, 3, f"keyframe {i}", "gaze"))
                if g is None:
                    raise ValueError(f"keyframe {i}: gaze must be a non-zero direction")
                gz.append(g)
            self.gazes = np.stack(gz)
        self._tangents = catmull_rom_tangents(self.times, self.positions)

    def sample(self, t: float) -> Pose:
        """The scripted pose at time ``t`` (clamped to the keyframes' range)."""
        t = float(t)
        if not np.isfinite(t):
            raise ValueError(f"ScriptedMotion.sample: t must be finite, got {t}")
        if len(self.times) == 1:
            g = None if self.gazes is None else self.gazes[0]
            return Pose(t, self.positions[0].copy(), self.orientations[0].copy(),
                        None if g is None else g.copy())
        i, u = bracket(self.times, t)
        h = float(self.times[i + 1] - self.times[i])
        p = hermite(self.positions[i], self.positions[i + 1], self._tangents[i],
                    self._tangents[i + 1], h, u)
        w = smoothstep(u) if self.ease == "smoothstep" else u
        q = slerp_quat(self.orientations[i], self.orientations[i + 1], w)
        g = None
        if self.gazes is not None:
            g = slerp_direction(self.gazes[i], self.gazes[i + 1], w)
        return Pose(t, p, q, g)


def look_around(targets: Sequence[tuple[float, float, float]], *,
                position: ArrayLike = (0.0, 1.7, 0.0), dwell_s: float = 0.0,
                base_orientation: ArrayLike = (0.0, 0.0, 0.0, 1.0),
                ease: Ease = "smoothstep") -> ScriptedMotion:
    """A still head that turns to look at a list of directions: "look around and catch the
    beam".

    Parameters
    ----------
    targets
        ``(t, yaw_deg, pitch_deg)`` triples, times strictly increasing; yaw positive
        turns left, pitch positive looks up, relative to ``base_orientation``.
    position
        where the head stays, world metres (default standing eye height 1.7 m).
    dwell_s
        how long the head holds each target before turning on (seconds, ≥ 0);
        each target after the first is reached at its ``t`` and held until ``t + dwell_s``,
        so a turn takes ``t_next − t − dwell_s`` seconds.
    base_orientation
        head-to-world quaternion the yaw and pitch are relative to.
    ease
        as in :class:`ScriptedMotion`.
    """
    if not (np.isfinite(dwell_s) and dwell_s >= 0):
        raise ValueError(f"look_around: dwell_s must be finite and ≥ 0, got {dwell_s!r}")
    base = safe_unit(finite_vector(base_orientation, 4, "look_around", "base_orientation"))
    if base is None:
        raise ValueError("look_around: base_orientation must be a non-zero quaternion")
    parsed: list[tuple[float, float, float]] = []
    for i, target in enumerate(targets):
        try:
            t, yaw, pitch = (float(v) for v in target)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"look_around target {i}: expected (t, yaw_deg, pitch_deg), "
                             f"got {target!r}") from exc
        parsed.append((t, yaw, pitch))
    frames: list[Keyframe] = []
    for i, (t, yaw, pitch) in enumerate(parsed):
        q = quat_multiply(base, quat_from_ypr_deg(yaw, pitch, 0.0))
        frames.append(Keyframe(t=t, position=position, orientation=q))
        if dwell_s > 0:
            if i + 1 < len(parsed) and parsed[i + 1][0] <= t + dwell_s:
                raise ValueError(f"look_around target {i + 1}: t={parsed[i + 1][0]} comes "
                                 f"before the dwell on target {i} ends (t={t + dwell_s})")
            frames.append(Keyframe(t=t + dwell_s, position=position, orientation=q))
    if not frames:
        raise ValueError("look_around: need at least one target")
    return ScriptedMotion(frames, ease=ease)
