"""A scene update recomputes only what changed (stamps), and never misses a change."""

import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from lightamp.core import Head, PointLight, Pose, SpotLight
from lightamp.scene import HeadNode, LightNode, Material, MeshNode, Node, Scene, box


def _scene():
    scene = Scene()
    rig = scene.add(Node("rig", translation=(1, 0, 0)))
    lamp = rig.add(LightNode(PointLight(), translation=(0, 2, 0)))
    ball = rig.add(MeshNode("ball", box((1, 1, 1)), Material(), translation=(0, 0, -3)))
    scene.update(0.0, 0.0)
    return scene, rig, lamp, ball


def test_an_unchanged_scene_keeps_every_world_matrix():
    scene, rig, lamp, ball = _scene()
    before = [n.world_matrix for n in scene.root.walk()]
    scene.update(1.0, 0.1)
    after = [n.world_matrix for n in scene.root.walk()]
    assert all(a is b for a, b in zip(before, after, strict=True))


def test_only_the_moved_subtree_is_recomputed():
    scene, rig, lamp, ball = _scene()
    other = scene.add(Node("other", translation=(0, 5, 0)))
    scene.update(0.0, 0.0)
    kept = other.world_matrix
    rig.translation = (4, 0, 0)
    scene.update(0.1, 0.1)
    assert other.world_matrix is kept
    assert_allclose(ball.world_position(), [4, 0, -3])
    assert_allclose(lamp.light.position, [4, 2, 0])
    assert_allclose(scene.light_table().position[0], [4, 2, 0])


def test_a_hook_moving_a_node_every_frame_is_followed():
    scene, rig, lamp, ball = _scene()
    rig.on_update = lambda node, t, dt: setattr(node, "translation", (t, 0, 0))
    for t in (1.0, 2.0, 3.0):
        scene.update(t, 1.0)
        assert_allclose(lamp.light.position, [t, 2, 0])


def test_visibility_is_inherited_after_a_change_only():
    scene, rig, lamp, ball = _scene()
    assert ball.world_visible
    rig.visible = False
    scene.update(0.1, 0.1)
    assert not ball.world_visible and not rig.visible
    rig.visible = True
    scene.update(0.2, 0.1)
    assert ball.world_visible


def test_a_light_position_assigned_is_placed_back_by_its_node():
    scene, rig, lamp, ball = _scene()
    lamp.light.position = (9, 9, 9)
    scene.update(0.1, 0.1)                 # nothing moved: the node's place still wins
    assert_allclose(lamp.light.position, [1, 2, 0])
    assert_allclose(scene.light_table().position[0], [1, 2, 0])


def test_a_light_added_later_is_placed():
    scene, rig, lamp, ball = _scene()
    spot = rig.add(LightNode(SpotLight(), translation=(0, 0, 7)))
    scene.update(0.1, 0.1)
    assert_allclose(spot.light.position, [1, 0, 7])
    assert_array_equal(scene.light_table().position[1], [1, 0, 7])


def test_a_tracked_head_is_followed_on_a_still_scene():
    scene = Scene()
    node = scene.add(HeadNode(Head((0, 1, 0))))
    scene.update(0.0, 0.0)
    node.track(Pose.make(0.0, (0.5, 0.0, 0.0)))
    scene.update(0.1, 0.1)
    assert_allclose(node.head.position, [0.5, 1, 0])


def test_a_replaced_mesh_or_material_counts_as_a_change_of_structure():
    scene, rig, lamp, ball = _scene()
    before = Node._topology
    ball.mesh = box((2, 2, 2))
    ball.material = Material(diffuse=(1, 0, 0))
    assert Node._topology == before + 2
    assert np.isclose(ball.mesh.bounds()[1, 0], 1.0)


def test_update_hooks_run_in_walk_order_as_assigned_even_by_another_hook():
    scene, rig, lamp, ball = _scene()
    calls: list[str] = []
    scene.update(0.0, 0.0)                 # the hooked list is made (empty) and kept
    ball.on_update = lambda node, t, dt: calls.append("ball")
    scene.update(1.0, 0.1)
    assert calls == ["ball"]

    def arm(node, t, dt):                  # gives a node later in the walk a hook, and
        calls.append("rig")                # takes the ball's away, within one frame
        lamp.on_update = lambda n, t, dt: calls.append("lamp")
        ball.on_update = None
    rig.on_update = arm
    calls.clear()
    scene.update(2.0, 0.1)
    assert calls == ["rig", "lamp"]
    rig.on_update = None
    calls.clear()
    scene.update(3.0, 0.1)
    assert calls == ["lamp"]
    late = rig.add(Node("late", on_update=lambda n, t, dt: calls.append("late")))
    calls.clear()
    scene.update(4.0, 0.1)
    assert calls == ["lamp", "late"] and late.parent is rig


def test_a_hook_that_cannot_be_called_is_refused_naming_the_node():
    scene, rig, lamp, ball = _scene()
    with pytest.raises(ValueError, match=r"MeshNode 'ball': on_update must be callable"):
        ball.on_update = 3
