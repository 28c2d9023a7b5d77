"""The amplifier: each frame, every light's effective intensity from the head's pose.

Effective intensity is always recomputed from the base (docs/method.md): the same pose gives the
same result on frame 1 and frame 1,000,000. Only temporal adaptation (off by
default) carries state from frame to frame, and that state is the last effective value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from types import ModuleType
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from .checks import number
from .head import Head
from .light_arrays import AmplifierLights
from .lights import Light
from .terms import FOVEA_DEG, fovea_radius

Rule = Literal["gain", "paper"]
Array = NDArray[np.float64]

#: An empty array: "no per-light gains" for the kernel.
_NONE = np.empty(0)
_NONE.flags.writeable = False


_KERNEL: list[ModuleType] = []


def _kernel() -> ModuleType:
    """The compiled kernel module (:mod:`.amplifier_kernel`), imported on first use:
    ``import numba`` takes about half a second, which commands that amplify nothing should
    not pay."""
    if not _KERNEL:
        from . import amplifier_kernel
        _KERNEL.append(amplifier_kernel)
    return _KERNEL[0]


@dataclass(frozen=True)
class Terms:
    """Per-light terms of one frame (docs/method.md): ``A``, ``D`` (screen-centre or beam-line,
    whichever the light uses; 0 where the light kind has none), the rule's ``factor`` and
    ``effective = base · factor``."""

    A: Array
    D: Array
    factor: Array
    effective: Array


#: Empty terms: "no terms wanted" for the kernel.
_NO_TERMS = np.empty((0, 0))


def _check_nonneg(value: float, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"Amplifier: {name} must be finite and ≥ 0, got {value!r}")
    return x


class Amplifier:
    """Computes effective light intensities for one frame (docs/method.md, amplification rules).

    Parameters
    ----------
    rule
        ``"gain"`` (default): ``base · (1 + gain_d·D + gain_a·A)``; ``"paper"``: the
        paper's Figure 1 as printed, ``base · factor`` with factor ``A`` (directional),
        ``1/max(s, s_f)`` (point), ``1/max(s, s_f) + A`` (spot); it dims lights off-gaze.
    gain_d, gain_a
        default gains (dimensionless, ≥ 0); a light's own gains override.
    fovea_deg
        angular size of the high-acuity area, degrees (default 15).
    max_gain
        optional cap on ``effective / base``.
    rise_s, fall_s
        time constants (seconds) of temporal adaptation toward the target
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
    def terms(self, lights: AmplifierLights, head: Head) -> Terms:
        """All terms for a :class:`AmplifierLights`, without state or custom updates.

        Raises ``ValueError`` naming the light if an effective value comes out negative or
        non-finite (an array changed in place without :meth:`AmplifierLights.validate`).
        """
        n = len(lights)
        rows, effective = np.empty((3, n)), np.empty(n)
        self._evaluate(lights, head, effective, rows)
        return Terms(rows[0], rows[1], rows[2], effective)

    def _evaluate(self, ls: AmplifierLights, head: Head, effective: Array,
                  terms: Array | None = None, *, retry: bool = True,
                  lit: bool = False) -> None:
        """Fill ``effective`` (and the rows ``A``, ``D``, ``factor`` of ``terms``, ``(3,
        N)``, if given): ``factor ·`` the lights' base intensities (``lit``: 0 where
        disabled).

        One compiled pass over the lights (:func:`.amplifier_kernel.amplify_py`). If a value
        comes out negative or non-finite, :meth:`AmplifierLights.validate` names the light
        (or clears the field its kind ignores, and the pass runs again).
        """
        eye, gaze = _head_floats(head)
        geometry, base, lit_base, own_d, own_a, idx, d_max, inv_span = ls._amplifier_inputs()
        gain = self.rule == "gain"
        if gain:
            gd, ga = self.gain_d, self.gain_a
        else:
            gd, ga, own_d, own_a = 1.0 / self.s_f, 1.0, None, None   # 1/max(s, s_f)
        ok = (_KERNEL[0] if _KERNEL else _kernel()).amplify(
            geometry, eye, gaze, self.s_f, lit_base if lit else base,
            _NONE if own_d is None else own_d, _NONE if own_a is None else own_a, gd, ga,
            gain, math.inf if self.max_gain is None else self.max_gain, idx, d_max,
            inv_span, effective, _NO_TERMS if terms is None else terms)
        if not ok:
            ls.validate()              # names the culprit, or clears fields its kind ignores
            if retry:
                return self._evaluate(ls, head, effective, terms, retry=False, lit=lit)
            i = int(np.flatnonzero(~(np.isfinite(effective) & (effective >= 0)))[0])
            raise ValueError(f"light {i}: effective intensity {effective[i]} is not finite "
                             f"(position {ls.position[i]} too far from the head?)")

    def targets(self, lights: Sequence[Light] | AmplifierLights, head: Head,
                dt: float = 1 / 60) -> Array:
        """This frame's target effective intensities (no adaptation), in the lights' order.

        Lights with their own ``update`` function get its value (checked finite, ≥ 0); for
        :class:`AmplifierLights`, those of the lights they were packed from (their
        ``lights``).
        """
        if type(lights) is AmplifierLights or isinstance(lights, AmplifierLights):
            ls = lights
        elif isinstance(lights, list | tuple):
            ls = AmplifierLights.from_lights(list(lights), gain_d=self.gain_d,
                                             gain_a=self.gain_a)
        else:
            raise ValueError(f"Amplifier: lights must be AmplifierLights or a list of "
                             f"lights, got {type(lights).__name__}")
        eff = np.empty(ls.kind.shape[0])
        self._evaluate(ls, head, eff, lit=True)      # 0 where disabled
        if ls.lights is not None and ls.custom.size:
            for i in ls.custom.tolist():
                eff[i] = _custom(ls.lights[i], i, head, dt)
        return eff

    def update(self, lights: Sequence[Light] | AmplifierLights, head: Head,
               dt: float = 1 / 60) -> Array:
        """Effective intensities for this frame, one per light, in the lights' order.

        ``dt`` (seconds since the last frame, ≥ 0) matters only for adaptation and for
        custom update functions.
        """
        if not (type(dt) is float and 0.0 <= dt < math.inf):
            dt = number(dt, "Amplifier.update", "dt")
            if not (math.isfinite(dt) and dt >= 0):
                raise ValueError(f"Amplifier.update: dt must be finite and ≥ 0, got {dt!r}")
        target = self.targets(lights, head, dt)
        if self.rise_s is None and self.fall_s is None:
            return target
        objects = lights.lights if isinstance(lights, AmplifierLights) else lights
        key = (("set", id(lights), len(lights)) if objects is None
               else ("list", tuple(map(id, objects))))
        prev = self._prev
        if prev is not None and key != self._prev_key:
            prev = _remap(self._prev_key, prev, key, target)
        if prev is None:
            out = target
        else:
            out = np.empty_like(target)
            _kernel().adapt(prev, target, dt, self.rise_s or 0.0, self.fall_s or 0.0, out)
        self._prev, self._prev_key = out.copy(), key
        return out


def _head_floats(head: Head) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The head's position and gaze direction as plain floats (a :class:`Head` has them
    checked; another object with ``position`` and ``gaze_direction`` is checked here)."""
    d = head.__dict__ if type(head) is Head else None
    cached = None if d is None else d.get("_eye_gaze")
    if cached is not None and (
            (cached[1] is None and "position" not in d and "rotation" not in d
             and d["gaze"] is None)                 # Head._trusted's, arrays not made yet
            or (cached[1] is head.position and cached[2] is head.rotation
                and cached[3] is head.gaze)):
        return cached[0]
    eye, gaze = _head_arrays(head)
    return tuple(eye.tolist()), tuple(gaze.tolist())


def _head_arrays(head: Head) -> tuple[Array, Array]:
    if not (hasattr(head, "position") and hasattr(head, "gaze_direction")):
        raise ValueError(f"Amplifier: head must be a lightamp Head, got "
                         f"{type(head).__name__}")
    eye = np.asarray(head.position, dtype=np.float64)
    gaze = np.asarray(head.gaze_direction, dtype=np.float64)
    if eye.shape != (3,) or gaze.shape != (3,):
        raise ValueError(f"head: position and gaze must be 3-vectors, got {eye}, {gaze}")
    ex, ey, ez = eye.tolist()
    gx, gy, gz = gaze.tolist()
    g2 = gx * gx + gy * gy + gz * gz
    if not math.isfinite(ex * ex + ey * ey + ez * ez):
        what = ("finite" if not np.isfinite(eye).all()
                else "within 1e150 m of the origin (distances would overflow)")
        raise ValueError(f"head: position must be {what}, got {eye}")
    if not (math.isfinite(g2) and g2 > 1e-24):
        raise ValueError(f"head: gaze direction must be a finite non-zero vector, got {gaze}")
    return eye, gaze


def _custom(light: Light, index: int, head: Head, dt: float) -> float:
    value = light.update(light, head, dt)
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{light.label(index)}: update returned {value!r}, not a number") from exc
    if not (math.isfinite(x) and x >= 0):
        raise ValueError(f"{light.label(index)}: update returned {x!r}; must be finite, ≥ 0")
    return x


def _remap(old_key: object, prev: Array, key: tuple, target: Array) -> Array | None:
    """Carry adaptation state across a change in a light list (or the lights a
    :class:`AmplifierLights` was packed from), matching lights by identity; ``None`` (start
    afresh) for another or resized bare :class:`AmplifierLights`."""
    if not (isinstance(old_key, tuple) and old_key[0] == key[0] == "list"):
        return None
    where = {k: i for i, k in enumerate(old_key[1])}
    out = target.copy()
    for i, k in enumerate(key[1]):
        j = where.get(k)
        if j is not None:
            out[i] = prev[j]
    return out
