"""Batched draws (render/batch.py): one multi-draw per pass gives the very same pixels as
drawing mesh by mesh (real GL, read back), and the batch follows the scene's meshes."""

from __future__ import annotations

import numpy as np
import pytest

import lightamp.render.renderer as renderer_module
from lightamp.core import PROFILES, Head
from lightamp.core.view import side_by_side
from lightamp.outputs import OffscreenTarget, render_image
from lightamp.scene import Material, MeshNode, box, sphere

from .test_culling import VIEW, H, W, _park

V8 = PROFILES["v8"]


def flat_image(r, scene, views, color=(1.0, 1.0, 1.0)):
    """:func:`render_image` for ``render_flat``: the views side by side, read back."""
    views = (views,) if not isinstance(views, (tuple, list)) else tuple(views)
    with OffscreenTarget.for_renderer(r, len(views)) as target:
        laid = (side_by_side(views, r.width, r.height) if len(views) > 1
                else tuple(v.with_viewport(None) for v in views))
        r.render_flat(scene, laid, target, color=color)
        return target.read()


@pytest.mark.parametrize("mode", ["ldr", "hdr"])
@pytest.mark.parametrize("deferred_from", [0.0, 1e9])     # deferred / forward lighting
@pytest.mark.parametrize("textured", [False, True])
def test_batched_draws_give_the_same_pixels(make_renderer, monkeypatch, mode,
                                            deferred_from, textured):
    monkeypatch.setattr(renderer_module, "DEFERRED_FROM_LIGHTS", deferred_from)
    scene = _park(seed=5)
    if textured:   # drawn on its own, between batched runs (forward) or no batch (deferred)
        checker = np.kron([[1, 0], [0, 1]], np.ones((8, 8)))[..., None] * [200, 120, 40] + 30
        scene.add(MeshNode("crate2", box((1, 1, 1)),
                           Material(diffuse=(0.9, 0.9, 0.9), texture=checker.astype(np.uint8)),
                           translation=(0.5, 0.5, -2.0)))
        scene.add(MeshNode("ball2", sphere(0.3), Material(specular=(0.5, 0.5, 0.5)),
                           translation=(-0.5, 0.3, -2.0)))
    scene.update(0, 0)
    views = V8.views(Head.looking(**VIEW))
    batched, single = (make_renderer(W, H, mode=mode, light_culling=True, batched_draws=b)
                       for b in (True, False))
    for r in (batched, single):
        assert r._batch.available                          # llvmpipe: GL 4.5
    got = render_image(batched, scene, views)
    assert batched.stats["deferred"] is (deferred_from == 0.0)
    want = render_image(single, scene, views)
    np.testing.assert_array_equal(got, want)
    assert (got != got[0, 0]).any()                         # something drawn
    if deferred_from == 0.0 and not textured:   # one G-buffer draw, not one per mesh
        assert single.stats["draws"] - batched.stats["draws"] == single.stats["meshes"] - 1
    elif deferred_from != 0.0:   # forward: one per run of meshes with the same program
        assert batched.stats["draws"] <= (single.stats["draws"] - single.stats["meshes"]
                                          + (5 if textured else 3))
    flat_a = flat_image(batched, scene, views[1], color=(0.2, 0.5, 0.9))
    assert batched.stats["draws"] == 1
    flat_b = flat_image(single, scene, views[1], color=(0.2, 0.5, 0.9))
    assert single.stats["draws"] == single.stats["meshes"] > 1
    np.testing.assert_array_equal(flat_a, flat_b)


def test_the_batch_follows_the_meshes(make_renderer):
    scene = _park(seed=7)
    scene.update(0, 0)
    view = V8.view(Head.looking(**VIEW))
    r = make_renderer(W, H, light_culling=False)
    ref = make_renderer(W, H, light_culling=False, batched_draws=False)
    flat_image(r, scene, view)
    render_image(r, scene, view)
    assert r._batch.builds == 1                             # built once, then reused
    scene.add(MeshNode("new ball", sphere(0.4), Material(diffuse=(0.9, 0.2, 0.2)),
                       translation=(0.3, 0.4, -2.5)))
    scene.add(MeshNode("new crate", box((0.5, 0.5, 0.5)), Material(),
                       translation=(-0.6, 0.25, -2.2)))
    scene.update(0, 0)
    np.testing.assert_array_equal(flat_image(r, scene, view), flat_image(ref, scene, view))
    assert r._batch.builds == 2
    np.testing.assert_array_equal(render_image(r, scene, view), render_image(ref, scene, view))
    before = {glo for _, glo in r.gl_objects()}
    r.close()
    assert r._batch.objects() == [] and before


def test_more_draws_than_the_buffers_held(make_renderer):
    """The per-draw and command buffers grow (first sized for a few draws): a frame with
    many more meshes than the last draws them all, as mesh by mesh does."""
    scene = _park(seed=11)
    scene.update(0, 0)
    view = V8.view(Head.looking(**VIEW))
    r = make_renderer(W, H, light_culling=False)
    ref = make_renderer(W, H, light_culling=False, batched_draws=False)
    np.testing.assert_array_equal(render_image(r, scene, view), render_image(ref, scene, view))
    for k in range(120):   # 26 floats a draw: well past the first 4 KiB
        scene.add(MeshNode(f"pebble{k}", box((0.1, 0.1, 0.1)), Material(diffuse=(0.8, 0.7, 0.2)),
                           translation=(-1.5 + 0.025 * k, 0.05, -2.0 - 0.01 * k)))
    scene.update(0, 0)
    for make in (render_image, flat_image):
        np.testing.assert_array_equal(make(r, scene, view), make(ref, scene, view))
    assert r.stats["meshes"] > 100 and r.stats["draws"] == 1


@pytest.mark.parametrize("deferred_from", [0.0, 1e9])
def test_nothing_in_view(make_renderer, monkeypatch, deferred_from):
    """Every mesh behind the eye (none drawn): the background, batched or not."""
    monkeypatch.setattr(renderer_module, "DEFERRED_FROM_LIGHTS", deferred_from)
    scene = _park(seed=5)
    scene.update(0, 0)
    view = V8.view(Head.looking((0.0, 1.7, 4.0), (0.0, 0.0, 1.0)))   # away from the park
    got = make_renderer(W, H, mode="hdr").render_linear(scene, view)
    want = make_renderer(W, H, mode="hdr", batched_draws=False).render_linear(scene, view)
    np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("deferred_from", [0.0, 1e9])     # deferred / forward lighting
def test_moving_stereo_frames_draw_each_frames_matrices(make_renderer, monkeypatch,
                                                        deferred_from):
    """Frame after frame with the head moving, one target per eye: the per-draw table
    (written once a frame for both eyes) and the draw commands kept per set of meshes
    drawn give, every frame, what drawing mesh by mesh gives."""
    monkeypatch.setattr(renderer_module, "DEFERRED_FROM_LIGHTS", deferred_from)
    scene = _park(seed=5)
    scene.update(0, 0)
    batched, single = (make_renderer(W, H, light_culling=True, batched_draws=b)
                       for b in (True, False))
    targets = {id(r): [OffscreenTarget.for_renderer(r) for _ in range(2)]
               for r in (batched, single)}
    seen = set()
    for k in range(5):
        views = V8.views(Head.looking((0.2 * k - 0.4, 1.7, 4.0 - 0.2 * k),
                                      (0.15 * k - 0.3, -0.25, -1.0)))
        images = []
        for r in (batched, single):
            r.render(scene, views, targets[id(r)])
            images.append([t.read() for t in targets[id(r)]])
        seen.add(images[0][0].tobytes())
        for got, want in zip(*images, strict=True):
            np.testing.assert_array_equal(got, want)
        assert batched.stats["draws"] < single.stats["draws"]     # batched
        assert (images[0][0] != images[0][0][0, 0]).any()
        r_flat = [flat_image(r, scene, views[1], color=(0.3, 0.6, 0.2)) for r in (batched, single)]
        np.testing.assert_array_equal(*r_flat)
    assert len(seen) == 5                                # every frame's image new
