"""Kill-and-restart: ``lightamp demo`` (a real process, a tiny scenario) is killed at
random moments with SIGINT, SIGTERM, SIGHUP or SIGKILL, and restarted. After every kill
``out/`` holds one complete set, the old one or a new one, never a mix; a run that was
signalled (not SIGKILLed) leaves no staging folder; the next run sweeps a SIGKILLed
run's. Three runs killed mid-run in CI, twelve under ``make fuzz`` (a run that finishes
before its signal does not count)."""

import csv
import hashlib
import signal
import subprocess
import sys
import time

import numpy as np
from PIL import Image

from lightamp.scenarios.outputs import container_of, sweep

from .conftest import size

KILLS = size(3, 12)
NAMES = {"figure3.png", "helicopter.mp4", "metrics.csv", "metrics.png"}
TINY = ["--set", "display.width=32", "--set", "display.height=24", "--set",
        "video.duration=0.5", "--set", "video.fps=4", "--no-progress"]
FRAMES = 2


def ctrl_c_default():
    """In the child before it runs: SIGINT as a terminal's Ctrl-C has it (a test runner
    started in the background hands its children SIGINT ignored, and Python keeps that)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def demo(out):
    return subprocess.Popen([sys.executable, "-m", "lightamp.cli", "demo", "--out", str(out),
                             *TINY], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            preexec_fn=ctrl_c_default)


def fingerprint(out):
    """The set ``out`` shows, checked complete: {name: sha256}."""
    folder = out.resolve()
    names = {p.name for p in folder.iterdir()}
    assert names == NAMES, f"{folder}: {sorted(names)}"
    with (folder / "metrics.csv").open(newline="") as f:
        assert len(list(csv.DictReader(f))) == FRAMES
    for png in ("figure3.png", "metrics.png"):
        with Image.open(folder / png) as im:
            im.load()
    assert (folder / "helicopter.mp4").stat().st_size > 0
    return {n: hashlib.sha256((folder / n).read_bytes()).hexdigest() for n in sorted(names)}


def stages(out):
    box = container_of(out)
    return {p.name for p in box.iterdir() if p.is_dir()} - {out.resolve().name}


def test_killed_demos_leave_a_whole_set(tmp_path):
    out = tmp_path / "out"
    t0 = time.monotonic()
    first = demo(out)
    assert first.wait(300) == 0, first.stderr.read().decode()
    run_s = time.monotonic() - t0
    sets = [fingerprint(out)]
    rng = np.random.default_rng(16)
    kinds = [signal.SIGTERM, signal.SIGKILL, signal.SIGHUP, signal.SIGINT]
    killed, k = 0, 0
    while killed < KILLS and k < 3 * KILLS:        # a run may finish before its signal
        sig = kinds[k % len(kinds)] if k < len(kinds) else kinds[rng.integers(4)]
        k += 1
        proc = demo(out)
        time.sleep(rng.uniform(0.2, 1.1) * run_s)
        proc.send_signal(sig)
        code = proc.wait(120)
        err = proc.stderr.read().decode()
        now = fingerprint(out)                          # complete, old or new
        if code == 0:
            sets.append(now)                            # it finished before the signal
        else:
            killed += 1
            assert now == sets[-1], f"{sig.name}: out/ changed though the run failed"
            if sig != signal.SIGKILL:
                # 130 and one line once the command runs; a signal during Python's start
                # (before any output exists) ends it the default way
                assert code in (130, -sig) or "KeyboardInterrupt" in err, (code, err)
                if code == 130:
                    assert err.strip().splitlines()[-1] == "Error: interrupted", err
                    assert "Traceback" not in err
                assert not any(f"-{proc.pid}-" in s for s in stages(out)), stages(out)
    print(f"demo kill: {killed} runs killed mid-run, out/ whole after each "
          f"({len(sets) - 1} more finished before their signal)")
    assert killed == KILLS
    sweep(out)                                          # what the next run does first
    assert stages(out) == set()
    assert not [p for p in container_of(out).iterdir()
                if p.name.endswith(".lock") and not (container_of(out) /
                                                     p.name.removesuffix(".lock")).exists()]
