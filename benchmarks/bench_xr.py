"""OpenXR frame benchmark: where one headset frame's CPU time goes, against a real runtime.

Needs an OpenXR runtime (``XR_RUNTIME_JSON``; here Monado's null compositor with its
simulated HMD, 320×240 per eye). For each frame of one session it times, side by side:

- ``runtime``: between two frame bodies: ``xrEndFrame``, ``xrWaitFrame`` (the runtime's
  pacing: it sleeps to the next display slot), ``xrBeginFrame``;
- ``locate``:  the head (``VIEW`` space) and both eyes located, eye gaze, the views made;
- ``step``:    the frame loop step (pose → scene transforms → amplifier);
- ``xr eyes``: both eyes rendered and presented into the swapchain images (colour and
  depth), images acquired and waited for;
- ``own eyes``: the same two eyes rendered into offscreen images of our own only
  (what ``lightamp view`` would draw): ``xr eyes / own eyes`` is the cost of handing
  frames to the runtime.

    XR_RUNTIME_JSON=... .venv/bin/python benchmarks/bench_xr.py [--frames 60]
"""

from __future__ import annotations

import argparse
import statistics
import time

from lightamp.outputs import OffscreenTarget
from lightamp.outputs.openxr.source import XrHeadSource
from lightamp.scenarios import load_config
from lightamp.scenarios.scenario import build_scenario
from lightamp.scenarios.xr_app import _draw_eyes, _session


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--frames", type=int, default=60)
    args = ap.parse_args()
    config = load_config(None, {})
    sc = build_scenario(config)
    head = XrHeadSource()
    loop = sc.frame_loop(amplified=True, pose_source=head)
    times: dict[str, list[float]] = {k: [] for k in
                                     ("runtime", "locate", "step", "xr eyes", "own eyes")}
    renderers: dict = {}
    with _session(sc, render=True, graphics="auto") as xrs:
        locate = xrs._locate

        def timed_locate(*a, **k):  # noqa: ANN002, ANN003, ANN202
            t0 = time.perf_counter()
            out = locate(*a, **k)
            times["locate"].append(time.perf_counter() - t0)
            return out

        xrs._locate = timed_locate  # type: ignore[method-assign]
        last = own = None
        for frame in xrs.frames(args.frames):
            now = time.perf_counter()
            if last is not None:
                times["runtime"].append(now - last - times["locate"][-1])
            head.push(frame.head)
            t0 = time.perf_counter()
            loop.step(frame.t, frame.dt)
            t1 = time.perf_counter()
            times["step"].append(t1 - t0)
            if frame.should_render:
                _draw_eyes(xrs, frame, sc.scene, config, renderers)
                xrs.ctx.finish()
                t2 = time.perf_counter()
                r = next(iter(renderers.values()))
                if own is None:
                    own = [OffscreenTarget.for_renderer(r) for _ in frame.views]
                r.render(sc.scene, [v.with_viewport(None) for v in frame.views], own)
                xrs.ctx.finish()
                t3 = time.perf_counter()
                times["xr eyes"].append(t2 - t1)
                times["own eyes"].append(t3 - t2)
            last = time.perf_counter()
        info = (xrs.system_name, xrs.eye_sizes)
        for r in renderers.values():
            r.close()
    print(f"OpenXR frame, {info[0]}, eyes {info[1]}, {args.frames} frames "
          f"(medians, ms)")
    for name, values in times.items():
        print(f"  {name:9} {1e3 * statistics.median(values):8.2f}  (n={len(values)})")
    ratio = statistics.median(a / b for a, b in zip(times["xr eyes"], times["own eyes"],
                                                     strict=True))
    print(f"  xr eyes / own eyes: {ratio:.2f}x (per frame, then median)")


if __name__ == "__main__":
    main()
