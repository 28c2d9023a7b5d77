"""The amplifier: each frame, every light's effective intensity from the viewer's pose.

Effective intensity is always recomputed from the base (SPEC §2): the same pose gives the
same result on frame 1 and frame 1,000,000. Only temporal adaptation (SPEC §8, off by
default) carries state from frame to frame, and that state is the last effective value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .lights import Light, LightSet
from .terms import (
    FOVEA_DEG,
    beam_line_term,
    fovea_radius,
    gaze_basis,
    screen_term_from_frame,
    to_gaze_frame,
)
from .viewer import Viewer

Rule = Literal["gain", "paper"]
Array = NDArray[np.float64]

#: Lights per vectorised block: temporaries stay in cache, so large sets stream once.
_BLOCK = 32768


@dataclass(frozen=True)
class Terms:
    """Per-light terms of one frame (SPEC §3): ``A``, ``D`` (screen-centre or beam-line,
    whichever the light uses; 0 where the light kind has none), the rule's ``factor`` and
    ``effective = base · factor``."""

    A: Array
    D: Array
    factor: Array
    effective: Array


def _check_nonneg(value: float, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"Amplifier: {name} must be finite and ≥ 0, got {value!r}")
    return x


class Amplifier:
    """Computes effective light intensities for one frame (SPEC §4, §8).

    Parameters
    ----------
    rule : ``"gain"`` (default): ``base · (1 + gain_d·D + gain_a·A)``; ``"paper"``: the
        paper's Figure 1 as printed, ``base · factor`` with factor ``A`` (directional),
        ``1/max(s, s_f)`` (point), ``1/max(s, s_f) + A`` (spot); it dims lights off-gaze.
    gain_d, gain_a : default gains (dimensionless, ≥ 0); a light's own gains override.
    fovea_deg : angular size of the high-acuity area, degrees (default 15).
    max_gain : optional cap on ``effective / base``.
    rise_s, fall_s : time constants (seconds) of temporal adaptation toward the target
        when brightening / dimming; ``None`` is instantaneous. Frame-rate independent.
    """

    def __init__(self, rule: Rule = "gain", *, gain_d: float = 1.0, gain_a: float = 1.0,
                 fovea_deg: float = FOVEA_DEG, max_gain: float | None = None,
                 rise_s: float | None = None, fall_s: float | None = None) -> None:
        if rule not in ("gain", "paper"):
            raise ValueError(f"Amplifier: rule must be 'gain' or 'paper', got {rule!r}")
        self.rule: Rule = rule
        self.gain_d = _check_nonneg(gain_d, "gain_d")
        self.gain_a = _check_nonneg(gain_a, "gain_a")
        self.fovea_deg = float(fovea_deg)
        self.s_f = fovea_radius(self.fovea_deg)
        if max_gain is not None and not _check_nonneg(max_gain, "max_gain") > 0:
            raise ValueError(f"Amplifier: max_gain must be finite and > 0, got {max_gain!r}")
        self.max_gain = None if max_gain is None else float(max_gain)
        self.rise_s = None if rise_s is None else _check_nonneg(rise_s, "rise_s")
        self.fall_s = None if fall_s is None else _check_nonneg(fall_s, "fall_s")
        self._prev: Array | None = None
        self._prev_key: object = None
        self._work: tuple[Array, ...] | None = None

    def __repr__(self) -> str:
        return (f"Amplifier(rule={self.rule!r}, gain_d={self.gain_d}, gain_a={self.gain_a}, "
                f"fovea_deg={self.fovea_deg}, max_gain={self.max_gain}, "
                f"rise_s={self.rise_s}, fall_s={self.fall_s})")

    @property
    def adapts(self) -> bool:
        return self.rise_s is not None or self.fall_s is not None

    def reset(self) -> None:
        """Forget adaptation state: the next frame starts at its target."""
        self._prev, self._prev_key = None, None

    # --- pure per-frame evaluation ----------------------------------------------------
    def terms(self, lights: LightSet, viewer: Viewer) -> Terms:
        """All terms for a :class:`LightSet`, without state or custom updates.

        Raises ``ValueError`` naming the light if an effective value comes out negative or
        non-finite (an array changed in place without :meth:`LightSet.validate`).
        """
        n = len(lights)
        out = Terms(np.empty(n), np.empty(n), np.empty(n), np.empty(n))
        self._evaluate(lights, viewer, out.effective, out)
        return out

    def _evaluate(self, ls: LightSet, viewer: Viewer, effective: Array,
                  terms: Terms | None = None, *, retry: bool = True) -> None:
        """Fill ``effective`` (and ``terms``' ``A``, ``D``, ``factor``, if given).

        Works in blocks of lights whose temporaries live in reused scratch arrays that stay
        in cache, about twenty array passes a block; the (few) beam lamps are gathered
        and evaluated together first.
        """
        eye, gaze = _viewer_arrays(viewer)
        basis = gaze_basis(gaze, self.s_f)
        n = len(ls)
        idx = ls.beam_indices
        beam_d = idx
        if idx.size:
            # Gathered along columns (np.take), so the beam lamps stay column-major too.
            pb = np.take(ls.position.T, idx, axis=1).T
            db = np.take(ls.direction.T, idx, axis=1).T
            beam_d = beam_line_term(pb, db, eye, ls.d_min[idx], ls.d_max[idx])
        q, tmp, *work = self._scratch(min(n, _BLOCK))
        ok = True
        with np.errstate(invalid="ignore", over="ignore"):    # the guard judges the results
            for lo in range(0, n, _BLOCK):
                hi = min(lo + _BLOCK, n)
                m = hi - lo
                a, dd, factor = ((terms.A[lo:hi], terms.D[lo:hi], terms.factor[lo:hi])
                                 if terms else (w[:m] for w in work))
                b0, b1 = np.searchsorted(idx, (lo, hi)) if idx.size else (0, 0)
                ok &= self._block(ls, lo, hi, idx[b0:b1] - lo, beam_d[b0:b1], eye, gaze,
                                  basis, q[:, :m], tmp[:m], a, dd, factor, effective[lo:hi])
        if not ok:
            ls.validate()              # names the culprit, or clears fields its kind ignores
            if retry:
                return self._evaluate(ls, viewer, effective, terms, retry=False)
            i = int(np.flatnonzero(~(np.isfinite(effective) & (effective >= 0)))[0])
            raise ValueError(f"light {i}: effective intensity {effective[i]} is not finite "
                             f"(position {ls.position[i]} too far from the viewer?)")

    def _scratch(self, size: int) -> tuple[Array, ...]:
        """Reused work arrays (``q (3, size)`` and four ``(size,)``), kept warm in cache."""
        if self._work is None or self._work[1].shape[0] < size:
            self._work = (np.empty((3, size)), *(np.empty(size) for _ in range(4)))
        return self._work

    def _block(self, ls: LightSet, lo: int, hi: int, beam_at: NDArray[np.intp],
               beam_d: Array, eye: Array, gaze: Array, basis: Array, q: Array, tmp: Array,
               a: Array, dd: Array, factor: Array, eff: Array) -> bool:
        """One block of lights ``lo:hi``; False if a result is negative or not finite."""
        # A = clamp(−d·g, 0, 1); d and g are unit, so only the lower bound can bind. Point
        # lights have d = 0 (LightSet.validate), hence A = 0.
        np.matmul(ls.direction[lo:hi], -gaze, out=a)
        np.maximum(a, 0.0, out=a)
        screen_term_from_frame(to_gaze_frame(ls.position[lo:hi], eye, basis, out=q),
                               out=dd, scratch=tmp)
        dd *= ls.has_d[lo:hi]
        if self.rule == "paper":
            np.multiply(dd, 1.0 / self.s_f, out=factor)        # 1 / max(s, s_f)
            factor += a
        dd[beam_at] = beam_d
        if self.rule == "gain":
            gd = self.gain_d if ls.gain_d is None else ls.gain_d[lo:hi]
            ga = self.gain_a if ls.gain_a is None else ls.gain_a[lo:hi]
            np.multiply(dd, gd, out=factor)
            np.multiply(a, ga, out=tmp)
            factor += tmp
            factor += 1.0
        if self.max_gain is not None:
            np.minimum(factor, self.max_gain, out=factor)
        np.multiply(factor, ls.intensity[lo:hi], out=eff)
        return bool(np.minimum.reduce(eff, initial=0.0) >= 0.0
                    and np.maximum.reduce(eff, initial=0.0) < np.inf)

    def targets(self, lights: Sequence[Light] | LightSet, viewer: Viewer,
                dt: float = 1 / 60) -> Array:
        """This frame's target effective intensities (no adaptation), in the lights' order.

        Lights with their own ``update`` function get its value (checked finite, ≥ 0).
        """
        if isinstance(lights, LightSet):
            ls, objects = lights, None
        else:
            objects = list(lights)
            ls = LightSet.from_lights(objects, gain_d=self.gain_d, gain_a=self.gain_a)
        eff = np.empty(len(ls))
        self._evaluate(ls, viewer, eff)
        if ls.enabled is not None:
            eff[~ls.enabled] = 0.0
        if objects is not None:
            for i, light in enumerate(objects):
                if light.update is not None and light.enabled:
                    eff[i] = _custom(light, i, viewer, dt)
        return eff

    def update(self, lights: Sequence[Light] | LightSet, viewer: Viewer,
               dt: float = 1 / 60) -> Array:
        """Effective intensities for this frame, one per light, in the lights' order.

        ``dt`` (seconds since the last frame, ≥ 0) matters only for adaptation and for
        custom update functions.
        """
        dt = float(dt)
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"Amplifier.update: dt must be finite and ≥ 0, got {dt!r}")
        target = self.targets(lights, viewer, dt)
        if not self.adapts:
            return target
        key = (("set", id(lights), len(lights)) if isinstance(lights, LightSet)
               else ("list", tuple(map(id, lights))))
        prev = self._prev
        if prev is not None and key != self._prev_key:
            prev = _remap(self._prev_key, prev, key, target)
        if prev is None:
            out = target
        else:
            tau = np.where(target > prev, self.rise_s or 0.0, self.fall_s or 0.0)
            with np.errstate(divide="ignore"):
                alpha = np.where(tau > 0, -np.expm1(-dt / np.where(tau > 0, tau, 1.0)), 1.0)
            out = prev + (target - prev) * alpha
        self._prev, self._prev_key = out.copy(), key
        return out


def _viewer_arrays(viewer: Viewer) -> tuple[Array, Array]:
    eye = np.asarray(viewer.position, dtype=np.float64)
    gaze = np.asarray(viewer.gaze_direction, dtype=np.float64)
    if eye.shape != (3,) or gaze.shape != (3,):
        raise ValueError(f"viewer: position and gaze must be 3-vectors, got {eye}, {gaze}")
    e2, g2 = float(eye @ eye), float(gaze @ gaze)
    if not math.isfinite(e2):
        raise ValueError(f"viewer: position must be finite, got {eye}")
    if not (math.isfinite(g2) and g2 > 1e-24):
        raise ValueError(f"viewer: gaze direction must be a finite non-zero vector, got {gaze}")
    return eye, gaze / math.sqrt(g2)


def _custom(light: Light, index: int, viewer: Viewer, dt: float) -> float:
    value = light.update(light, viewer, dt)
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{light.label(index)}: update returned {value!r}, not a number") from exc
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"{light.label(index)}: update returned {x!r}; must be finite, ≥ 0")
    return x


def _remap(old_key: object, prev: Array, key: tuple, target: Array) -> Array | None:
    """Carry adaptation state across a change in a light list, matching lights by identity;
    ``None`` (start afresh) for another or resized :class:`LightSet`."""
    if not (isinstance(old_key, tuple) and old_key[0] == key[0] == "list"):
        return None
    where = {k: i for i, k in enumerate(old_key[1])}
    out = target.copy()
    for i, k in enumerate(key[1]):
        j = where.get(k)
        if j is not None:
            out[i] = prev[j]
    return out
