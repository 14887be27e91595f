"""Plots of periodic solutions, the way rotorcraft dynamics plots them.

The only module that imports Matplotlib; it uses the object-oriented API (no pyplot
state), so it runs headless. Every function takes results and returns a Figure.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

FORCE_LABEL = r"damper force $F_D$ [N]"
AZIMUTH_LABEL = r"azimuth $\psi$ [deg]"


def plot_result(result, points: int = 721) -> Figure:
    """Force, scaled piston velocity and valve activity over azimuth, and the two loops."""
    grid = result.grid(points)
    psi = np.degrees(grid["azimuth"])
    fig = Figure(figsize=(11, 7), layout="constrained")
    axes = fig.subplot_mosaic([["history", "history"], ["velocity", "displacement"]])
    ax = axes["history"]
    ax.plot(psi, grid["force"], color="k", label=r"$F_D$")
    force_max = max(np.max(np.abs(grid["force"])), 1e-300)
    v = grid["velocity"]
    ax.plot(psi, v / max(np.max(np.abs(v)), 1e-300) * force_max, "--", color="tab:blue",
            label=r"$\dot y_P$ (scaled)")
    x = grid["valve_parameter"]
    ax.plot(psi, x / max(np.max(np.abs(x)), 1e-300) * force_max, ":", color="tab:red",
            label="valve parameter (scaled)")
    ax.set(xlabel=AZIMUTH_LABEL, ylabel=FORCE_LABEL, xlim=(0, 360), xticks=np.arange(0, 361, 45))
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    axes["velocity"].plot(v, grid["force"], color="k")
    axes["velocity"].set(xlabel=r"piston velocity $\dot y_P$ [m/s]", ylabel=FORCE_LABEL)
    axes["displacement"].plot(grid["displacement"], grid["force"], color="k")
    axes["displacement"].set(xlabel=r"piston displacement $y_P$ [m]", ylabel=FORCE_LABEL)
    for name in ("velocity", "displacement"):
        axes[name].grid(alpha=0.3)
    s = result.summary
    fig.suptitle(f"{result.case.name}: peak {s.peak_force:.5g} N, W_PC {s.work_per_cycle:.5g} J")
    return fig


def argand(results: Sequence, orders: Sequence[int] = (1, 2, 3), labels: Sequence[str] | None = None) -> Figure:
    """Argand diagram of force harmonics: x the cosine, y the sine component, in N."""
    fig = Figure(figsize=(6, 6), layout="constrained")
    ax = fig.add_subplot()
    for i, result in enumerate(results):
        h = result.harmonics
        for k in orders:
            c, s = h.cos[k], h.sin[k]
            ax.annotate("", xy=(c, s), xytext=(0, 0),
                        arrowprops={"arrowstyle": "->", "color": f"C{i}"})
            ax.text(c, s, f"{k}R", color=f"C{i}")
        if labels:
            ax.plot([], [], color=f"C{i}", label=labels[i])
    ax.axhline(0, color="0.6", lw=0.5)
    ax.axvline(0, color="0.6", lw=0.5)
    ax.set(xlabel=r"cosine component $F_{C,k}$ [N]", ylabel=r"sine component $F_{S,k}$ [N]", aspect="equal")
    if labels:
        ax.legend()
    return fig
