"""Benchmark: the engine integrations' per-frame update against the naive per-light task.

Run: ``python benchmarks/bench_integrations.py [--engine panda3d|pygfx|both] [--quick]``;
``--head`` times instead building the frame's :class:`~lightamp.core.Head` (µs), against
the same validation written with numpy array calls, interleaved.

For 8, 64 and 1,000 engine lights (point, spot and directional in turn, a quarter of them
on a parent that moves every frame, the camera turning every frame) it times, per frame:

- *integration*: ``PandaAmplification.step`` / ``PygfxAmplification.update``: read the
  lights' world transforms, run the amplifier once, write the changed colours/intensities;
- *naive*: what an app would write without lightamp, the paper's loop as a per-frame Python
  task: for each light read its world position and direction from the engine, compute its
  factor with plain floats, write ``set_color`` (Panda3D) or ``intensity`` (pygfx);
- *engine frame*: the engine rendering the same scene (a lit plane) offscreen at 64×64,
  without either (Panda3D's fixed-function lighting uses at most 8 of the lights, as GL
  does; pygfx's forward shader all of them);
- pygfx, moving lights: the moved lights' world matrices, timed after the integration's
  update: pygfx's renderer makes them for every moved object when it draws; the naive
  task makes them in its loop (``world.position``), the integration computes the lights'
  positions without them, so they are left to the renderer (the last two columns).

A second table gives Panda3D's frames beyond the median (p99, worst, the first frame,
which writes every light): what a user feels as a hitch, e.g. the rescan for lights added
or removed; and a second layout, the moving quarter on a parent *beside* the others'
(a vehicle's lamps and the level's) rather than under it.

"Cold, as a frame sees it": every frame is timed once, after the scene moved (nothing is
repeated on an unchanged state); the table gives medians over the frames. Integration and
naive run on two identical copies of the scene, interleaved frame by frame, so both see the
same machine noise; their factors are checked equal (1e-5) at the end.
"""

from __future__ import annotations

import argparse
import math
import operator
import statistics
import sys
import time
from collections import deque

import numpy as np
from tqdm import tqdm

from lightamp.core import Amplifier
from lightamp.core.terms import fovea_radius

S_F = fovea_radius()
_WORLD_MATRIX = operator.attrgetter("world.matrix")
KINDS = ("point", "spot", "directional")


def factor_of(kind: str, p, d, eye, gaze) -> float:
    """The gain rule (gains 1) for one light, plain floats (the naive task's maths)."""
    gx, gy, gz = gaze
    f = 1.0
    if kind != "directional":
        vx, vy, vz = p[0] - eye[0], p[1] - eye[1], p[2] - eye[2]
        dist = math.sqrt(vx * vx + vy * vy + vz * vz)
        c = (vx * gx + vy * gy + vz * gz) / dist if dist > 0 else 0.0
        if c > 0:
            s = math.sqrt(max(1 - c * c, 0.0)) / c
            f += 1.0 if s <= S_F else S_F / s
    if kind != "point":
        f += min(max(-(d[0] * gx + d[1] * gy + d[2] * gz), 0.0), 1.0)
    return f


# --- Panda3D ------------------------------------------------------------------------------
_PANDA = []


def panda_setup():
    """One ShowBase for the whole run (Panda3D allows one per process)."""
    if _PANDA:
        return _PANDA[0]
    from panda3d.core import loadPrcFileData

    loadPrcFileData("bench", "window-type offscreen\nwin-size 64 64\nload-display p3headlessgl\n"
                    "audio-library-name null\nsync-video false\nnotify-level error\n"
                    "default-directnotify-level error\n")
    from direct.showbase.ShowBase import ShowBase

    base = ShowBase()
    from panda3d.core import CardMaker

    cm = CardMaker("ground")
    cm.setFrame(-50, 50, -50, 50)
    ground = base.render.attachNewNode(cm.generate())
    ground.setP(-90)
    _PANDA.append(base)
    return base


def timed_core(amp, log: list[float]) -> None:
    """Wrap the integration's amplifier call so its share of the update is recorded."""
    inner = amp.lights.update

    def update(*args):
        t0 = time.perf_counter()
        out = inner(*args)
        log.append(time.perf_counter() - t0)
        return out

    amp.lights.update = update


def panda_scene(base, n: int, seed: int, beside: bool = False):
    """``n`` lights, every fourth on ``mover``; the others on ``root`` with the mover
    (its parent's bounds stale whenever it moves), or, ``beside``, on a ``level`` node
    beside the mover (a vehicle's lamps and the level's)."""
    from panda3d.core import DirectionalLight, PointLight, Spotlight

    rng = np.random.default_rng(seed)
    top = base.render.attachNewNode(f"bench-{seed}")
    mover = top.attachNewNode("mover")
    root = top.attachNewNode("level") if beside else top
    lights = []
    for i in range(n):
        kind = KINDS[i % 3]
        node = {"point": PointLight, "spot": Spotlight, "directional": DirectionalLight}[kind](
            f"{kind}{i}")
        node.setColor((*rng.random(3) * 0.5, 1))
        path = (mover if i % 4 == 0 else root).attachNewNode(node)
        path.setPos(*(rng.normal(size=3) * 20))
        path.setHpr(*(rng.random(3) * 360))
        base.render.setLight(path)
        lights.append((path, node, kind, tuple(node.getColor())))
    return top, mover, lights


def panda_naive(base, lights, camera):
    """The per-light Python task: Panda3D's own world queries, then set_color."""
    from panda3d.core import LColor

    render = base.render
    eye = camera.getPos(render)
    gaze = render.getRelativeVector(camera, (0, 1, 0))
    gaze.normalize()
    factors = []
    for path, node, kind, colour in lights:
        p = path.getPos(render)
        if kind == "spot":
            d = render.getRelativeVector(path, (0, 1, 0))
        elif kind == "directional":
            d = render.getRelativeVector(path, node.getDirection())
        else:
            d = None
        if d is not None:
            d.normalize()
        f = factor_of(kind, p, d, eye, gaze)
        node.setColor(LColor(colour[0] * f, colour[1] * f, colour[2] * f, colour[3]))
        factors.append(f)
    return factors


#: Panda3D frames' spread: (lights, what moves) → (integration p50, p99, worst after the
#: first frame, the first frame (every light written), worst thread time after it, naive
#: p50, p99, worst, worst thread time) in seconds
PANDA_SPREAD: dict[tuple[int, str], tuple[float, ...]] = {}


def spread(times: list[float]) -> tuple[float, float, float]:
    """Median, 99th percentile and worst of one series of frame times."""
    q = statistics.quantiles(times, n=100, method="inclusive") if len(times) > 1 else times
    return statistics.median(times), q[-1], max(times)


def bench_panda(sizes, frames, moving: bool, beside: bool = False) -> list[tuple]:
    from lightamp.integrations.panda3d import attach

    base = panda_setup()
    rows = []
    for n in tqdm(sizes, desc="panda3d", file=sys.stderr):
        root_a, mover_a, _ = panda_scene(base, n, 1, beside)
        root_b, mover_b, lights_b = panda_scene(base, n, 1, beside)
        amp = attach(base, root=root_a, amplifier=Amplifier())
        ours, naive, frame, core = [], [], [], []
        cpu = {0: [], 1: []}                       # thread time: without other processes
        amp.refresh()
        timed_core(amp, core)
        for k in range(frames[n]):
            t = k / 60
            base.camera.setHpr(40 * math.sin(t * 3), 10 * math.cos(t * 2), 0)
            for mover in (mover_a, mover_b) if moving else ():
                mover.setPos(math.sin(t) * 5, t, 0)
            order = (0, 1) if k % 2 == 0 else (1, 0)
            for which in order:
                t0, c0 = time.perf_counter(), time.thread_time()
                if which == 0:
                    amp.step(1 / 60)
                else:
                    factors = panda_naive(base, lights_b, base.cam)
                cpu[which].append(time.thread_time() - c0)
                (ours if which == 0 else naive).append(time.perf_counter() - t0)
            if k % 4 == 0:
                t0 = time.perf_counter()
                base.graphicsEngine.renderFrame()
                frame.append(time.perf_counter() - t0)
        names = [p.getName() for p in amp.paths]
        by_name = dict(zip((p.getName() for p, *_ in lights_b), factors, strict=True))
        assert np.allclose(amp.factor, [by_name[m] for m in names], atol=1e-5), "mismatch"
        amp.detach()
        root_a.removeNode()
        root_b.removeNode()
        base.render.clearLight()
        what = "beside" if beside else "a quarter" if moving else "no"
        PANDA_SPREAD[n, what] = (*spread(ours[1:]), ours[0], max(cpu[0][1:]),
                                 *spread(naive), max(cpu[1]))
        rows.append(("panda3d", n, moving, statistics.median(ours), statistics.median(core),
                     statistics.median(naive), statistics.median(frame), math.nan))
    return rows


# --- pygfx ----------------------------------------------------------------------------
def gfx_scene(n: int, seed: int):
    import pygfx as gfx

    rng = np.random.default_rng(seed)
    scene = gfx.Scene()
    ground = gfx.Mesh(gfx.plane_geometry(100, 100), gfx.MeshPhongMaterial())
    ground.local.rotation = (-math.sqrt(0.5), 0, 0, math.sqrt(0.5))
    scene.add(ground)
    mover = gfx.Group()
    scene.add(mover)
    lights = []
    for i in range(n):
        kind = KINDS[i % 3]
        light = {"point": gfx.PointLight, "spot": gfx.SpotLight,
                 "directional": gfx.DirectionalLight}[kind](intensity=float(rng.random() + 0.5))
        light.name = f"{kind}{i}"
        light.local.position = rng.normal(size=3) * 20
        if kind != "point":
            light.target.local.position = rng.normal(size=3) * 20
        (mover if i % 4 == 0 else scene).add(light)
        lights.append((light, kind, light.intensity))
    camera = gfx.PerspectiveCamera(60, 1)
    scene.add(camera)
    return scene, mover, camera, lights


def gfx_naive(lights, camera):
    """The per-light Python task: pygfx's world positions/targets, then ``intensity``."""
    m = camera.world.matrix
    eye = m[:3, 3].tolist()
    g = (-m[:3, 2]).tolist()
    norm = math.sqrt(g[0] ** 2 + g[1] ** 2 + g[2] ** 2)
    gaze = (g[0] / norm, g[1] / norm, g[2] / norm)
    factors = []
    for light, kind, base in lights:
        p = light.world.position.tolist()
        d = None
        if kind != "point":
            q = light.target.world.position.tolist()
            d = [q[0] - p[0], q[1] - p[1], q[2] - p[2]]
            dn = math.sqrt(d[0] ** 2 + d[1] ** 2 + d[2] ** 2)
            d = [c / dn for c in d]
        f = factor_of(kind, p, d, eye, gaze)
        light.intensity = base * f
        factors.append(f)
    return factors


def gfx_draw(canvas, renderer, scene, camera, n: int) -> float | None:
    """One offscreen frame of ``scene``: its wall time (s), or ``None`` (said on stderr)
    when pygfx could not render it (rendercanvas logs a draw's error instead of raising:
    it is caught inside the draw)."""
    errors = []

    def draw():
        try:
            renderer.render(scene, camera)
        except Exception as exc:  # a driver's limits on lights: say so, carry on
            errors.append(exc)

    canvas.request_draw(draw)
    t0 = time.perf_counter()
    canvas.draw()
    took = time.perf_counter() - t0
    if errors:
        lines = [line.strip() for line in str(errors[0]).splitlines() if line.strip()]
        why = lines[-1] if lines else type(errors[0]).__name__     # wgpu's cause comes last
        print(f"pygfx could not render {n} lights: {why}", file=sys.stderr)
        return None
    return took


def bench_pygfx(sizes, frames, moving: bool) -> list[tuple]:
    import pygfx as gfx
    from rendercanvas.offscreen import RenderCanvas

    from lightamp.integrations.pygfx import attach

    canvas = RenderCanvas(size=(64, 64), pixel_ratio=1)
    renderer = gfx.WgpuRenderer(canvas, pixel_scale=1, ppaa="none")
    rows = []
    for n in tqdm(sizes, desc="pygfx", file=sys.stderr):
        scene_a, mover_a, cam_a, _ = gfx_scene(n, 1)
        scene_b, mover_b, cam_b, lights_b = gfx_scene(n, 1)
        amp = attach(scene_a, cam_a, amplifier=Amplifier())
        ours, naive, frame, core, left = [], [], [], [], []
        timed_core(amp, core)
        carried = [light for light in mover_a.children if isinstance(light, gfx.Light)]
        render_ok = True
        for k in range(frames[n]):
            t = k / 60
            # a unit quaternion (pygfx makes a sheared matrix of an unnormalised one)
            qx, qy = 0.1 * math.sin(3 * t), 0.3 * math.sin(t)
            qn = math.sqrt(qx * qx + qy * qy + 1)
            for cam, mover in ((cam_a, mover_a), (cam_b, mover_b)):
                cam.local.rotation = (qx / qn, qy / qn, 0, 1 / qn)
                if moving:
                    mover.local.position = (math.sin(t) * 5, 0, t)
            order = (0, 1) if k % 2 == 0 else (1, 0)
            for which in order:
                t0 = time.perf_counter()
                if which == 0:
                    amp.update(1 / 60)
                else:
                    factors = gfx_naive(lights_b, cam_b)
                (ours if which == 0 else naive).append(time.perf_counter() - t0)
                if which == 0 and moving:
                    # the moved lights' world matrices, which pygfx's renderer makes for
                    # every moved object when it draws (the naive task made its copy's in
                    # its loop; the integration computes positions without them)
                    t0 = time.perf_counter()
                    deque(map(_WORLD_MATRIX, carried), maxlen=0)
                    left.append(time.perf_counter() - t0)
            if render_ok and (k == 0 or k % 4 == 0):     # the first frame compiles shaders
                took = gfx_draw(canvas, renderer, scene_b, cam_b, n)
                render_ok = took is not None
                if render_ok and k > 0:
                    frame.append(took)
        names = amp.lights.names
        by_name = dict(zip((light.name for light, *_ in lights_b), factors, strict=True))
        assert np.allclose(amp.factor, [by_name[m] for m in names], atol=1e-5), "mismatch"
        amp.detach()
        rows.append(("pygfx", n, moving, statistics.median(ours), statistics.median(core),
                     statistics.median(naive), statistics.median(frame) if frame else math.nan,
                     statistics.median(left) if left else math.nan))
    return rows


def numpy_head(position, orientation, gaze=None):
    """The reference: a head's checks and rotation written with numpy array calls."""
    from lightamp.core.checks import finite_vector
    from lightamp.core.transforms import quat_to_matrix
    p = finite_vector(position, 3, "head", "position")
    q = finite_vector(orientation, 4, "head", "orientation")
    q = q / np.linalg.norm(q)
    g = None if gaze is None else finite_vector(gaze, 3, "head", "gaze")
    return p, q, None if g is None else g / np.linalg.norm(g), quat_to_matrix(q)


def head_costs(rounds: int) -> None:
    """Head construction against its numpy reference, interleaved (µs, median of rounds)."""
    from lightamp.core import Head
    p, q, g = np.array([1.0, 1.7, 5.0]), np.array([0.1, 0.2, 0.3, 0.9]), (0.0, 0.0, -1.0)
    cases = {
        "Head(position, orientation)": (lambda: Head(p, q), lambda: numpy_head(p, q)),
        "Head(..., gaze)": (lambda: Head(p, q, g), lambda: numpy_head(p, q, g)),
        "Head.looking(position, forward)": (
            lambda: Head.looking(p, (0.0, -0.1, -1.0)), None),
    }
    print("| head | ours µs | numpy reference µs | ratio |")
    print("| --- | ---: | ---: | ---: |")
    for label, (ours, ref) in cases.items():
        t_ours, t_ref = [], []
        for _ in tqdm(range(rounds), desc=label, leave=False):
            for fn, log in ((ours, t_ours), (ref, t_ref)):
                if fn is not None:
                    t0 = time.perf_counter()
                    for _ in range(20):
                        fn()
                    log.append((time.perf_counter() - t0) / 20)
        a = statistics.median(t_ours) * 1e6
        b = statistics.median(t_ref) * 1e6 if t_ref else math.nan
        rb, ratio = (f"{b:.1f}", f"{b / a:.1f}×") if t_ref else ("—", "—")
        print(f"| {label} | {a:.1f} | {rb} | {ratio} |")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--engine", choices=("panda3d", "pygfx", "both"), default="both")
    ap.add_argument("--quick", action="store_true", help="fewer frames")
    ap.add_argument("--head", action="store_true", help="time building a Head instead")
    args = ap.parse_args(argv)
    if args.head:
        head_costs(100 if args.quick else 500)
        return
    sizes = (8, 64, 1000)
    frames = {8: 300, 64: 300, 1000: 90} if not args.quick else {8: 40, 64: 40, 1000: 8}
    rows = []
    for moving in (False, True):
        if args.engine in ("panda3d", "both"):
            rows += bench_panda(sizes, frames, moving)
        if args.engine in ("pygfx", "both"):
            rows += bench_pygfx(sizes, frames, moving)
    print("| engine | lights | lights move | integration ms | of which amplifier ms "
          "| naive task ms | naive / integration | engine frame ms "
          "| moved lights' matrices left to the renderer ms | naive / (integration + them) |")
    print("| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for engine, n, moving, ours, core, naive, frame, left in sorted(rows, key=lambda r: r[:3]):
        fr = f"{frame * 1e3:.2f}" if math.isfinite(frame) else "—"
        lf, both = ((f"{left * 1e3:.3f}", f"{naive / (ours + left):.1f}×")
                    if math.isfinite(left) else ("—", "—"))
        print(f"| {engine} | {n:,} | {'a quarter' if moving else 'no'} | {ours * 1e3:.3f} "
              f"| {core * 1e3:.3f} | {naive * 1e3:.3f} | {naive / ours:.1f}× | {fr} "
              f"| {lf} | {both} |")
    if args.engine in ("panda3d", "both"):
        bench_panda(sizes, frames, True, beside=True)
        panda_spread_table()


def panda_spread_table() -> None:
    """Panda3D's frames beyond the median (the rescan walk, a refresh, noise: what a user
    feels as a hitch), and the second layout: the moving quarter beside the others."""
    print("\nPanda3D frames: median, 99th percentile and worst after the first frame, the "
          "first, and the worst in thread time (other processes' time left out) (ms); "
          "*beside*: the moving quarter on a parent beside the others'")
    print("| lights | lights move | integration p50 | p99 | worst | first frame "
          "| worst, thread time | naive p50 | p99 | worst | worst, thread time "
          "| naive / integration (p50) |")
    print("| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    order = {"no": 0, "a quarter": 1, "beside": 2}
    for (n, what), (a, a99, amax, first, acpu, b, b99, bmax, bcpu) in sorted(
            PANDA_SPREAD.items(), key=lambda item: (item[0][0], order[item[0][1]])):
        ms = [f"{v * 1e3:.3f}" for v in (a, a99, amax, first, acpu, b, b99, bmax, bcpu)]
        print(f"| {n:,} | {what} | {' | '.join(ms)} | {b / a:.1f}× |")

if __name__ == "__main__":
    main()
