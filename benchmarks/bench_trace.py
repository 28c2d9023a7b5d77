"""Benchmark: loading a 1,000,000-row head trace (quaternions and gaze, a fifth of the rows
without gaze) into a TraceSource.

Run: ``make bench-trace`` (or ``python benchmarks/bench_trace.py [--rows N]``).

*now*: ``TraceSource(path)`` (numpy parses the file in 4 MiB chunks into arrays);
*careful*: the row-by-row reader that also names the line and field of a bad row (what
every file went through before; now only files with something wrong in them). Each runs
in a fresh process, one after the other in the same run; memory is the process's peak
resident size above what it held after the imports.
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
path, mode = Path(sys.argv[1]), sys.argv[2]
if mode == "careful":
    tr._fast_arrays = lambda *a: None
base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t0 = time.perf_counter()
src = tr.TraceSource(path)
dt = time.perf_counter() - t0
peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(len(src), dt, (peak - base) / 1024)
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


def measure(path: Path, mode: str) -> tuple[int, float, float]:
    out = subprocess.run([sys.executable, "-c", CHILD, str(path), mode], check=True,
                         capture_output=True, text=True).stdout.split()
    return int(out[0]), float(out[1]), float(out[2])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--careful-rows", type=int, default=None,
                    help="rows for the careful reader (default: --rows; it takes minutes)")
    args = ap.parse_args()
    print(f"{'reader':>8} {'rows':>10} {'MB':>5} {'seconds':>8} {'µs/row':>7} {'MiB':>6}")
    per_row = {}
    with tempfile.TemporaryDirectory() as tmp:
        for mode, rows in (("now", args.rows), ("careful", args.careful_rows or args.rows)):
            path = Path(tmp) / f"{rows}.csv"
            if not path.exists():
                write_big(path, rows)
            n, dt, mib = measure(path, mode)
            assert n == rows
            per_row[mode] = dt / rows
            print(f"{mode:>8} {rows:10,} {path.stat().st_size / 1e6:5.0f} {dt:8.2f} "
                  f"{dt / rows * 1e6:7.2f} {mib:6.0f}")
    print(f"careful / now per row: {per_row['careful'] / per_row['now']:.1f}x")


if __name__ == "__main__":
    main()
