"""Tile-list benchmark: the CPU cost of the light lists (render/tiling.py) in a frame.

Renders one V8 stereo frame (2×640×480, 16 px tiles) of the renderer benchmark's night
park (``bench_render.build_scene``) with 8 and 64 lights, records the arguments of every
call the renderer makes into :mod:`lightamp.render.tiling`, then times each call again on
its own (median of ``--reps``), in the frame's order:

- ``bracket``:  ``bracket_bounds`` (the lights' bracket bounds over the materials);
- ``coarse``:   ``tile_light_lists`` with 4× coarser tiles, no depth, no rectangles (the
                estimate that chooses deferred vs forward shading and the pre-pass);
- ``surfaces``: ``tile_surfaces`` (the nodes' screen rectangles), per eye;
- ``lists``:    ``tile_light_lists`` with the tiles' depth ranges and rectangles, per eye.

    .venv/bin/python benchmarks/bench_tiling.py
    .venv/bin/python benchmarks/bench_tiling.py --lights 64 --reps 200
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable
from typing import Any

from bench_render import build_scene

import lightamp.render.renderer as renderer_module
from lightamp.core import PROFILES, Head, side_by_side
from lightamp.outputs import OffscreenTarget

_NAMES = ("bracket_bounds", "tile_surfaces", "tile_light_lists")


def record_calls(n_lights: int) -> list[tuple[str, tuple[Any, ...], dict[str, Any]]]:
    """The tiling calls of one stereo frame, in order."""
    calls: list[tuple[str, tuple[Any, ...], dict[str, Any]]] = []
    real = {name: getattr(renderer_module, name) for name in _NAMES}

    def recorder(name: str) -> Callable[..., Any]:
        def record(*args: Any, **kwargs: Any) -> Any:
            calls.append((name, args, kwargs))
            return real[name](*args, **kwargs)
        return record

    scene = build_scene(n_lights)
    scene.update(0.0, 1 / 60)
    views = side_by_side(PROFILES["v8"].views(Head.looking((0, 1.7, 5), (0, -0.1, -1))),
                         640, 480)
    try:
        for name in _NAMES:
            setattr(renderer_module, name, recorder(name))
        with renderer_module.Renderer(640, 480) as r:
            with OffscreenTarget.for_renderer(r, 2) as target:
                r.render(scene, views, target)
    finally:
        for name in _NAMES:
            setattr(renderer_module, name, real[name])
    return calls


def median_ms(fn: Callable[[], Any], reps: int) -> float:
    for _ in range(3):
        fn()
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * statistics.median(times)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lights", type=int, nargs="+", default=[8, 64])
    ap.add_argument("--reps", type=int, default=60)
    args = ap.parse_args()
    print(f"{'lights':>6} {'call':>9} {'ms':>8}")
    for n in args.lights:
        total = 0.0
        for name, a, kw in record_calls(n):
            fn = getattr(renderer_module, name)
            label = {"bracket_bounds": "bracket", "tile_surfaces": "surfaces"}.get(
                name, "lists" if kw.get("depth") is not None else "coarse")
            ms = median_ms(lambda fn=fn, a=a, kw=kw: fn(*a, **kw), args.reps)
            total += ms
            print(f"{n:6d} {label:>9} {ms:8.3f}")
        print(f"{n:6d} {'frame':>9} {total:8.3f}")


if __name__ == "__main__":
    main()
