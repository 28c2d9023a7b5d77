"""Photosensitive safety: a flash analyser that knows the headset, and a live
flash governor for the amplifier.

- :func:`analyse_frames` / :class:`FlashAnalyser`: WCAG 2.x / IRIS general and red flashes
  in every 10° field, flat-screen or HMD convention (:mod:`.fields`);
- :func:`analyse_video`: the same on a video file or a folder of PNG frames;
- :class:`FlashGovernor`, :class:`GovernedAmplifier`: keep the displayed image under the
  limit by rate-limiting ``effective / base`` while the last second is full.

An aid, not a certification: see docs/safety.md for what the rules do not cover.
"""

from .analyser import FlashAnalyser, FlashReport, FrameFlash, analyse_frames
from .fields import (
    FieldError,
    FieldGeometry,
    flat_fields,
    hmd_fields,
    tan_extents_from_fov,
    tan_extents_from_projection,
)

__all__ = ["FieldError", "FieldGeometry", "FlashAnalyser", "FlashReport", "FrameFlash",
           "analyse_frames", "flat_fields", "hmd_fields", "tan_extents_from_fov",
           "tan_extents_from_projection"]
