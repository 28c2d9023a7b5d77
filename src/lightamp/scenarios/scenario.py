"""The helicopter scenario assembled: scene, head, HMD, amplifier, head motion, lamp aim.

:func:`build_scenario` turns a :class:`~lightamp.scenarios.config.ScenarioConfig` into a
:class:`HelicopterScenario`. Only the searchlight is amplified (the paper's scene): the
moon, the street lamp and the room's light carry gains of 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lightamp.core import presets
from lightamp.core.amplifier import Amplifier
from lightamp.core.head import Head
from lightamp.core.hmd import HMDProfile, get_profile
from lightamp.core.lights import DirectionalLight, PointLight
from lightamp.core.pose import Pose
from lightamp.core.transforms import normalize, quat_to_matrix
from lightamp.core.view import View
from lightamp.scene.frame import FrameLoop, FrameState
from lightamp.scene.nodes import HeadNode, LightNode, Node, Scene

from .city import Layout, build_city
from .config import ScenarioConfig
from .flight import FlightPath
from .helicopter import LAMP_MOUNT, SearchlightAim, build_helicopter
from .motion import CatchTheBeam, look_quat

Array = NDArray[np.float64]

#: Direction the moonlight travels (world): from behind the building toward the street,
#: so it lights the sides of things that face the viewer's window.
MOON_DIRECTION = normalize(np.array([0.45, -0.55, 0.7]))
NIGHT_SKY = (0.012, 0.018, 0.045)
NIGHT_AMBIENT = (0.05, 0.055, 0.07)


@dataclass
class HelicopterScenario:
    """Everything one run needs. ``lamp`` is the searchlight's node (``lamp.light`` its
    core :class:`~lightamp.core.SpotLight`, ``lamp.effective`` this frame's intensity);
    ``head_node`` carries the head (at the scene's root: its tracked poses are world
    poses), ``profile`` is the HMD the views are made for."""

    config: ScenarioConfig
    scene: Scene
    head_node: HeadNode
    profile: HMDProfile
    layout: Layout
    path: FlightPath
    aim: SearchlightAim
    helicopter: Node
    lamp: LightNode
    amplifier: Amplifier

    @property
    def eye(self) -> Array:
        return self.layout.eye

    @property
    def head(self) -> Head:
        """The head as of the last frame (world)."""
        return self.head_node.head

    def views(self, head: Head | None = None, *, stereo: bool = False) -> tuple[View, ...]:
        """The HMD's views of ``head`` (default :attr:`head`): ``(left, right)`` in
        stereo, else the one cyclopean view."""
        head = self.head if head is None else head
        return self.profile.views(head) if stereo else (self.profile.view(head),)

    def lamp_position(self, t: float) -> Array:
        """World position of the searchlight at ``t`` (from the flight path, no scene
        update needed)."""
        r = quat_to_matrix(self.path.orientation(t))
        return self.path.position(t) + r @ np.asarray(LAMP_MOUNT)

    def head_motion(self) -> CatchTheBeam:
        """The configured scripted head motion (a pose source)."""
        c = self.config
        return CatchTheBeam(c.head_motion, self.eye, self.lamp_position,
                            front_time=c.helicopter.front_time, duration=c.video.duration)

    def look_at_lamp(self, t: float) -> Pose:
        """A head pose at the viewer's place looking straight at the lamp at ``t``."""
        return Pose.make(t, self.eye, look_quat(self.eye, self.lamp_position(t)))

    def away_target(self, t: float) -> Array:
        """A street point well away from the viewer, for "beam pointing away"."""
        p = self.lamp_position(t)
        return np.array([p[0] + 16.0, 0.0, p[2] + 10.0])

    def frame_loop(self, *, amplified: bool = True, pose_source=None,
                   on_frame=None) -> FrameLoop:
        """A frame loop over this scenario, with or without the amplifier."""
        return FrameLoop(self.scene, self.head_node, self.amplifier if amplified else None,
                         pose_source, on_frame=on_frame)

    def still(self, t: float, *, pose: Pose, amplified: bool,
              target: Array | None = None) -> FrameState:
        """Run one frame at ``t`` with the head at ``pose`` and the lamp aimed at
        ``target`` (world; ``None`` sweeps as in the video); returns the frame state."""
        self.aim.fixed(target)
        try:
            self.head_node.track(pose)
            return self.frame_loop(amplified=amplified).step(t, 0.0)
        finally:
            self.aim.fixed(None)


def build_scenario(config: ScenarioConfig) -> HelicopterScenario:
    """Build the night scene, the helicopter and its searchlight, the head and the
    amplifier ``presets.helicopter((c0, c1, c2))`` with the configured fovea."""
    c = config
    scene = Scene(global_ambient=NIGHT_AMBIENT, background=NIGHT_SKY)
    city, layout = build_city(c.building, c.viewer, moon_direction=MOON_DIRECTION)
    scene.add(city)
    h = c.helicopter
    path = FlightPath(radius=h.path_radius, altitude=h.altitude, speed=h.speed,
                      front_time=h.front_time, clockwise=h.clockwise)
    inner = c.building.depth / 2 - 0.3 - c.viewer.distance_from_window
    aim = SearchlightAim(path, c.lamp, layout.eye, inner, c.building.storey_height)
    heli, lamp = build_helicopter(path, c.lamp, aim, rotor_rpm=h.rotor_rpm)
    scene.add(heli)
    for light in _ambient_lights(layout):
        scene.add(LightNode(light))
    head_node = scene.add(HeadNode(name="head", translation=(0.0, 0.0, 0.0)))
    start = Head.looking(layout.eye, (0.0, 0.0, 1.0))
    head_node.track(Pose.make(0.0, start.position, start.orientation))
    scene.update_transforms()
    amp = presets.helicopter((c.lamp.c0, c.lamp.c1, c.lamp.c2), fovea_deg=c.viewer.fovea)
    return HelicopterScenario(c, scene, head_node, get_profile(c.viewer.hmd), layout, path,
                              aim, heli, lamp, amp)


def _ambient_lights(layout: Layout) -> list:
    """Moonlight, one street lamp in front and a dim light in the room; not amplified."""
    road_z = layout.building.depth / 2 + 10.0
    y_room = layout.floor_y(layout.viewer.storey) + layout.building.storey_height - 0.4
    return [
        DirectionalLight(name="moon", direction=tuple(MOON_DIRECTION),
                         color=(0.3, 0.33, 0.45), intensity=1.0, gain_d=0.0, gain_a=0.0),
        PointLight(name="street_lamp", position=(8.0, 4.7, road_z + 5.7),
                   color=(1.0, 0.75, 0.4), intensity=1.6, attenuation=(1.0, 0.0, 0.02),
                   gain_d=0.0, gain_a=0.0),
        PointLight(name="room_light", position=(0.0, y_room, layout.inner_face_z - 3.2),
                   color=(0.8, 0.85, 1.0), intensity=0.22, attenuation=(1.0, 0.3, 0.0),
                   gain_d=0.0, gain_a=0.0),
    ]
