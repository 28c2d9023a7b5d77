"""Light lists built on the GPU (``light_culling='gpu'``, render/gpu_lists.py): the same
bound and budget as the CPU lists, real GL (llvmpipe runs the compute shader), lists and
pixels read back.

From the depth ranges alone (forward shading, or fewer than ``SURFACES_FROM_LIGHTS``
positional lights) the GPU's bound leaves out the CPU's per-tile materials and
flat-surface ``n·l``, so it is never below the CPU's bound of the same light and tile;
its lists then hold every light the CPU keeps (on these scenes). From the G-buffer's
pixels (deferred, many lights) it uses the tiles' own surfaces: each light it leaves
out, rendered alone, adds no more than its bound there. Either way every pixel stays
within ``cull_error`` (each within its tile's offset) of evaluating every light.
"""

from __future__ import annotations

import functools
import importlib.util
from pathlib import Path

import numpy as np
import pytest

import lightamp.render.renderer as renderer_module
from lightamp.core import PROFILES, DirectionalLight, Head
from lightamp.outputs import render_image
from lightamp.render.gpu_lists import SURFACES_FROM_LIGHTS, GpuLightLists
from lightamp.scenarios.config import load_config
from lightamp.scenarios.scenario import build_scenario

from .test_culling import (
    FLOAT_TOL,
    VIEW,
    H,
    W,
    _lights_left_out_within_bounds,
    _park,
    _tile_of_pixels,
)

V8 = PROFILES["v8"]
#: Views of the scenes below: (position, forward).
POSES = [((0.0, 1.7, 5.0), (0.0, -0.1, -1.0)), ((3.0, 2.5, 0.0), (-0.4, -0.3, -1.0)),
         ((-6.0, 1.2, -10.0), (0.8, -0.05, -0.3))]


@functools.cache
def _bench_park(n_lights: int):
    """The benchmark's park (benchmarks/bench_render.py), updated once (shared: a test
    that switches its lights off switches them on again)."""
    path = Path(__file__).parents[2] / "benchmarks" / "bench_render.py"
    spec = importlib.util.spec_from_file_location("bench_render", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    scene = module.build_scene(n_lights)
    scene.update(0.0, 1 / 60)
    return scene


@pytest.fixture(scope="module")
def helicopter():
    scenario = build_scenario(load_config(None))
    scenario.scene.update(scenario.config.helicopter.front_time, 1 / 30)
    return scenario


def _views(name, k, helicopter):
    if name == "helicopter":
        head = Head.looking(*POSES[k]) if k else helicopter.head
        return helicopter.scene, helicopter.views(head, stereo=True)
    scene = _park() if name == "test park" else _bench_park(64)
    return scene, V8.views(Head.looking(*POSES[k]))


def _both(make_renderer, scene, view, **kwargs):
    """The CPU lists and the GPU lists (with their bounds) of one view."""
    cpu = make_renderer(W, H, light_culling=True, **kwargs)
    cpu.render_linear(scene, view)
    gpu = make_renderer(W, H, light_culling="gpu", **kwargs)
    gpu.gpu_lists.record_bounds = True
    gpu.render_linear(scene, view)
    assert gpu.last_tiles is None                  # nothing listed on the CPU
    return cpu, cpu.last_tiles, gpu, gpu.gpu_lists.read()


@pytest.mark.parametrize("scene_name", ["test park", "benchmark park", "helicopter"])
@pytest.mark.parametrize("pose", [0, 1, 2])
def test_gpu_lists_hold_the_cpu_lists_within_the_same_bound(make_renderer, helicopter,
                                                            monkeypatch, scene_name, pose):
    monkeypatch.setattr(renderer_module, "PREPASS_FROM_LIGHTS", 0.0)  # pre-pass always
    scene, views = _views(scene_name, pose, helicopter)
    for view in views:                              # both eyes
        cpu, c, gpu, g = _both(make_renderer, scene, view, mode="hdr", cull_error=2e-3,
                               deferred=False)          # forward, with the pre-pass
        assert gpu.stats["prepass"] and cpu.stats["prepass"] and not gpu.stats["deferred"]
        assert (g.tile, g.counts.shape, g.first_slot) == (c.tile, c.counts.shape,
                                                          c.first_slot)
        n = c.keep.shape[2]
        # Each GPU bound is ≥ the CPU's (float32, rounded up), so a light the GPU leaves
        # out is one the CPU's bound lets go as well...
        assert (g.bounds >= c.bounds * (1 - 1e-6)).all()
        assert (g.keep | ~c.keep).all()              # ...and it keeps all the CPU keeps
        # What it leaves out sums, by the CPU's bound too, within twice the budget; the
        # offset is half its own sum.
        left_gpu = np.where(g.keep, 0.0, g.bounds).sum(axis=2)
        assert (np.where(g.keep, 0.0, c.bounds).sum(axis=2) <= 2 * 2e-3).all()
        np.testing.assert_allclose(g.offset, left_gpu / 2, rtol=1e-5, atol=1e-9)
        assert g.offset.max() <= 2e-3
        np.testing.assert_array_equal(g.counts, g.keep.sum(axis=2))
        if n >= 8:   # it culls: hardly longer than the CPU's lists, much shorter than all
            assert g.counts.mean() <= c.counts.mean() + 0.25 * n
            assert g.counts.mean() < 0.8 * n


@pytest.mark.parametrize("scene_name", ["test park", "benchmark park"])
def test_gpu_lists_from_the_g_buffer_bound_what_they_leave_out(make_renderer, scene_name):
    """Deferred, many lights: each light left out of a tile, rendered alone, adds no
    more than its GPU bound there; the lists are about as short as the CPU's."""
    scene = _park(seed=11) if scene_name == "test park" else _bench_park(64)
    view = V8.views(Head.looking(*POSES[0]))[0] if scene_name != "test park" else (
        V8.view(Head.looking(**VIEW)))
    plain = {"mode": "hdr", "beams": False, "glow": False}   # lit pixels only
    cpu, c, gpu, g = _both(make_renderer, scene, view, cull_error=2e-3, **plain)
    assert gpu.stats["deferred"] and gpu.stats["prepass"]
    n = c.keep.shape[2]
    assert n >= SURFACES_FROM_LIGHTS                      # the lists read the pixels
    assert g.counts.mean() <= 1.1 * c.counts.mean() and g.counts.mean() < 0.5 * n
    positional = [nd for nd in scene.light_nodes()
                  if nd.light.enabled and not isinstance(nd.light, DirectionalLight)]
    assert len(positional) == n
    ref = make_renderer(W, H, light_culling=False, **plain)
    _, adding = _lights_left_out_within_bounds(ref, scene, view, g, positional)
    assert adding >= 5                  # lights that do add something where left out


@pytest.mark.parametrize("path", ["deferred", "forward", "forward, no pre-pass", "msaa"])
@pytest.mark.parametrize("error", [0.0, 2e-3])
def test_gpu_lists_move_no_pixel_by_more_than_the_bound(make_renderer, path, error):
    scene, view = _park(), V8.view(Head.looking(**VIEW))
    options = {"deferred": path == "deferred", "depth_prepass": path != "forward, no pre-pass",
               "samples": 4 if path == "msaa" else 0}
    gpu = make_renderer(W, H, mode="hdr", light_culling="gpu", cull_error=error, **options)
    every = make_renderer(W, H, mode="hdr", light_culling=False, **options)
    got = gpu.render_linear(scene, view).astype(np.float64)
    want = every.render_linear(scene, view)
    assert gpu.stats["deferred"] is (path == "deferred")
    tiles = gpu.gpu_lists.read()
    ranges = path in ("deferred", "forward")
    assert gpu.stats["prepass"] is ranges
    assert tiles.counts.mean() < (0.85 if ranges or error else 1.0) * 24   # it did cull
    assert want.max() > 0.15
    diff = np.abs(got - want)
    if path == "msaa":       # each sample within the bound; the resolve averages them
        assert diff.max() <= error + FLOAT_TOL
        return
    rows, cols = _tile_of_pixels(tiles, H, W)
    offset = tiles.offset[rows, cols][..., None]
    assert (diff <= offset + FLOAT_TOL).all()        # within its tile's own offset
    assert diff.max() <= error + FLOAT_TOL
    if error == 0:
        assert tiles.offset.max() == 0.0


def test_gpu_lists_in_ldr_stereo_keep_each_pixel_within_a_level(make_renderer, helicopter):
    """Both eyes of a stereo frame (each its own lists) in the default LDR budget."""
    for scene, views in ((helicopter.scene, helicopter.views(stereo=True)),
                         (_bench_park(64), V8.views(Head.looking(*POSES[0])))):
        gpu = make_renderer(W, H, light_culling="gpu")
        every = make_renderer(W, H, light_culling=False)
        got = render_image(gpu, scene, views).astype(int)
        want = render_image(every, scene, views).astype(int)
        assert want.max() > 40
        assert np.abs(got - want).max() <= 1


def test_a_tile_whose_list_finds_no_room_gets_every_light(make_renderer, gl_ctx):
    """With a pool too small for the lists, the tiles that miss out evaluate every light
    with offset 0 (exact), and the image stays within the bound."""
    scene, view = _park(), V8.view(Head.looking(**VIEW))
    gpu = make_renderer(W, H, mode="hdr", light_culling="gpu", cull_error=2e-3)
    n_tiles = -(-W // 16) * -(-H // 16)
    gpu._gpu_lists = GpuLightLists(gl_ctx, gpu._keep, 2 * n_tiles + 12 + 40)
    got = gpu.render_linear(scene, view).astype(np.float64)
    tiles = gpu._gpu_lists.read()
    every = make_renderer(W, H, mode="hdr", light_culling=False)
    want = every.render_linear(scene, view)
    full = tiles.counts == 24
    assert full.any() and (tiles.counts < 24).any()
    assert (tiles.offset[full] == 0.0).all() and tiles.keep[full].all()
    assert np.abs(got - want).max() <= 2e-3 + FLOAT_TOL
