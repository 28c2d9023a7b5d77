"""Plots of per-frame metrics over time (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np


def plot_metrics(rows: Sequence[Mapping[str, float]], path: str | Path, *,
                 title: str = "Helicopter searchlight: amplification over time",
                 fovea_deg: float = 15.0) -> Path:
    """Three stacked panels over ``t``: lamp base and effective intensity; mean luminance
    in the fovea and outside it; share of saturated pixels. Writes a PNG to ``path``.

    ``rows`` need keys ``t``, ``lamp_base``, ``lamp_effective``, ``lum_fovea``,
    ``lum_periphery`` and ``saturated``.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    if not rows:
        raise ValueError("plot_metrics: no rows to plot")
    col = {k: np.array([float(r[k]) for r in rows]) for k in
           ("t", "lamp_base", "lamp_effective", "lum_fovea", "lum_periphery", "saturated")}
    t = col["t"]
    fig = Figure(figsize=(8.0, 6.4), dpi=100, layout="constrained")
    ax1, ax2, ax3 = fig.subplots(3, 1, sharex=True)
    ax1.plot(t, col["lamp_effective"], color="tab:orange", label="effective")
    ax1.plot(t, col["lamp_base"], color="0.4", linestyle="--", label="base (standard)")
    ax1.set_ylabel("lamp intensity")
    ax1.legend(loc="upper right", fontsize=8)
    ax2.plot(t, col["lum_fovea"], color="tab:red", label=f"central {fovea_deg:g}° (fovea)")
    ax2.plot(t, col["lum_periphery"], color="tab:blue", label="outside")
    ax2.set_ylabel("mean rel. luminance")
    ax2.set_ylim(0.0, 1.0)
    ax2.legend(loc="upper right", fontsize=8)
    ax3.plot(t, 100.0 * col["saturated"], color="k")
    ax3.set_ylabel("saturated pixels (%)")
    ax3.set_xlabel("time (s)")
    ax3.set_ylim(bottom=0.0)
    for ax in (ax1, ax2, ax3):
        ax.grid(True, alpha=0.3)
    fig.suptitle(title, fontsize=11)
    path = Path(path)
    fig.savefig(path, format="png")
    return path
