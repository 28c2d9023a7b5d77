"""A glTF written the way Blender's exporter (io_scene_gltf2) writes lights, read back.

The test builds a small Blender scene in Blender's own terms (Z up, lights shining down
their local −Z, powers in W, spot size and blend, custom properties) and writes it with
pygltflib as the exporter does: locations ``(x, z, −y)``, rotations conjugated by the same
axis change, the −90° X correction for lights (folded into the node, or as the older
exporters' ``<object>_Orientation`` child), intensities in its *Standard* mode (W/4π ×
683 cd; suns W/m² × 683 lux), cones from ``spot_size``/``spot_blend``, the light data's
custom properties as the light's ``extras``. The expected world poses come straight from
the Blender scene through the axis change, not through the file's nodes.
"""

import math

import numpy as np
import pygltflib
import pytest
import trimesh

from lightamp.core.lights import DirectionalLight, PointLight, SpotLight
from lightamp.core.transforms import quat_from_matrix
from lightamp.scene.gltf import load_gltf, spot_exponent

WATTS_TO_LUMENS = 683.0
#: Blender (x, y, z) → glTF (x, z, −y), as a matrix acting on column vectors.
AXES = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])


def euler_xyz(x_deg, y_deg, z_deg):
    """Blender's XYZ Euler rotation (X first), 3×3."""
    x, y, z = np.radians([x_deg, y_deg, z_deg])
    rx = np.array([[1, 0, 0], [0, math.cos(x), -math.sin(x)], [0, math.sin(x), math.cos(x)]])
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rz = np.array([[math.cos(z), -math.sin(z), 0], [math.sin(z), math.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx


def blender_matrix(location, rotation_deg, scale=1.0):
    m = np.eye(4)
    m[:3, :3] = euler_xyz(*rotation_deg) * scale
    m[:3, 3] = location
    return m


#: The −90° rotation about X the exporter appends to a light's (and camera's) matrix.
CORRECTION = blender_matrix((0, 0, 0), (-90, 0, 0))

#: The Blender scene: a rig (empty) carrying the searchlight; a sun; a bulb.
RIG = blender_matrix((0.5, -1.0, 2.0), (0, 0, 90), scale=2.0)
OBJECTS = {
    "Searchlight": dict(parent="Rig", local=blender_matrix((1.0, -2.0, 0.5), (60, 0, 30)),
                        data=dict(name="Spot", type="SPOT", energy=1000.0, spot_size=50.0,
                                  spot_blend=0.2, color=[1.0, 0.9, 0.8],
                                  custom={"gain_d": 2.0, "beam_d_min": 1.0,
                                          "beam_d_max": 12.0}),
                        custom={"gain_a": 1.5}),
    "Sun": dict(parent=None, local=blender_matrix((0, 0, 10.0), (45, 0, -20)),
                data=dict(name="Sun", type="SUN", energy=3.0, color=[1.0, 1.0, 1.0])),
    "Bulb": dict(parent=None, local=blender_matrix((-1.0, 1.0, 0.5), (0, 0, 0)),
                 data=dict(name="Bulb", type="POINT", energy=100.0, color=[1.0, 0.6, 0.3])),
}


def world_of(name):
    obj = OBJECTS[name]
    return (RIG if obj["parent"] == "Rig" else np.eye(4)) @ obj["local"]


def gltf_trs(m):
    """The exporter's node TRS of a Blender-space matrix (uniform scale): decomposed,
    then swizzled to Y up (translation ``(x, z, −y)``, quaternion ``(x, z, −y, w)``)."""
    s = float(np.cbrt(np.linalg.det(m[:3, :3])))
    qx, qy, qz, qw = quat_from_matrix(m[:3, :3] / s)
    t = m[:3, 3]
    return dict(translation=[t[0], t[2], -t[1]], rotation=[qx, qz, -qy, qw],
                scale=[s, s, s])


def light_record(data):
    """The KHR_lights_punctual record the exporter writes (Standard lighting mode)."""
    kind = {"SPOT": "spot", "SUN": "directional", "POINT": "point"}[data["type"]]
    if kind == "directional":
        intensity = data["energy"] * WATTS_TO_LUMENS
    else:
        intensity = data["energy"] / (4 * math.pi) * WATTS_TO_LUMENS
    record = {"color": data["color"], "intensity": intensity, "type": kind,
              "name": data["name"]}
    if kind == "spot":
        outer = math.radians(data["spot_size"]) / 2
        record["spot"] = {"innerConeAngle": outer - outer * data["spot_blend"],
                          "outerConeAngle": outer}
    if data.get("custom"):
        record["extras"] = dict(data["custom"])
    return record


def write_blender_style(path, *, legacy):
    """The scene as Blender exports it; ``legacy``: with the older exporters'
    ``<object>_Orientation`` child nodes instead of the folded correction."""
    floor = path.with_suffix(".floor.glb")
    trimesh.Scene(trimesh.creation.box((4.0, 0.1, 4.0))).export(str(floor))
    doc = pygltflib.GLTF2().load(str(floor))
    doc.asset.generator = "Khronos glTF Blender I/O v4.2.0"
    doc.extensionsUsed = [*(doc.extensionsUsed or []), "KHR_lights_punctual"]
    records = []
    nodes = doc.nodes

    def add(node):
        nodes.append(node)
        return len(nodes) - 1

    def light_nodes(name, parent_matrix):
        obj = OBJECTS[name]
        records.append(light_record(obj["data"]))
        ext = {"KHR_lights_punctual": {"light": len(records) - 1}}
        world = world_of(name)
        extras = obj.get("custom")
        if legacy:
            local = np.linalg.inv(parent_matrix) @ world
            child = add(pygltflib.Node(name=f"{name}_Orientation",
                                       rotation=[-math.sqrt(0.5), 0, 0, math.sqrt(0.5)],
                                       extensions=ext))
            return add(pygltflib.Node(name=name, children=[child], extras=extras,
                                      **gltf_trs(local)))
        # newer exporters: the correction folded into the light's world matrix
        local = np.linalg.inv(parent_matrix) @ world @ CORRECTION
        return add(pygltflib.Node(name=name, extensions=ext, extras=extras, **gltf_trs(local)))

    searchlight = light_nodes("Searchlight", RIG)
    rig = add(pygltflib.Node(name="Rig", children=[searchlight], **gltf_trs(RIG)))
    roots = [rig, light_nodes("Sun", np.eye(4)), light_nodes("Bulb", np.eye(4))]
    doc.extensions = {"KHR_lights_punctual": {"lights": records}}
    doc.scenes[doc.scene or 0].nodes += roots
    doc.save(str(path))
    return path


@pytest.mark.parametrize("legacy", [False, True], ids=["folded", "orientation-child"])
def test_a_blender_export_loads_with_its_world_poses_and_parameters(tmp_path, legacy):
    path = write_blender_style(tmp_path / "blender.glb", legacy=legacy)
    scene = load_gltf(path)
    scene.update(0.0, 0.0)
    lights = {n.name: n.light for n in scene.light_nodes()}
    assert set(lights) == {"Spot", "Sun", "Bulb"}

    for name, light in (("Searchlight", lights["Spot"]), ("Sun", lights["Sun"]),
                        ("Bulb", lights["Bulb"])):
        world = world_of(name)
        if not isinstance(light, DirectionalLight):
            assert np.allclose(light.position, AXES @ world[:3, 3], atol=1e-9), name
        if type(light) is not PointLight:
            shines = world[:3, :3] @ (0.0, 0.0, -1.0)          # Blender: down local −Z
            want = AXES @ shines / np.linalg.norm(shines)
            assert np.allclose(light.direction, want, atol=1e-9), name

    spot = lights["Spot"]
    assert isinstance(spot, SpotLight)
    assert spot.intensity == pytest.approx(1000.0 / (4 * math.pi) * 683.0)   # 54,351 cd
    assert spot.cutoff == pytest.approx(25.0)                   # spot_size / 2
    inner = math.radians(25.0) * (1 - 0.2)
    assert spot.exponent == pytest.approx(spot_exponent(inner, math.radians(25.0)))
    assert spot.color == (1.0, 0.9, 0.8)
    assert spot.gain_d == 2.0 and spot.gain_a == 1.5     # light data's, object's property
    assert (spot.beam.d_min, spot.beam.d_max) == (1.0, 12.0)
    assert lights["Sun"].intensity == pytest.approx(3.0 * 683.0)               # lux
    assert lights["Bulb"].intensity == pytest.approx(100.0 / (4 * math.pi) * 683.0)

    # the documented scale turns Standard candela back into the watts set in Blender
    back = {n.name: n.light.intensity
            for n in load_gltf(path, scale=4 * math.pi / 683).light_nodes()}
    assert back["Spot"] == pytest.approx(1000.0) and back["Bulb"] == pytest.approx(100.0)
