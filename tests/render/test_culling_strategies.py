"""Light-culling strategies (render/culling): what each decides, and that the renderer
asks its strategy once per frame and draws what it decided (real GL, pixels read back)."""

from __future__ import annotations

import numpy as np
import pytest

from lightamp.core import PROFILES, Head
from lightamp.outputs import render_image
from lightamp.render.culling import (
    GPU_LISTS_UP_TO,
    LIST_FROM_LIGHT_PIXELS,
    EveryLight,
    GpuLists,
    Measured,
    TileLists,
    lists_on_gpu,
    strategy,
)

from .test_culling import VIEW, H, W, _park

V8 = PROFILES["v8"]


def test_the_named_strategies():
    assert strategy(True) == TileLists() and strategy(False) == EveryLight()
    assert strategy("measured") == Measured()
    own = Measured(light_pixels=10.0)
    assert strategy(own) is own
    for bad in ("auto", None, 1, object()):
        with pytest.raises(ValueError, match="light_culling"):
            strategy(bad)


def test_measured_lists_only_where_many_lights_meet_many_pixels():
    m = Measured()
    assert m.per_tile_lists(63, 640, 480)          # the park, 64 lights, V8
    assert m.per_tile_lists(7, 640, 480)           # 8 lights
    assert not m.per_tile_lists(3, 640, 480)       # the helicopter scene
    assert not m.per_tile_lists(1, 640, 480)
    assert not m.per_tile_lists(63, 64, 64)        # a headset frame at 64×64 per eye
    assert not m.per_tile_lists(0, 4000, 4000)     # nothing to list
    n = int(np.ceil(LIST_FROM_LIGHT_PIXELS / (W * H)))
    assert m.per_tile_lists(n, W, H) and not m.per_tile_lists(n - 1, W, H)
    assert not EveryLight().per_tile_lists(500, 4000, 4000)
    assert TileLists().per_tile_lists(1, 8, 8) and TileLists().per_tile_lists(0, 8, 8)


class _Recording:
    """A strategy that answers ``lists`` and records what it was asked."""

    def __init__(self, lists: bool) -> None:
        self.lists, self.asked = lists, []

    def per_tile_lists(self, positional, width, height):
        self.asked.append((positional, width, height))
        return self.lists


@pytest.mark.parametrize("lists", [True, False])
def test_the_renderer_draws_what_its_strategy_decides(make_renderer, lists):
    scene = _park()                                # 24 lights, all positional
    views = V8.views(Head.looking(**VIEW))
    own = _Recording(lists)
    r = make_renderer(W, H, mode="hdr", light_culling=own)
    got = render_image(r, scene, views)
    assert own.asked == [(24, W, H)]               # once for both eyes
    tiles = r.last_tiles.counts
    if lists:
        assert tiles.size > 1 and tiles.mean() < 24
        ref = make_renderer(W, H, mode="hdr", light_culling=True)
    else:
        assert tiles.shape == (1, 1) and tiles[0, 0] == 24
        ref = make_renderer(W, H, mode="hdr", light_culling=False)
    want = render_image(ref, scene, views)
    np.testing.assert_array_equal(got, want)       # the same path, the same pixels


def test_the_default_is_measured_and_exact_where_it_lists_nothing(make_renderer):
    scene = _park(n_lights=4)                      # 4 positional × 96×72: every light
    view = V8.view(Head.looking(**VIEW))
    r = make_renderer(W, H, mode="hdr")
    assert r.culling == Measured()
    got = r.render_linear(scene, view)
    assert r.last_tiles.counts.shape == (1, 1)
    want = make_renderer(W, H, mode="hdr", light_culling=False).render_linear(scene, view)
    np.testing.assert_array_equal(got, want)


def test_the_gpu_strategy_lists_on_the_gpu():
    assert strategy("gpu") == GpuLists()
    assert GpuLists().per_tile_lists(1, 8, 8) and lists_on_gpu(GpuLists(), 1, 8, 8)
    assert not lists_on_gpu(TileLists(), 63, 640, 480)        # no lists_on_gpu: the CPU
    assert not lists_on_gpu(_Recording(True), 63, 640, 480)


def test_measured_lists_on_the_gpu_up_to_where_the_cpu_lists_measured_faster():
    m = Measured()
    assert lists_on_gpu(m, 7, 640, 480)                       # the park, 8 lights, V8
    assert not lists_on_gpu(m, 63, 640, 480)                  # 64 lights: the CPU's lists
    assert lists_on_gpu(m, GPU_LISTS_UP_TO, 640, 480)
    assert not lists_on_gpu(m, GPU_LISTS_UP_TO + 1, 640, 480)
    assert not lists_on_gpu(m, 3, 640, 480)                   # no lists at all there
    assert not lists_on_gpu(m, 7, 64, 64)
    assert lists_on_gpu(Measured(gpu_up_to=100), 63, 640, 480)


class _RecordingGpu(_Recording):
    """Lists, on the GPU where ``gpu`` says so; records what it was asked."""

    def __init__(self, gpu: bool) -> None:
        super().__init__(True)
        self.gpu, self.asked_gpu = gpu, []

    def lists_on_gpu(self, positional, width, height):
        self.asked_gpu.append((positional, width, height))
        return self.gpu


@pytest.mark.parametrize("gpu", [True, False])
def test_the_renderer_builds_the_lists_where_its_strategy_says(make_renderer, gpu):
    scene = _park()
    views = V8.views(Head.looking(**VIEW))
    own = _RecordingGpu(gpu)
    r = make_renderer(W, H, mode="hdr", light_culling=own)
    got = render_image(r, scene, views)
    assert own.asked == own.asked_gpu == [(24, W, H)]        # once for both eyes
    if gpu:
        assert r.last_tiles is None
        tiles = r.gpu_lists.read()
        ref = make_renderer(W, H, mode="hdr", light_culling="gpu")
    else:
        tiles = r.last_tiles
        ref = make_renderer(W, H, mode="hdr", light_culling=True)
    assert tiles.counts.size > 1 and tiles.counts.mean() < 24
    np.testing.assert_array_equal(got, render_image(ref, scene, views))
