"""lightamp: view-dependent light amplification for head-mounted displays.

The top level re-exports the core (numpy only); the renderer, scenarios and tracking live
in subpackages and are imported only when used.
"""

from .core import (
    PROFILES,
    Amplifier,
    AmplifierLights,
    Beam,
    DirectionalLight,
    Fov,
    Head,
    HMDProfile,
    Light,
    PointLight,
    Pose,
    SpotLight,
    View,
    presets,
)

__version__ = "0.1.0"

__all__ = [
    "PROFILES", "Amplifier", "Beam", "DirectionalLight", "Fov", "HMDProfile", "Head", "Light",
    "AmplifierLights", "PointLight", "Pose", "SpotLight", "View", "presets", "__version__",
]
