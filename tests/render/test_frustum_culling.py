"""Meshes outside an eye's view volume are not drawn, and the image does not change."""

import numpy as np
import pytest

from lightamp.core import PROFILES, DirectionalLight, Head, PointLight, SpotLight
from lightamp.outputs import OffscreenTarget, render_image
from lightamp.scene import LightNode, Material, MeshNode, Scene, box, plane, sphere

V8 = PROFILES["v8"]

def flat_image(renderer, scene, view):
    """``render_flat`` of one view, read back."""
    with OffscreenTarget.for_renderer(renderer) as target:
        renderer.render_flat(scene, view, target)
        return target.read()

def _scene():
    """Balls and boxes in two rows from far left to far right, one row behind the head,
    on a ground plane, lit by each kind of light."""
    scene = Scene()
    scene.add(MeshNode("ground", plane(80, 80, subdivisions=4),
                       Material(diffuse=(0.5, 0.5, 0.45))))
    for k, x in enumerate(np.linspace(-30, 30, 25)):
        for z in (-10.0, 9.0):
            mat = Material(diffuse=(0.2 + 0.02 * k, 0.5, 0.4), specular=(0.3, 0.3, 0.3),
                           shininess=16)
            shape = sphere(0.5, segments=12, rings=6) if k % 2 else box()
            scene.add(MeshNode(f"m{k}_{z}", shape, mat, translation=(x, 0.5, z)))
    scene.add(LightNode(DirectionalLight(direction=(0.2, -1, -0.3), color=(0.3, 0.3, 0.3))))
    scene.add(LightNode(PointLight(position=(1, 2, -4), attenuation=(1, 0.2, 0.1))))
    scene.add(LightNode(SpotLight(position=(-2, 5, -5), direction=(0, -1, 0), cutoff=30)))
    scene.update(0.0, 0.0)
    return scene


@pytest.mark.parametrize("options", [{}, {"light_culling": False}, {"deferred": False},
                                     {"mode": "hdr"}, {"samples": 2}])
def test_meshes_out_of_view_are_not_drawn_and_change_no_pixel(make_renderer, options):
    scene = _scene()
    views = V8.views(Head.looking((0, 1.7, 3), (0, -0.1, -1)))
    culled = make_renderer(96, 72, **options)
    every = make_renderer(96, 72, frustum_culling=False, **options)
    total = len(scene.mesh_nodes())
    for view in views:
        image = render_image(culled, scene, view)
        assert 3 < culled.stats["meshes"] < total / 2   # most are out of view, some in it
        reference = render_image(every, scene, view)
        assert every.stats["meshes"] == total
        assert np.array_equal(image, reference)
        flat = flat_image(culled, scene, view)
        assert np.array_equal(flat, flat_image(every, scene, view))
        assert culled.stats["meshes"] < total


def test_a_mesh_beside_the_view_is_culled_until_it_turns_into_it(make_renderer):
    scene = Scene()
    ball = scene.add(MeshNode("ball", sphere(0.5), translation=(0, 0, -5)))
    scene.add(LightNode(PointLight(position=(0, 2, 0))))
    view = V8.view(Head.looking((0, 0, 0), (1, 0, 0)))  # looking along +X: ball aside
    r = make_renderer(32, 32)
    scene.update(0.0, 0.0)
    assert not render_image(r, scene, view).any() and r.stats["meshes"] == 0
    view = V8.view(Head.looking((0, 0, 0), (0, 0, -1)))
    scene.update(0.0, 0.0)
    assert render_image(r, scene, view).any() and r.stats["meshes"] == 1
    assert ball.world_visible
