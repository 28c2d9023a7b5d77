"""A procedural helicopter with a searchlight (paper §4, Figure 2).

Body frame: nose along local −Z, +Y up, metres, origin at the fuselage's centre. The
searchlight is a :class:`~lightamp.scene.LightNode` child of a mount under the nose; its
aim is set every frame by a hook (see :class:`SearchlightAim`).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from lightamp.core.lights import Beam, SpotLight
from lightamp.core.transforms import compose, quat_from_axis_angle
from lightamp.scene.geometry import Mesh, box, cylinder, merge, sphere
from lightamp.scene.material import Material
from lightamp.scene.nodes import LightNode, MeshNode, Node

from .config import LampConfig
from .flight import FlightPath

Array = NDArray[np.float64]

#: Where the searchlight sits in the body frame (under the nose).
LAMP_MOUNT = (0.0, -1.05, -1.7)

_HULL = Material(ambient=(0.22, 0.26, 0.24), diffuse=(0.3, 0.36, 0.32),
                 specular=(0.4, 0.4, 0.4), shininess=40.0)
_GLASS = Material(ambient=(0.05, 0.08, 0.1), diffuse=(0.08, 0.12, 0.16),
                  specular=(0.9, 0.9, 0.9), shininess=96.0, emission=(0.03, 0.06, 0.08))
_DARK = Material(ambient=(0.06, 0.06, 0.06), diffuse=(0.08, 0.08, 0.08),
                 specular=(0.2, 0.2, 0.2), shininess=16.0)
_STRIPE = Material(ambient=(0.5, 0.45, 0.1), diffuse=(0.7, 0.6, 0.1))
_RED = Material(ambient=(0, 0, 0), diffuse=(0.2, 0, 0), emission=(1.0, 0.1, 0.05))
_GREEN = Material(ambient=(0, 0, 0), diffuse=(0, 0.2, 0), emission=(0.1, 1.0, 0.2))
_LENS = Material(ambient=(0, 0, 0), diffuse=(0.3, 0.3, 0.3), emission=(1.0, 0.97, 0.9))


def _along_z(mesh: Mesh) -> Mesh:
    """A mesh built about +Y turned to lie along −Z (its +Y end forward)."""
    return mesh.transformed(compose(rotation=quat_from_axis_angle((1, 0, 0), -math.pi / 2)))


def _scaled_sphere(radii, centre=(0.0, 0.0, 0.0)) -> Mesh:
    return sphere(1.0, segments=20, rings=12).transformed(compose(centre, scale=radii))


def _hull_meshes() -> dict[str, Mesh]:
    body = _scaled_sphere((1.15, 1.1, 2.3), (0.0, 0.0, -0.3))
    engine = box((1.1, 0.55, 1.8)).transformed(compose((0.0, 1.0, 0.5)))
    boom = _along_z(cylinder(0.22, 5.6, segments=12)).transformed(compose((0.0, 0.35, 4.3)))
    fin = box((0.12, 1.5, 0.9)).transformed(compose((0.0, 1.05, 6.9)))
    stab = box((2.0, 0.08, 0.5)).transformed(compose((0.0, 0.35, 6.4)))
    mast = cylinder(0.12, 0.55, segments=10).transformed(compose((0.0, 1.5, 0.2)))
    struts, skids = [], []
    for x in (-0.85, 0.85):
        skids.append(_along_z(cylinder(0.07, 3.6, segments=8)).transformed(
            compose((x, -1.55, -0.2))))
        for z in (-1.2, 0.8):
            struts.append(box((0.07, 0.6, 0.07)).transformed(compose((x * 0.85, -1.25, z))))
    glass = _scaled_sphere((0.95, 0.75, 1.1), (0.0, 0.15, -1.75))
    stripe = box((2.32, 0.18, 1.6)).transformed(compose((0.0, -0.35, 0.3)))
    return {"hull": merge([body, engine, boom, fin, stab]), "dark": merge([mast, *struts,
            *skids]), "glass": glass, "stripe": stripe}


def _rotor(length: float, chord: float, blades: int) -> Mesh:
    parts = []
    for k in range(blades):
        q = quat_from_axis_angle((0, 1, 0), math.pi * k / blades)
        parts.append(box((length, 0.05, chord)).transformed(compose(rotation=q)))
    parts.append(cylinder(0.18, 0.2, segments=10))
    return merge(parts)


class SearchlightAim:
    """Where the searchlight points, as a world target point per time.

    Default (``mode = "sweep"``): a point inside the façade that faces the helicopter, at
    the viewer's eye height, swept sideways by ``±sweep`` m and up and down by about a
    storey, so the beam crosses the windows and "looks" into them; at the helicopter's
    ``front_time`` the sweep is centred, so the beam passes through the viewer's eye.
    ``fixed(target)`` holds a world point (the figure's panels use it).
    """

    def __init__(self, path: FlightPath, lamp: LampConfig, eye: Array, inner_depth: float,
                 storey_height: float) -> None:
        self.path, self.lamp = path, lamp
        self.eye = np.asarray(eye, dtype=np.float64)
        self.inner_depth = float(inner_depth)
        self.storey_height = float(storey_height)
        self.target_override: Array | None = None

    def fixed(self, target: Array | None) -> None:
        """Hold ``target`` (world, metres); ``None`` goes back to sweeping."""
        self.target_override = None if target is None else np.asarray(target, np.float64)

    def target(self, t: float) -> Array:
        if self.target_override is not None:
            return self.target_override
        pos = self.path.position(t)
        n = np.array([pos[0], 0.0, pos[2]])
        n /= max(np.linalg.norm(n), 1e-9)
        side = np.array([n[2], 0.0, -n[0]])
        phase = 2 * math.pi * (t - self.path.front_time) / self.lamp.sweep_period
        lateral = self.lamp.sweep * math.sin(phase)
        vertical = 0.8 * self.storey_height * math.sin(phase * 0.55)
        centre = np.array([0.0, self.eye[1], 0.0]) + n * self.inner_depth
        return centre + side * lateral + np.array([0.0, vertical, 0.0])


def searchlight(lamp: LampConfig) -> SpotLight:
    """The searchlight spot: base intensity ``c0``, a visible beam, GL attenuation tuned so
    that at about 25 m its standard light is moderate and its amplified light saturates."""
    return SpotLight(
        name="searchlight", intensity=lamp.c0, color=(1.0, 0.97, 0.88),
        cutoff=lamp.cutoff, exponent=lamp.exponent, attenuation=(1.0, 0.0, 0.008),
        beam=(Beam(d_min=lamp.d_min, d_max=lamp.d_max, length=lamp.beam_length)
              if lamp.beam else None),
    )


def build_helicopter(path: FlightPath, lamp: LampConfig, aim: SearchlightAim, *,
                     rotor_rpm: float = 240.0) -> tuple[Node, LightNode]:
    """The helicopter node (flying ``path``) and its searchlight node.

    Hooks: the body follows the path, the main rotor turns at ``rotor_rpm`` about +Y and
    the tail rotor five times faster about +X, the red beacon blinks at 1 Hz, and the
    searchlight turns to ``aim.target(t)`` (after its parents moved: hooks run parents
    first).
    """

    def fly(node: Node, t: float, dt: float) -> None:
        node.translation = path.position(t)
        node.rotation = path.orientation(t)

    heli = Node("helicopter", on_update=fly)
    for name, mesh in _hull_meshes().items():
        material = {"hull": _HULL, "dark": _DARK, "glass": _GLASS, "stripe": _STRIPE}[name]
        heli.add(MeshNode(f"helicopter:{name}", mesh, material))

    omega = 2 * math.pi * rotor_rpm / 60.0

    def spin_main(node: Node, t: float, dt: float) -> None:
        node.rotation = quat_from_axis_angle((0, 1, 0), (omega * t) % (2 * math.pi))

    def spin_tail(node: Node, t: float, dt: float) -> None:
        node.rotation = quat_from_axis_angle((1, 0, 0), (5 * omega * t) % (2 * math.pi))

    main = heli.add(Node("main_rotor", translation=(0.0, 1.85, 0.2), on_update=spin_main))
    main.add(MeshNode("main_rotor:blades", _rotor(10.5, 0.32, 4), _DARK))
    tail = heli.add(Node("tail_rotor", translation=(0.22, 1.0, 7.05), on_update=spin_tail))
    tail.add(MeshNode("tail_rotor:blades", _rotor(1.7, 0.16, 2).transformed(
        compose(rotation=quat_from_axis_angle((0, 0, 1), math.pi / 2))), _DARK))

    beacon = MeshNode("beacon", sphere(0.13, segments=10, rings=6), _RED,
                      translation=(0.0, 1.35, 1.3))

    def blink(node: Node, t: float, dt: float) -> None:
        node.visible = (t % 1.0) < 0.35

    beacon.on_update = blink
    heli.add(beacon)
    heli.add(MeshNode("nav_left", sphere(0.1, segments=8, rings=6), _RED,
                      translation=(-1.0, 0.35, 6.4)))
    heli.add(MeshNode("nav_right", sphere(0.1, segments=8, rings=6), _GREEN,
                      translation=(1.0, 0.35, 6.4)))

    def point(node: Node, t: float, dt: float) -> None:
        node.look_at(aim.target(t))

    lamp_node = LightNode(searchlight(lamp), translation=LAMP_MOUNT, on_update=point)
    heli.add(lamp_node)
    housing = _along_z(cylinder(0.32, 0.6, segments=16)).transformed(compose((0, 0, 0.25)))
    lamp_node.add(MeshNode("searchlight:housing", housing, _DARK))
    lens = _along_z(cylinder(0.27, 0.04, segments=16, caps=True)).transformed(
        compose((0, 0, -0.07)))
    lamp_node.add(MeshNode("searchlight:lens", lens, _LENS))
    return heli, lamp_node


