"""An engine's lights as one :class:`~lightamp.core.AmplifierLights`, updated in place.

Both integrations keep the lights they found in one of these: fixed per-light fields
(kind, gains, beam) are packed when the engine's light list changes; every frame the
world positions and directions go into the set's geometry in one vectorised write, the
amplifier runs once for the head, and :meth:`EngineLights.update` returns one factor per
light (``effective / base``) that the integration multiplies into the engine's base colour
or intensity. Every light's lightamp base intensity is 1, so the factor *is* the effective
intensity, and the engine's own base value (colour, intensity) stays the engine's.

A light whose world geometry is unusable this frame (a zero or non-finite direction, e.g.
a zero scale; a non-finite position) keeps factor 1 (its base) and is reported once by
name until it is usable again: one bad light never stops the frame.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..core.amplifier import Amplifier
from ..core.head import Head
from ..core.light_arrays import AmplifierLights
from ..core.lights import DIRECTIONAL, POINT, SPOT
from . import engine_kernels

Array = NDArray[np.float64]
log = logging.getLogger("lightamp.integrations")

KINDS = {"directional": DIRECTIONAL, "point": POINT, "spot": SPOT}


@dataclass(frozen=True)
class LightGains:
    """Per-light settings an app may give by light name: the gain rule's ``gain_d`` and
    ``gain_a`` (``None``: the amplifier's), and a visible beam's ``d_min``/``d_max``
    (metres; a spot with them uses the beam-line term)."""

    gain_d: float | None = None
    gain_a: float | None = None
    d_min: float | None = None
    d_max: float | None = None


class EngineLights:
    """The lights one integration found, as one :class:`~lightamp.core.AmplifierLights`
    (see the module docstring).

    Parameters
    ----------
    names
        one name per light (for reports), in the engine's order.
    kinds
        ``"point"``, ``"spot"`` or ``"directional"`` per light.
    gains
        optional :class:`LightGains` by light name.
    amplifier
        used for its default gains.
    """

    def __init__(self, names: Sequence[str], kinds: Sequence[str],
                 gains: Mapping[str, LightGains], amplifier: Amplifier) -> None:
        n = len(names)
        self.names = list(names)
        kind = np.array([KINDS[k] for k in kinds], np.int8).reshape(n)
        per = [gains.get(name, LightGains()) for name in self.names]

        def column(field: str, default: float) -> Array | None:
            values = [getattr(g, field) for g in per]
            if all(v is None for v in values):
                return None
            return np.array([default if v is None else float(v) for v in values])

        beam = np.array([k == SPOT and g.d_min is not None and g.d_max is not None
                         for k, g in zip(kind.tolist(), per, strict=True)], bool).reshape(n)
        direction = np.zeros((n, 3))
        direction[:, 2] = -1.0
        self.set = AmplifierLights(
            kind, np.zeros((n, 3)), direction, np.ones(n),
            gain_d=column("gain_d", amplifier.gain_d), gain_a=column("gain_a", amplifier.gain_a),
            beam=beam if beam.any() else None,
            d_min=column("d_min", 1.0), d_max=column("d_max", 10.0))
        self._positional = kind != DIRECTIONAL
        self._oriented = kind != POINT
        self._unoriented = (~self._oriented).astype(np.float64)
        self._oriented_f = self._oriented.astype(np.float64)
        self._positional_f = self._positional.astype(np.float64)
        self._no_light = np.zeros(n, bool)            # "no light is unusable"
        self._bad = self._no_light
        self.problems: dict[str, str] = {}
        self.factor = np.ones(n)

    def __len__(self) -> int:
        return len(self.names)

    def place(self, position: Array, direction: Array) -> None:
        """Write this frame's world ``position`` and ``direction`` (``(N, 3)``, lightamp's
        frame; rows a kind lacks are ignored) into the set in place. Unusable rows are
        marked (their light keeps its base this frame) and reported once."""
        g = self.set.geometry
        # written straight into the set's rows and checked there, in one compiled pass
        if engine_kernels.place(position, direction, self._positional_f, self._oriented_f, g):
            if self._bad is not self._no_light:
                self._report(self._no_light, position)
                self._bad = self._no_light
            return
        norm2 = np.einsum("ij,ij->i", direction, direction) + self._unoriented
        bad = self._unusable(position, norm2)
        raw = position
        position = np.where(bad[:, None] | ~self._positional[:, None], 0.0, position)
        direction = np.where(bad[:, None], (0.0, 0.0, -1.0), direction)
        norm2 = np.where(bad, 1.0, norm2)
        np.multiply(position.T, self._positional, out=g[3:6])
        inv = np.sqrt(norm2)
        np.divide(self._oriented_f, inv, out=inv)       # 1/|d|, 0 for rows without one
        np.multiply(direction.T, inv, out=g[0:3])
        self._report(bad, raw)
        self._bad = bad if bad.any() else self._no_light

    def _unusable(self, position: Array, norm2: Array) -> NDArray[np.bool_]:
        with np.errstate(invalid="ignore", over="ignore"):
            return ((~np.isfinite(position).all(axis=1) & self._positional)
                    | (~(np.isfinite(norm2) & (norm2 > 1e-18)) & self._oriented))

    def _report(self, bad: NDArray[np.bool_], position: Array) -> None:
        for i in np.flatnonzero(bad & ~self._bad).tolist():
            name = self.names[i]
            what = ("position is not finite" if self._positional[i] and not
                    np.isfinite(position[i]).all() else
                    "direction is zero or not finite (a zero scale in its parents?)")
            self.problems[name] = what
            log.warning("lightamp: light %r: %s; left at its base until it is usable",
                        name, what)
        for i in np.flatnonzero(self._bad & ~bad).tolist():
            self.problems.pop(self.names[i], None)

    def update(self, amplifier: Amplifier, head: Head, dt: float) -> Array:
        """This frame's factor per light (effective / base, 1 for unusable lights)."""
        factor = amplifier.update(self.set, head, dt)
        if self._bad is not self._no_light:
            factor = np.where(self._bad, 1.0, factor)
        self.factor = factor
        return factor


class EngineAttachment:
    """What both engine attachments share: the lights they refused, the camera's problem,
    the app's gaze, and one amplification per frame for the engine camera's head.

    A subclass calls this ``__init__``, sets ``lights`` and defines ``head()`` (the
    camera's head in lightamp's frame; ``ValueError`` for an unusable pose).
    """

    lights: EngineLights
    _camera_problem: str | None = None

    def __init__(self, amplifier: Amplifier | None, gains: Mapping[str, LightGains] | None,
                 rescan_frames: int, gaze: ArrayLike | Callable[[], ArrayLike] | None) -> None:
        self.amplifier = amplifier if amplifier is not None else Amplifier()
        self.gains = dict(gains or {})
        self.gaze = gaze
        self.rescan_frames = max(1, int(rescan_frames))
        self.frames = 0
        self.refused: dict[str, str] = {}

    def _app_gaze(self) -> ArrayLike | None:
        """The gaze the app gave (a direction, or a function called each frame), or ``None``."""
        return self.gaze() if callable(self.gaze) else self.gaze

    def _refuse(self, name: str, why: str) -> None:
        if self.refused.get(name) != why:
            log.warning("lightamp: light %r refused: %s", name, why)
        self.refused[name] = why

    @property
    def problems(self) -> dict[str, str]:
        """Light name (or ``"camera"``) → why it is refused or left at its base now."""
        out = {**self.refused, **self.lights.problems}
        if self._camera_problem:
            out["camera"] = self._camera_problem
        return out

    def _amplify(self, dt: float) -> Array | None:
        """This frame's factors for the camera's head, or ``None`` (the reason kept for
        :attr:`problems`) when the camera has no usable pose."""
        try:
            head = self.head()
        except ValueError as exc:
            self._camera_problem = str(exc)
            return None
        self._camera_problem = None
        return self.lights.update(self.amplifier, head, dt)
