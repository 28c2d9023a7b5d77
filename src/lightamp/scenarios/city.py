"""The static night city: the building with window openings, the viewer's room, street,
ground and neighbouring blocks. Built in code from boxes and planes (no assets).

World frame as in :mod:`lightamp.scenarios.flight`: street at ``y = 0``, the building
centred on the ``y`` axis, the viewer's window on the ``+z`` façade at ``x = 0``.
Static geometry is merged per material, so the whole city is a handful of draw calls.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from lightamp.core.transforms import compose, quat_from_axis_angle
from lightamp.scene.geometry import Mesh, box, merge, plane
from lightamp.scene.material import Material
from lightamp.scene.nodes import MeshNode, Node

from .config import BuildingConfig, ViewerConfig

Array = NDArray[np.float64]

WALL = 0.3           #: façade thickness, m
SLAB = 0.25          #: floor slab thickness, m
PARTITION = 0.12     #: interior wall thickness, m
WINDOW_W = 2.0       #: window opening width, m
SILL = 0.9           #: sill height above the floor, m
WINDOW_TOP = 2.6     #: window head height above the floor, m
ROOM_DEPTH = 4.5     #: viewer's room, from the façade's inner face inward, m

MATERIALS: dict[str, Material] = {
    "facade": Material(ambient=(0.55, 0.52, 0.5), diffuse=(0.55, 0.52, 0.5),
                       specular=(0.05, 0.05, 0.05), shininess=8.0),
    "slab": Material(ambient=(0.4, 0.4, 0.4), diffuse=(0.42, 0.42, 0.42)),
    "room_wall": Material(ambient=(0.6, 0.57, 0.5), diffuse=(0.42, 0.4, 0.35)),
    "room_floor": Material(ambient=(0.45, 0.3, 0.18), diffuse=(0.45, 0.3, 0.18),
                           specular=(0.15, 0.15, 0.15), shininess=24.0),
    "furniture": Material(ambient=(0.3, 0.22, 0.16), diffuse=(0.32, 0.23, 0.16)),
    "frame": Material(ambient=(0.12, 0.12, 0.13), diffuse=(0.15, 0.15, 0.16),
                      specular=(0.3, 0.3, 0.3), shininess=32.0),
    "road": Material(ambient=(0.12, 0.12, 0.13), diffuse=(0.14, 0.14, 0.15)),
    "marking": Material(ambient=(0.7, 0.7, 0.6), diffuse=(0.75, 0.75, 0.65)),
    "ground": Material(ambient=(0.1, 0.13, 0.08), diffuse=(0.12, 0.16, 0.1)),
    "pavement": Material(ambient=(0.3, 0.3, 0.3), diffuse=(0.32, 0.32, 0.31)),
    "block": Material(ambient=(0.28, 0.29, 0.33), diffuse=(0.3, 0.31, 0.35)),
    "lit_window": Material(ambient=(0, 0, 0), diffuse=(0.1, 0.1, 0.1),
                           emission=(0.55, 0.42, 0.2)),
    "dark_window": Material(ambient=(0.05, 0.06, 0.08), diffuse=(0.06, 0.07, 0.09),
                            specular=(0.5, 0.5, 0.55), shininess=64.0),
    "lamp_post": Material(ambient=(0.1, 0.1, 0.1), diffuse=(0.15, 0.15, 0.15)),
    "lamp_head": Material(ambient=(0, 0, 0), diffuse=(0.2, 0.2, 0.2),
                          emission=(1.0, 0.8, 0.45)),
    "moon": Material(ambient=(0, 0, 0), diffuse=(0, 0, 0), emission=(0.85, 0.87, 0.95)),
}


@dataclass(frozen=True)
class Layout:
    """Derived dimensions of the building and the viewer's place (metres, world)."""

    building: BuildingConfig
    viewer: ViewerConfig

    @property
    def height(self) -> float:
        return self.building.storeys * self.building.storey_height

    def floor_y(self, storey: int) -> float:
        """Top of the floor slab of ``storey`` (0 = the street)."""
        return storey * self.building.storey_height

    def window_columns(self, length: float) -> Array:
        """Window centres along a façade of ``length``: an odd count, one at the middle."""
        n = max(1, int(length // 3.6))
        n -= 1 - n % 2
        return (np.arange(n) + 0.5) * (length / n) - length / 2

    @property
    def room_half_width(self) -> float:
        """Half width of the viewer's room: from pier centre to pier centre."""
        cols = self.window_columns(self.building.width)
        return float(cols[1] - cols[0]) / 2 if len(cols) > 1 else self.building.width / 2 - WALL

    @property
    def inner_face_z(self) -> float:
        """``z`` of the inner face of the viewer's façade."""
        return self.building.depth / 2 - WALL

    @property
    def eye(self) -> Array:
        """The viewer's standing eye position (head, cyclopean)."""
        return np.array([0.0, self.floor_y(self.viewer.storey) + self.viewer.eye_height,
                         self.inner_face_z - self.viewer.distance_from_window])


class _Batch:
    """Meshes collected per material name, merged into one node each."""

    def __init__(self) -> None:
        self.parts: dict[str, list[Mesh]] = defaultdict(list)

    def box(self, material: str, centre, size, rotation=(0.0, 0.0, 0.0, 1.0)) -> None:
        self.parts[material].append(box(size).transformed(compose(centre, rotation)))

    def add(self, material: str, mesh: Mesh) -> None:
        self.parts[material].append(mesh)

    def nodes(self, prefix: str) -> list[MeshNode]:
        return [MeshNode(f"{prefix}:{name}", merge(parts), MATERIALS[name])
                for name, parts in self.parts.items() if parts]


def _facade(batch: _Batch, layout: Layout, length: float, centre_offset: float,
            yaw_deg: float, *, glass: bool) -> None:
    """One façade wall with a grid of window openings.

    Built in a local frame (wall along x, outer face toward +z at ``z = centre_offset``)
    and turned by ``yaw_deg`` about +y. Each storey is a spandrel under the sills, a band
    over the window heads and piers between the openings.
    """
    b = layout.building
    h = b.storey_height
    q = quat_from_axis_angle((0.0, 1.0, 0.0), math.radians(yaw_deg))
    z = centre_offset - WALL / 2
    rot = compose(rotation=q)

    def put(material: str, cx: float, cy: float, cz: float, size) -> None:
        c = rot[:3, :3] @ np.array([cx, cy, cz])
        batch.box(material, c, size, q)

    cols = layout.window_columns(length)
    for s in range(b.storeys):
        y0 = layout.floor_y(s)
        put("facade", 0.0, y0 + SILL / 2, z, (length + 2 * WALL, SILL, WALL))
        put("facade", 0.0, y0 + (WINDOW_TOP + h) / 2, z, (length + 2 * WALL, h - WINDOW_TOP, WALL))
        edges = [-length / 2 - WALL] + [e for c in cols for e in (c - WINDOW_W / 2,
                                                                 c + WINDOW_W / 2)]
        edges.append(length / 2 + WALL)
        for a, e in zip(edges[0::2], edges[1::2], strict=True):
            if e - a > 1e-6:
                put("facade", (a + e) / 2, y0 + (SILL + WINDOW_TOP) / 2, z,
                    (e - a, WINDOW_TOP - SILL, WALL))
        for c in cols:
            # Window frame: a sill ledge and a thin mullion, dark metal.
            put("frame", c, y0 + SILL + 0.03, z + WALL / 2, (WINDOW_W + 0.2, 0.06, 0.12))
            if glass:
                put("dark_window", c, y0 + (SILL + WINDOW_TOP) / 2, z - WALL / 2 + 0.02,
                    (WINDOW_W, WINDOW_TOP - SILL, 0.02))


def _building(batch: _Batch, layout: Layout) -> None:
    b = layout.building
    w, d = b.width, b.depth
    _facade(batch, layout, w, d / 2, 0.0, glass=False)         # +z: the viewer's façade
    _facade(batch, layout, w, d / 2, 180.0, glass=False)       # −z
    _facade(batch, layout, d, w / 2, 90.0, glass=False)        # +x
    _facade(batch, layout, d, w / 2, -90.0, glass=False)       # −x
    for s in range(1, b.storeys + 1):
        y = layout.floor_y(s)
        batch.box("slab", (0.0, y - SLAB / 2, 0.0), (w, SLAB, d))
    # A parapet on the roof.
    top = layout.height
    batch.box("facade", (0.0, top + 0.5, d / 2 - 0.15), (w + 0.6, 1.0, 0.3))
    batch.box("facade", (0.0, top + 0.5, -d / 2 + 0.15), (w + 0.6, 1.0, 0.3))
    batch.box("facade", (w / 2 - 0.15, top + 0.5, 0.0), (0.3, 1.0, d))
    batch.box("facade", (-w / 2 + 0.15, top + 0.5, 0.0), (0.3, 1.0, d))


def _room(batch: _Batch, layout: Layout) -> None:
    """The viewer's room: partitions left, right and back (with a door), a floor finish,
    a table and a chair, so it reads as a room."""
    h = layout.building.storey_height
    y0 = layout.floor_y(layout.viewer.storey)
    half = layout.room_half_width
    z1 = layout.inner_face_z
    z0 = z1 - ROOM_DEPTH
    clear = h - SLAB
    for x in (-half, half):
        batch.box("room_wall", (x, y0 + clear / 2, (z0 + z1) / 2), (PARTITION, clear, ROOM_DEPTH))
    door_w, door_h = 0.9, 2.1
    side = (2 * half - door_w) / 2
    batch.box("room_wall", (-half + side / 2, y0 + clear / 2, z0), (side, clear, PARTITION))
    batch.box("room_wall", (half - side / 2, y0 + clear / 2, z0), (side, clear, PARTITION))
    batch.box("room_wall", (0.0, y0 + (door_h + clear) / 2, z0),
              (door_w, clear - door_h, PARTITION))
    batch.box("room_floor", (0.0, y0 + 0.01, (z0 + z1) / 2), (2 * half, 0.02, ROOM_DEPTH))
    # Inner faces of the façade around the window, in the room's wall colour.
    cx = 0.0
    batch.box("room_wall", (cx, y0 + SILL / 2, z1 - 0.01), (2 * half, SILL, 0.02))
    batch.box("room_wall", (cx, y0 + (WINDOW_TOP + clear) / 2, z1 - 0.01),
              (2 * half, clear - WINDOW_TOP, 0.02))
    pier = half - WINDOW_W / 2
    for sgn in (-1.0, 1.0):
        batch.box("room_wall", (sgn * (WINDOW_W / 2 + pier / 2), y0 + (SILL + WINDOW_TOP) / 2,
                                z1 - 0.01), (pier, WINDOW_TOP - SILL, 0.02))
    # A table by the left wall and a chair.
    tx, tz = -half + 0.6, z0 + 1.6
    batch.box("furniture", (tx, y0 + 0.74, tz), (0.9, 0.05, 1.4))
    for dx in (-0.38, 0.38):
        for dz in (-0.62, 0.62):
            batch.box("furniture", (tx + dx, y0 + 0.36, tz + dz), (0.05, 0.72, 0.05))
    cx2, cz2 = tx + 0.75, tz + 0.2
    batch.box("furniture", (cx2, y0 + 0.45, cz2), (0.45, 0.05, 0.45))
    batch.box("furniture", (cx2 + 0.2, y0 + 0.7, cz2), (0.05, 0.5, 0.45))


def _street(batch: _Batch, layout: Layout, rng: np.random.Generator) -> None:
    d = layout.building.depth
    batch.add("ground", plane(400.0, 400.0, subdivisions=8).transformed(
        compose((0.0, -0.02, 0.0))))
    # Pavement around the building, a road along x in front of the viewer's façade.
    batch.box("pavement", (0.0, 0.05, 0.0), (layout.building.width + 8.0, 0.1, d + 8.0))
    road_z = d / 2 + 4.0 + 6.0
    batch.box("road", (0.0, 0.005, road_z), (400.0, 0.01, 12.0))
    for x in np.arange(-100.0, 100.0, 6.0):
        batch.box("marking", (float(x), 0.012, road_z), (3.0, 0.01, 0.18))
    batch.box("pavement", (0.0, 0.06, road_z + 8.0), (400.0, 0.12, 4.0))
    # Street lamps along the far pavement.
    for x in (-24.0, -8.0, 8.0, 24.0):
        batch.box("lamp_post", (x, 2.5, road_z + 7.0), (0.15, 5.0, 0.15))
        batch.box("lamp_post", (x, 5.0, road_z + 6.3), (0.12, 0.12, 1.5))
        batch.box("lamp_head", (x, 4.92, road_z + 5.7), (0.35, 0.1, 0.35))
    # Blocks across the street and to the sides, with a few lit windows.
    blocks = [(-40.0, 85.0, 22.0, 13.0), (-12.0, 80.0, 18.0, 9.0), (14.0, 88.0, 24.0, 16.0),
              (44.0, 82.0, 18.0, 11.0), (-70.0, 20.0, 20.0, 14.0), (72.0, 0.0, 22.0, 18.0),
              (-20.0, -75.0, 26.0, 20.0), (24.0, -80.0, 20.0, 12.0)]
    for bx, bz, size, height in blocks:
        batch.box("block", (bx, height / 2, bz), (size, height, size))
        _lit_windows(batch, bx, bz, size, height, rng)


def _lit_windows(batch: _Batch, bx: float, bz: float, size: float, height: float,
                 rng: np.random.Generator) -> None:
    """Window panes on every face of a block, about a third of them lit."""
    half = size / 2 + 0.02
    for face in range(4):
        yaw = math.radians(90.0 * face)
        q = quat_from_axis_angle((0.0, 1.0, 0.0), yaw)
        normal = np.array([math.sin(yaw), 0.0, math.cos(yaw)])
        along = np.array([math.cos(yaw), 0.0, -math.sin(yaw)])
        for y in np.arange(2.0, height - 1.0, 3.2):
            for u in np.arange(-size / 2 + 1.5, size / 2 - 1.0, 3.0):
                name = "lit_window" if rng.random() < 0.3 else "dark_window"
                c = np.array([bx, y, bz]) + normal * half + along * u
                batch.box(name, c, (1.4, 1.6, 0.04), q)


def _moon(batch: _Batch, direction: Array) -> None:
    from lightamp.scene.geometry import sphere

    c = -np.asarray(direction) * 350.0
    batch.add("moon", sphere(9.0, segments=24, rings=12).transformed(compose(c)))


def build_city(building: BuildingConfig, viewer: ViewerConfig, *,
               moon_direction: Array, seed: int = 7) -> tuple[Node, Layout]:
    """The static city as one node (children merged per material) and its layout."""
    layout = Layout(building, viewer)
    batch = _Batch()
    _building(batch, layout)
    _room(batch, layout)
    _street(batch, layout, np.random.default_rng(seed))
    _moon(batch, moon_direction)
    root = Node("city")
    for node in batch.nodes("city"):
        root.add(node)
    return root, layout
