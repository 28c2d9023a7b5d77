"""Benchmark: loading a 1,000,000-row head trace (quaternions and gaze, a fifth of the rows
without gaze), and the CSV parsers that could do it, side by side in one run.

Run: ``make bench-trace`` (or ``python benchmarks/bench_trace.py [--rows N]``).

Each case runs in a fresh process, one after the other:

- *now*: ``TraceSource(path)``: pandas' C reader parses the file, its bytes checked as it
  reads them (plain decimal text, and the commas counted: the right number of cells on
  every line), 16,384 rows at a time converted into the final arrays;
- *careful*: the row-by-row reader that names the line and field of a bad row (what a
  lenient read of a file with anything wrong in it goes through, and a strict read for
  the blocks of lines the fast checks refuse; ``--careful-rows``);
- *error*: ``TraceSource(path)`` on the same rows and one bad row after them: the time to
  the error (the fast path's attempt, then the search block by block);
- the parsers alone, reading the whole file into float64 columns: numpy's ``loadtxt`` (in
  chunks, what *now* used before), ``pandas.read_csv`` (C engine; default converter and
  ``float_precision='high'``, which pandas ≥ 3.1 maps to the same one), and, where
  installed (they are not dependencies; ``--others PYTHON`` names an interpreter that has
  them), ``pyarrow.csv`` and ``polars.read_csv``.

*import s* is the CPU time of importing the parser's package, *cpu s* that of the load
(on a shared machine the wall time also holds the waits for a core; pyarrow and polars use
threads, so their CPU time may exceed the wall time); *peak MiB* is the whole process's
peak resident size (Python and numpy included), *exact* whether every number equals
Python's ``float`` of its text (checked on the first 100,000 rows), *installed MB* the
package's files on disk (its own, not its dependencies').
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

CHILD = r"""
import importlib.metadata, io, itertools, resource, sys, time, warnings
from pathlib import Path
import numpy as np

def status(key):
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) / 1024

path, mode = Path(sys.argv[1]), sys.argv[2]
cpu = lambda: sum(resource.getrusage(resource.RUSAGE_SELF)[:2])
NAMES = "t,x,y,z,qx,qy,qz,qw,gx,gy,gz".split(",")
package = {"now": "pandas", "error": "pandas", "careful": None, "loadtxt": None, "pandas": "pandas",
           "pandas-high": "pandas", "pyarrow": "pyarrow", "polars": "polars"}[mode]
if mode in ("now", "careful", "error"):
    import lightamp.tracking.trace as tr
    if mode == "careful":
        tr._fast_arrays = tr._strict_blocks = lambda *a: None
c0 = cpu()
if package:
    try:
        mod = __import__(package)
    except ImportError:
        print("missing"); sys.exit()
    if package == "pyarrow":
        import pyarrow.csv
imported = cpu() - c0
size = 0.0
if package:
    files = importlib.metadata.distribution(package).files or []
    size = sum(f.locate().stat().st_size for f in files if f.locate().exists()) / 1e6
    if package == "polars":   # the compiled engine is a package of its own
        for dist in importlib.metadata.distributions():
            if dist.metadata["Name"].startswith("polars-runtime"):
                size += sum(f.locate().stat().st_size for f in dist.files or []
                            if f.locate().exists()) / 1e6

def skip_header(f):
    while (line := f.readline()).startswith(b"#"):
        pass

t0, c0 = time.perf_counter(), cpu()
if mode in ("now", "careful"):
    src = tr.TraceSource(path)
    a = src.times
elif mode == "error":
    try:
        tr.TraceSource(path)
    except tr.TraceError as exc:   # the bad row follows the comment, header and rows
        a = np.empty(exc.line - 3)
elif mode == "loadtxt":
    parts = []
    with path.open("rb") as f:
        skip_header(f)
        while chunk := f.read(4 << 20):
            chunk = (chunk + f.readline()).replace(b",,,\n", b",nan,nan,nan\n")
            parts.append(np.loadtxt(io.StringIO(chunk.decode()), delimiter=",", ndmin=2))
    a = np.concatenate(parts)
elif mode.startswith("pandas"):
    kw = {"float_precision": "high"} if mode == "pandas-high" else {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        a = mod.read_csv(path, comment="#", dtype=np.float64, engine="c", **kw).to_numpy()
elif mode == "pyarrow":
    table = pyarrow.csv.read_csv(path, read_options=pyarrow.csv.ReadOptions(skip_rows=1))
    a = np.column_stack([c.to_numpy() for c in table.columns])
elif mode == "polars":
    a = mod.read_csv(path, comment_prefix="#",
                     schema_overrides={c: mod.Float64 for c in NAMES}).to_numpy()
wall, used = time.perf_counter() - t0, cpu() - c0
exact = "-"
if mode not in ("now", "careful", "error"):   # these keep unit quaternions (exactness: tests)
    with path.open() as f:
        ref = np.array([[float(x) if x else np.nan for x in line.rstrip("\n").split(",")]
                        for line in itertools.islice(f, 2, 100_002)])
    got = a[:len(ref)]
    exact = "yes" if ((got == ref) | (np.isnan(got) & np.isnan(ref))).all() else "NO"
print(len(a), imported, wall, used, status("VmHWM"), size, exact)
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


def measure(path: Path, mode: str, python: str) -> list[str]:
    run = subprocess.run([python, "-c", CHILD, str(path), mode],
                         capture_output=True, text=True)
    if run.returncode:
        raise SystemExit(f"{mode}: {run.stderr.strip().splitlines()[-1]}")
    return run.stdout.split()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=1_000_000)
    ap.add_argument("--careful-rows", type=int, default=100_000,
                    help="rows for the careful reader (it takes about 35 µs a row)")
    ap.add_argument("--others", default=sys.executable, metavar="PYTHON",
                    help="the interpreter for pyarrow and polars (an environment that has "
                         "them: they are not lightamp's dependencies)")
    args = ap.parse_args()
    print(f"{'reader':>12} {'rows':>10} {'MB':>5} {'import s':>8} {'wall s':>7} {'cpu s':>7} "
          f"{'cpu µs/row':>10} {'peak MiB':>8} {'exact':>5} {'installed MB':>12}")
    per_row = {}
    totals = {}
    cases = [("now", args.rows), ("careful", args.careful_rows), ("error", args.rows),
             ("loadtxt", args.rows),
             ("pandas", args.rows), ("pandas-high", args.rows), ("pyarrow", args.rows),
             ("polars", args.rows)]
    with tempfile.TemporaryDirectory() as tmp:
        for mode, rows in cases:
            path = Path(tmp) / f"{rows}.csv"
            if not path.exists():
                write_big(path, rows)
            if mode == "error":
                bad = path.with_name(f"{rows}-bad.csv")
                bad.write_bytes(path.read_bytes() + b"1e9,0,1.7,0,0,0,0,1,0,0\n")
                path = bad
            python = args.others if mode in ("pyarrow", "polars") else sys.executable
            out = measure(path, mode, python)
            if out == ["missing"]:
                print(f"{mode:>12}  not installed")
                continue
            n, imported, wall, cpu, peak, size = int(out[0]), *map(float, out[1:6])
            assert n == rows, (mode, n, rows)
            per_row[mode] = cpu / rows
            totals[mode] = cpu, imported
            print(f"{mode:>12} {rows:10,} {path.stat().st_size / 1e6:5.0f} {imported:8.2f} "
                  f"{wall:7.2f} {cpu:7.2f} {cpu / rows * 1e6:10.2f} {peak:8.0f} {out[6]:>5} "
                  f"{size:12.0f}")
    print(f"careful / now, CPU per row: {per_row['careful'] / per_row['now']:.1f}x; "
          f"loadtxt / now: {per_row['loadtxt'] / per_row['now']:.1f}x; "
          f"now / pandas.read_csv alone: {per_row['now'] / per_row['pandas']:.2f}x")
    load, imported = totals["now"]
    print(f"now, {args.rows:,} rows: load {load:.2f} s CPU + pandas import {imported:.2f} s "
          f"= {load + imported:.2f} s (the import is paid once per process, by the first "
          f"trace read)")


if __name__ == "__main__":
    main()
