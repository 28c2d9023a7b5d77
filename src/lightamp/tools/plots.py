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


def term_curves(fovea_deg: float = 15.0, d_min: float = 1.0,
                d_max: float = 10.0) -> dict[str, np.ndarray]:
    """The three amplification terms along simple sweeps, computed by the core's own term
    functions (docs/method.md): what :func:`plot_terms` draws.

    Keys: ``angle_deg`` (0–60°) with ``A`` (a light turned that far from pointing into the
    eyes) and ``D_screen`` (a light that far from the gaze); ``dist_m`` (0–12 m) with
    ``D_beam`` (the beam passing the eye that far off) and ``helicopter`` (the lamp's
    intensity ``5 + 5·D_beam + 6·A`` for a beam straight into the eyes, ``A = 1``, and
    across the view, ``A = 0``: keys ``helicopter_into`` and ``helicopter_across``).
    """
    from lightamp.core import presets
    from lightamp.core.terms import beam_line_term, orientation_term, screen_center_term

    angle = np.linspace(0.0, 60.0, 241)
    rad = np.radians(angle)
    gaze = np.array([0.0, 0.0, -1.0])
    eye = np.zeros(3)
    # a light turned by `angle` away from shining straight back along the gaze
    towards_eye = np.stack([np.sin(rad), np.zeros_like(rad), np.cos(rad)], axis=1)
    a = orientation_term(towards_eye, gaze)
    # a light 10 m away, `angle` off the gaze
    lamp = 10.0 * np.stack([np.sin(rad), np.zeros_like(rad), -np.cos(rad)], axis=1)
    d_screen = screen_center_term(lamp, eye, gaze, fovea_deg)
    dist = np.linspace(0.0, 12.0, 241)
    # a beam along +X passing the eye at `dist` (the lamp 20 m to the side)
    origins = np.stack([np.full_like(dist, -20.0), np.zeros_like(dist), -dist], axis=1)
    axis = np.tile([1.0, 0.0, 0.0], (dist.size, 1))
    d_beam = beam_line_term(origins, axis, eye, d_min, d_max)
    c0, c1, c2 = presets.HELICOPTER_C
    return {"angle_deg": angle, "A": a, "D_screen": d_screen, "dist_m": dist,
            "D_beam": d_beam, "helicopter_into": c0 + c1 * d_beam + c2,
            "helicopter_across": c0 + c1 * d_beam}


def plot_terms(path: str | Path, *, fovea_deg: float = 15.0, d_min: float = 1.0,
               d_max: float = 10.0) -> Path:
    """Two panels, a PNG at ``path``: ``A`` and ``D_screen`` against angle (degrees), and
    ``D_beam`` and the helicopter lamp's intensity against the beam's distance from the
    eye (metres). The picture in docs/method.md."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    c = term_curves(fovea_deg, d_min, d_max)
    fig = Figure(figsize=(9.0, 3.6), dpi=100, layout="constrained")
    ax1, ax2 = fig.subplots(1, 2)
    ax1.plot(c["angle_deg"], c["A"], color="tab:orange",
             label="A: light turned away from the eyes")
    ax1.plot(c["angle_deg"], c["D_screen"], color="tab:blue",
             label="D_screen: light away from the gaze")
    ax1.axvspan(0.0, fovea_deg / 2, color="tab:blue", alpha=0.1,
                label=f"fovea ({fovea_deg:g}° across)")
    ax1.set_xlabel("angle (degrees)")
    ax1.set_ylabel("term")
    ax1.set_ylim(0.0, 1.05)
    ax1.legend(loc="lower left", fontsize=8)
    ax2.plot(c["dist_m"], c["D_beam"], color="tab:green", label="D_beam")
    ax2.set_xlabel("distance of the beam from the eye (m)")
    ax2.set_ylabel("D_beam")
    ax2.set_ylim(0.0, 1.05)
    twin = ax2.twinx()
    twin.plot(c["dist_m"], c["helicopter_into"], color="tab:red",
              label="lamp, beam into the eyes (A = 1)")
    twin.plot(c["dist_m"], c["helicopter_across"], color="tab:red", linestyle="--",
              label="lamp, beam across the view (A = 0)")
    twin.set_ylabel("helicopter lamp intensity")
    twin.set_ylim(0.0, 17.0)
    lines = ax2.get_lines() + twin.get_lines()
    ax2.legend(lines, [ln.get_label() for ln in lines], loc="upper right", fontsize=8)
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    fig.suptitle("The amplification terms (defaults: fovea 15°, d_min 1 m, d_max 10 m)",
                 fontsize=11)
    path = Path(path)
    fig.savefig(path, format="png")
    return path
