"""Benchmark: the flash analyser's speed and the flash governor's cost per frame.

Run: ``make bench-flashes`` (or ``python benchmarks/bench_flashes.py [--quick]``).

- *analysis*: :class:`lightamp.safety.FlashAnalyser` on frames in memory (a noisy scene
  with a flashing patch), flat and HMD conventions, 640×480 and 1920×1080;
- *from file*: ``analyse_video`` on an H.264 file (decoding included), and decoding
  alone, at the same sizes; "× real time" is frames per second over the video's 30 fps;
- *governor*: per frame at 64 lights, ``GovernedAmplifier.update`` minus
  ``Amplifier.update`` (the rate limit), timed interleaved, plus
  ``GovernedAmplifier.observe`` of a displayed frame (the low-resolution analysis), for a
  V8 eye (640×480) and a Quest 3 eye (2064×2208).

Each figure is the best of several runs (the least disturbed by other jobs).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import lightamp as la
from lightamp.core.hmd import get_profile
from lightamp.safety import FlashAnalyser, flat_fields, hmd_fields, tan_extents_from_fov
from lightamp.safety.governor import governed
from lightamp.safety.video import analyse_video, open_frames

FPS = 30


def scene_frames(width: int, height: int, n: int = 8, seed: int = 0) -> list[np.ndarray]:
    """A noisy still scene with a patch flashing every other frame."""
    rng = np.random.default_rng(seed)
    base = rng.integers(0, 200, (height, width, 3), dtype=np.uint8)
    out = []
    for k in range(n):
        f = np.clip(base.astype(np.int16) + rng.integers(-3, 4, base.shape), 0, 255)
        f = f.astype(np.uint8)
        if k % 2:
            f[height // 3:height // 2, width // 3:width // 2] = 255
        out.append(f)
    return out


def best_rate(fn, frames: int, repeats: int) -> float:
    """Frames per second of ``fn()`` (which processes ``frames`` frames), best of runs."""
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return frames / best


def analysis(sizes, repeats: int, count: int) -> None:
    print("analysis, frames in memory (frames per second; × real time at 30 fps)")
    print(f"{'size':>11} {'convention':>10} {'grid':>9} {'fps':>7} {'× real time':>11}")
    v8 = get_profile("v8")
    for w, h in sizes:
        frames = scene_frames(w, h)
        for name, geometry in (("flat", flat_fields(w, h)),
                               ("hmd v8", hmd_fields(w, h, tan_extents_from_fov(
                                   v8.h_fov_deg, v8.v_fov_deg)))):
            def run(geometry=geometry, frames=frames) -> None:
                a = FlashAnalyser(geometry)
                for k in range(count):
                    a.push(frames[k % len(frames)], k / FPS)

            fps = best_rate(run, count, repeats)
            gh, gw = geometry.grid_shape
            print(f"{w:>5}×{h:<5} {name:>10} {gw:>4}×{gh:<4} {fps:>7.0f} {fps / FPS:>10.1f}×")


def from_file(sizes, repeats: int, count: int) -> None:
    import imageio.v2 as imageio

    print("\nfrom an H.264 file: decoding + analysis, and decoding alone (frames per second)")
    print(f"{'size':>11} {'analyse_video':>14} {'× real time':>11} {'decode only':>12}")
    with tempfile.TemporaryDirectory() as tmp:
        for w, h in sizes:
            path = Path(tmp) / f"clip{w}.mp4"
            frames = scene_frames(w, h)
            writer = imageio.get_writer(path, fps=FPS, codec="libx264", quality=8,
                                        pixelformat="yuv420p", macro_block_size=1,
                                        ffmpeg_log_level="error")
            for k in range(count):
                writer.append_data(frames[k % len(frames)])
            writer.close()

            def decode(path=path) -> None:
                for _ in open_frames(path).frames:
                    pass

            full = best_rate(lambda path=path: analyse_video(path), count, repeats)
            dec = best_rate(decode, count, repeats)
            print(f"{w:>5}×{h:<5} {full:>14.0f} {full / FPS:>10.1f}× {dec:>12.0f}")


def governor_cost(repeats: int, reps: int) -> None:
    from bench_amplifier import make_lights

    print("\ngovernor per frame at 64 lights (ms): the rate limit (governed update minus "
          "update), observing one eye's frame, total")
    lights = make_lights(64)
    viewer = la.Head.looking((0, 1.7, 0), (0, 0, -1))
    for hmd in ("v8", "quest3"):
        p = get_profile(hmd)
        plain = la.presets.helicopter()
        gov = governed(la.presets.helicopter(), 3, view=p)
        frame = scene_frames(p.width, p.height, n=2)
        limit = look = base = np.inf
        for _ in range(repeats):
            t0 = time.perf_counter()
            for _ in range(reps):
                plain.update(lights, viewer, 1 / 90)
            t1 = time.perf_counter()
            for _ in range(reps):
                gov.update(lights, viewer, 1 / 90)
            t2 = time.perf_counter()
            for k in range(reps):
                gov.observe(frame[k % 2])
                gov.governor._clock += 1 / 90     # a new frame each time
            t3 = time.perf_counter()
            base = min(base, (t1 - t0) / reps)
            limit = min(limit, ((t2 - t1) - (t1 - t0)) / reps)
            look = min(look, (t3 - t2) / reps)
        limit = max(limit, 0.0)
        g = gov.governor._analyser.geometry
        print(f"  {hmd:>6} {p.width}×{p.height}: rate limit {1e3 * limit:.3f}, observe "
              f"{1e3 * look:.3f} (grid {g.grid_shape[1]}×{g.grid_shape[0]}, "
              f"{g.n_fields} fields), total {1e3 * (limit + look):.3f}; the amplifier "
              f"itself {1e3 * base:.3f} (total / amplifier {(limit + look) / base:.1f}×)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer frames and runs")
    args = parser.parse_args()
    sys.path.insert(0, str(Path(__file__).parent))
    repeats = 2 if args.quick else 3
    sizes = [(640, 480), (1920, 1080)]
    analysis(sizes, repeats, 30 if args.quick else 90)
    from_file(sizes, repeats, 30 if args.quick else 90)
    governor_cost(repeats + 2, 100 if args.quick else 300)


if __name__ == "__main__":
    main()
