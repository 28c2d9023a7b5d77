"""Benchmark: the flash analyser's speed and the flash governor's cost per frame.

Run: ``make bench-flashes`` (or ``python benchmarks/bench_flashes.py [--quick]``).

- *analysis*: :class:`lightamp.safety.FlashAnalyser` on frames in memory (a noisy scene
  with a flashing patch), flat and HMD conventions, 640×480 and 1920×1080;
- *from files*: ``analyse_video`` on an H.264 file and on a folder of PNG frames of
  moving content (:data:`CONTENTS`; reading included), and reading alone, at the same
  sizes, with the former reader (imageio's ``get_reader``) side by side; "× real time" is
  frames per second over the video's 30 fps; and the CPU time per frame (Python and
  ffmpeg), which says what the 2 cores allow when other jobs take part of them;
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


#: Moving content for the file benchmarks, made by ffmpeg itself: its ``testsrc2`` pattern
#: (moving colour bars, a moving box, gradients, a running clock) with temporal grain of
#: strength ``grain``: light grain is camera-like footage at a common bitrate; heavy grain
#: is close to a decoder's worst case (every pixel changes every frame).
CONTENTS = {"moving, light grain": 6, "moving, heavy grain": 40}


def write_clip(folder: Path, w: int, h: int, frames: int, grain: int) -> tuple[Path, Path]:
    """An H.264 file (yuv420p, x264's default quality) and a folder of the same frames as
    PNG, both of ``frames`` frames of ``testsrc2`` with grain at 30 fps."""
    import subprocess

    import imageio_ffmpeg

    src = f"testsrc2=size={w}x{h}:rate={FPS},noise=alls={grain}:allf=t+u,format=yuv420p"
    mp4, pngs = folder / f"clip{w}-{grain}.mp4", folder / f"png{w}-{grain}"
    pngs.mkdir()
    ffmpeg = [imageio_ffmpeg.get_ffmpeg_exe(), "-v", "error", "-f", "lavfi", "-i", src,
              "-frames:v", str(frames)]
    subprocess.run([*ffmpeg, "-c:v", "libx264", str(mp4)], check=True)
    subprocess.run([*ffmpeg, "-pix_fmt", "rgb24", str(pngs / "f%d.png")], check=True)
    return mp4, pngs


def cpu_per_frame(fn, frames: int, repeats: int) -> tuple[float, float]:
    """CPU seconds per frame of ``fn()``: this process (all threads) and its finished child
    processes (ffmpeg), best of runs. On a loaded machine the wall time says how much of
    the cores this job got; the CPU time says what the work costs."""
    import resource

    best = (np.inf, np.inf)
    for _ in range(repeats):
        s0 = resource.getrusage(resource.RUSAGE_SELF)
        c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        fn()
        s1 = resource.getrusage(resource.RUSAGE_SELF)
        c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        own = (s1.ru_utime + s1.ru_stime - s0.ru_utime - s0.ru_stime) / frames
        child = (c1.ru_utime + c1.ru_stime - c0.ru_utime - c0.ru_stime) / frames
        if own + child < sum(best):
            best = (own, child)
    return best


def from_file(sizes, repeats: int, count: int, contents: dict[str, int]) -> None:
    import imageio.v2 as imageio

    def imageio_decode(path: Path) -> None:
        """The reader before imageio-ffmpeg's read_frames: imageio's ffmpeg plugin."""
        reader = imageio.get_reader(path)
        for _ in reader:
            pass
        reader.close()

    def decode(path: Path) -> None:
        for _ in open_frames(path, FPS).frames:
            pass

    print("\nfrom files: analyse_video (reading + analysis, flat convention) and reading "
          "alone, frames per second of wall time; for H.264 also the reader before "
          "(imageio's get_reader), side by side; and analyse_video's CPU ms per frame "
          "(Python, ffmpeg), with the frame rate that CPU time allows on 2 free cores")
    print(f"{'size':>11} {'content':>20} {'input':>10} {'Mbit/s':>6} {'analyse':>7} "
          f"{'×30fps':>6} {'read':>5} {'before':>6} {'now/bef':>7} {'CPU ms py+ff':>13} "
          f"{'2-core fps':>10}")
    with tempfile.TemporaryDirectory() as tmp:
        for w, h in sizes:
            for content, grain in contents.items():
                mp4, pngs = write_clip(Path(tmp), w, h, count, grain)
                mbit = mp4.stat().st_size * 8 / 1e6 / (count / FPS)
                for kind, path in (("H.264", mp4), ("PNG folder", pngs)):
                    def run(path=path) -> None:
                        analyse_video(path, fps=FPS)

                    full = best_rate(run, count, repeats)
                    read = best_rate(lambda path=path: decode(path), count, repeats)
                    own, child = cpu_per_frame(run, count, repeats)
                    # Python and ffmpeg run side by side; each may use one core at most
                    # (ffmpeg more with threads, so this is the lower estimate).
                    two_core = 1 / max(own, child, (own + child) / 2)
                    before = ratio = ""
                    if kind == "H.264":
                        b = best_rate(lambda path=path: imageio_decode(path), count, repeats)
                        before, ratio = f"{b:.0f}", f"{read / b:.2f}×"
                    print(f"{w:>5}×{h:<5} {content:>20} {kind:>10} "
                          f"{mbit if kind == 'H.264' else 0:>6.1f} {full:>7.0f} "
                          f"{full / FPS:>5.1f}× {read:>5.0f} {before:>6} {ratio:>7} "
                          f"{1e3 * own:>6.1f}+{1e3 * max(child, 0.0):<6.1f} {two_core:>10.0f}",
                          flush=True)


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
    contents = dict(list(CONTENTS.items())[:1]) if args.quick else CONTENTS
    from_file(sizes, repeats, 30 if args.quick else 90, contents)
    governor_cost(repeats + 2, 100 if args.quick else 300)


if __name__ == "__main__":
    main()
