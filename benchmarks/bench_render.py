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
import resource
import statistics
import sys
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
    ("lightamp.render.gpu_lists", "GpuLightLists.dispatch", "tile lists on the GPU"),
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


def _timed_attr(obj: Any, name: str, out: list[float]) -> None:
    """Wrap ``obj.name`` (a bound method) so that each call's seconds go to ``out``."""
    f = getattr(obj, name)

    def g(*a: Any, **k: Any) -> Any:
        t = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            out.append(time.perf_counter() - t)
    setattr(obj, name, g)


def frame_cost(n_lights: int, frames: int, renderers: dict[str, Renderer],
               hmd: str = "quest3", spread: float = 70.0) -> dict[str, dict[str, float]]:
    """The CPU a frame costs where rasterisation is negligible (the renderers' size,
    e.g. 64×64 px per eye) at ``hmd``'s field of view: per renderer (interleaved frame by
    frame) the FrameLoop step with the amplifier and both eyes drawn and read back.

    Returns per renderer: ``python`` (ms of a frame outside moderngl's GL calls, median;
    ``python_best`` the least disturbed frame), ``wall`` (ms of the whole frame, median,
    from frames without the GL timer; ``wall_best`` the least disturbed), ``thread_cpu``
    (ms of CPU the main thread used in such a frame, median: Python and the driver's
    work on that thread, steadier than wall on a shared machine), ``gl_calls`` per frame
    and ``amp`` (ms of the frame's ``FrameLoop.update_lights``, median: cold, as the frame
    sees it)."""
    from gl_time import gl_timer

    scene = build_scene(n_lights, spread=spread)
    profile = get_profile(hmd)
    loops = {}
    amp_times: dict[str, list[float]] = {}
    for name, r in renderers.items():
        eyes = [OffscreenTarget.for_renderer(r) for _ in range(2)]

        def draw(state: FrameState, r: Renderer = r, eyes: list[Any] = eyes) -> None:
            r.render(scene, profile.views(state.head), eyes)
            for eye in eyes:      # read back (waits for the GPU)
                eye.read()
        loops[name] = FrameLoop(scene, Head.looking((0, 1.7, 5), (0, -0.1, -1)),
                                presets.helicopter(), on_frame=draw)
        amp_times[name] = []
        _timed_attr(loops[name], "update_lights", amp_times[name])
    wall: dict[str, list[float]] = {n: [] for n in renderers}
    cpu: dict[str, list[float]] = {n: [] for n in renderers}
    py: dict[str, list[float]] = {n: [] for n in renderers}
    calls: dict[str, list[int]] = {n: [] for n in renderers}
    warmup = 5
    for k in range(warmup + frames):
        t = k / 60
        head = Head.looking((np.sin(t), 1.7, 5), (np.sin(2 * t) * 0.3, -0.1, -1))
        for name, loop in loops.items():
            loop.head = head
            t0, c0 = time.perf_counter(), time.thread_time()
            loop.step(t, 1 / 60)
            t1, c1 = time.perf_counter(), time.thread_time()
            with gl_timer() as gl:
                t2 = time.perf_counter()
                loop.step(t, 1 / 60)
                t3 = time.perf_counter()
            if k >= warmup:
                wall[name].append(t1 - t0)
                cpu[name].append(c1 - c0)
                py[name].append(t3 - t2 - gl.seconds)
                calls[name].append(gl.calls)
    return {name: {"python": 1e3 * statistics.median(py[name]),
                   "python_best": 1e3 * min(py[name]),
                   "wall": 1e3 * statistics.median(wall[name]),
                   "wall_best": 1e3 * min(wall[name]),
                   "thread_cpu": 1e3 * statistics.median(cpu[name]),
                   "gl_calls": statistics.median(calls[name]),
                   "amp": 1e3 * statistics.median(amp_times[name][2 * warmup:])}
            for name in renderers}


def versus_every_light(step: Callable[[Renderer], None], frames: int,
                       default: Renderer, every: Renderer) -> tuple[float, float, float]:
    """Median ms of ``step(renderer)`` for the default renderer and one evaluating every
    light at every pixel, interleaved frame by frame; and their ratio."""
    times: dict[int, list[float]] = {0: [], 1: []}
    for k in range(frames + 3):
        for i, r in enumerate((default, every)):
            t0 = time.perf_counter()
            step(r)
            if k >= 3:
                times[i].append(time.perf_counter() - t0)
    a, b = (statistics.median(times[i]) for i in (0, 1))
    return 1e3 * a, 1e3 * b, a / b


#: The light-culling strategies ``strategies`` compares: label → RenderOptions.light_culling.
STRATEGIES: dict[str, bool | str] = {"every light": False, "cpu lists": True,
                                     "gpu lists": "gpu", "default": "measured"}


def side_by_side(step: Callable[[Renderer], None], frames: int,
                 renderers: dict[str, Renderer]) -> dict[str, float]:
    """Median ms of ``step(renderer)`` per renderer, interleaved frame by frame."""
    times: dict[str, list[float]] = {name: [] for name in renderers}
    for k in range(frames + 3):
        for name, r in renderers.items():
            t0 = time.perf_counter()
            step(r)
            if k >= 3:
                times[name].append(time.perf_counter() - t0)
    return {name: 1e3 * statistics.median(v) for name, v in times.items()}


def park_step(n_lights: int, hmd: str, spread: float) -> Callable[[Renderer], None]:
    """One lit stereo frame of the park (fixed pose, the scene updated once)."""
    scene = build_scene(n_lights, spread=spread)
    scene.update(0.0, 1 / 60)
    views = get_profile(hmd).views(Head.looking((0, 1.7, 5), (0, -0.1, -1)))
    targets: dict[int, list[Any]] = {}

    def step(r: Renderer) -> None:
        eyes = targets.setdefault(id(r), [OffscreenTarget.for_renderer(r) for _ in views])
        r.render(scene, views, eyes)
        r.ctx.finish()
    return step


def helicopter_steps() -> tuple[Callable[[Renderer], None], Callable[..., Renderer]]:
    """A step of the shipped helicopter scenario (its frame loop at successive times,
    both eyes drawn) and a factory of renderers at its resolution and display mode."""
    from lightamp.scenarios.config import load_config
    from lightamp.scenarios.demo import make_renderer
    from lightamp.scenarios.scenario import build_scenario

    config = load_config()
    scenario = build_scenario(config)
    loop = scenario.frame_loop(amplified=True, pose_source=scenario.head_motion())
    clock = iter(range(10 ** 9))
    fps = config.video.fps
    front = config.helicopter.front_time
    targets: dict[int, list[Any]] = {}

    def step(r: Renderer) -> None:
        t = front - 1.0 + (next(clock) // 2) / fps   # both renderers see the same frame
        state = loop.step(t, 1 / fps)
        eyes = targets.setdefault(id(r), [OffscreenTarget.for_renderer(r) for _ in range(2)])
        r.render(scenario.scene, scenario.views(state.head, stereo=True), eyes)
        r.ctx.finish()

    def factory(**kwargs: Any) -> Renderer:
        return make_renderer(config, options=RenderOptions(**kwargs))
    return step, factory


def after_deferred(size: tuple[int, int], hmd: str, spread: float, frames: int = 20,
                   heavy: int = 100) -> dict[str, float]:
    """The same 1-light lit and flat stereo frames in a renderer before and after it drew
    ``heavy`` 64-light (deferred) frames, and in a control renderer of the same process
    that drew none, interleaved: per kind of frame the median wall ms, the median CPU ms
    of the whole process (every thread: steadier than wall on a shared machine) and the
    minor page faults per frame (memory the process got fresh from the kernel)."""
    light1 = build_scene(1, spread=spread)
    light64 = build_scene(64, spread=spread)
    for s in (light1, light64):
        s.update(0.0, 1 / 60)
    views = get_profile(hmd).views(Head.looking((0, 1.7, 5), (0, -0.1, -1)))
    out: dict[str, float] = {}

    def faults() -> int:
        return resource.getrusage(resource.RUSAGE_SELF).ru_minflt

    with Renderer(*size) as r, Renderer(*size) as control:
        eyes = {id(x): [OffscreenTarget.for_renderer(x) for _ in views] for x in (r, control)}

        def stereo(x: Renderer, scene: Any, flat: bool = False) -> None:
            (x.render_flat if flat else x.render)(scene, views, eyes[id(x)])
            x.ctx.finish()

        def measure(label: str) -> None:
            acc: dict[str, list[float]] = {}
            for _ in range(frames):
                for who, x in (("", r), ("control_", control)):
                    for kind in ("lit", "flat"):
                        t0, c0, f0 = time.perf_counter(), time.process_time(), faults()
                        stereo(x, light1, flat=kind == "flat")
                        f1, c1, t1 = faults(), time.process_time(), time.perf_counter()
                        for what, v in (("wall", t1 - t0), ("cpu", c1 - c0),
                                        ("faults", f1 - f0)):
                            acc.setdefault(f"{who}{kind}_{what}_{label}", []).append(v)
            for key, v in acc.items():
                out[key] = statistics.median(v) * (1 if "faults" in key else 1e3)

        for x in (r, control):
            stereo(x, light1)
        measure("before")
        for _ in range(heavy):
            stereo(r, light64)
        out["deferred"] = bool(r.stats["deferred"])
        measure("after")
    return out


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size: WxH in pixels, got {text!r}") from None
    if w < 1 or h < 1:
        raise argparse.ArgumentTypeError(f"--size: both sides ≥ 1 px, got {text!r}")
    return w, h


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few frames only")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--lights", type=int, nargs="+", default=[1, 8, 64])
    ap.add_argument("--hmd", default="v8", help="HMD profile: per-eye size and FOV (v8)")
    ap.add_argument("--size", type=_size, default=None, metavar="WxH",
                    help="per-eye image size of the table (default: the HMD's)")
    ap.add_argument("--spread", type=float, default=70.0,
                    help="side (m) of the square the lights and objects are scattered over "
                         "(35: as dense as the first version of this benchmark)")
    ap.add_argument("--no-culling", action="store_true",
                    help="every light at every pixel (the reference path)")
    ap.add_argument("--tiles", action="store_true",
                    help="per-tile light lists always (default: the measured choice)")
    ap.add_argument("--gpu", action="store_true",
                    help="per-tile light lists always, built on the GPU (a compute shader)")
    ap.add_argument("--forward", action="store_true",
                    help="forward shading (each mesh drawn lit) instead of deferred lighting")
    ap.add_argument("--only", nargs="+", choices=list(_SECTIONS), default=list(_SECTIONS),
                    help="run only these sections (default: all, in this order)")
    ap.add_argument("--json", help="also write the results to this file")
    ap.add_argument("--stages", action="store_true",
                    help="time each stage of the lit frame (serialised) instead")
    args = ap.parse_args()
    sys.stdout.reconfigure(line_buffering=True)   # each section as it ends, into a file too
    frames, warmup = (5, 2) if args.quick else (args.frames, 5)
    profile = get_profile(args.hmd)
    size = args.size or (profile.width, profile.height)
    culling: bool | str = (False if args.no_culling else True if args.tiles else
                           "gpu" if args.gpu else "measured")
    options = RenderOptions(light_culling=culling, deferred=not args.forward)
    results: dict[str, Any] = {}
    if args.stages:
        with Renderer(*size, mode="ldr", options=options) as r:
            print(f"renderer: {r.ctx.info['GL_RENDERER']}; {profile.name} stereo "
                  f"2×{size[0]}×{size[1]}; {frames} frames (mean)")
            for n in args.lights:
                stages(n, frames, r, args.hmd, args.spread)
        return
    if "after" in args.only:   # first: in a process that has drawn nothing else
        a = after_deferred(size, args.hmd, args.spread, frames=10 if args.quick else 20,
                           heavy=10 if args.quick else 100)
        results["after_deferred"] = a
        print(f"1-light stereo frame (2×{size[0]}×{size[1]}) before → after 100 64-light "
              f"frames (deferred: {a['deferred']}), medians: wall ms, CPU ms (all threads), "
              f"minor page faults per frame:")
        for who, label in (("", "that renderer"), ("control_", "a control renderer")):
            for kind in ("lit", "flat"):
                k = f"{who}{kind}_"
                print(f"  {label:18s} {kind:4s} wall {a[k + 'wall_before']:6.1f} → "
                      f"{a[k + 'wall_after']:6.1f}   CPU {a[k + 'cpu_before']:6.1f} → "
                      f"{a[k + 'cpu_after']:6.1f} ({a[k + 'cpu_after'] / a[k + 'cpu_before']:.2f}×)"
                      f"   faults {a[k + 'faults_before']:5.0f} → {a[k + 'faults_after']:5.0f}")
    if "cost" in args.only:
        cost_frames = 10 if args.quick else max(30, frames)
        made = {name: Renderer(64, 64, options=RenderOptions(light_culling=culling))
                for name, culling in (("default", "measured"), *(
                    (k, v) for k, v in STRATEGIES.items() if k != "default"))}
        try:
            rows = {n: frame_cost(n, cost_frames, made, "quest3", args.spread)
                    for n in args.lights}
        finally:
            for r in made.values():
                r.close()
        results["frame_cost"] = rows
        print(f"CPU per stereo frame at 2×64×64 px, quest3 field of view (FrameLoop step "
              f"with the amplifier, both eyes drawn and read back; {cost_frames} frames, "
              f"interleaved), ms: python = outside moderngl's GL calls (median, best "
              f"frame), wall = the main thread's whole frame (median, best), thread CPU = "
              f"the main thread's CPU time in it (median), amp = FrameLoop light update "
              f"(median, cold)", flush=True)
        print(f"{'lights':>6} {'':12s} {'python':>7} {'best':>6} {'wall':>7} {'best':>6} "
              f"{'thr CPU':>7} {'GL calls':>8} {'amp':>6}")
        for n, per in rows.items():
            for name, c in per.items():
                print(f"{n:>6} {name:12s} {c['python']:>7.2f} {c['python_best']:>6.2f} "
                      f"{c['wall']:>7.2f} {c['wall_best']:>6.2f} {c['thread_cpu']:>7.2f} "
                      f"{c['gl_calls']:>8.0f} {c['amp']:>6.3f}")
    if "table" in args.only:
        with Renderer(*size, mode="ldr", options=options) as r:
            gl = r.ctx.info["GL_RENDERER"]
            table = [bench(n, frames, warmup, r, args.hmd, args.spread) for n in args.lights]
        results["table"] = table
        print(f"renderer: {gl}; {profile.name} field of view, stereo 2×{size[0]}×{size[1]}; "
              f"{frames} frames (median); lights spread over {args.spread:g} m; culling "
              f"{r.culling}; "
              f"{'forward shading' if args.forward else 'deferred lighting where lists are long'}")
        print(f"{'lights':>6} {'tris':>6} {'fps lit+amp':>11} {'fps lit':>8} {'fps flat':>8} "
              f"{'ms amp':>7} {'amp share':>9} {'on/off':>7} {'lit/flat':>8} {'tile lts':>8} "
              f"{'prepass':>7} {'deferred':>8}")
        for row in table:
            print(f"{row['lights']:>6} {row['triangles']:>6} {row['fps_lit_amp']:>11.1f} "
                  f"{row['fps_lit']:>8.1f} {row['fps_flat']:>8.1f} {row['ms_amp']:>7.3f} "
                  f"{100 * row['amp_share_of_frame']:>8.2f}% {row['amp_on_off_ratio']:>7.3f} "
                  f"{row['lit_over_flat']:>8.2f} {row['tile_lights']:>8.2f} "
                  f"{100 * row['prepass_share']:>6.0f}% {100 * row['deferred_share']:>7.0f}%")
    if "every" in args.only:
        every_frames = 6 if args.quick else max(20, frames // 2)
        ratios: dict[str, Any] = {}
        with Renderer(*size) as default, \
                Renderer(*size, options=RenderOptions(light_culling=False)) as every:
            for n in args.lights:
                ratios[f"park {n}"] = versus_every_light(
                    park_step(n, args.hmd, args.spread), every_frames, default, every)
        step, factory = helicopter_steps()
        with factory() as default, factory(light_culling=False) as every:
            ratios["helicopter"] = versus_every_light(step, every_frames, default, every)
            heli = f"{default.width}×{default.height}"
        results["versus_every_light"] = ratios
        print(f"default / every light at every pixel (lit stereo frames, interleaved, "
              f"{every_frames} frames, medians; park 2×{size[0]}×{size[1]}, helicopter "
              f"scenario 2×{heli}):")
        for label, (a, b, ratio) in ratios.items():
            print(f"  {label:12s} default / every light: {ratio:.2f}×  ({a:.1f} / {b:.1f} ms)")
    if "strategies" in args.only:
        strategy_frames = 6 if args.quick else max(15, frames // 4)
        per: dict[str, dict[str, float]] = {}
        made = {name: Renderer(*size, options=RenderOptions(light_culling=culling))
                for name, culling in STRATEGIES.items()}
        try:
            for n in args.lights:
                per[f"park {n}"] = side_by_side(park_step(n, args.hmd, args.spread),
                                                strategy_frames, made)
        finally:
            for r in made.values():
                r.close()
        step, factory = helicopter_steps()
        made = {name: factory(light_culling=culling) for name, culling in STRATEGIES.items()}
        try:
            per["helicopter"] = side_by_side(step, strategy_frames, made)
            heli = f"{made['default'].width}×{made['default'].height}"
        finally:
            for r in made.values():
                r.close()
        results["strategies"] = per
        print(f"light culling strategies, lit stereo frames (interleaved, {strategy_frames} "
              f"frames, medians; park 2×{size[0]}×{size[1]} {profile.name}, helicopter "
              f"scenario 2×{heli}): fps, and ms / every light's ms")
        print(f"{'':14s}" + "".join(f"{name:>17s}" for name in STRATEGIES))
        for label, ms in per.items():
            base = ms["every light"]
            print(f"{label:14s}" + "".join(f"{1e3 / ms[name]:>8.2f} fps {ms[name] / base:>4.2f}×"
                                           for name in STRATEGIES))
    if "cost" in args.only or "table" in args.only:
        amp = ([row["ms_amp"] for row in results.get("table", []) if row["lights"] == 64]
               + [c["amp"] for n, per in results.get("frame_cost", {}).items() if n == 64
                  for c in per.values()])
        if amp:
            print(f"amplifier step in the frame (FrameLoop light update, cold) at 64 lights: "
                  f"{' / '.join(f'{x:.3f}' for x in amp)} ms (target ≤ 0.1)")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(results, f, indent=2, default=float)


#: The report's sections, in the order they run.
_SECTIONS = {"after": "a 1-light frame before and after 100 64-light frames",
             "cost": "CPU per frame at 64×64 px per eye, quest3 field of view",
             "table": "fps, amplifier share and lit / flat at --size",
             "every": "default / every light at every pixel, park and helicopter",
             "strategies": "every light, CPU lists, GPU lists, default side by side at --size"}


if __name__ == "__main__":
    main()
