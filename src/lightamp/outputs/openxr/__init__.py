"""OpenXR output and pose source (pyopenxr, the optional extra ``lightamp[xr]``).

Pure parts, importable without pyopenxr: :mod:`.views` (XrPosef ↔ pose, the anchor that
places the runtime's space in the scene, per-eye views with OpenXR's projection) and
:mod:`.session_state` (the session lifecycle as a table). :mod:`.runtime` opens the
instance, system and session and runs frames; :mod:`.target` draws a renderer's eyes into
the swapchain images.
"""

from .session_state import Action, SessionState, SessionStateMachine
from .views import Anchor, Fov, View, eye_views, head_pose

__all__ = ["Action", "Anchor", "Fov", "SessionState", "SessionStateMachine", "View",
           "eye_views", "head_pose"]
