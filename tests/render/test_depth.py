"""Per-tile depth ranges reduced on the GPU against the depth buffer read back whole.

``TileDepthPass`` (what the renderer uses) and ``tile_depths`` (read back, numpy) must
agree tile by tile: the same empty tiles, and window depths within one 24-bit step (the
sampled value is z / (2^24 − 1), Mesa's glReadPixels gives z / 2^24), far inside the
4-step slack both add.
"""

import numpy as np
import pytest

import lightamp.render.renderer as renderer_module
from lightamp.core import PROFILES, Head, PointLight
from lightamp.outputs import render_image
from lightamp.render.depth import tile_depths
from lightamp.scene import LightNode, Material, MeshNode, Scene, box, plane, sphere

V8 = PROFILES["v8"]
def _scene():
    scene = Scene()
    scene.add(MeshNode("ground", plane(30, 60, subdivisions=4), Material(),
                       translation=(0, 0, -25)))
    scene.add(MeshNode("ball", sphere(0.6, segments=16, rings=8), Material(),
                       translation=(0.8, 1.2, 1.5)))
    scene.add(MeshNode("crate", box((1, 1, 1)), Material(), translation=(-1.5, 0.5, -4)))
    scene.add(LightNode(PointLight(position=(0, 2, -3))))
    scene.update(0, 0)
    return scene


def _window(ranges, projection):
    """Eye-space ranges back to window depths (finite entries only)."""
    p22, p23 = projection[2, 2], projection[2, 3]
    return (p23 / ranges - p22 + 1.0) / 2.0


@pytest.mark.parametrize("deferred", [True, False])
@pytest.mark.parametrize("size, tile", [((96, 72), 16), ((70, 45), 16), ((70, 45), 5)])
def test_gpu_tile_depths_match_the_read_back(make_renderer, monkeypatch, deferred, size,
                                             tile):
    """Partial edge tiles (45, 70 px) and an odd tile edge (the two bands' rows differ)."""
    monkeypatch.setattr(renderer_module, "PREPASS_FROM_LIGHTS", 0.0)
    monkeypatch.setattr(renderer_module, "DEFERRED_FROM_LIGHTS", 0.0)
    w, h = size
    scene = _scene()
    view, _ = V8.views(Head.looking((0, 1.7, 4), (0, 0.1, -1)))
    r = make_renderer(w, h, deferred=deferred, tile_size=tile, light_culling=True)
    render_image(r, scene, view)
    assert r.stats["prepass"] and r.stats["deferred"] is deferred
    projection = view.projection()
    got = r._tile_depth.ranges(projection)
    want = tile_depths(r._fbo, projection, w, h, r.tile_size)
    assert got.shape == want.shape == (-(-h // tile), -(-w // tile), 2)
    empty = np.isinf(want[..., 0])
    assert empty.any() and not empty.all()       # sky above, ground and objects below
    np.testing.assert_array_equal(np.isinf(got), np.isinf(want))
    near, far = want[~empty].T
    assert np.ptp(near) > 1.0                     # the ranges really vary
    step = 1.0 / (1 << 24)
    np.testing.assert_allclose(_window(got[~empty], projection),
                               _window(want[~empty], projection), rtol=0, atol=1.5 * step)
