"""lightamp's engine-agnostic core: numpy only, no OpenGL, no files.

Another engine can use this package alone: build lights, a viewer, an amplifier, and call
``Amplifier.update`` once per frame.
"""

from . import presets
from .amplifier import Amplifier, Terms
from .hmd import PROFILES, HMDProfile, get_profile
from .light_arrays import AmplifierLights
from .light_table import LightTable
from .lights import DIRECTIONAL, POINT, SPOT, Beam, DirectionalLight, Light, PointLight, SpotLight
from .pose import Pose, PoseSource
from .terms import beam_line_term, inverse_screen_distance, orientation_term, screen_center_term
from .viewer import Viewer

__all__ = [
    "DIRECTIONAL", "POINT", "SPOT", "PROFILES", "Amplifier", "Beam", "DirectionalLight",
    "HMDProfile", "Light", "AmplifierLights", "LightTable", "PointLight", "Pose", "PoseSource",
    "SpotLight", "Terms", "Viewer",
    "beam_line_term", "get_profile", "inverse_screen_distance", "orientation_term",
    "presets", "screen_center_term",
]
