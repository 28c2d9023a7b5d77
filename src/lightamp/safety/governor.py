"""The live flash governor: keeps the displayed image under the flash limit by acting on
the lights the amplifier makes brighter.

Each displayed frame is handed to :meth:`FlashGovernor.observe`, which runs the flash
analyser (:class:`~lightamp.safety.analyser.FlashAnalyser`, HMD convention from the
view's field of view) on a low-resolution grid of the image: about 6 samples across a
10° field, fields every 5°. Before the next frame, :meth:`FlashGovernor.govern` takes
the amplifier's targets. While the last second holds fewer than ``2·limit − margin``
transitions (in any 10° field, general or red) the targets pass unchanged. Once it holds
that many, a new transition could exceed the limit, and until old transitions leave the
window ``effective / base`` of every amplified light is rate-limited, by a factor of at
most ``exp(slow_rate)`` per second: it is held (or falls toward a lower target), never
rises; and if the image still flashes while it is held (a light held bright flashes when
the head sweeps it across the view), it falls toward the base at ``descent_rate`` (the
base is the author's scene, which the governor does not judge). A steady look is never
held back for long: nothing new flashes while it is held, so the window clears within
about a second and the full amplification arrives, with no dip after it.

Why the image and not a prediction of each light's screen contribution: docs/safety.md.
The governor counts every transition it sees, including ones the amplifier did not make
(a blinking beacon, the head sweeping past an unamplified lamp); those use up the budget
too and slow the amplification, which is the safe side.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from lightamp.core.amplifier import Amplifier
from lightamp.core.head import Head
from lightamp.core.hmd import HMDProfile, get_profile
from lightamp.core.light_arrays import AmplifierLights
from lightamp.core.lights import Light
from lightamp.core.view import Fov

from . import rules
from .analyser import FlashAnalyser, FrameFlash
from .fields import hmd_fields, tan_extents_of

Array = NDArray[np.float64]

#: The governor's default flash limit (per second), WCAG's.
FLASH_LIMIT = rules.MAX_FLASHES
#: Rate limit on ``effective / base`` while the window is full: at most a factor of
#: ``exp(SLOW_RATE)`` per second (log units per second).
SLOW_RATE = 2.0
#: The same toward the base, once the image flashes while held: a halving in ~90 ms.
DESCENT_RATE = 8.0
#: Transitions kept in reserve: one for the frame between seeing and acting, one that the
#: rate-limited change itself may still complete, one for the descent toward the base.
MARGIN = 3
#: Samples across a 10° field in the governor's low-resolution grid, and field centres
#: half a field (5°) apart: a few hundred samples and fields whatever the display's size.
GOVERNOR_SAMPLES = 6
GOVERNOR_CENTRE_STEP = 0.5


class FlashGovernor:
    """Rate-limits amplification while the last second is at the flash budget.

    Parameters
    ----------
    flash_limit
        flashes per second to stay at or under (≥ 1; WCAG: 3).
    view
        the headset (an :class:`~lightamp.core.HMDProfile` or its name), an eye's
        :class:`~lightamp.core.Fov`, or the view's tangent extents ``(left, right, down,
        up)``, for the 10° fields.
    slow_rate
        how fast ``effective / base`` may change while limiting, log units per
        second (> 0).
    descent_rate
        the same while steering toward the base.
    margin
        transitions held in reserve (see :data:`MARGIN`).
    samples_per_field
        grid samples across a 10° field.

    Attributes
    ----------
    limiting
        whether the last :meth:`govern` rate-limited.
    descending
        whether it is steering toward the base (the image flashed while held).
    limited_frames
        frames in which it did.
    last
        the last observed frame's :class:`~lightamp.safety.analyser.FrameFlash`.
    """

    def __init__(self, flash_limit: int = FLASH_LIMIT, *,
                 view: HMDProfile | str | Fov | Sequence[float] = "v8",
                 slow_rate: float = SLOW_RATE, descent_rate: float = DESCENT_RATE,
                 margin: int = MARGIN,
                 samples_per_field: int = GOVERNOR_SAMPLES) -> None:
        if isinstance(flash_limit, bool) or int(flash_limit) != flash_limit or flash_limit < 1:
            raise ValueError(f"FlashGovernor: flash_limit must be an integer ≥ 1, "
                             f"got {flash_limit!r}")
        for name, rate in (("slow_rate", slow_rate), ("descent_rate", descent_rate)):
            if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0):
                raise ValueError(f"FlashGovernor: {name} must be a finite number > 0, "
                                 f"got {rate!r}")
        if int(margin) != margin or not 0 <= margin < 2 * flash_limit:
            raise ValueError(f"FlashGovernor: margin must be an integer in "
                             f"[0, {2 * flash_limit}), got {margin!r}")
        self.flash_limit = int(flash_limit)
        self.budget = 2 * self.flash_limit - int(margin)
        self.slow_rate, self.descent_rate = float(slow_rate), float(descent_rate)
        if isinstance(view, HMDProfile | str):
            p = get_profile(view)
            self.tan_extents = tan_extents_of(p.fov)
            self.view_name = p.name
        elif isinstance(view, Fov):
            self.tan_extents, self.view_name = tan_extents_of(view), ""
        else:
            self.tan_extents = tuple(float(v) for v in view)
            self.view_name = ""
        self.samples_per_field = int(samples_per_field)
        self._analyser: FlashAnalyser | None = None
        self._last: tuple[Array, Array] | None = None     # (effective, base) last frame
        self._clock = 0.0
        self._observed_at = -math.inf
        self.limiting = False
        self.descending = False
        self.limited_frames = 0
        self.last: FrameFlash | None = None

    def reset(self) -> None:
        """Forget what was seen and the last gains."""
        self._analyser, self._last, self.last = None, None, None
        self._observed_at = -math.inf
        self.limiting = self.descending = False

    @property
    def transitions(self) -> int:
        """The most transitions (general or red) in any 10° field over the last second."""
        if self.last is None:
            return 0
        return max(self.last.transitions, self.last.red_transitions)

    def observe(self, frame: NDArray) -> FrameFlash | None:
        """Take the frame just displayed (``(H, W, 3)``, uint8 or float sRGB), at the time
        of the last :meth:`govern`. A frame at the same time as the last one (``dt = 0``)
        is not counted again; returns its analysis, or ``None`` if skipped."""
        if self._clock <= self._observed_at:
            return None
        a = np.asarray(frame)
        g = self._analyser.geometry if self._analyser is not None else None
        if g is None or g.frame_size != (a.shape[1], a.shape[0]):
            geometry = hmd_fields(a.shape[1], a.shape[0], self.tan_extents,
                                  samples_per_field=self.samples_per_field,
                                  centre_step=GOVERNOR_CENTRE_STEP, name=self.view_name)
            self._analyser = FlashAnalyser(geometry)
        self.last = self._analyser.push(a, self._clock, detail=False)
        self._observed_at = self._clock
        return self.last

    def govern(self, target: Array, base: Array, dt: float) -> Array:
        """This frame's effective intensities from the amplifier's ``target`` and the
        lights' ``base`` (both ``(N,)``), ``dt`` seconds after the last frame.

        Lights with base 0 or a target of 0 (off) pass unchanged. Always finite, ≥ 0."""
        target = np.asarray(target, dtype=np.float64)
        base = np.asarray(base, dtype=np.float64)
        dt = float(dt)
        if not (math.isfinite(dt) and dt >= 0):
            raise ValueError(f"FlashGovernor.govern: dt must be finite and ≥ 0, got {dt!r}")
        self._clock += dt
        last = self._last
        was_limiting = self.limiting
        self.limiting = (last is not None and last[0].shape == target.shape
                         and self.transitions >= self.budget)
        if not self.limiting:                    # the common case: a few cheap checks
            self.descending = False
            self._last = (target, base)
            return target
        if was_limiting and self.last is not None and (
                self.last.new_transitions or self.last.new_red_transitions):
            self.descending = True      # held where it is, the image still flashes
        # Held, or falling toward the target if it is lower; once the image flashes while
        # held, toward the base. By a factor of at most exp(rate · dt): a rate limit on
        # effective/base in log terms, so each frame changes the light's linear
        # contribution by the same small fraction.
        with np.errstate(divide="ignore", invalid="ignore"):
            prev = np.where(last[1] > 0, last[0] / last[1], 0.0)
            gain = np.where(base > 0, target / base, 0.0)
        live = (base > 0) & (target > 0) & (prev > 0)
        factor = math.exp((self.descent_rate if self.descending else self.slow_rate) * dt)
        goal = np.minimum(gain, 1.0 if self.descending else prev)
        held = np.clip(goal, prev / factor, prev * factor)
        out = np.where(live, held * base, target)
        self.limited_frames += 1
        self._last = (out, base)
        return out


class GovernedAmplifier(Amplifier):
    """An :class:`~lightamp.core.Amplifier` whose results pass through a
    :class:`FlashGovernor`. It *is* an Amplifier (same rule, gains and options as the
    one it was made from), so a frame loop reads the scene's light table for it as for
    any amplifier. Hand each displayed frame to :meth:`observe`."""

    governor: FlashGovernor

    @classmethod
    def wrap(cls, amplifier: Amplifier, governor: FlashGovernor) -> GovernedAmplifier:
        """A governed copy of ``amplifier`` (its settings; fresh adaptation state)."""
        if not isinstance(amplifier, Amplifier):
            raise ValueError(f"GovernedAmplifier: expected an Amplifier, got "
                             f"{type(amplifier).__name__}")
        out = cls.__new__(cls)
        out.__dict__.update(amplifier.__dict__)
        out.reset()
        out._work = None
        out.governor = governor
        return out

    def __repr__(self) -> str:
        return (f"GovernedAmplifier({super().__repr__()}, "
                f"flash_limit={self.governor.flash_limit})")

    def update(self, lights: Sequence[Light] | AmplifierLights, head: Head, dt: float = 1 / 60
               ) -> Array:
        """The amplifier's effective intensities for this frame, governed."""
        target = super().update(lights, head, dt)
        base = (lights.intensity if isinstance(lights, AmplifierLights)
                else np.array([light.intensity for light in lights], dtype=np.float64))
        return self.governor.govern(target, base, dt)

    def observe(self, frame: NDArray) -> FrameFlash | None:
        """Hand the governor the frame just displayed."""
        return self.governor.observe(frame)


def governed(amplifier: Amplifier | None, flash_limit: int | None = FLASH_LIMIT, *,
             view: HMDProfile | str | Fov | Sequence[float] = "v8", **options: float
             ) -> Amplifier | None:
    """``amplifier`` with a :class:`FlashGovernor` of ``flash_limit`` flashes per second
    for ``view``; ``flash_limit=None`` (or no amplifier) returns it unchanged."""
    if amplifier is None or flash_limit is None:
        return amplifier
    return GovernedAmplifier.wrap(amplifier, FlashGovernor(flash_limit, view=view, **options))
