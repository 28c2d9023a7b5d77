import numpy as np
import pytest
from numpy.testing import assert_allclose

from lightamp.core import DirectionalLight, PointLight, SpotLight
from lightamp.core.transforms import quat_from_axis_angle
from lightamp.scene import LightNode, Material, MeshNode, Node, Scene, box


def test_world_matrices_compose_parent_first():
    scene = Scene()
    parent = scene.add(Node("p", translation=(1, 0, 0),
                            rotation=quat_from_axis_angle((0, 1, 0), np.pi / 2)))
    child = parent.add(Node("c", translation=(0, 0, -2)))
    scene.update(0.0, 0.0)
    # Rotating +90° about Y maps local −Z to world −X.
    assert_allclose(child.world_position(), [-1, 0, 0], atol=1e-12)
    assert_allclose(child.world_forward(), [-1, 0, 0], atol=1e-12)
    assert scene.find("c") is child
    assert [n.name for n in scene.root.walk()] == ["root", "p", "c"]


def test_light_follows_its_parent_node():
    scene = Scene()
    heli = scene.add(Node("heli", translation=(0, 10, 0)))
    lamp = heli.add(LightNode(SpotLight(cutoff=10), translation=(0, -1, 0)))
    lamp.look_at((5, 0, 0))
    heli.on_update = lambda node, t, dt: setattr(node, "translation", (t, 10, 0))
    scene.update(2.0, 0.1)
    light = lamp.light
    assert_allclose(light.position, [2, 9, 0])
    # look_at was computed with the heli at x=0: the axis keeps that world direction.
    expected = np.array([5, -9, 0]) / np.linalg.norm([5, -9, 0])
    assert_allclose(light.direction, expected, atol=1e-9)


def test_lightnode_defaults_to_the_lights_own_placement():
    spot = SpotLight(position=(1, 2, 3), direction=(0, -1, 0))
    sun = DirectionalLight(direction=(1, -1, 0))
    scene = Scene()
    scene.add(LightNode(spot))
    scene.add(LightNode(sun))
    scene.update(0.0, 0.0)
    assert_allclose(spot.position, [1, 2, 3])
    assert_allclose(spot.direction, [0, -1, 0], atol=1e-12)
    assert_allclose(sun.direction, np.array([1, -1, 0]) / np.sqrt(2), atol=1e-12)
    assert [type(x) for x in scene.lights()] == [SpotLight, DirectionalLight]


def test_hooks_run_before_transforms():
    scene = Scene()
    seen = []
    a = scene.add(Node("a", on_update=lambda n, t, dt: setattr(n, "translation", (t, 0, 0))))
    b = a.add(Node("b", on_update=lambda n, t, dt: seen.append(n.parent.translation[0])))
    scene.update(3.0, 0.5)
    assert seen == [3.0]  # parent's hook ran first
    assert_allclose(b.world_position(), [3, 0, 0])


def test_visibility_is_inherited():
    scene = Scene()
    a = scene.add(Node("a"))
    m = a.add(MeshNode("m", box()))
    a.visible = False
    scene.update(0.0, 0.0)
    assert not m.world_visible and scene.mesh_nodes() == [m]


def test_bad_input():
    with pytest.raises(ValueError, match="translation"):
        Node("x", translation=(0, np.nan, 0))
    with pytest.raises(ValueError, match="rotation"):
        Node("x", rotation=(0, 0, 0, 0))
    with pytest.raises(ValueError, match="scale"):
        Node("x", scale=(1, 0, 1))
    with pytest.raises(ValueError, match="mesh"):
        MeshNode("m", None)
    with pytest.raises(ValueError, match="shininess"):
        Material(shininess=200)
    with pytest.raises(ValueError, match="diffuse"):
        Material(diffuse=(1, -1, 0))
    n = Node("n")
    with pytest.raises(ValueError, match="cycle"):
        n.add(n)
    lamp = LightNode(PointLight())
    with pytest.raises(ValueError, match="effective"):
        lamp.set_effective(float("nan"))


def test_cached_local_matrix_follows_every_transform_field():
    """The local matrix is cached; setting any field recomputes it, and the fields cannot
    be changed in place behind the cache's back."""
    from lightamp.core.transforms import compose, quat_to_matrix
    rng = np.random.default_rng(5)
    node = Node("n")
    for _ in range(20):
        t, q, s = rng.normal(size=3), rng.normal(size=4), rng.uniform(0.5, 2, 3)
        node.translation, node.rotation, node.scale = t, q, s
        want = np.eye(4)
        want[:3, :3] = quat_to_matrix(q) * s[None, :]
        want[:3, 3] = t
        assert_allclose(node.local_matrix(), want, atol=1e-14)
        assert_allclose(compose(t, q, s), want, atol=1e-14)
    with pytest.raises(ValueError, match="read-only"):
        node.translation[0] = 5.0
    with pytest.raises(ValueError, match="read-only"):
        node.local_matrix()[0, 3] = 5.0
