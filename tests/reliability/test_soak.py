"""Soak: the frame loop and the real renderer (headless GL) for many frames at a tiny size.
The same pose at the same time gives the same image, bit for bit, however long it runs;
the process's resident memory grows by less than 10 MiB after warming up. 400 frames in
CI, 100,000 under ``make soak``."""

import hashlib
from pathlib import Path

import numpy as np

from lightamp.core import PROFILES, Head, presets
from lightamp.core.pose import Pose
from lightamp.outputs import OffscreenTarget
from lightamp.render import Renderer
from lightamp.scenarios.demo_scene import build_demo_scene
from lightamp.scene import FrameLoop

from .conftest import size

FRAMES = size(400, 100_000)
PERIOD = 50                                     # poses (and scene times) repeat this often
WARMUP = 4 * PERIOD
MIB = 1 << 20


def rss() -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS")


class Cycle:
    """A head looking around, the same pose every PERIOD frames."""

    def __init__(self):
        k = np.arange(PERIOD)
        yaw = 0.6 * np.sin(2 * np.pi * k / PERIOD)
        pitch = 0.3 + 0.2 * np.cos(2 * np.pi * k / PERIOD)
        self.poses = [Pose.make(0.0, (0, 1.7, 0),
                                (np.sin(p / 2) * np.cos(y / 2), np.cos(p / 2) * np.sin(y / 2),
                                 -np.sin(p / 2) * np.sin(y / 2), np.cos(p / 2) * np.cos(y / 2)))
                      for y, p in zip(yaw, pitch, strict=True)]
        self.frame = 0

    def sample(self, t):
        pose = self.poses[self.frame % PERIOD]
        self.frame += 1
        return Pose(t, pose.position, pose.orientation, pose.gaze)


def test_soak_frame_loop_and_renderer(gl_ctx):
    scene = build_demo_scene()
    loop = FrameLoop(scene, Head(position=(0, 1.7, 0)), presets.helicopter(),
                     pose_source=Cycle())
    v8 = PROFILES["v8"]
    first: list[str] = []
    with Renderer(16, 12, ctx=gl_ctx) as renderer, \
            OffscreenTarget.for_renderer(renderer) as target:
        base = None
        for k in range(FRAMES):
            state = loop.step((k % PERIOD) / 60, 1 / 60)
            assert np.isfinite(state.effective).all()
            renderer.render(scene, v8.view(state.head), target)
            digest = hashlib.blake2b(target.read().tobytes(), digest_size=16).hexdigest()
            if k < PERIOD:
                first.append(digest)
            else:
                assert digest == first[k % PERIOD], f"frame {k}: a different image"
            if k == WARMUP:
                base = rss()
        grown = rss() - base
    print(f"soak: {FRAMES} frames, RSS grew {grown / MIB:.2f} MiB after frame {WARMUP}")
    assert len(set(first)) > PERIOD // 2              # the poses do change the picture
    assert grown < 10 * MIB, f"RSS grew {grown / MIB:.1f} MiB over {FRAMES - WARMUP} frames"
