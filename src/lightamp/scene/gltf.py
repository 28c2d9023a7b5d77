"""A user's glTF 2.0 scene (``.glb``/``.gltf``, as Blender exports it) as a lightamp scene,
with its ``KHR_lights_punctual`` lights.

glTF's frame is lightamp's (right-handed, +Y up, metres; lights and cameras look down
their local −Z), so node transforms carry over unchanged. Meshes come through trimesh
(baked to world space, one mesh node per glTF mesh instance, the material's
``baseColorFactor`` as diffuse and ambient colour); lights through pygltflib, each at its
node's world position and −Z axis.

Light parameters (glTF → lightamp):

- ``color`` (linear RGB) → ``color``; ``intensity`` → ``intensity × scale``:
  point and spot lights are in candela, so at ``scale = 1`` a 1 cd light lights a white
  surface 1 m away and facing it with its full colour, falling off as ``1/d²``
  (attenuation ``(kc, kl, kq) = (0, 0, 1)``; glTF's optional ``range`` is not used);
  directional lights are in lux, taken as is (× ``scale``).
- Blender's exporter (``io_scene_gltf2``) writes, from a light of power ``P`` W (a sun of
  strength ``S`` W/m²) and exposure ``e``, in its lighting modes: *Standard* (the
  default, physical): ``P / 4π × 683 × 2^e`` cd (683 lm/W, its ``PBR_WATTS_TO_LUMENS``)
  and ``S × 683 × 2^e`` lux; *Unitless*: ``P / 4π × 2^e`` cd and ``S × 2^e``; *Raw*:
  ``P × 2^e`` and ``S × 2^e``. A 1,000 W Standard point light is 54,351 cd, far past a
  display's range at GL lighting: pass ``scale`` (``4π/683 ≈ 0.0184`` turns Standard cd
  back into W, ``1/683`` lux into W/m²), or export Unitless. Its spot cone: outer =
  ``spot_size / 2``, inner = outer × (1 − ``spot_blend``); its ``extras`` are the light
  data's custom properties (``gain_d`` etc. set there), the node's those of the object.
  Lights shine down the node's −Z: newer exporters fold Blender's −90° X correction into
  the node, older ones add a child ``<object>_Orientation`` node carrying the light
  (its parent's name and extras are the light's).
- spot ``outerConeAngle`` (radians, default π/4) → ``cutoff`` (its half-angle in degrees);
  ``innerConeAngle`` (default 0) → ``exponent``: glTF's falloff (``t²`` of the cosine's
  position ``t`` between outer and inner) is 1/4 at the angle whose cosine lies half way
  between theirs; the GL exponent is chosen to give the same 1/4 there,
  ``e = ln 0.25 / ln cos θ½`` (0, a hard edge, when inner = outer).
- per-light gains from the light's ``extras`` (or its node's): ``gain_d``, ``gain_a``, and
  a visible beam with ``beam_d_min``/``beam_d_max`` (metres) on a spot.

Anything else a file holds (cameras, animations, textures) is not read. Bad input (a file
that is not glTF, an unknown light type, a light index that does not exist, bad values)
raises :class:`GltfError` naming the file, the light and the field.
"""

from __future__ import annotations

import math
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..core.lights import Beam, DirectionalLight, Light, PointLight, SpotLight
from ..core.transforms import look_rotation, quat_from_matrix
from .geometry import from_trimesh
from .material import Material
from .nodes import LightNode, MeshNode, Scene

__all__ = ["GltfError", "gltf_light", "load_gltf", "spot_exponent", "viewpoint"]

Array = NDArray[np.float64]
EXTENSION = "KHR_lights_punctual"


class GltfError(ValueError):
    """A glTF file that cannot be read as a scene; the message names file, item, field."""


def spot_exponent(inner: float, outer: float) -> float:
    """The GL spot exponent matching glTF's cone falloff (see the module docstring)."""
    ci, co = math.cos(inner), math.cos(outer)
    if ci - co < 1e-9:
        return 0.0
    c_half = 0.5 * (ci + co)
    return math.log(0.25) / math.log(c_half)


def _number(value: Any, where: str, field: str, *, lo: float = 0.0,
            hi: float = math.inf) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise GltfError(f"{where}: {field} must be a number, got {value!r}") from None
    if not (math.isfinite(x) and lo <= x <= hi):
        raise GltfError(f"{where}: {field} must be in [{lo}, {hi}], got {value!r}")
    return x


def gltf_light(spec: dict[str, Any], name: str, extras: dict[str, Any], *,
               scale: float = 1.0, where: str = "light") -> Light:
    """One ``KHR_lights_punctual`` light record as a lightamp light (at the origin,
    pointing down −Z: its node places it)."""
    kind = spec.get("type")
    color = spec.get("color", [1.0, 1.0, 1.0])
    if not (isinstance(color, list | tuple) and len(color) == 3):
        raise GltfError(f"{where}: color must be 3 numbers, got {color!r}")
    rgb = tuple(_number(c, where, "color") for c in color)
    intensity = _number(spec.get("intensity", 1.0), where, "intensity") * scale
    gains: dict[str, Any] = {}
    for key in ("gain_d", "gain_a"):
        if key in extras:
            gains[key] = _number(extras[key], where, f"extras.{key}")
    common = {"color": rgb, "intensity": intensity, "name": name, **gains}
    if kind == "directional":
        return DirectionalLight(direction=(0.0, 0.0, -1.0), **common)
    if kind == "point":
        return PointLight(attenuation=(0.0, 0.0, 1.0), **common)
    if kind == "spot":
        cone = spec.get("spot", {})
        outer = _number(cone.get("outerConeAngle", math.pi / 4), where,
                        "spot.outerConeAngle", hi=math.pi / 2)
        inner = _number(cone.get("innerConeAngle", 0.0), where, "spot.innerConeAngle",
                        hi=outer)
        if outer <= 0:
            raise GltfError(f"{where}: spot.outerConeAngle must be > 0, got {outer}")
        beam = None
        if "beam_d_min" in extras or "beam_d_max" in extras:
            beam = Beam(d_min=_number(extras.get("beam_d_min", 1.0), where, "extras.beam_d_min"),
                        d_max=_number(extras.get("beam_d_max", 10.0), where,
                                      "extras.beam_d_max"))
        return SpotLight(attenuation=(0.0, 0.0, 1.0), direction=(0.0, 0.0, -1.0),
                         cutoff=math.degrees(outer), exponent=spot_exponent(inner, outer),
                         beam=beam, **common)
    raise GltfError(f"{where}: type must be 'point', 'spot' or 'directional', got {kind!r}")


def _local_matrix(node: Any) -> Array:
    if node.matrix is not None:
        return np.asarray(node.matrix, np.float64).reshape(4, 4).T   # glTF: column-major
    t = np.asarray(node.translation or (0.0, 0.0, 0.0), np.float64)
    x, y, z, w = np.asarray(node.rotation or (0.0, 0.0, 0.0, 1.0), np.float64)
    s = np.asarray(node.scale or (1.0, 1.0, 1.0), np.float64)
    r = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = r * s
    m[:3, 3] = t
    return m


def _world_matrices(doc: Any) -> dict[int, Array]:
    """World matrix of every node reachable from the default scene (or all roots)."""
    scenes = doc.scenes or []
    index = doc.scene if doc.scene is not None else 0
    if scenes:
        roots = list(scenes[index].nodes or [])
    else:
        children = {c for n in doc.nodes for c in (n.children or [])}
        roots = [i for i in range(len(doc.nodes)) if i not in children]
    out: dict[int, Array] = {}
    stack = [(i, np.eye(4)) for i in roots]
    while stack:
        i, parent = stack.pop()
        if i in out:
            continue
        m = parent @ _local_matrix(doc.nodes[i])
        out[i] = m
        stack.extend((c, m) for c in (doc.nodes[i].children or []))
    return out


def load_gltf(path: str | PathLike[str], *, scale: float = 1.0) -> Scene:
    """Load a glTF 2.0 file as a :class:`Scene`: its meshes and its punctual lights
    (``scale`` multiplies light intensities, see the module docstring)."""
    import pygltflib
    import trimesh

    path = Path(path)
    if not path.is_file():
        raise GltfError(f"{path}: no such file")
    try:
        doc = pygltflib.GLTF2().load(str(path))
    except Exception as exc:  # pygltflib raises many kinds for malformed files
        raise GltfError(f"{path}: not a glTF 2.0 file ({type(exc).__name__}: {exc})") from None
    if doc is None:
        raise GltfError(f"{path}: not a glTF 2.0 file")
    scene = Scene()
    try:
        loaded = trimesh.load(str(path), force="scene", process=False)
    except Exception as exc:  # trimesh raises many kinds too
        raise GltfError(f"{path}: meshes could not be read ({exc})") from None
    for node_name in loaded.graph.nodes_geometry:
        matrix, geometry_name = loaded.graph[node_name]
        geometry = loaded.geometry[geometry_name]
        if not isinstance(geometry, trimesh.Trimesh) or len(geometry.faces) == 0:
            continue
        mesh = from_trimesh(geometry).transformed(matrix)
        scene.add(MeshNode(str(node_name), mesh, _material(geometry)))
    records = ((doc.extensions or {}).get(EXTENSION) or {}).get("lights", [])
    parent_of = {c: i for i, n in enumerate(doc.nodes) for c in (n.children or [])}
    for i, m in _world_matrices(doc).items():
        node = doc.nodes[i]
        ref = (node.extensions or {}).get(EXTENSION)
        if ref is None:
            continue
        k = ref.get("light") if isinstance(ref, dict) else None
        where = f"{path}: node {i} ({node.name or 'unnamed'})"
        if not isinstance(k, int) or not 0 <= k < len(records):
            raise GltfError(f"{where}: {EXTENSION}.light must index one of {len(records)} "
                            f"lights, got {k!r}")
        spec = records[k]
        owner = _blender_light_object(doc, i, parent_of)
        name = spec.get("name") or owner.name or f"light{k}"
        extras = {**(owner.extras or {}), **(node.extras or {}), **(spec.get("extras") or {})}
        light = gltf_light(spec, name, extras, scale=scale,
                           where=f"{path}: light {k} ({name!r})")
        position, rotation = _light_pose(m, where)
        scene.add(LightNode(light, name=name, translation=position, rotation=rotation))
    return scene


def _blender_light_object(doc: Any, i: int, parent_of: dict[int, int]) -> Any:
    """The node standing for a light's object: older versions of Blender's exporter put
    the light on a child ``<object>_Orientation`` (rotated −90° about X, for the Y-up
    conversion) of the object's node, which keeps the object's name and custom
    properties; newer ones fold that rotation into the object's node."""
    node = doc.nodes[i]
    parent = doc.nodes[parent_of[i]] if i in parent_of else None
    if parent is not None and parent.name and node.name == f"{parent.name}_Orientation":
        return parent
    return node


def _light_pose(m: Array, where: str) -> tuple[Array, Array]:
    """Position and rotation (quaternion) of a light node's world matrix: its origin, and
    a rotation whose −Z is the matrix's −Z axis exactly (what a light shines along; scale
    and shear in the parents do not matter to a light)."""
    forward = -m[:3, 2]
    n = float(np.linalg.norm(forward))
    if not n > 1e-12:
        raise GltfError(f"{where}: world transform has a zero scale")
    up = m[:3, 1] if np.linalg.norm(np.cross(forward, m[:3, 1])) > 1e-9 * n else m[:3, 0]
    return m[:3, 3].copy(), quat_from_matrix(look_rotation(forward / n, up))


def _material(geometry: Any) -> Material:
    colour = (0.8, 0.8, 0.8)
    visual = getattr(geometry, "visual", None)
    mat = getattr(visual, "material", None)
    base = getattr(mat, "baseColorFactor", None)
    if base is not None:
        c = np.asarray(base, np.float64).reshape(-1)[:3]
        colour = tuple(float(v) / (255.0 if c.max() > 1.0 else 1.0) for v in c)
    return Material(diffuse=colour, ambient=colour)


def viewpoint(scene: Scene) -> tuple[LightNode, Array, Array]:
    """Where to look at a loaded scene from: its brightest light (intensity × the largest
    colour channel), an eye outside the bounds of its meshes and lights (in front, along
    +Z, at eye level with the bounds' centre) and the point to look at (the light's
    position; the centre for a directional light). ``ValueError`` if it has no light."""
    lights = scene.light_nodes()
    if not lights:
        raise GltfError("the scene has no KHR_lights_punctual lights to amplify")
    scene.update_transforms()
    lamp = max(lights, key=lambda n: n.light.intensity * max(n.light.color))
    boxes = [n.mesh.transformed(n.world_matrix).bounds() for n in scene.mesh_nodes()]
    boxes += [np.array([n.world_matrix[:3, 3]] * 2) for n in lights]
    corners = np.concatenate(boxes).reshape(-1, 3)
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    centre, size = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) or 1.0
    eye = centre + np.array([0.0, 0.0, 0.75 * size + 1.0])
    target = np.asarray(getattr(lamp.light, "position", centre), np.float64)
    return lamp, eye, target
