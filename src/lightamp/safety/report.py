"""A :class:`~lightamp.safety.analyser.FlashReport` as text, CSV, JSON and a plot."""

from __future__ import annotations

import csv
import json
from collections.abc import Mapping
from pathlib import Path

from . import rules
from .analyser import FlashReport

#: Columns of the per-frame CSV: time (s); general: share of the worst field that changed,
#: accumulated luminance change, transitions in the last second, flashes in the last
#: second; the same for red; the frame's result (pass, warning, extended, fail).
CSV_COLUMNS = ("frame", "t", "flash_area", "luminance_acc", "transitions", "flashes",
               "red_area", "red_acc", "red_transitions", "red_flashes", "result")


def failing_lines(report: FlashReport) -> list[str]:
    """One line per failing second."""
    out = []
    for s in report.seconds():
        if s["fail"]:
            out.append(f"second {s['second']:d}: {s['flashes']:g} general and "
                       f"{s['red_flashes']:g} red flashes per second "
                       f"(limit {rules.MAX_FLASHES}), changing area up to "
                       f"{100 * s['area']:.0f} % of a 10° field")
    return out


def summary_line(report: FlashReport, name: str = "") -> str:
    """The one-line summary: verdict, worst rates, totals, the convention."""
    head = f"{name}: " if name else ""
    extended = "; extended warning (2–3 flashes/s sustained over 5 s)" \
        if report.extended_warning else ""
    return (f"{head}{report.verdict.upper()}: at most {report.max_general_flashes_per_second:g} "
            f"general and {report.max_red_flashes_per_second:g} red flashes in any second "
            f"(limit {rules.MAX_FLASHES}); {report.general_flashes} general and "
            f"{report.red_flashes} red flashes in {report.duration_s:.2f} s"
            f"{extended}; convention {report.geometry.description}")


def write_csv(report: FlashReport, path: str | Path) -> Path:
    """A row per frame (see :data:`CSV_COLUMNS`)."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(CSV_COLUMNS)
        for r in report.frames:
            w.writerow([r.index, f"{r.t:.6f}", f"{r.area:.6f}", f"{r.luminance_acc:.6f}",
                        r.transitions, r.flashes, f"{r.red_area:.6f}", f"{r.red_acc:.6f}",
                        r.red_transitions, r.red_flashes, r.result])
    return path


def write_json(report: FlashReport, path: str | Path, **extra: object) -> Path:
    """The summary (:meth:`FlashReport.to_dict`, plus ``extra`` keys) as JSON."""
    path = Path(path)
    path.write_text(json.dumps({**report.to_dict(), **extra}, indent=2) + "\n",
                    encoding="utf-8")
    return path


def plot_flashes(reports: Mapping[str, FlashReport], path: str | Path, *,
                 title: str = "Flashes per second (any 10° field)") -> Path:
    """Flashes in the last second over time, general (solid) and red (dotted), for each
    labelled report, with the limit; a PNG at ``path``."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    if not reports:
        raise ValueError("plot_flashes: no reports")
    fig = Figure(figsize=(8.0, 3.6), dpi=100, layout="constrained")
    ax = fig.subplots()
    colours = ("tab:green", "tab:red", "tab:blue", "tab:purple")
    for (label, rep), colour in zip(reports.items(), colours * 4, strict=False):
        t = [f.t for f in rep.frames]
        ax.plot(t, [f.flashes for f in rep.frames], color=colour,
                label=f"{label}: {rep.verdict}", drawstyle="steps-post")
        if any(f.red_transitions for f in rep.frames):
            ax.plot(t, [f.red_flashes for f in rep.frames], color=colour, linestyle=":",
                    label=f"{label}: red", drawstyle="steps-post")
    ax.axhline(rules.MAX_FLASHES, color="k", linestyle="--", linewidth=1,
               label=f"limit ({rules.MAX_FLASHES} per second)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("flashes in the last second")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    first = next(iter(reports.values()))
    ax.set_title(f"{title}\n{first.geometry.description}", fontsize=9)
    path = Path(path)
    fig.savefig(path, format="png")
    return path
