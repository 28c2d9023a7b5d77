"""Renderer benchmark: ~50k triangles, 1/8/64 lights, V8 stereo (640×480 per eye), headless.

For each light count it times, interleaved frame by frame in one run:

- ``lit+amp``: a full frame, FrameLoop step with the amplifier + both eyes lit;
- ``lit``:     the same with the amplifier off (effective = base);
- ``flat``:    a FrameLoop step without the amplifier whose ``on_frame`` draws both eyes
               in one flat colour over the same geometry (the floor).

``lit`` and ``flat`` do the same non-draw work (the FrameLoop step: scene update and
effective intensities), so lit / flat compares only the draws: the scene update is
charged to both sides.

and reports fps, the amplifier on/off frame-time ratio, the amplifier's own time per
frame (``FrameLoop.update_lights``, as the step runs it: the amplifier on the scene's
light table, the effective intensities written back to the nodes), and lit / flat.
Each eye goes into an 8-bit offscreen target of its own (as an OpenXR swapchain image per
eye), drawn straight in; images are not read back (``ctx.finish()`` waits for the GPU).
``tile lts`` is the mean positional lights per tile list, ``prepass`` the share of
frames whose lists used per-tile depth ranges (deferred: the G-buffer's depth; forward:
a depth pre-pass), ``deferred`` the share lit with deferred lighting. The flat pass
draws every mesh with one draw call each, as the lit forward pass and the G-buffer
pass do.

    .venv/bin/python benchmarks/bench_render.py            # full run
    .venv/bin/python benchmarks/bench_render.py --quick    # a few frames
    .venv/bin/python benchmarks/bench_render.py --hmd quest3   # a current headset (GPU)
    .venv/bin/python benchmarks/bench_render.py --stages   # where a lit stereo frame goes

``--stages`` times each stage of the lit stereo frame with a ``finish()`` before and
after it (so nothing overlaps: the stages add up to more than a normal frame) and the
flat pass, per light count.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import numpy as np

from lightamp.core import (
    DirectionalLight,
    Head,
    PointLight,
    SpotLight,
    get_profile,
    presets,
)
from lightamp.outputs import OffscreenTarget
from lightamp.render import Renderer, RenderOptions
from lightamp.scene import (
    FrameLoop,
    FrameState,
    LightNode,
    Material,
    MeshNode,
    Scene,
    cylinder,
    plane,
    sphere,
)


def build_scene(n_lights: int, seed: int = 1, spread: float = 70.0) -> Scene:
    """A night park (≈ 50k triangles): ground, 40 balls and 30 posts, and the lights,
    scattered over a ``spread`` m square in front of the viewer (who stands at its near
    edge, z = 5, looking down −Z).

    Lights: the amplified searchlight of the paper (a narrow spot 12 m up, aimed at the
    viewer's ground), a dim moon (directional), then alternately street lamps (spots
    4 m up pointing down, 35° cutoff, exponent 8, attenuation (1, 0.1, 0.05)) and
    lanterns (point lights 1–2.5 m up, intensity 0.3, attenuation (1, 0.5, 2), as the
    demo scene's lamp glows). ``spread = 35`` packs them as densely as the first version
    of this benchmark did (64 lights 4 m apart).
    """
    rng = np.random.default_rng(seed)
    half = spread / 2

    def spot_xz() -> tuple[float, float]:
        return rng.uniform(-half, half), rng.uniform(5 - spread, 5)

    scene = Scene(global_ambient=(0.05, 0.05, 0.06), background=(0.01, 0.01, 0.03))
    ground = spread + 10
    scene.add(MeshNode("ground", plane(ground, ground, subdivisions=64),
                       Material(diffuse=(0.5, 0.5, 0.45)), translation=(0, 0, 5 - spread / 2)))
    ball = sphere(0.6, segments=32, rings=16)
    post = cylinder(0.15, 3.0, segments=32)
    for k in range(40):
        x, z = spot_xz()
        scene.add(MeshNode(f"ball{k}", ball,
                           Material(diffuse=tuple(rng.uniform(0.2, 0.9, 3)),
                                    specular=(0.5, 0.5, 0.5), shininess=32),
                           translation=(x, 0.6, z)))
    for k in range(30):
        x, z = spot_xz()
        scene.add(MeshNode(f"post{k}", post, Material(diffuse=(0.3, 0.3, 0.35)),
                           translation=(x, 1.5, z)))
    lamp = presets.helicopter_lamp()
    scene.add(LightNode(lamp, translation=(0, 12, -25))).look_at((0, 1.7, 0))
    for k in range(n_lights - 1):
        x, z = spot_xz()
        if k == 0:
            light = DirectionalLight(direction=(0.3, -1, -0.2), color=(0.2, 0.2, 0.3))
        elif k % 2:
            light = SpotLight(position=(x, 4.0, z), direction=(0, -1, 0), cutoff=35,
                              exponent=8, attenuation=(1, 0.1, 0.05), color=(1, 0.8, 0.6))
        else:
            light = PointLight(position=(x, rng.uniform(1.0, 2.5), z), intensity=0.3,
                               attenuation=(1, 0.5, 2.0), color=(0.6, 0.7, 1))
        scene.add(LightNode(light))
    return scene


def triangles(scene: Scene) -> int:
    return sum(n.mesh.triangle_count for n in scene.mesh_nodes())


def bench(n_lights: int, frames: int, warmup: int, renderer: Renderer,
          hmd: str = "v8", spread: float = 70.0) -> dict[str, float]:
    scene = build_scene(n_lights, spread=spread)
    profile = get_profile(hmd)
    head = Head.looking((0, 1.7, 5), (0, -0.1, -1))
    amp = presets.helicopter()
    eyes = [OffscreenTarget.for_renderer(renderer) for _ in range(2)]  # one image per eye

    def draw(state: FrameState) -> None:
        renderer.render(scene, profile.views(state.head), eyes)
        renderer.ctx.finish()

    def draw_flat(state: FrameState) -> None:
        renderer.render_flat(scene, profile.views(state.head), eyes)
        renderer.ctx.finish()

    on = FrameLoop(scene, head, amp, on_frame=draw)
    off = FrameLoop(scene, head, None, on_frame=draw)
    flat = FrameLoop(scene, head, None, on_frame=draw_flat)
    times: dict[str, list[float]] = {"lit+amp": [], "lit": [], "flat": [], "amp": []}
    tile_lights: list[float] = []
    prepasses = deferred = 0
    for k in range(warmup + frames):
        t = k / 60
        head = Head.looking((np.sin(t), 1.7, 5), (np.sin(2 * t) * 0.3, -0.1, -1))
        on.head = off.head = flat.head = head
        t0 = time.perf_counter()
        on.step(t, 1 / 60)
        t1 = time.perf_counter()
        off.step(t, 1 / 60)
        t2 = time.perf_counter()
        tile_lights.append(renderer.stats.get("tile_lights", np.nan))
        prepasses += bool(renderer.stats.get("prepass", False))
        deferred += bool(renderer.stats.get("deferred", False))
        flat.step(t, 1 / 60)
        t3 = time.perf_counter()
        a0 = time.perf_counter()
        on.update_lights(1 / 60)   # step 3 alone, as the frame loop runs it
        a1 = time.perf_counter()
        if k >= warmup:
            times["lit+amp"].append(t1 - t0)
            times["lit"].append(t2 - t1)
            times["flat"].append(t3 - t2)
            times["amp"].append(a1 - a0)
    med = {k: statistics.median(v) for k, v in times.items()}
    return {
        "lights": n_lights, "triangles": triangles(scene),
        "fps_lit_amp": 1 / med["lit+amp"], "fps_lit": 1 / med["lit"],
        "fps_flat": 1 / med["flat"], "ms_lit_amp": 1e3 * med["lit+amp"],
        "ms_lit": 1e3 * med["lit"], "ms_flat": 1e3 * med["flat"], "ms_amp": 1e3 * med["amp"],
        "amp_on_off_ratio": med["lit+amp"] / med["lit"],
        "amp_share_of_frame": med["amp"] / med["lit+amp"],
        "lit_over_flat": med["lit"] / med["flat"],
        "tile_lights": statistics.mean(tile_lights),
        "prepass_share": prepasses / len(tile_lights),
        "deferred_share": deferred / len(tile_lights),
    }


#: (module, attribute, label) of the stages --stages times.
_STAGES = [
    ("lightamp.render.deferred", "DeferredPass.gbuffer_pass", "G-buffer pass"),
    ("lightamp.render.depth", "TileDepthPass.ranges", "depth ranges (GPU reduction)"),
    ("lightamp.render.depth", "depth_prepass", "depth pre-pass (forward)"),
    ("lightamp.render.renderer", "tile_surfaces", "node rectangles (tile_surfaces)"),
    ("lightamp.render.renderer", "Renderer._light_lists", "tile lists (incl. estimate)"),
    ("lightamp.render.deferred", "DeferredPass.material_slots", "Materials block"),
    ("lightamp.render.renderer", "Renderer._upload_lights", "Lights + Tiles upload"),
    ("lightamp.render.deferred", "DeferredPass.lighting_pass", "lighting pass"),
    ("lightamp.render.renderer", "Renderer._draw_forward", "forward lit pass"),
    ("lightamp.render.beams", "BeamPass.draw", "beams + glow"),
    ("lightamp.render.renderer", "Renderer._present", "into the target (copy / tone map)"),
]


@contextmanager
def _stage_timers(renderer: Renderer) -> Iterator[Counter[str]]:
    """Wrap each of ``_STAGES`` with ``finish()`` before and after; yields the seconds
    spent per label (restored on exit)."""
    import importlib

    acc: Counter[str] = Counter()
    undo: list[tuple[Any, str, Any]] = []

    def timed(f: Callable[..., Any], label: str) -> Callable[..., Any]:
        def g(*a: Any, **k: Any) -> Any:
            renderer.ctx.finish()
            t = time.perf_counter()
            try:
                out = f(*a, **k)
                renderer.ctx.finish()
                return out
            finally:
                acc[label] += time.perf_counter() - t
        return g

    for module, attr, label in _STAGES:
        owner: Any = importlib.import_module(module)
        *path, name = attr.split(".")
        for part in path:
            owner = getattr(owner, part)
        undo.append((owner, name, owner.__dict__[name]))
        setattr(owner, name, timed(getattr(owner, name), label))
    try:
        yield acc
    finally:
        for owner, name, f in reversed(undo):
            setattr(owner, name, f)


def stages(n_lights: int, frames: int, renderer: Renderer, hmd: str = "v8",
           spread: float = 70.0) -> None:
    """Print ms per stereo frame per stage (each between ``finish()``es) and the flat
    pass, for one light count (a fixed pose)."""
    scene = build_scene(n_lights, spread=spread)
    scene.update(0.0, 1 / 60)
    views = get_profile(hmd).views(Head.looking((0, 1.7, 5), (0, -0.1, -1)))
    target = [OffscreenTarget.for_renderer(renderer) for _ in views]   # one image per eye
    for _ in range(3):
        renderer.render(scene, views, target)
        renderer.ctx.finish()
    with _stage_timers(renderer) as acc:
        t0 = time.perf_counter()
        for _ in range(frames):
            renderer.render(scene, views, target)
            renderer.ctx.finish()
        total = (time.perf_counter() - t0) / frames
    t0 = time.perf_counter()
    for _ in range(frames):
        renderer.render_flat(scene, views, target)
        renderer.ctx.finish()
    flat = (time.perf_counter() - t0) / frames
    print(f"{n_lights} lights: lit stereo frame {1e3 * total:.1f} ms with the stages "
          f"serialised (deferred: {renderer.stats['deferred']}, "
          f"{renderer.stats['tile_lights']:.2f} lights per tile); flat {1e3 * flat:.1f} ms")
    for label, seconds in acc.most_common():
        print(f"  {label:32s} {1e3 * seconds / frames:7.2f}")
    print(f"  {'rest (matrices, state, python)':32s} "
          f"{1e3 * (total - sum(acc.values()) / frames):7.2f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few frames only")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--lights", type=int, nargs="+", default=[1, 8, 64])
    ap.add_argument("--hmd", default="v8", help="HMD profile: per-eye size and FOV (v8)")
    ap.add_argument("--spread", type=float, default=70.0,
                    help="side (m) of the square the lights and objects are scattered over "
                         "(35: as dense as the first version of this benchmark)")
    ap.add_argument("--no-culling", action="store_true",
                    help="every light at every pixel (the reference path)")
    ap.add_argument("--forward", action="store_true",
                    help="forward shading (each mesh drawn lit) instead of deferred lighting")
    ap.add_argument("--json", help="also write the results to this file")
    ap.add_argument("--stages", action="store_true",
                    help="time each stage of the lit frame (serialised) instead")
    args = ap.parse_args()
    frames, warmup = (5, 2) if args.quick else (args.frames, 5)
    profile = get_profile(args.hmd)
    options = RenderOptions(light_culling=not args.no_culling, deferred=not args.forward)
    with Renderer(profile.width, profile.height, mode="ldr", options=options) as r:
        gl = r.ctx.info["GL_RENDERER"]
        if args.stages:
            print(f"renderer: {gl}; {profile.name} stereo 2×{profile.width}×{profile.height}; "
                  f"{frames} frames (mean)")
            for n in args.lights:
                stages(n, frames, r, args.hmd, args.spread)
            return
        rows = [bench(n, frames, warmup, r, args.hmd, args.spread) for n in args.lights]
    print(f"renderer: {gl}; {profile.name} stereo 2×{profile.width}×{profile.height}; "
          f"{frames} frames (median); lights spread over {args.spread:g} m; culling "
          f"{'off' if args.no_culling else 'on'}; "
          f"{'forward shading' if args.forward else 'deferred lighting where lists are long'}")
    print(f"{'lights':>6} {'tris':>6} {'fps lit+amp':>11} {'fps lit':>8} {'fps flat':>8} "
          f"{'ms amp':>7} {'amp share':>9} {'on/off':>7} {'lit/flat':>8} {'tile lts':>8} "
          f"{'prepass':>7} {'deferred':>8}")
    for row in rows:
        print(f"{row['lights']:>6} {row['triangles']:>6} {row['fps_lit_amp']:>11.1f} "
              f"{row['fps_lit']:>8.1f} {row['fps_flat']:>8.1f} {row['ms_amp']:>7.3f} "
              f"{100 * row['amp_share_of_frame']:>8.2f}% {row['amp_on_off_ratio']:>7.3f} "
              f"{row['lit_over_flat']:>8.2f} {row['tile_lights']:>8.2f} "
              f"{100 * row['prepass_share']:>6.0f}% {100 * row['deferred_share']:>7.0f}%")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"renderer": gl, "rows": rows}, f, indent=2)


if __name__ == "__main__":
    main()
