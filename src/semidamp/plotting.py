"""Plots of periodic solutions, the way rotorcraft dynamics plots them.

The only module that imports Matplotlib. It uses the object-oriented API (no pyplot
state), so it runs headless; every function takes results (from :func:`semidamp.solve`)
and returns a :class:`matplotlib.figure.Figure`, so users build their own figures from
their own cases. :func:`paper_figure` draws the source paper's Figs. 4-13.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

FORCE = r"damper force $F_D$ [N]"
AZIMUTH = r"azimuth $\psi$ [deg]"
VELOCITY = r"piston velocity $\dot y_P$ [m/s]"
DISPLACEMENT = r"piston displacement $y_P$ [m]"
POINTS = 721


def _grid(result, points: int = POINTS) -> dict[str, np.ndarray]:
    return result.grid(points)


def _axes(ax, figsize=(6, 4.5)):
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def loops(results: Sequence, domain: str = "velocity", labels: Sequence[str] | None = None,
          styles: Sequence[dict] | None = None, scale: tuple[float, float] | None = None, ax=None) -> Figure:
    """Force-velocity (``domain="velocity"``) or force-displacement loops of several results.

    ``scale = (x_scale, force_scale)`` divides both axes (scaled plots, as in the paper).
    """
    if domain not in ("velocity", "displacement"):
        raise ValueError("domain must be 'velocity' or 'displacement'.")
    fig, ax = _axes(ax)
    for i, result in enumerate(results):
        g = _grid(result)
        x, f = g[domain], g["force"]
        if scale:
            x, f = x / scale[0], f / scale[1]
        style = {"color": "k"} | (styles[i] if styles else {})
        ax.plot(x, f, label=labels[i] if labels else None, **style)
    if scale:
        sym = r"\dot y_P" if domain == "velocity" else "y_P"
        ax.set(xlabel=rf"scaled {domain} ${sym}/{sym},_{{max}}$ [-]", ylabel=r"scaled force $F_D/F_{D,max}$ [-]")
    else:
        ax.set(xlabel=VELOCITY if domain == "velocity" else DISPLACEMENT, ylabel=FORCE)
    ax.grid(alpha=0.3)
    if labels:
        ax.legend(loc="upper left", fontsize="small")
    return fig


def azimuth_history(results: Sequence, labels: Sequence[str], styles: Sequence[str] = ("--", "-"),
                    ax=None) -> Figure:
    """F_D(psi) in N, with dy_P/dt and the valve parameter scaled onto the force axis (Fig. 7)."""
    fig, ax = _axes(ax, (9, 4.5))
    force_max = max(np.max(np.abs(_grid(r)["force"])) for r in results)
    for result, label, style in zip(results, labels, styles, strict=False):
        g = _grid(result)
        psi = np.degrees(g["azimuth"])
        ax.plot(psi, g["force"], style, color="k", label=rf"$F_D$ {label}")
        v = g["velocity"]
        ax.plot(psi, v / np.max(np.abs(v)) * force_max, style, color="tab:blue", lw=1,
                label=rf"$\dot y_P$ {label} (scaled)")
        xv = g["valve_parameter"]
        ax.plot(psi, xv / np.max(np.abs(xv)) * 0.9 * force_max, style, color="tab:red", lw=1,
                label=rf"$x_V$ {label} (scaled)")
    ax.set(xlabel=AZIMUTH, ylabel=FORCE, xlim=(0, 360), xticks=np.arange(0, 361, 45))
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small", ncol=3, loc="lower left")
    return fig


def flow_balance(results: Sequence, labels: Sequence[str], styles: Sequence[str] = ("--", "-")) -> Figure:
    """Q_beta, Q_V, Q_P over the azimuth (top) and dp (bottom), as the paper's Fig. 9."""
    fig = Figure(figsize=(9, 6.5), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    colours = {"flow_compressibility": "tab:orange", "flow_valve": "tab:green", "flow_piston": "k"}
    names = {"flow_compressibility": r"$Q_\beta$", "flow_valve": r"$Q_V$", "flow_piston": r"$Q_P$"}
    for result, label, style in zip(results, labels, styles, strict=False):
        g = _grid(result)
        psi = np.degrees(g["azimuth"])
        for key in colours:
            top.plot(psi, g[key] * 1e3, style, color=colours[key], label=f"{names[key]} {label}")
        bottom.plot(psi, g["pressure_difference"] / 1e6, style, color="k", label=rf"$\Delta p$ {label}")
    top.set(ylabel=r"flow rate [$10^{-3}$ m$^3$/s]")
    bottom.set(xlabel=AZIMUTH, ylabel=r"pressure difference $\Delta p$ [MPa]", xlim=(0, 360),
               xticks=np.arange(0, 361, 45))
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small", ncol=3)
    return fig


def argand(results: Sequence, orders: Sequence[int] = tuple(range(1, 9)), labels: Sequence[str] | None = None,
           ax=None) -> Figure:
    """Argand diagram of force harmonics: x the cosine, y the sine component, in N; labels "kR"."""
    fig, ax = _axes(ax, (6.5, 6.5))
    # annotations do not take part in autoscaling: set the limits from the components
    c = np.array([0.0] + [r.harmonics.cos[k] for r in results for k in orders])
    s = np.array([0.0] + [r.harmonics.sin[k] for r in results for k in orders])
    margin = 0.08 * max(np.ptp(c), np.ptp(s), 1e-300)
    ax.set(xlim=(c.min() - margin, c.max() + margin), ylim=(s.min() - margin, s.max() + margin))
    for i, result in enumerate(results):
        h = result.harmonics
        colour = "k" if i == 0 else "0.55"
        for k in orders:
            c, s = h.cos[k], h.sin[k]
            ax.annotate("", xy=(c, s), xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.2})
            ax.text(c, s, f"{k}R", color=colour, fontsize=9,
                    fontweight="bold" if i == 0 else "normal", fontstyle="normal" if i == 0 else "italic")
        ax.plot([], [], color=colour, label=labels[i] if labels else None)
    ax.axhline(0, color="0.7", lw=0.6)
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set(xlabel=r"cosine component $F_{C,k}$ [N]", ylabel=r"sine component $F_{S,k}$ [N]")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    if labels:
        ax.legend(fontsize="small")
    return fig


def argand_loops(results: Sequence, orders: Sequence[int] = tuple(range(2, 9)), closed: bool = False,
                 ax=None) -> Figure:
    """Argand loops of each harmonic over a sweep (the paper's Fig. 13), in N.

    ``closed`` joins the last point to the first, for a sweep over a full period of the
    swept parameter.
    """
    fig, ax = _axes(ax, (7, 7))
    for k in orders:
        ends = [results[0]] if closed else []
        c = np.array([r.harmonics.cos[k] for r in list(results) + ends])
        s = np.array([r.harmonics.sin[k] for r in list(results) + ends])
        (line,) = ax.plot(c, s, ".-", lw=1, ms=3)
        ax.text(c[0], s[0], f" {k}R", color=line.get_color(), fontsize=9)
    ax.axhline(0, color="0.7", lw=0.6)
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set(xlabel=r"cosine component $F_{C,k}$ [N]", ylabel=r"sine component $F_{S,k}$ [N]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    return fig


def loop_grid(cells: Mapping[tuple[int, float], Sequence], reference, domain: str = "velocity",
              rows: Sequence[float] = (0.0, 90.0, 180.0, 270.0), columns: Sequence[int] = (1, 2, 3)) -> Figure:
    """Grid of loops, columns the activity order, rows its phase (the paper's Figs. 11, 12).

    Each cell holds (main, +20 deg, -20 deg) results; thick solid, dotted and dashed, over
    the thin reference; everything scaled by the reference's maxima, axes shared.
    """
    ref = _grid(reference)
    scale = (np.max(np.abs(ref[domain])), np.max(np.abs(ref["force"])))
    fig = Figure(figsize=(10, 11), layout="constrained")
    axes = fig.subplots(len(rows), len(columns), sharex=True, sharey=True, squeeze=False)
    for i, phi in enumerate(rows):
        for j, k in enumerate(columns):
            ax = axes[i, j]
            main, plus, minus = cells[(k, phi)]
            loops([reference, main, plus, minus], domain, scale=scale, ax=ax,
                  styles=[{"lw": 0.6, "color": "0.45"}, {"lw": 2.0}, {"ls": ":", "lw": 1.2},
                          {"ls": "--", "lw": 1.2}])
            ax.set_title(rf"{k}R, $\phi_X$ = {phi:.0f}$^\circ$", fontsize=9)
            if i < len(rows) - 1:
                ax.set_xlabel("")
            if j > 0:
                ax.set_ylabel("")
    return fig


def activity_signal(result, ax=None) -> Figure:
    """The active valve parameter over the azimuth, control points marked (the paper's Fig. 6)."""
    fig, ax = _axes(ax, (8, 3.5))
    g = _grid(result)
    psi = np.degrees(g["azimuth"])
    ax.plot(psi, g["valve_parameter"] * 1e3, color="k")
    activity = result.case.valve.activity
    knots = getattr(activity, "azimuth", None)
    if knots is not None:
        knots = np.degrees(np.asarray(knots))
        values = result.case.valve.reference * activity.value(np.radians(knots)) * 1e3
        ax.plot(knots, values, "o", color="tab:red")
        for name, x, y in zip(["", "A", "B", "C", "D", ""], knots, values, strict=False):
            ax.annotate(name, (x, y), textcoords="offset points", xytext=(4, 6))
    ax.set(xlabel=AZIMUTH, ylabel=r"valve opening $x_V$ [mm]", xlim=(0, 360), xticks=np.arange(0, 361, 45))
    ax.grid(alpha=0.3)
    return fig


def plot_result(result, points: int = POINTS) -> Figure:
    """Force, scaled velocity and valve activity over azimuth, and the two loops of one result."""
    fig = Figure(figsize=(11, 7), layout="constrained")
    axes = fig.subplot_mosaic([["history", "history"], ["velocity", "displacement"]])
    azimuth_history([result], [""], ("-",), ax=axes["history"])
    loops([result], "velocity", ax=axes["velocity"])
    loops([result], "displacement", ax=axes["displacement"])
    s = result.summary
    fig.suptitle(f"{result.case.name}: peak {s.peak_force:.5g} N, W_PC {s.work_per_cycle:.5g} J")
    return fig


def paper_figure(data) -> Figure:
    """One of the paper's Figs. 4-13 from its :class:`semidamp.paper.FigureData`."""
    r = data.results
    n = data.number
    if n in (4, 5):
        keys = list(r)
        scaling = r[keys[0]] if n == 4 else r[keys[-1]]
        g = _grid(scaling)
        scale = (np.max(np.abs(g["velocity"])), np.max(np.abs(g["force"])))
        fig = Figure(figsize=(12, 4), layout="constrained")
        axes = fig.subplots(1, 3, sharex=True, sharey=True)
        for ax, key, letter in zip(axes, keys, "abc", strict=True):
            loops([r[key]], "velocity", scale=scale, ax=ax)
            case = r[key].case
            beta = case.fluid.compressibility / 1.39e-9
            title = (rf"$\beta$ = {beta:g} $\beta_0$" if n == 4
                     else rf"$d_o$ = {case.valve.restrictor.diameter * 1e3:.1f} mm")
            ax.set_title(f"{n}{letter}: {title}", fontsize=10)
        return fig
    if n == 6:
        return activity_signal(r["perturbed"])
    if n == 7:
        return azimuth_history([r["nominal"], r["perturbed"]], ["nominal", "perturbed"])
    if n == 8:
        fig = Figure(figsize=(11, 4.5), layout="constrained")
        left, right = fig.subplots(1, 2)
        styles = [{"ls": "--"}, {"ls": "-"}]
        loops([r["nominal"], r["perturbed"]], "displacement", ["nominal", "perturbed"], styles, ax=left)
        loops([r["nominal"], r["perturbed"]], "velocity", ["nominal", "perturbed"], styles, ax=right)
        return fig
    if n == 9:
        return flow_balance([r["nominal"], r["perturbed"]], ["nominal (0)", "perturbed (ptb)"])
    if n == 10:
        fig = Figure(figsize=(10, 4.8), layout="constrained")
        argand([r["nominal"], r["perturbed"]], labels=["nominal", "perturbed"], ax=fig.add_subplot())
        return fig
    if n in (11, 12):
        cells = {key: [r[k] for k in keys] for key, keys in data.extra["cells"].items()}
        return loop_grid(cells, r["nominal"], "velocity" if n == 11 else "displacement")
    if n == 13:
        return argand_loops(list(r.values()))
    raise ValueError(f"no paper figure {n}.")


# ----------------------------------------------------------------------------- studies
def sweep_argand(dataset, orders: Sequence[int] = tuple(range(2, 9)), ax=None) -> Figure:
    """Argand loops of the force harmonics along a one-dimensional sweep (Fig. 13 for any sweep)."""
    dims = [d for d in dataset["force_cos"].dims if d != "order"]
    if len(dims) != 1:
        raise ValueError(f"sweep_argand needs a one-dimensional sweep, this one has {dims}.")
    fig, ax = _axes(ax, (7, 7))
    for k in orders:
        c = dataset["force_cos"].sel(order=k).values
        s = dataset["force_sin"].sel(order=k).values
        (line,) = ax.plot(c, s, ".-", lw=1, ms=3)
        ax.text(c[0], s[0], f" {k}R", color=line.get_color(), fontsize=9)
    ax.axhline(0, color="0.7", lw=0.6)
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set(xlabel=r"cosine component $F_{C,k}$ [N]", ylabel=r"sine component $F_{S,k}$ [N]",
           title=f"harmonics along {dims[0]}")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    return fig


def sweep_heatmap(dataset, order: int, quantity: str = "force_amplitude", ax=None) -> Figure:
    """A harmonic's amplitude (or another variable with ``order``) over two swept axes."""
    field = dataset[quantity].sel(order=order) if "order" in dataset[quantity].dims else dataset[quantity]
    if field.ndim != 2:
        raise ValueError(f"sweep_heatmap needs two swept axes, this field has dims {field.dims}.")
    fig, ax = _axes(ax, (7, 5))
    y_name, x_name = field.dims
    mesh = ax.pcolormesh(field[x_name].values, field[y_name].values, field.values, shading="auto")
    unit = dataset[quantity].attrs.get("units", "")
    fig.colorbar(mesh, ax=ax, label=f"{order}R {quantity.replace('_', ' ')} [{unit}]")
    ax.set(xlabel=x_name, ylabel=y_name)
    return fig


def optimization_history(optimum, ax=None) -> Figure:
    """The objective over the optimiser's iterations."""
    fig, ax = _axes(ax, (6, 4))
    values = [h["objective"] for h in optimum.history if "objective" in h]
    ax.plot(np.arange(len(values)), values, "o-", color="k")
    ax.set(xlabel="iteration", ylabel=f"objective ({optimum.method})")
    if values and min(values) > 0:
        ax.set_yscale("log")
    ax.grid(alpha=0.3)
    return fig


def schedule(optimum, passive=None) -> Figure:
    """The optimal valve schedule beside the passive one: opening and force over the azimuth."""
    from semidamp.api import solve

    optimal = solve({"activity": optimum.activity})
    passive = passive or solve()
    fig = Figure(figsize=(9, 6), layout="constrained")
    top, bottom = fig.subplots(2, 1, sharex=True)
    for result, label, style in ((passive, "passive", "--"), (optimal, "optimal", "-")):
        g = _grid(result)
        psi = np.degrees(g["azimuth"])
        top.plot(psi, g["valve_parameter"] / result.case.valve.reference, style, color="k", label=label)
        bottom.plot(psi, g["force"], style, color="k", label=label)
    top.set(ylabel=r"normalized opening $\bar p(\psi)$ [-]")
    bottom.set(xlabel=AZIMUTH, ylabel=FORCE, xlim=(0, 360), xticks=np.arange(0, 361, 45))
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize="small")
    return fig
