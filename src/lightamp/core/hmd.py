"""Head-mounted display profiles: per-eye resolution and field of view (docs/method.md).

The paper's HMDs are given by a diagonal FOV; horizontal and vertical follow from the
aspect, ``tan(h/2) = tan(diag/2)·W/√(W²+H²)``. Current headsets publish horizontal and
vertical FOV, which are stored as given (their pixels need not be square in angle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from .head import Head
from .view import Fov, View, mono_view, stereo_views


@dataclass(frozen=True)
class HMDProfile:
    """One headset. Resolution in pixels per eye, angles in degrees, lengths in metres."""

    name: str
    width: int
    height: int
    diagonal_fov_deg: float | None = None
    h_fov_deg_given: float | None = None
    v_fov_deg_given: float | None = None
    ipd_m: float = 0.064
    near_m: float = 0.05
    far_m: float = 1000.0
    refresh_hz: float = 60.0
    notes: str = ""

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ValueError(f"HMD {self.name!r}: width and height must be > 0")
        given = (self.h_fov_deg_given, self.v_fov_deg_given)
        if self.diagonal_fov_deg is None and None in given:
            raise ValueError(f"HMD {self.name!r}: give diagonal_fov_deg, or both h and v FOV")
        for f in (self.diagonal_fov_deg, *given):
            if f is not None and not 0 < f < 180:
                raise ValueError(f"HMD {self.name!r}: FOV must be in (0, 180) degrees, got {f}")
        if not 0 < self.near_m < self.far_m:
            raise ValueError(f"HMD {self.name!r}: need 0 < near_m < far_m")

    @property
    def aspect(self) -> float:
        return self.width / self.height

    def _tan_half(self) -> tuple[float, float]:
        if self.h_fov_deg_given is not None and self.v_fov_deg_given is not None:
            return (math.tan(math.radians(self.h_fov_deg_given) / 2),
                    math.tan(math.radians(self.v_fov_deg_given) / 2))
        t = math.tan(math.radians(self.diagonal_fov_deg) / 2)
        d = math.hypot(self.width, self.height)
        return t * self.width / d, t * self.height / d

    @property
    def h_fov_deg(self) -> float:
        return math.degrees(2 * math.atan(self._tan_half()[0]))

    @property
    def v_fov_deg(self) -> float:
        return math.degrees(2 * math.atan(self._tan_half()[1]))

    @property
    def diag_fov_deg(self) -> float:
        th, tv = self._tan_half()
        return math.degrees(2 * math.atan(math.hypot(th, tv)))

    @property
    def tan_half_fov(self) -> tuple[float, float]:
        """``(tan(h/2), tan(v/2))``: the image half-extent on a plane at unit distance."""
        return self._tan_half()

    @cached_property
    def fov(self) -> Fov:
        """Each eye's (symmetric) field of view with parallel frusta."""
        tx, ty = self._tan_half()
        return Fov.from_tangents(-tx, tx, ty, -ty)

    def views(self, head: Head, ipd_m: float | None = None,
              convergence_m: float | None = None) -> tuple[View, View]:
        """``(left, right)`` eye views for ``head``: eyes ± IPD/2 (the profile's unless
        ``ipd_m`` is given) along the head's right axis, parallel axes, frusta shifted
        off-axis about ``convergence_m`` metres (``None``: symmetric, zero disparity at
        infinity). Each view covers a whole target (one eye's image; lay them out in
        one target with :func:`~lightamp.core.view.side_by_side`)."""
        return stereo_views(head, self.fov, ipd_m=self.ipd_m if ipd_m is None else ipd_m,
                            convergence_m=convergence_m, near=self.near_m, far=self.far_m)

    def view(self, head: Head) -> View:
        """One view at the head (cyclopean eye): mono, a desktop window."""
        return mono_view(head, self.fov, near=self.near_m, far=self.far_m)


PROFILES: dict[str, HMDProfile] = {
    p.name: p
    for p in (
        HMDProfile("v8", 640, 480, diagonal_fov_deg=60.0,
                   notes="Virtual Research V8 (the paper's HMD)"),
        HMDProfile("5dt800", 800, 600, diagonal_fov_deg=40.0,
                   notes="5DT HMD 800 (the paper's second HMD)"),
        HMDProfile("quest2", 1832, 1920, h_fov_deg_given=97.0, v_fov_deg_given=93.0,
                   refresh_hz=90.0, ipd_m=0.063, notes="Meta Quest 2, per-eye, nominal FOV"),
        HMDProfile("quest3", 2064, 2208, h_fov_deg_given=110.0, v_fov_deg_given=96.0,
                   refresh_hz=90.0, ipd_m=0.063, notes="Meta Quest 3, published 110°×96°"),
        HMDProfile("index", 1440, 1600, h_fov_deg_given=108.0, v_fov_deg_given=104.0,
                   refresh_hz=120.0, ipd_m=0.063, notes="Valve Index, per-eye, nominal FOV"),
        HMDProfile("vivepro2", 2448, 2448, h_fov_deg_given=116.0, v_fov_deg_given=96.0,
                   refresh_hz=90.0, ipd_m=0.063, notes="HTC Vive Pro 2, per-eye, nominal FOV"),
        HMDProfile("desktop", 1280, 720, h_fov_deg_given=90.0, v_fov_deg_given=58.7,
                   notes="a desktop window, mono"),
    )
}


def get_profile(hmd: str | HMDProfile | None) -> HMDProfile:
    """A profile by name (case-insensitive), a profile itself, or V8 for ``None``."""
    if isinstance(hmd, HMDProfile):
        return hmd
    key = "v8" if hmd is None else str(hmd).lower().replace(" ", "").replace("-", "")
    try:
        return PROFILES[key]
    except KeyError:
        raise ValueError(f"unknown HMD profile {hmd!r}; known: {', '.join(PROFILES)}") from None
