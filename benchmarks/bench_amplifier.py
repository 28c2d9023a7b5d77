"""Benchmark: Amplifier.update against the paper's per-light loop and a one-pass floor.

Run: ``make bench`` (or ``python benchmarks/bench_amplifier.py [--quick]``).

- *naive*: the paper's pseudocode as a Python loop over light objects, one light at a time;
- *amplifier*: ``Amplifier.update`` on a struct-of-arrays :class:`lightamp.AmplifierLights`;
- *floor*: one numpy pass that reads every input array once and writes one output
  (``base · (1 + p·g + d·g)``, into preallocated arrays), i.e. the memory traffic any
  vectorised version must pay.

All three run in the same process, side by side; the table gives medians and ratios. The
amplifier and the floor are timed interleaved, so both see the same machine noise.

``--cold`` (also part of the default run) times ``Amplifier.update`` as a frame sees it, at
8, 64 and 1,000 lights: before every call 32 MiB are streamed through the caches and some
unrelated Python runs (what a frame's drawing does between two amplifier calls), and every
call gets a new head pose. Beside the amplifier (its compiled kernel) it times, interleaved,
the same frame written with the documented numpy reference functions of
:mod:`lightamp.core.terms` (``orientation_term``, ``screen_center_term``,
``beam_line_term``), and the amplifier with adaptation on (``rise_s``/``fall_s``). Warm: the
same call repeated back to back. (The numpy block loop the kernel replaced was measured
beside it in the same way; docs/benchmarks.md has the figures.)

``--frame`` times instead what a frame loop pays per frame around the amplifier, in the
renderer benchmark's night park (``bench_render.build_scene``) at 64 and 1,000 lights, the
way it was (*objects*: each light node written into its light, the lights packed into
AmplifierLights and validated, ``effective`` set node by node, the GPU pack read light by
light, each eye's block written member by member into a hand-laid 5 × vec4 record) against
the scene's light table (*table*: world geometry placed in one vectorised step, the
amplifier on the kept AmplifierLights, its output array written into the table in one
step, the GPU pack gathered from the table's arrays, the generated record's
view-independent members packed once per frame and only the geometry per eye). Both are
timed interleaved on two copies of the same scene; *eyes* is a stereo frame's two blocks.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from pathlib import Path

import numpy as np

import lightamp as la
from lightamp.core.terms import fovea_radius


def make_lights(n: int, seed: int = 0) -> la.AmplifierLights:
    rng = np.random.default_rng(seed)
    kind = rng.integers(0, 3, n).astype(np.int8)
    position = rng.normal(size=(n, 3)) * 20
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    beam = (kind == la.core.SPOT) & (rng.random(n) < 0.25)
    return la.AmplifierLights(kind, position, direction, rng.random(n) * 5, beam=beam,
                       d_min=1.0, d_max=10.0)


def naive(ls: la.AmplifierLights, eye, gaze, gain_d=1.0, gain_a=1.0) -> list[float]:
    """The paper's loop: for every light, its factor from the camera, one at a time."""
    s_f = fovea_radius()
    ex, ey, ez = eye
    gx, gy, gz = gaze
    out = []
    for k, (px, py, pz), (dx, dy, dz), base, beam in zip(
        ls.kind.tolist(), ls.position.tolist(), ls.direction.tolist(),
        ls.intensity.tolist(), ls.beam.tolist(), strict=True,
    ):
        a = 0.0 if k == 1 else min(max(-(dx * gx + dy * gy + dz * gz), 0.0), 1.0)
        d = 0.0
        if k != 0:
            vx, vy, vz = px - ex, py - ey, pz - ez
            if beam:
                t = max(-(vx * dx + vy * dy + vz * dz), 0.0)
                dist = math.dist((ex, ey, ez), (px + t * dx, py + t * dy, pz + t * dz))
                d = min(max((10.0 - dist) / 9.0, 0.0), 1.0)
            else:
                c = vx * gx + vy * gy + vz * gz
                if c > 0:
                    r = math.sqrt(max(vx * vx + vy * vy + vz * vz - c * c, 0.0))
                    d = 1.0 if r <= s_f * c else s_f * c / r
        out.append(base * (1.0 + gain_d * d + gain_a * a))
    return out


class Floor:
    """One pass that reads every input once and writes one output: ``base·(1 + p·g + d·g)``.

    Its two scratch arrays are allocated once, so it times arithmetic and memory traffic,
    not the allocator (whose page faults would otherwise make it bimodal).
    """

    def __init__(self, n: int) -> None:
        self.a, self.b = np.empty(n), np.empty(n)

    def __call__(self, ls: la.AmplifierLights, eye, gaze) -> np.ndarray:
        np.matmul(ls.position, gaze, out=self.a)
        np.matmul(ls.direction, gaze, out=self.b)
        self.a += self.b
        self.a += 1.0
        return np.multiply(self.a, ls.intensity, out=self.b)


def timed(fns: dict, *, min_time: float, max_reps: int = 2000) -> dict[str, float]:
    """Median seconds per call of each function, timed interleaved (round-robin).

    Interleaving gives every contender the same share of the machine's noise, so the
    ratios stay meaningful on a shared, busy machine.
    """
    for fn in fns.values():
        fn()  # warm up
    times: dict[str, list[float]] = {k: [] for k in fns}
    start = time.perf_counter()
    reps = 0
    while reps < max_reps and (time.perf_counter() - start < min_time or reps < 3):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - t0)
        reps += 1
    return {k: float(np.min(v)) for k, v in times.items()}


# --- cold, as a frame sees it ---------------------------------------------------------------
def reference_update(amp: la.Amplifier, ls: la.AmplifierLights, head: la.Head) -> np.ndarray:
    """The gain rule from :mod:`lightamp.core.terms`' vectorised functions (the documented
    reference), with the amplifier's gains: ``base · (1 + gd·D + ga·A)``."""
    from lightamp.core import terms

    eye, gaze = head.position, head.gaze_direction
    d = terms.screen_center_term(ls.position, eye, gaze, amp.fovea_deg)
    d[ls.kind == la.core.DIRECTIONAL] = 0.0
    at = ls.beam_indices
    if at.size:
        d[at] = terms.beam_line_term(ls.position[at], ls.direction[at], eye, ls.d_min[at],
                                     ls.d_max[at])
    a = terms.orientation_term(ls.direction, gaze)
    return ls.intensity * (1.0 + amp.gain_d * d + amp.gain_a * a)


_FLUSH = np.ones(4 << 20)             # 32 MiB: more than the last-level cache


def _between_frames() -> None:
    """What a frame does between two amplifier calls, roughly: stream memory, run Python."""
    _FLUSH.sum()
    sorted(str(i * 7919 % 1000) for i in range(1500))


def cold_costs(sizes: list[int], frames: int) -> None:
    """Cold and warm µs per ``Amplifier.update`` (kernel), beside the numpy reference and
    with adaptation; cold interleaved, medians; warm: each alone, best of 200."""
    rng = np.random.default_rng(5)
    heads = [la.Head.looking((rng.normal(), 1.7, 5 + rng.normal()),
                             (rng.normal() * 0.3, -0.1, -1)) for _ in range(frames + 1)]
    amp = la.Amplifier(gain_d=1.0, gain_a=1.2)
    contenders: dict[str, object] = {
        "kernel": amp.update,
        "numpy reference": lambda ls, head: reference_update(amp, ls, head),
    }
    adapting = la.Amplifier(gain_d=1.0, gain_a=1.2, rise_s=0.1, fall_s=0.3)
    contenders["kernel adapting"] = lambda ls, head: adapting.update(ls, head, 1 / 60)
    names = list(contenders)
    print(f"Amplifier.update cold (as a frame sees it; {frames} frames, medians) and warm "
          f"(best of 200), µs")
    print(f"{'lights':>7} " + " ".join(f"{n + ' cold':>22} {'warm':>6}" for n in names)
          + "   " + "  ".join(f"{n} / kernel" for n in names[1:]))
    for n in sizes:
        ls = make_lights(n, seed=n)
        for fn in contenders.values():          # each checked against the kernel
            np.testing.assert_allclose(fn(ls, heads[0]), amp.update(ls, heads[0]),
                                       rtol=1e-12, atol=1e-12)
        cold: dict[str, list[float]] = {k: [] for k in names}
        for k in range(frames):
            for name in names[k % len(names):] + names[:k % len(names)]:
                _between_frames()
                t0 = time.perf_counter()
                contenders[name](ls, heads[k + 1])
                cold[name].append(time.perf_counter() - t0)
        warm = {k: timed({k: lambda fn=fn, ls=ls: fn(ls, heads[0])}, min_time=0.0,
                         max_reps=200)[k]
                for k, fn in contenders.items()}     # each alone: its own state stays warm
        med = {k: float(np.median(v)) for k, v in cold.items()}
        print(f"{n:>7,} " + " ".join(f"{med[k] * 1e6:22.1f} {warm[k] * 1e6:6.1f}" for k in names)
              + "   " + "  ".join(f"{med[k] / med['kernel']:{len(k) + 9}.1f}×"
                                  for k in names[1:]))


# --- per frame, in a scene ------------------------------------------------------------------
def _sync_objects(nodes) -> None:
    """The per-node light sync as it was (world origin and −Z into each light object),
    with plain attribute writes as before lights recorded assignments."""
    for node in nodes:
        m, light = node.world_matrix, node.light
        if isinstance(light, la.PointLight):
            x, y, z = m[:3, 3].tolist()
            light.__dict__["position"] = (x, y, z)
        if isinstance(light, (la.SpotLight, la.DirectionalLight)):
            x, y, z = m[:3, 2].tolist()
            n = math.sqrt(x * x + y * y + z * z)
            light.__dict__["direction"] = (-x / n, -y / n, -z / n)


def _amplify_objects(amp, nodes, head) -> None:
    """FrameLoop's step 3 as it was: light objects in, effective set node by node."""
    eff = np.asarray(amp.update([n.light for n in nodes], head, 1 / 60), np.float64)
    for node, value in zip(nodes, eff, strict=True):
        node.set_effective(value)


def _pack_objects(scene):
    """``pack_lights`` as it was: light by light, from the objects."""
    nodes = [n for n in scene.light_nodes() if n.light.enabled and n.world_visible]
    k = len(nodes)
    positional, position, direction = np.zeros(k, bool), np.zeros((k, 3)), np.zeros((k, 3))
    diffuse, ambient, cos_cutoff = np.zeros((k, 3)), np.zeros((k, 3)), np.full(k, -2.0)
    attenuation, exponent, beams = np.tile([1.0, 0.0, 0.0], (k, 1)), np.zeros(k), []
    for i, node in enumerate(nodes):
        light = node.light
        eff = float(node.effective)
        if not (np.isfinite(eff) and eff >= 0):
            raise ValueError("effective")
        diffuse[i] = np.asarray(light.color) * eff
        ambient[i] = light.ambient
        if isinstance(light, la.PointLight):
            positional[i] = True
            position[i] = light.position
            attenuation[i] = light.attenuation
        if isinstance(light, (la.SpotLight, la.DirectionalLight)):
            direction[i] = light.direction
        if isinstance(light, la.SpotLight):
            cos_cutoff[i] = np.cos(np.radians(light.cutoff))
            exponent[i] = light.exponent
            if light.beam is not None:
                beams.append((node, node.ratio))
    return (positional, position, direction, diffuse, ambient, cos_cutoff, attenuation, exponent,
            beams)


def _blocks_by_hand(pack, views, capacity: int) -> list[bytes]:
    """Each eye's block as it was written before the record was generated: 5 vec4 per
    light laid out by hand, every member moved and written per eye."""
    positional, position, direction, diffuse, ambient, cos_cutoff, attenuation, exponent, _ = pack
    out = []
    for view in views:
        n = len(positional)
        rot, trans = view[:3, :3], view[:3, 3]
        block = np.zeros((capacity, 5, 4), np.float32)
        o = np.concatenate([np.flatnonzero(~positional), np.flatnonzero(positional)])
        pos = position[o] @ rot.T + trans
        axis = direction[o] @ rot.T
        block[:n, 0, :3] = np.where(positional[o, None], pos, -axis)
        block[:n, 1, :3] = diffuse[o]
        block[:n, 2, :3] = ambient[o]
        block[:n, 3, :3] = axis
        block[:n, 3, 3] = cos_cutoff[o]
        block[:n, 4, :3] = attenuation[o]
        block[:n, 4, 3] = exponent[o]
        out.append(block.tobytes())
    return out


def _frame_contenders(n: int) -> tuple[dict, list, list]:
    """The per-frame stages, objects vs table, on two copies of the park with ``n`` lights."""
    from bench_render import build_scene

    from lightamp.render.lightpack import FrameLights, eye_space_block, pack_lights
    from lightamp.scene import FrameLoop

    head = la.Head.looking((0, 1.7, 5), (0, -0.1, -1))
    old, new = build_scene(n), build_scene(n)
    amp_old = la.presets.helicopter()
    loop = FrameLoop(new, head, la.presets.helicopter())
    for scene in (old, new):
        scene.update(0.0, 1 / 60)
    old_nodes = old.light_nodes()
    views = [v.view_matrix() for v in la.PROFILES["v8"].views(head)]
    old_pack, new_pack = _pack_objects(old), pack_lights(new)
    capacity = max(8, 1 << max(0, n - 1).bit_length())

    def eyes_new() -> list[bytes]:
        lights = FrameLights(new_pack.arrays, new_pack.beams)  # a frame's: nothing cached
        return [eye_space_block(lights, view, capacity) for view in views]

    fns = {
        "sync old": lambda: _sync_objects(old_nodes),
        "sync new": new._place_lights,
        "amplifier old": lambda: _amplify_objects(amp_old, old_nodes, head),
        "amplifier new": lambda: loop.update_lights(1 / 60),
        "pack old": lambda: _pack_objects(old),
        "pack new": lambda: pack_lights(new),
        "eyes old": lambda: _blocks_by_hand(old_pack, views, capacity),
        "eyes new": eyes_new,
    }
    return fns, old_nodes, new.light_nodes()


def frame_costs(sizes: list[int], min_time: float) -> None:
    """Per-frame costs around the amplifier, objects vs table, interleaved (µs, best run)."""
    sys.path.insert(0, str(Path(__file__).parent))
    print(f"{'lights':>7} {'stage':>10} {'objects µs':>11} {'table µs':>9} {'ratio':>7}")
    for n in sizes:
        fns, old_nodes, new_nodes = _frame_contenders(n)
        t = timed(fns, min_time=min_time)
        np.testing.assert_allclose([x.effective for x in new_nodes],
                                   [x.effective for x in old_nodes], rtol=1e-12)
        from lightamp.render.lightpack import LIGHT_DTYPE
        by_hand = np.frombuffer(fns["eyes old"]()[0], np.float32).reshape(-1, 5, 4)
        generated = np.frombuffer(fns["eyes new"]()[0], LIGHT_DTYPE)
        np.testing.assert_array_equal(generated["diffuse"], by_hand[:, 1, :3])  # same lights
        np.testing.assert_array_equal(generated["position"][generated["positional"] == 1],
                                      by_hand[:, 0, :3][generated["positional"] == 1])
        for stage in ("sync", "amplifier", "pack", "eyes"):
            a, b = t[f"{stage} old"], t[f"{stage} new"]
            print(f"{n:>7,} {stage:>10} {a * 1e6:11.1f} {b * 1e6:9.1f} {a / b:6.1f}×")
        a = sum(v for k, v in t.items() if k.endswith("old"))
        b = sum(v for k, v in t.items() if k.endswith("new"))
        print(f"{n:>7,} {'all four':>10} {a * 1e6:11.1f} {b * 1e6:9.1f} {a / b:6.1f}×")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer sizes, shorter timing")
    ap.add_argument("--naive-max", type=int, default=100_000,
                    help="largest size for the (slow) naive loop")
    ap.add_argument("--sizes", type=int, nargs="+", help="light counts to time")
    ap.add_argument("--cold", action="store_true",
                    help="only the cold per-frame cost at 8, 64 and 1,000 lights")
    ap.add_argument("--frame", action="store_true",
                    help="per-frame costs around the amplifier in a scene (64, 1000 lights)")
    args = ap.parse_args()
    if args.frame:
        frame_costs(args.sizes or [64, 1000], 0.2 if args.quick else 1.0)
        return
    if args.cold:
        cold_costs(args.sizes or [8, 64, 1000], 100 if args.quick else 400)
        return
    sizes = args.sizes or ([10, 1_000, 10_000] if args.quick
                           else [10, 1_000, 10_000, 100_000, 1_000_000])
    min_time = 0.2 if args.quick else 1.0
    head = la.Head.looking((0, 1.7, 0), (0.3, -0.1, -1))
    eye, gaze = head.position, head.gaze_direction
    amp = la.Amplifier(gain_d=1.0, gain_a=1.0)

    print(f"{'lights':>10} {'naive ms':>10} {'amplifier ms':>13} {'floor ms':>9} "
          f"{'naive/amp':>10} {'amp/floor':>10}")
    for n in sizes:
        ls = make_lights(n)
        floor = Floor(n)
        t = timed({"amp": lambda ls=ls: amp.update(ls, head),
                   "floor": lambda ls=ls, f=floor: f(ls, eye, gaze)}, min_time=min_time)
        t_amp, t_floor = t["amp"], t["floor"]
        if n <= args.naive_max:
            np.testing.assert_allclose(amp.update(ls, head), naive(ls, eye, gaze),
                                       rtol=1e-9, atol=1e-12)
            # Alone: its allocations would evict the others' working set if interleaved.
            t_naive = timed({"naive": lambda ls=ls: naive(ls, eye, gaze)},
                            min_time=min_time, max_reps=20)["naive"]
            speedup = t_naive / t_amp
            naive_ms, ratio = f"{t_naive * 1e3:10.3f}", f"{speedup:9.{0 if speedup >= 10 else 1}f}×"
        else:
            naive_ms, ratio = f"{'—':>10}", f"{'—':>10}"
        print(f"{n:>10,} {naive_ms} {t_amp * 1e3:13.3f} {t_floor * 1e3:9.3f} "
              f"{ratio} {t_amp / t_floor:9.2f}×")
    print()
    cold_costs([8, 64, 1000], 100 if args.quick else 400)


if __name__ == "__main__":
    main()
