"""Ready-made amplifiers.

- :func:`paper`: the paper's method as docs/method.md fixes it (gain rule, fovea 15°), with every
  extra beyond the paper (adaptation, caps) off.
- :func:`paper_literal`: Figure 1 as printed (``rule="paper"``), for comparison only.
- :func:`helicopter`: the helicopter lamp of Figure 2, ``5 + 5·D + 6·A`` for a lamp of base
  intensity 5 (``gain_d = 1``, ``gain_a = 1.2``); use with :func:`helicopter_lamp`.
"""

from __future__ import annotations

from .amplifier import Amplifier
from .lights import Beam, SpotLight

#: The paper's helicopter constants ``c0, c1, c2`` (Figure 2).
HELICOPTER_C = (5.0, 5.0, 6.0)


def paper() -> Amplifier:
    """The method as docs/method.md fixes it: gain rule, gains 1, a 15° fovea, nothing
    beyond the paper (no adaptation, no cap)."""
    return Amplifier("gain", gain_d=1.0, gain_a=1.0, fovea_deg=15.0)


def paper_literal() -> Amplifier:
    """Figure 1 as printed (``rule="paper"``, 15° fovea); it dims lights away from the
    gaze, so it is for comparison only."""
    return Amplifier("paper", fovea_deg=15.0)


def helicopter(c: tuple[float, float, float] = HELICOPTER_C, **kwargs: float) -> Amplifier:
    """Amplifier for ``c0 + c1·D_beam + c2·A`` on a lamp of base intensity ``c0``."""
    c0, c1, c2 = c
    if c0 <= 0:
        raise ValueError(f"helicopter: c0 must be > 0, got {c0}")
    return Amplifier("gain", gain_d=c1 / c0, gain_a=c2 / c0, **kwargs)


def helicopter_lamp(*, c: tuple[float, float, float] = HELICOPTER_C, d_min: float = 1.0,
                    d_max: float = 10.0, **kwargs) -> SpotLight:
    """The searchlight: a spot of base intensity ``c0`` with a visible beam."""
    kwargs.setdefault("cutoff", 8.0)
    kwargs.setdefault("exponent", 10.0)
    kwargs.setdefault("name", "searchlight")
    return SpotLight(intensity=c[0], beam=Beam(d_min=d_min, d_max=d_max), **kwargs)
