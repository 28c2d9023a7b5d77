"""Head-pose and gaze sources for the frame loop: scripted motion, trace replay, OpenTrack
over UDP, a One Euro filter, a guard against bad samples, and recording to traces.

Every source has ``sample(t) -> Pose | None`` (``None``: nothing new, keep the last pose)
and, where it holds resources, ``close()``. Imports only :mod:`lightamp.core`, numpy and
the standard library. See ``docs/tracking.md``.
"""

from .base import GuardedSource, PoseGuard, PoseSource, SourceStats, close_source
from .factory import LOOK_AROUND_TARGETS, open_source, record_session
from .filters import (
    FilteredSource,
    OneEuroDirection,
    OneEuroFilter,
    OneEuroRotation,
    smoothing_factor,
)
from .opentrack import (
    DATAGRAM_SIZE,
    DEFAULT_PORT,
    OpenTrackReceiver,
    parse_address,
    pose_from_opentrack,
    send_opentrack,
)
from .scripted import Keyframe, ScriptedMotion, look_around
from .trace import TraceError, TraceRecorder, TraceSource, read_trace, write_trace

__all__ = [
    "DATAGRAM_SIZE", "DEFAULT_PORT", "LOOK_AROUND_TARGETS", "FilteredSource", "GuardedSource",
    "Keyframe", "OneEuroDirection", "OneEuroFilter", "OneEuroRotation", "OpenTrackReceiver",
    "PoseGuard", "PoseSource", "ScriptedMotion", "SourceStats", "TraceError", "TraceRecorder",
    "TraceSource", "close_source", "look_around", "open_source", "parse_address",
    "pose_from_opentrack", "read_trace", "record_session", "send_opentrack",
    "smoothing_factor", "write_trace",
]
