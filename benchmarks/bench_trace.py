"""Benchmark: loading a 1,000,000-row head trace (quaternions and gaze, a fifth of the rows
without gaze) into a TraceSource.

Run: ``make bench-trace`` (or ``python benchmarks/bench_trace.py [--rows N]``).

*now*: ``TraceSource(path)`` (numpy parses the file in 4 MiB chunks into arrays);
*careful*: the row-by-row reader that also names the line and field of a bad row (what
every file went through before; now only files with something wrong in them). Each runs
in a fresh process, one after the other in the same run. *cpu s* is the process's CPU
time for the load (on a shared machine the wall time also holds the waits for a core);
*peak MiB* is the whole process's peak resident size (Python and numpy included), *kept
MiB* what the loaded source holds.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CHILD = r"""
import resource, sys, time
from pathlib import Path
import lightamp.tracking.trace as tr

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024

path, mode = Path(sys.argv[1]), sys.argv[2]
if mode == "careful":
    tr._fast_arrays = lambda *a: None
cpu = lambda: sum(resource.getrusage(resource.RUSAGE_SELF)[:2])
before = status("VmRSS")
t0, c0 = time.perf_counter(), cpu()
src = tr.TraceSource(path)
wall, used = time.perf_counter() - t0, cpu() - c0
print(len(src), wall, used, status("VmHWM"), status("VmRSS") - before)
"""


def write_big(path: Path, n: int) -> None:
    rng = np.random.default_rng(0)
    with path.open("w") as f:
        f.write("# lightamp head trace v1\nt,x,y,z,qx,qy,qz,qw,gx,gy,gz\n")
        for start in range(0, n, 100_000):
            m = min(100_000, n - start)
            v = rng.normal(size=(m, 10))
            t = (start + np.arange(m)) / 90.0
            rows = [",".join(map(repr, [float(t[i]), *v[i].tolist()])) if (start + i) % 5
                    else ",".join(map(repr, [float(t[i]), *v[i, :7].tolist()])) + ",,,"
                    for i in range(m)]
            f.write("\n".join(rows) + "\n")


def measure(path: Path, mode: str) -> tuple[int, float, float, float, float]:
    out = subprocess.run([sys.executable, "-c", CHILD, str(path), mode], check=True,
                         capture_output=True, text=True).stdout.split()
    return int(out[0]), *(float(x) for x in out[1:])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--careful-rows", type=int, default=None,
                    help="rows for the careful reader (default: --rows; it takes minutes)")
    args = ap.parse_args()
    print(f"{'reader':>8} {'rows':>10} {'MB':>5} {'wall s':>7} {'cpu s':>7} {'cpu µs/row':>10} "
          f"{'peak MiB':>8} {'kept MiB':>8}")
    per_row = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode, rows in (("now", args.rows), ("careful", args.careful_rows or args.rows)):
            path = Path(tmp) / f"{rows}.csv"
            if not path.exists():
                write_big(path, rows)
            n, wall, cpu, peak, kept = measure(path, mode)
            assert n == rows
            per_row[mode] = cpu / rows
            print(f"{mode:>8} {rows:10,} {path.stat().st_size / 1e6:5.0f} {wall:7.2f} "
                  f"{cpu:7.2f} {cpu / rows * 1e6:10.2f} {peak:8.0f} {kept:8.0f}")
    print(f"careful / now, CPU per row: {per_row['careful'] / per_row['now']:.1f}x")


if __name__ == "__main__":
    main()
