"""lightamp's engine-agnostic core: numpy only, no OpenGL, no files.

Another engine can use this package alone: build lights, a head, an amplifier, and call
``Amplifier.update`` once per frame.
"""

from . import presets
from .amplifier import Amplifier, Terms
from .head import Head
from .hmd import PROFILES, HMDProfile, get_profile
from .light_arrays import AmplifierLights
from .light_table import LightTable
from .lights import DIRECTIONAL, POINT, SPOT, Beam, DirectionalLight, Light, PointLight, SpotLight
from .pose import Pose, PoseSource
from .terms import beam_line_term, inverse_screen_distance, orientation_term, screen_center_term
from .view import Fov, View, mono_view, side_by_side, stereo_views

__all__ = [
    "DIRECTIONAL", "POINT", "SPOT", "PROFILES", "Amplifier", "Beam", "DirectionalLight",
    "Fov", "HMDProfile", "Head", "Light", "AmplifierLights", "LightTable", "PointLight", "Pose",
    "PoseSource", "SpotLight", "Terms", "View",
    "beam_line_term", "get_profile", "inverse_screen_distance", "orientation_term",
    "mono_view", "presets", "screen_center_term", "side_by_side", "stereo_views",
]
