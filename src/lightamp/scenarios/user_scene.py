"""A user's own glTF scene as a scenario the viewer runs (``lightamp view my_scene.glb``).

The scene and its ``KHR_lights_punctual`` lights come from :func:`lightamp.scene.gltf.
load_gltf`; the head starts outside the scene's bounds, level, looking at its brightest
light (the *lamp* the window's title reports). The amplifier is the gain rule with the
scenario's fovea; lights carry their own gains and beams from the file's ``extras``.
"""

from __future__ import annotations

from dataclasses import dataclass
from os import PathLike

import numpy as np
from numpy.typing import NDArray

from lightamp.core.amplifier import Amplifier
from lightamp.core.head import Head
from lightamp.core.hmd import HMDProfile, get_profile
from lightamp.core.pose import Pose
from lightamp.core.view import View
from lightamp.scene.frame import FrameLoop
from lightamp.scene.gltf import load_gltf, viewpoint
from lightamp.scene.nodes import HeadNode, LightNode, Scene

from .config import ScenarioConfig
from .motion import look_quat

Array = NDArray[np.float64]


@dataclass
class UserScenario:
    """What the viewer needs of a scenario, for a scene from a file."""

    config: ScenarioConfig
    scene: Scene
    head_node: HeadNode
    profile: HMDProfile
    lamp: LightNode
    amplifier: Amplifier
    eye: Array

    @property
    def head(self) -> Head:
        return self.head_node.head

    def views(self, head: Head | None = None, *, stereo: bool = False) -> tuple[View, ...]:
        head = self.head if head is None else head
        return self.profile.views(head) if stereo else (self.profile.view(head),)

    def lamp_position(self, t: float) -> Array:
        """Where the lamp is (world; the file's lights do not move)."""
        light = self.lamp.light
        return np.asarray(getattr(light, "position", self.eye - np.asarray(light.direction)))

    def frame_loop(self, *, amplified: bool = True, pose_source=None,  # noqa: ANN001
                   on_frame=None) -> FrameLoop:  # noqa: ANN001
        return FrameLoop(self.scene, self.head_node, self.amplifier if amplified else None,
                         pose_source, on_frame=on_frame)


def build_user_scenario(config: ScenarioConfig, path: str | PathLike[str], *,
                        scale: float = 1.0) -> UserScenario:
    """Load ``path`` (glTF 2.0) and place a head to look at its brightest light."""
    scene = load_gltf(path, scale=scale)
    try:
        lamp, eye, target = viewpoint(scene)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None
    head_node = scene.add(HeadNode(name="head"))
    head_node.track(Pose.make(0.0, eye, look_quat(eye, target)))
    scene.update_transforms()
    amplifier = Amplifier(fovea_deg=config.viewer.fovea)
    return UserScenario(config, scene, head_node, get_profile(config.viewer.hmd), lamp,
                        amplifier, eye)
