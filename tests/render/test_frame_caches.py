"""What the renderer keeps from frame to frame (a still scene's meshes, the Materials
block, the light packing, the Tiles block, a beam's cone) never hides a change: each
change draws the same image as a renderer that kept nothing."""

import numpy as np
import pytest

from lightamp.core import PROFILES, Beam, Head, PointLight, SpotLight
from lightamp.outputs import render_image
from lightamp.scene import FrameLoop, LightNode, Material, MeshNode, Node, Scene, box, sphere

V8 = PROFILES["v8"]
W, H = 48, 36


def _scene():
    scene = Scene(global_ambient=(0.05, 0.05, 0.05))
    scene.add(MeshNode("floor", box((8, 0.1, 8)), Material(diffuse=(0.6, 0.6, 0.6)),
                       translation=(0, -1, -4)))
    scene.add(MeshNode("ball", sphere(0.5), Material(diffuse=(0.2, 0.4, 0.9),
                                                     specular=(0.5, 0.5, 0.5), shininess=20),
                       translation=(0.5, 0, -4)))
    scene.add(LightNode(PointLight(position=(0, 1, -3), color=(1, 0.9, 0.8),
                                   attenuation=(1, 0.2, 0.05))))
    scene.add(LightNode(SpotLight(position=(-1, 2, -2), direction=(0.3, -1, -0.5), cutoff=30,
                                  beam=Beam(length=3.0))))
    scene.update(0.0, 0.0)
    return scene


def _changes():
    """Changes to a scene, one at a time (each must change the image)."""
    return [
        lambda s: setattr(s.find("ball").material, "diffuse", (0.9, 0.1, 0.1)),  # a field
        lambda s: setattr(s.find("ball"), "translation", (-0.5, 0, -4)),         # moved
        lambda s: setattr(s.find("ball"), "visible", False),                      # hidden
        lambda s: setattr(s.find("ball"), "visible", True),
        lambda s: setattr(s.find("ball"), "mesh", box((1, 1, 1))),                # a mesh
        lambda s: setattr(s, "global_ambient", np.array([0.3, 0.3, 0.3])),
        lambda s: setattr(s, "global_ambient", (0.1, 0.2, 0.3)),           # as a tuple
        lambda s: setattr(s.lights()[0], "color", (0.2, 1.0, 0.2)),              # a light
        lambda s: setattr(s.light_nodes()[0], "translation", (1, 0.5, -3)),       # moved
        lambda s: setattr(s.light_nodes()[1], "translation", (1, 2, -2)),   # a beam lamp
        lambda s: s.add(Node("extra")).add(
            MeshNode("box", box((0.5, 0.5, 0.5)), Material(emission=(1, 1, 0)),
                     translation=(-1, 0, -3))),
    ]


@pytest.mark.parametrize("deferred", [True, False])
def test_every_change_reaches_the_image_of_a_renderer_that_kept_its_frames(make_renderer,
                                                                           deferred):
    """One scene and renderer changed step by step draw what a new scene with the same
    changes draws in a new renderer."""
    scene, kept = _scene(), make_renderer(W, H, deferred=deferred)
    views = V8.views(Head((0, 0.2, 0)))
    last = render_image(kept, scene, views)
    assert np.array_equal(render_image(kept, scene, views), last)    # still: the same image
    changes = _changes()
    for k, change in enumerate(changes):
        change(scene)
        scene.update(0.0, 0.0)
        image = render_image(kept, scene, views)
        fresh = _scene()
        for earlier in changes[:k + 1]:
            earlier(fresh)
        fresh.update(0.0, 0.0)
        np.testing.assert_array_equal(
            image, render_image(make_renderer(W, H, deferred=deferred), fresh, views))
        assert not np.array_equal(image, last), k
        last = image


def test_the_amplified_intensities_reach_each_frame(make_renderer):
    """The packing kept between frames takes each frame's effective intensities: the same
    head looking the same way, only its tracked gaze moving, draws other images."""
    from lightamp.core import presets

    scene = _scene()
    r = make_renderer(W, H)
    images = []

    def draw(state):
        images.append(render_image(r, scene, V8.views(state.head)))

    loop = FrameLoop(scene, Head((0, 0.2, 0)), presets.helicopter(), on_frame=draw)
    for k, gaze in enumerate([(0, 0, -1), (0.6, -0.3, -1), (0, 0, -1)]):
        loop.head = Head((0, 0.2, 0), gaze=gaze)
        loop.step(k / 60, 1 / 60)
    assert not np.array_equal(images[0], images[1])
    np.testing.assert_array_equal(images[0], images[2])
