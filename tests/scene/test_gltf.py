"""glTF 2.0 scenes with KHR_lights_punctual: a file written by real glTF libraries
(trimesh exports the mesh, pygltflib adds nested light nodes) read back by load_gltf."""

import math

import numpy as np
import pygltflib
import pytest
import trimesh

from lightamp.core.lights import DirectionalLight, PointLight, SpotLight
from lightamp.scene import LightNode
from lightamp.scene.gltf import GltfError, load_gltf, spot_exponent


def trs(t=(0, 0, 0), r=(0, 0, 0, 1), s=(1, 1, 1)):
    """4×4 from glTF's TRS, written out independently of the loader."""
    x, y, z, w = np.asarray(r, float) / np.linalg.norm(r)
    rot = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                    [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                    [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    m = np.eye(4)
    m[:3, :3] = rot @ np.diag(s)
    m[:3, 3] = t
    return m


def unit(q):
    q = np.asarray(q, float)
    return (q / np.linalg.norm(q)).tolist()


LIGHTS = [
    {"type": "spot", "name": "searchlight", "color": [1.0, 0.9, 0.8], "intensity": 5.0,
     "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.3},
     "extras": {"gain_d": 1.0, "gain_a": 1.2, "beam_d_min": 1.0, "beam_d_max": 10.0}},
    {"type": "point", "name": "bulb", "color": [1.0, 0.5, 0.2], "intensity": 2.0},
    {"type": "directional", "name": "moon", "intensity": 0.1},
]
OUTER = dict(t=(1.0, 2.0, -3.0), r=unit((0.2, 0.3, -0.1, 0.9)), s=(2.0, 2.0, 2.0))
INNER = dict(t=(-0.5, 1.0, 2.0), r=unit((-0.4, 0.1, 0.5, 0.76)), s=(1.5, 0.7, 1.2))
LEAVES = {
    "searchlight": dict(t=(0.3, 0.2, -1.0), r=unit((0.1, -0.6, 0.2, 0.75))),
    "bulb": dict(t=(2.0, 0.0, 1.0)),
    "moon": dict(r=unit((-0.5, 0.1, 0.0, 0.86))),
}


@pytest.fixture
def scene_file(tmp_path):
    """A .glb: trimesh writes a box, pygltflib adds three lights under two nested,
    rotated and scaled parents (the searchlight's extras carry gains and a beam)."""
    box = tmp_path / "box.glb"
    trimesh.Scene(trimesh.creation.box((2, 1, 3))).export(str(box))
    doc = pygltflib.GLTF2().load(str(box))
    doc.extensionsUsed = [*(doc.extensionsUsed or []), "KHR_lights_punctual"]
    doc.extensions = {"KHR_lights_punctual": {"lights": LIGHTS}}
    first = len(doc.nodes)
    outer = pygltflib.Node(name="outer", translation=list(OUTER["t"]), rotation=OUTER["r"],
                           scale=list(OUTER["s"]), children=[first + 1])
    inner = pygltflib.Node(name="inner", translation=list(INNER["t"]), rotation=INNER["r"],
                           scale=list(INNER["s"]), children=[first + 2, first + 3, first + 4])
    doc.nodes += [outer, inner]
    for k, light in enumerate(LIGHTS):
        leaf = LEAVES[light["name"]]
        doc.nodes.append(pygltflib.Node(
            name=f"{light['name']}-node", translation=list(leaf.get("t", (0, 0, 0))),
            rotation=list(leaf.get("r", (0, 0, 0, 1))),
            extensions={"KHR_lights_punctual": {"light": k}}))
    doc.scenes[doc.scene or 0].nodes.append(first)
    path = tmp_path / "lit.glb"
    doc.save(str(path))
    return path


def test_lights_round_trip_with_world_pose_and_parameters(scene_file):
    scene = load_gltf(scene_file)
    scene.update(0.0, 0.0)
    nodes = {n.name: n for n in scene.light_nodes()}
    assert set(nodes) == {"searchlight", "bulb", "moon"}
    parents = trs(**OUTER) @ trs(**INNER)
    for name, leaf in LEAVES.items():
        world = parents @ trs(leaf.get("t", (0, 0, 0)), leaf.get("r", (0, 0, 0, 1)))
        light = nodes[name].light
        if not isinstance(light, DirectionalLight):
            assert np.allclose(light.position, world[:3, 3], atol=1e-9)
        if not isinstance(light, PointLight) or isinstance(light, SpotLight):
            want = -world[:3, 2] / np.linalg.norm(world[:3, 2])
            assert np.allclose(light.direction, want, atol=1e-9)
    spot = nodes["searchlight"].light
    assert isinstance(spot, SpotLight)
    assert spot.cutoff == pytest.approx(math.degrees(0.3))
    half = math.acos(0.5 * (math.cos(0.1) + math.cos(0.3)))
    assert math.cos(half) ** spot.exponent == pytest.approx(0.25)   # glTF's falloff there
    assert (spot.intensity, spot.color) == (5.0, (1.0, 0.9, 0.8))
    assert (spot.gain_d, spot.gain_a) == (1.0, 1.2)
    assert (spot.beam.d_min, spot.beam.d_max) == (1.0, 10.0)
    assert spot.attenuation == (0.0, 0.0, 1.0)                    # candela: 1/d²
    bulb = nodes["bulb"].light
    assert type(bulb) is PointLight and bulb.intensity == 2.0 and bulb.gain_d is None
    assert isinstance(nodes["moon"].light, DirectionalLight)
    meshes = scene.mesh_nodes()
    assert len(meshes) == 1 and meshes[0].mesh.triangle_count == 12
    assert isinstance(nodes["bulb"], LightNode)


def test_scale_multiplies_intensity(scene_file):
    scene = load_gltf(scene_file, scale=0.5)
    assert {n.name: n.light.intensity for n in scene.light_nodes()}["searchlight"] == 2.5


def test_spot_exponent_edges():
    assert spot_exponent(0.3, 0.3) == 0.0                          # hard edge
    assert spot_exponent(0.0, math.pi / 4) > 0


def test_bad_files_name_the_light_and_field(tmp_path, scene_file):
    bad = tmp_path / "bad.glb"
    bad.write_bytes(b"not a gltf at all")
    with pytest.raises(GltfError, match="bad.glb"):
        load_gltf(bad)
    with pytest.raises(GltfError, match="no such file"):
        load_gltf(tmp_path / "missing.glb")
    doc = pygltflib.GLTF2().load(str(scene_file))
    doc.extensions["KHR_lights_punctual"]["lights"][1]["type"] = "area"
    doc.save(str(tmp_path / "area.glb"))
    with pytest.raises(GltfError, match=r"light 1 \('bulb'\): type"):
        load_gltf(tmp_path / "area.glb")
    doc.extensions["KHR_lights_punctual"]["lights"][1] = {"type": "point", "color": [1, -1, 0]}
    doc.save(str(tmp_path / "negative.glb"))
    with pytest.raises(GltfError, match="color"):
        load_gltf(tmp_path / "negative.glb")
    doc.nodes[-1].extensions["KHR_lights_punctual"]["light"] = 7
    doc.save(str(tmp_path / "index.glb"))
    with pytest.raises(GltfError, match="must index one of"):
        load_gltf(tmp_path / "index.glb")
