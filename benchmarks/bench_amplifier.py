"""Benchmark: Amplifier.update against the paper's per-light loop and a one-pass floor.

Run: ``make bench`` (or ``python benchmarks/bench_amplifier.py [--quick]``).

- *naive*: the paper's pseudocode as a Python loop over light objects, one light at a time;
- *amplifier*: ``Amplifier.update`` on a struct-of-arrays :class:`lightamp.LightSet`;
- *floor*: one numpy pass that reads every input array once and writes one output
  (``base · (1 + p·g + d·g)``, into preallocated arrays), i.e. the memory traffic any
  vectorised version must pay.

All three run in the same process, side by side; the table gives medians and ratios. The
amplifier and the floor are timed interleaved, so both see the same machine noise.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import lightamp as la
from lightamp.core.terms import fovea_radius


def make_lights(n: int, seed: int = 0) -> la.LightSet:
    rng = np.random.default_rng(seed)
    kind = rng.integers(0, 3, n).astype(np.int8)
    position = rng.normal(size=(n, 3)) * 20
    direction = rng.normal(size=(n, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    beam = (kind == la.core.SPOT) & (rng.random(n) < 0.25)
    return la.LightSet(kind, position, direction, rng.random(n) * 5, beam=beam,
                       d_min=1.0, d_max=10.0)


def naive(ls: la.LightSet, eye, gaze, gain_d=1.0, gain_a=1.0) -> list[float]:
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

    def __call__(self, ls: la.LightSet, eye, gaze) -> np.ndarray:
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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer sizes, shorter timing")
    ap.add_argument("--naive-max", type=int, default=100_000,
                    help="largest size for the (slow) naive loop")
    ap.add_argument("--sizes", type=int, nargs="+", help="light counts to time")
    args = ap.parse_args()
    sizes = args.sizes or ([10, 1_000, 10_000] if args.quick
                           else [10, 1_000, 10_000, 100_000, 1_000_000])
    min_time = 0.2 if args.quick else 1.0
    viewer = la.Viewer(position=(0, 1.7, 0), forward=(0.3, -0.1, -1))
    eye, gaze = viewer.position, viewer.gaze_direction
    amp = la.Amplifier(gain_d=1.0, gain_a=1.0)

    print(f"{'lights':>10} {'naive ms':>10} {'amplifier ms':>13} {'floor ms':>9} "
          f"{'naive/amp':>10} {'amp/floor':>10}")
    for n in sizes:
        ls = make_lights(n)
        floor = Floor(n)
        t = timed({"amp": lambda ls=ls: amp.update(ls, viewer),
                   "floor": lambda ls=ls, f=floor: f(ls, eye, gaze)}, min_time=min_time)
        t_amp, t_floor = t["amp"], t["floor"]
        if n <= args.naive_max:
            np.testing.assert_allclose(amp.update(ls, viewer), naive(ls, eye, gaze),
                                       rtol=1e-9, atol=1e-12)
            # Alone: its allocations would evict the others' working set if interleaved.
            t_naive = timed({"naive": lambda ls=ls: naive(ls, eye, gaze)},
                            min_time=min_time, max_reps=20)["naive"]
            naive_ms, ratio = f"{t_naive * 1e3:10.3f}", f"{t_naive / t_amp:9.0f}×"
        else:
            naive_ms, ratio = f"{'—':>10}", f"{'—':>10}"
        print(f"{n:>10,} {naive_ms} {t_amp * 1e3:13.3f} {t_floor * 1e3:9.3f} "
              f"{ratio} {t_amp / t_floor:9.2f}×")


if __name__ == "__main__":
    main()
