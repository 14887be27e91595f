"""Plots of periodic solutions, the way rotorcraft dynamics plots them.

The only module that imports Matplotlib. It uses the object-oriented API (no pyplot
state), so it runs headless; every function takes results (from :func:`semidamp.solve`)
and returns a :class:`matplotlib.figure.Figure`, so users build their own figures from
their own cases. :func:`paper_figure` draws the source paper's Figs. 4-13 and Figs. 14-16 beyond it.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.text import Text

from semidamp.text import number, quantity

FORCE = r"damper force $F_D$ [N]"
AZIMUTH = r"azimuth $\psi$ [deg]"
VELOCITY = r"piston velocity $\dot y_P$ [m/s]"
DISPLACEMENT = r"piston displacement $y_P$ [m]"
DISPLACEMENT_MM = r"piston displacement $y_P$ [mm]"
POINTS = 721
#: The control points of the paper's Table 1 activity, A-D (deg).
TABLE1_POINTS = {"A": 45.0, "B": 75.0, "C": 105.0, "D": 135.0}


def _grid(result, points: int = POINTS) -> dict[str, np.ndarray]:
    return result.grid(points)


def _axes(ax, figsize=(6, 4.5)):
    if ax is not None:
        return ax.figure, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def loops(results: Sequence, domain: str = "velocity", labels: Sequence[str] | None = None,
          styles: Sequence[dict] | None = None, scale: tuple[float, float] | None = None, ax=None,
          displacement_unit: str = "m") -> Figure:
    """Force-velocity (``domain="velocity"``) or force-displacement loops of several results.

    ``scale = (x_scale, force_scale)`` divides both axes (scaled plots, as in the paper);
    ``displacement_unit="mm"`` draws a displacement axis in millimetres.
    """
    if domain not in ("velocity", "displacement"):
        raise ValueError("domain must be 'velocity' or 'displacement'.")
    if displacement_unit not in ("m", "mm"):
        raise ValueError("displacement_unit must be 'm' or 'mm'.")
    fig, ax = _axes(ax)
    in_mm = domain == "displacement" and displacement_unit == "mm" and not scale
    for i, result in enumerate(results):
        g = _grid(result)
        x, f = g[domain], g["force"]
        if scale:
            x, f = x / scale[0], f / scale[1]
        elif in_mm:
            x = x * 1e3
        style = {"color": "k"} | (styles[i] if styles else {})
        ax.plot(x, f, label=labels[i] if labels else None, **style)
    if scale:
        sym = r"\dot y_P" if domain == "velocity" else "y_P"
        ax.set(xlabel=rf"scaled {domain} ${sym}/{sym},_{{max}}$ [-]", ylabel=r"scaled force $F_D/F_{D,max}$ [-]")
    else:
        ax.set(xlabel=VELOCITY if domain == "velocity" else (DISPLACEMENT_MM if in_mm else DISPLACEMENT),
               ylabel=FORCE)
    ax.grid(alpha=0.3)
    if labels:
        ax.legend(loc="upper left", fontsize="small")
    return fig


def _same(arrays: Sequence[np.ndarray]) -> bool:
    """The curves agree to rounding (1e-9 of their largest value)."""
    tolerance = 1e-9 * max(float(np.max(np.abs(a))) for a in arrays)
    return all(np.allclose(a, arrays[0], rtol=0.0, atol=tolerance) for a in arrays[1:])


def azimuth_history(results: Sequence, labels: Sequence[str], styles: Sequence[str] = ("--", "-"),
                    ax=None) -> Figure:
    """F_D(psi) in N, with dy_P/dt and the valve parameter drawn on the force axis (Fig. 7).

    Each of the two is multiplied by the factor its legend entry states, so it can be read
    back in its own unit; a curve that is the same in every result (the piston velocity of
    a prescribed motion) is drawn once. The legend sits below the axes, off the curves.
    """
    fig, ax = _axes(ax, (9, 5))
    grids = [_grid(r) for r in results]
    force_max = max(np.max(np.abs(g["force"])) for g in grids)
    v_max = max(np.max(np.abs(g["velocity"])) for g in grids)
    x_max = max(np.max(np.abs(g["valve_parameter"])) for g in grids)
    v_factor = force_max / v_max  # N per m/s
    x_factor = 0.9 * force_max / (x_max * 1e3)  # N per mm
    one_velocity = _same([g["velocity"] for g in grids])
    for i, (g, label, style) in enumerate(zip(grids, labels, styles, strict=False)):
        psi = np.degrees(g["azimuth"])
        ax.plot(psi, g["force"], style, color="k", label=rf"$F_D$ {label} [N]")
        if not one_velocity or i == len(grids) - 1:
            which = "(all cases)" if one_velocity and len(grids) > 1 else label
            ax.plot(psi, g["velocity"] * v_factor, "-" if one_velocity else style, color="tab:blue", lw=1,
                    label=rf"$\dot y_P$ {which} [m/s] $\times$ {number(v_factor)}")
        ax.plot(psi, g["valve_parameter"] * 1e3 * x_factor, style, color="tab:red", lw=1,
                label=rf"$x_V$ {label} [mm] $\times$ {number(x_factor)}")
    ax.set(xlabel=AZIMUTH, ylabel=FORCE + r", scaled $\dot y_P$ and $x_V$", xlim=(0, 360),
           xticks=np.arange(0, 361, 45))
    ax.grid(alpha=0.3)
    ax.legend(fontsize="small", ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.13), frameon=False)
    return fig


def flow_balance(results: Sequence, labels: Sequence[str], styles: Sequence[str] = ("--", "-"),
                 marks: Mapping[str, float] | None = None) -> Figure:
    """Q_beta, Q_V, Q_P over the azimuth (top) and dp (bottom), as the paper's Fig. 9.

    ``marks`` (label -> azimuth in deg) draws vertical lines, e.g. the control points A-D of
    an activity. The balance is Q_P = Q_beta + Q_V with Q_P = A_P dy_P/dt (the paper writes
    Q_beta + Q_V + Q_P = 0, counting Q_P into the chamber); the figure says so.
    """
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
    top.set(ylabel=r"flow rate [$10^{-3}$ m$^3$/s]",
            title=r"balance $Q_P = Q_\beta + Q_V$, $Q_P = A_P \dot y_P$ (the paper: $Q_\beta + Q_V + Q_P = 0$, "
                  r"$Q_P$ into the chamber)")
    top.title.set_fontsize(9)
    bottom.set(xlabel=AZIMUTH, ylabel=r"pressure difference $\Delta p$ [MPa]", xlim=(0, 360),
               xticks=np.arange(0, 361, 45))
    for name, psi in (marks or {}).items():
        for ax in (top, bottom):
            ax.axvline(psi, color="0.4", lw=0.8, ls=":")
        top.annotate(name, (psi, 1.0), xycoords=("data", "axes fraction"), xytext=(0, -2),
                     textcoords="offset points", ha="center", va="top", fontsize=10, fontweight="bold")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small", ncol=3, loc="lower right")
    return fig


def _renderer(fig):
    """The renderer of ``fig`` after its layout is applied (an Agg canvas is attached if needed)."""
    if not isinstance(fig.canvas, FigureCanvasAgg):
        FigureCanvasAgg(fig)
    fig.draw_without_rendering()
    return fig.canvas.get_renderer()


def place_labels(ax, anchors: Sequence[tuple[float, float]], texts: Sequence[str], colours: Sequence = (),
                 directions: Sequence[float] = (), fontsize: float = 9, weights: Sequence[str] = ()) -> list:
    """Label points so that no two labels overlap, nor a label another labelled point.

    Greedy, in the order given: each label tries offsets around its anchor (five radii,
    sixteen directions, starting with its preferred direction in rad, e.g. outward along an
    Argand vector; far offsets get a leader line) and takes the first whose box is inside
    the axes and free of other labels, labelled points and curves; if none is, the one that
    overlaps least. A hand-made greedy search rather than a force-directed library: it is
    deterministic and its result is checked by a test. Call :func:`freeze_layout` once every label of the figure is
    placed, so that saving it does not move the axes under the labels. Returns the annotations.
    """
    fig = ax.figure
    renderer = _renderer(fig)
    frame = ax.get_window_extent(renderer)
    to_display = ax.transData.transform
    marks = [to_display(a) for a in anchors]
    # the vertices of every curve, densified, so that a label keeps off the lines too
    curves = [_dense(to_display(np.column_stack(line.get_data()).astype(float)))
              for line in ax.get_lines() if len(line.get_xdata()) > 1]
    vertices = np.concatenate(curves) if curves else np.empty((0, 2))
    taken: list = []
    made = []
    for i, (anchor, text) in enumerate(zip(anchors, texts, strict=True)):
        base = directions[i] if i < len(directions) else 0.0
        turns = sorted(range(16), key=lambda j: min(j, 16 - j))
        best, best_cost = None, np.inf
        for radius in (5.0, 12.0, 22.0, 36.0, 55.0):
            for j in turns:
                angle = base + j * np.pi / 8
                c, s_ = np.cos(angle), np.sin(angle)
                ha = "left" if c > 0.38 else ("right" if c < -0.38 else "center")
                va = "bottom" if s_ > 0.38 else ("top" if s_ < -0.38 else "center")
                colour = colours[i] if i < len(colours) else "k"
                leader = {"arrowstyle": "-", "color": colour, "lw": 0.6} if radius > 20 else None
                note = ax.annotate(text, anchor, xytext=(radius * c, radius * s_), textcoords="offset points",
                                   ha=ha, va=va, fontsize=fontsize, color=colour, arrowprops=leader,
                                   fontweight=weights[i] if i < len(weights) else "normal")
                note.update_positions(renderer)
                box = Text.get_window_extent(note, renderer)  # the text alone, not its leader line
                cost = sum(_overlap(box, other) for other in taken)
                cost += sum(1.0 for k, m in enumerate(marks) if k != i and box.contains(*m))
                inside = ((vertices[:, 0] > box.x0) & (vertices[:, 0] < box.x1) & (vertices[:, 1] > box.y0)
                          & (vertices[:, 1] < box.y1))
                cost += float(np.count_nonzero(inside)) + 0.01 * radius
                outside = max(frame.x0 - box.x0, 0) + max(box.x1 - frame.x1, 0) + max(frame.y0 - box.y0, 0) + max(
                    box.y1 - frame.y1, 0)
                cost += outside * 10.0
                if cost < best_cost:
                    if best is not None:
                        best[0].remove()
                    best, best_cost = (note, box), cost
                else:
                    note.remove()
                if best_cost <= 0.01 * radius:
                    break
            if best_cost <= 0.01 * radius:
                break
        taken.append(best[1])
        made.append(best[0])
    return made


def freeze_layout(fig) -> Figure:
    """Apply the layout once and keep it: labels placed in display space stay where they are
    when the figure is saved."""
    _renderer(fig)
    fig.set_layout_engine("none")
    return fig


def _dense(points: np.ndarray, spacing: float = 3.0) -> np.ndarray:
    """A polyline in display coordinates with extra vertices at most ``spacing`` pixels apart."""
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = max(int(np.hypot(*(b - a)) // spacing), 1)
        out.append(a + np.outer(np.arange(1, n + 1) / n, b - a))
    return np.concatenate(out)


def _overlap(a, b) -> float:
    """Overlapping area of two display boxes (pixels^2)."""
    width = min(a.x1, b.x1) - max(a.x0, b.x0)
    height = min(a.y1, b.y1) - max(a.y0, b.y0)
    return float(width * height) if width > 0 and height > 0 else 0.0


def _zero_level(result) -> float:
    summary = getattr(result, "summary", None)
    return summary.zero_level if summary is not None else 0.0


def argand(results: Sequence, orders: Sequence[int] = tuple(range(1, 9)), labels: Sequence[str] | None = None,
           ax=None) -> Figure:
    """Argand diagram of force harmonics: x the cosine, y the sine component, in N; labels "kR".

    A harmonic that is zero to the solver's accuracy (below ``summary.zero_level``) is
    neither drawn nor labelled; labels are placed so that none overlap. Without ``ax`` the
    figure takes the data's aspect ratio, so the equal-aspect axes fill it.
    """
    shown = [(i, k) for i, r in enumerate(results) for k in orders if r.harmonics.amplitude[k] > _zero_level(r)]
    c = np.array([0.0] + [results[i].harmonics.cos[k] for i, k in shown])
    s = np.array([0.0] + [results[i].harmonics.sin[k] for i, k in shown])
    span_x, span_y = max(np.ptp(c), 1e-300), max(np.ptp(s), 1e-300)
    margin = 0.12 * max(span_x, span_y)
    if ax is None:
        width = 9.0  # the axes get about 1.1 in less (tick labels), and 0.8 in go to the x label
        height = float(np.clip((width - 1.1) * (span_y + 2 * margin) / (span_x + 2 * margin), 2.5, 9.0)) + 0.8
        fig, ax = _axes(None, (width, height))
    else:
        fig = ax.figure
    ax.set(xlim=(c.min() - margin, c.max() + margin), ylim=(s.min() - margin, s.max() + margin))
    ax.set_aspect("equal")
    anchors, texts, colours, directions, weights = [], [], [], [], []
    for i, k in shown:
        h = results[i].harmonics
        colour = "k" if i == 0 else "0.45"
        ax.annotate("", xy=(h.cos[k], h.sin[k]), xytext=(0, 0),
                    arrowprops={"arrowstyle": "->", "color": colour, "lw": 1.2})
        anchors.append((h.cos[k], h.sin[k]))
        texts.append(f"{k}R")
        colours.append(colour)
        directions.append(float(np.arctan2(h.sin[k], h.cos[k])))
        weights.append("bold" if i == 0 else "normal")
    for i, _ in enumerate(results):
        ax.plot([], [], color="k" if i == 0 else "0.45", label=labels[i] if labels else None)
    ax.axhline(0, color="0.7", lw=0.6)
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set(xlabel=r"cosine component $F_{C,k}$ [N]", ylabel=r"sine component $F_{S,k}$ [N]")
    ax.grid(alpha=0.3)
    if labels:
        ax.legend(fontsize="small", loc="best")
    place_labels(ax, anchors, texts, colours, directions, weights=weights)
    return freeze_layout(fig)


def _loop_points(results: Sequence, k: int, closed: bool) -> tuple[np.ndarray, np.ndarray]:
    ends = [results[0]] if closed else []
    c = np.array([r.harmonics.cos[k] for r in list(results) + ends])
    s = np.array([r.harmonics.sin[k] for r in list(results) + ends])
    return c, s


def argand_loops(results: Sequence, orders: Sequence[int] = tuple(range(2, 9)), closed: bool = False,
                 ax=None, title: str | None = None, label: bool = True) -> Figure:
    """Argand loops of each harmonic over a sweep (the paper's Fig. 13), in N.

    ``closed`` joins the last point to the first, for a sweep over a full period of the
    swept parameter. A filled circle marks the first point of the sweep and an arrow the
    direction of the sweep; each loop's label sits outside its own curve (``label=False``
    leaves the labels to :func:`label_loops`, for figures of several panels).
    """
    fig, ax = _axes(ax, (7, 7))
    for k in orders:
        c, s = _loop_points(results, k, closed)
        (line,) = ax.plot(c, s, ".-", lw=1, ms=3, gid=f"{k}R")
        colour = line.get_color()
        ax.plot(c[0], s[0], "o", color=colour, ms=6)
        if len(c) > 2:
            ax.annotate("", xy=(c[2], s[2]), xytext=(c[0], s[0]),
                        arrowprops={"arrowstyle": "-|>", "color": colour, "lw": 1.5, "mutation_scale": 12})
    ax.plot([], [], "ko", ms=6, label=r"$\phi_X = 0$ (arrow: $\phi_X$ increasing)")
    ax.axhline(0, color="0.7", lw=0.6)
    ax.axvline(0, color="0.7", lw=0.6)
    ax.set(xlabel=r"cosine component $F_{C,k}$ [N]", ylabel=r"sine component $F_{S,k}$ [N]")
    if title:
        ax.set_title(title, fontsize=10)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(fontsize="x-small", loc="lower left")
    if label:
        label_loops(ax)
        freeze_layout(fig)
    return fig


def label_loops(ax) -> list:
    """Label the loops :func:`argand_loops` drew in ``ax``, each outside its own curve."""
    lines = [line for line in ax.get_lines() if (line.get_gid() or "").endswith("R")]
    curves = [(line.get_gid(), line.get_xdata() + 1j * line.get_ydata(), line.get_color()) for line in lines]
    centre = np.concatenate([z for _, z, _ in curves]).mean()
    anchors, texts, colours, directions = [], [], [], []
    for name, z, colour in curves:
        own = z.mean()
        # the point of the loop farthest out from the loop's own centre, on the side away
        # from the picture's centre: a label there does not sit on its own curve
        outward = (own - centre) if abs(own - centre) > 0 else 1.0
        score = np.real((z - own) * np.conj(outward)) / abs(outward) + 0.5 * np.abs(z - own)
        j = int(np.argmax(score))
        anchors.append((z[j].real, z[j].imag))
        texts.append(name)
        colours.append(colour)
        directions.append(float(np.angle(z[j] - own)) if abs(z[j] - own) > 0 else 0.0)
    return place_labels(ax, anchors, texts, colours, directions)


#: Line styles of the loop grids (Figs. 11-12): passive reference, main phase, +20 deg, -20 deg.
GRID_STYLES = [{"lw": 0.6, "color": "0.45"}, {"lw": 2.0}, {"ls": ":", "lw": 1.2}, {"ls": "--", "lw": 1.2}]


def loop_grid(cells: Mapping[tuple[int, float], Sequence], reference, domain: str = "velocity",
              rows: Sequence[float] = (0.0, 90.0, 180.0, 270.0), columns: Sequence[int] = (1, 2, 3),
              delta_deg: float = 20.0) -> Figure:
    """Grid of loops, columns the activity order, rows its phase (the paper's Figs. 11, 12).

    Each cell holds (main, +delta, -delta) results; thick solid, dotted and dashed, over
    the thin reference; everything scaled by the reference's maxima, axes shared. The key
    of the line styles is in the figure, so the image explains itself.
    """
    ref = _grid(reference)
    scale = (np.max(np.abs(ref[domain])), np.max(np.abs(ref["force"])))
    fig = Figure(figsize=(10, 11.5), layout="constrained")
    axes = fig.subplots(len(rows), len(columns), sharex=True, sharey=True, squeeze=False)
    for i, phi in enumerate(rows):
        for j, k in enumerate(columns):
            ax = axes[i, j]
            main, plus, minus = cells[(k, phi)]
            loops([reference, main, plus, minus], domain, scale=scale, ax=ax, styles=GRID_STYLES)
            ax.set_title(rf"{k}R, $\phi_X$ = {phi:.0f}$^\circ$", fontsize=9)
            if i < len(rows) - 1:
                ax.set_xlabel("")
            if j > 0:
                ax.set_ylabel("")
    names = [r"passive reference", r"$\phi_X$ (main)", rf"$\phi_X + {delta_deg:g}^\circ$",
             rf"$\phi_X - {delta_deg:g}^\circ$"]
    handles = [Line2D([], [], **({"color": "k"} | style)) for style in GRID_STYLES]
    fig.legend(handles, names, loc="outside lower center", ncol=4, fontsize="small", frameon=False)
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
    """One of Figs. 4-16 from its :class:`semidamp.paper.FigureData`."""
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
        pair = [r["nominal"], r["perturbed"]]
        loops(pair, "displacement", ["nominal", "perturbed"], styles, ax=left, displacement_unit="mm")
        loops(pair, "velocity", ["nominal", "perturbed"], styles, ax=right)
        work = "\n".join(rf"$W_{{PC}}$ {name} = {quantity(res.work_per_cycle, 'J')}"
                         for name, res in zip(("nominal", "perturbed"), pair, strict=True))
        left.text(0.97, 0.04, work, transform=left.transAxes, ha="right", va="bottom", fontsize=9,
                  bbox={"facecolor": "white", "edgecolor": "0.7", "alpha": 0.9})
        return fig
    if n == 9:
        return flow_balance([r["nominal"], r["perturbed"]], ["nominal (0)", "perturbed (ptb)"], marks=TABLE1_POINTS)
    if n == 10:
        return argand([r["nominal"], r["perturbed"]], labels=["nominal", "perturbed"])
    if n in (11, 12):
        cells = {key: [r[k] for k in keys] for key, keys in data.extra["cells"].items()}
        return loop_grid(cells, r["nominal"], "velocity" if n == 11 else "displacement")
    if n == 13:
        fig = Figure(figsize=(13, 6.8), layout="constrained")
        axes = fig.subplots(1, 2)
        for ax, convention in zip(axes, ("shift", "eq30"), strict=True):
            sweep = [r[key] for key in data.extra[convention]["keys"]]
            argand_loops(sweep, closed=convention == "shift", ax=ax, label=False,
                         title=f"{'a' if convention == 'shift' else 'b'}: {data.extra['readings'][convention]}")
        _renderer(fig)
        for ax in axes:
            label_loops(ax)
        return freeze_layout(fig)
    if n == 14:
        return _relief_figure(data)
    if n == 15:
        keys = list(r)
        g = _grid(r[keys[0]])
        scale = (np.max(np.abs(g["velocity"])), np.max(np.abs(g["force"])))
        fig = Figure(figsize=(12, 3.8), layout="constrained")
        axes = fig.subplots(1, len(keys), sharex=True, sharey=True)
        for ax, key, letter in zip(axes, keys, "abcd", strict=False):
            loops([r[key]], "velocity", scale=scale, ax=ax)
            case = r[key].case
            ax.set_title(rf"15{letter}: $p_0$ = {number(case.geometry.charge_pressure / 1e6)} MPa, "
                         rf"$\alpha$ = {case.fluid.air_fraction:g}", fontsize=10)
            if letter != "a":
                ax.set_ylabel("")
        return fig
    if n == 16:
        return _actuator_figure(data)
    raise ValueError(f"no paper figure {n}.")


def _relief_figure(data) -> Figure:
    """Fig. 14: force-velocity loops with and without relief valves, and the poppets' lift."""
    r = data.results
    fig = Figure(figsize=(12, 4.8), layout="constrained")
    left, right = fig.subplots(1, 2)
    # the static law last, on top: the poppets' loop follows it except where they ring
    styles = [{"color": "0.6", "lw": 1.0}, {"ls": "-", "color": "tab:red", "lw": 1.0},
              {"ls": "--", "color": "k", "lw": 1.4}]
    names = ["no relief valve", "relief poppets (dynamic)", "static relief law"]
    loops([r["relief-none"], r["relief-dynamic"], r["relief-static"]], "velocity", names, styles, ax=left)
    dynamic = _grid(r["relief-dynamic"])
    psi = np.degrees(dynamic["azimuth"])
    relief = r["relief-dynamic"].solution.model.relief
    static = _grid(r["relief-static"])
    law = relief.max_lift * np.clip((np.abs(static["pressure_difference"]) - relief.crack_pressure)
                                    / (relief.full_open_pressure - relief.crack_pressure), 0.0, 1.0)
    right.plot(psi, dynamic["lift_a"] * 1e3, color="tab:red", lw=1.0, label="poppet a (opens for $p_1 > p_2$)")
    right.plot(psi, dynamic["lift_b"] * 1e3, color="tab:blue", lw=1.0, label="poppet b (opens for $p_2 > p_1$)")
    right.plot(np.degrees(static["azimuth"]), law * 1e3, "--", color="k", lw=1.4, label="static law (both valves)")
    right.set(xlabel=AZIMUTH, ylabel="poppet lift [mm]", xlim=(0, 360), xticks=np.arange(0, 361, 45))
    right.grid(alpha=0.3)
    right.legend(fontsize="small", loc="upper right")
    return fig


def _actuator_figure(data) -> Figure:
    """Fig. 16: 2R and 3R of the Table 1 schedule through actuators, and what survives."""
    r = data.results
    fig = Figure(figsize=(12, 5.2), layout="constrained")
    left, right = fig.subplots(1, 2)
    keys = list(r)
    labels = {"nominal": "passive", "perturbed": "ideal valve"}
    markers = "osD^vx"
    for i, key in enumerate(keys):
        h = r[key].harmonics
        label = labels.get(key, key.removeprefix("actuator-").replace("Hz", " Hz actuator"))
        colour = f"C{i}"
        for k, fill in ((2, colour), (3, "none")):
            left.plot(h.cos[k], h.sin[k], markers[i % len(markers)], ms=8, mfc=fill, mec=colour,
                      label=f"{label}" if k == 2 else None)
            left.annotate(f"{k}R", (h.cos[k], h.sin[k]), xytext=(5, 4), textcoords="offset points", fontsize=8,
                          color=colour)
    left.axhline(0, color="0.7", lw=0.6)
    left.axvline(0, color="0.7", lw=0.6)
    left.set(xlabel=r"cosine component $F_{C,k}$ [N]", ylabel=r"sine component $F_{S,k}$ [N]",
             title="2R (filled) and 3R (open) of the force")
    left.set_aspect("equal", adjustable="datalim")
    left.grid(alpha=0.3)
    left.legend(fontsize="small")
    kept = data.extra["kept"]
    names = [k for k in kept if k != "perturbed"]
    x = np.arange(len(names))
    right.bar(x - 0.18, [100 * kept[k][0] for k in names], 0.36, label="2R gain kept", color="tab:blue")
    right.bar(x + 0.18, [100 * kept[k][1] for k in names], 0.36, label="3R reduction kept", color="tab:orange")
    right.axhline(100, color="k", lw=0.8, ls="--")
    right.set_xticks(x, [k.removeprefix("actuator-").replace("Hz", " Hz") for k in names])
    right.set(xlabel="actuator bandwidth", ylabel="of the ideal valve's effect [%]")
    right.grid(alpha=0.3, axis="y")
    right.legend(fontsize="small")
    return fig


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


def plot_rotor(result, points: int = POINTS) -> Figure:
    """The rotor at a glance: lag angle over azimuth, the damper's force-displacement loop, the
    hub's N_b/rev force as vectors (H and Y, cos and sin parts) and the Floquet multipliers on
    the unit circle with the lag mode marked."""
    g = result.solution.grid(points)
    psi = np.degrees(g["azimuth"])
    fig = Figure(figsize=(11, 8.5), layout="constrained")
    FigureCanvasAgg(fig)
    (lag, loop), (hub, floquet) = fig.subplots(2, 2)
    lag.plot(psi, np.degrees(g["lag_angle"]), color="C0")
    lag.set_xlabel("azimuth ψ [deg]")
    lag.set_ylabel("lag angle ζ [deg] (positive opposite to rotation)")
    lag.set_xticks(np.arange(0, 361, 90))
    lag.set_xlim(0, 360)
    lag.grid(alpha=0.3)
    loop.plot(1e3 * g["displacement"], 1e-3 * g["force"], color="C1")
    loop.set_xlabel("damper displacement y_P = d_a ζ [mm]")
    loop.set_ylabel("damper force F_D [kN]")
    damper = result.damper
    loop.set_title(f"W_PC = {quantity(damper.work_per_cycle, 'J')}, peak {quantity(damper.peak_force, 'N')}")
    loop.grid(alpha=0.3)
    blades = result.rotor.blades
    entry = next((h for h in result.hub_forces if h["order"] == blades), None)
    if entry is not None:
        for name, colour in (("H", "C2"), ("Y", "C3")):
            c, s = entry[f"{name}_cos"], entry[f"{name}_sin"]
            hub.annotate("", xy=(c, s), xytext=(0, 0), arrowprops={"arrowstyle": "->", "color": colour, "lw": 2})
            hub.plot([c], [s], "o", color=colour, label=f"{name}: {quantity(float(np.hypot(c, s)), 'N')}")
        reach = 1.2 * max(1e-9, max(abs(entry[k]) for k in ("H_cos", "H_sin", "Y_cos", "Y_sin")))
        hub.set_xlim(-reach, reach)
        hub.set_ylim(-reach, reach)
        hub.legend(loc="upper left")
    hub.set_aspect("equal")
    hub.axhline(0, color="0.6", lw=0.8)
    hub.axvline(0, color="0.6", lw=0.8)
    hub.set_xlabel(f"{blades}/rev cos part [N]")
    hub.set_ylabel(f"{blades}/rev sin part [N]")
    hub.set_title(f"fixed-frame in-plane hub force, {blades}/rev")
    theta = np.linspace(0, 2 * np.pi, 361)
    floquet.plot(np.cos(theta), np.sin(theta), color="0.6", lw=0.8)
    multipliers = np.array(result.solution.report.floquet_multipliers, dtype=float).reshape(-1, 2)
    floquet.plot(multipliers[:, 0], multipliers[:, 1], "x", color="C0", label="Floquet multipliers")
    mode = result.lag_mode
    floquet.plot([mode.multiplier.real, mode.multiplier.real], [mode.multiplier.imag, -mode.multiplier.imag], "o",
                 mfc="none", color="C3", ms=10,
                 label=f"lag mode: damping {100 * mode.damping_ratio:.2f} %, {mode.frequency_per_rev:.3f}/rev")
    floquet.set_aspect("equal")
    floquet.set_xlim(-1.15, 1.15)
    floquet.set_ylim(-1.15, 1.15)
    floquet.set_xlabel("Re λ")
    floquet.set_ylabel("Im λ")
    floquet.set_title("Floquet multipliers (|λ| < 1: stable)")
    floquet.legend(loc="lower left", fontsize="small")
    fig.suptitle(f"{result.case.name}: {result.solution.model.describe()}")
    return fig


def plot_control(history) -> Figure:
    """A closed-loop HHC history: the objective (log scale), the schedule and the lag damping
    ratio against the update, with the flight-condition changes marked."""
    fig = Figure(figsize=(9, 8), layout="constrained")
    FigureCanvasAgg(fig)
    objective, design, damping = fig.subplots(3, 1, sharex=True)
    update = history["update"].values
    objective.semilogy(update, history["objective"].values, "o-", color="C0")
    objective.set_ylabel(f"objective: {history.attrs['objective']} [N²]")
    for name in history["parameter"].values:
        design.plot(update, history["design"].sel(parameter=name).values, "o-", label=str(name))
    design.set_ylabel("schedule coefficient [-]")
    design.legend(ncol=4, fontsize="small")
    damping.plot(update, 100 * history["lag_damping_ratio"].values, "o-", color="C3", label="lag damping")
    floor = history.attrs.get("lag_damping_min")
    if floor is not None and np.isfinite(floor):
        damping.axhline(100 * floor, color="C3", ls="--", label="floor")
    damping.set_ylabel("lag damping ratio [%]")
    damping.set_xlabel(f"update (every {history.attrs['wait_revolutions']} revolutions)")
    damping.legend(fontsize="small")
    changes = np.flatnonzero(np.diff(history["flight_condition"].values)) + 1
    for ax in (objective, design, damping):
        ax.grid(alpha=0.3)
        for k in changes:
            ax.axvline(update[k], color="0.5", ls=":")
    fig.suptitle(f"semi-active HHC, {history.attrs['estimation']} T-matrix, relaxation "
                 f"{history.attrs['relaxation']:g}")
    return fig


def plot_fit_test(fit_result, test: int, points: int = POINTS) -> Figure:
    """One test of a fit (:func:`semidamp.studies.fit.fit`): the measured cycle (points) against
    the fitted model (lines) as force-displacement and force-velocity loops, and the force
    residual over azimuth with the record's cycle-to-cycle scatter."""
    problem = fit_result.problem
    record = problem.tests[test].record
    result = fit_result.results[test]
    g = result.solution.grid(points)
    mean, cos, sin = record.stroke()
    k = np.arange(1, cos.size + 1)
    psi = record.azimuth
    rate = np.sum(k[:, None] * (sin[:, None] * np.cos(np.outer(k, psi)) - cos[:, None] * np.sin(np.outer(k, psi))),
                  axis=0)
    measured_velocity = 2.0 * np.pi * record.frequency * rate  # the stroke's series, differentiated
    residual = fit_result.forces[test] - record.force
    fig = Figure(figsize=(12, 4.2), layout="constrained")
    ax_x, ax_v, ax_r = fig.subplots(1, 3)
    style = {"s": 6, "color": "0.45", "label": "measured", "zorder": 1}
    ax_x.scatter(1e3 * record.displacement, record.force, **style)
    ax_x.plot(1e3 * g["displacement"], g["force"], color="C0", label="fitted", zorder=2)
    ax_x.set(xlabel=DISPLACEMENT_MM, ylabel=FORCE, title="force-displacement")
    ax_v.scatter(measured_velocity, record.force, **style)
    ax_v.plot(g["velocity"], g["force"], color="C0", label="fitted", zorder=2)
    ax_v.set(xlabel=VELOCITY, ylabel=FORCE, title="force-velocity")
    order = np.argsort(psi)
    ax_r.plot(np.degrees(psi[order]), residual[order], color="C3", lw=1.0)
    if record.force_scatter > 0.0:
        ax_r.axhspan(-record.force_scatter, record.force_scatter, color="0.85", label="cycle-to-cycle scatter")
        ax_r.legend(loc="upper right", fontsize=8)
    ax_r.axhline(0.0, color="0.3", lw=0.6)
    ax_r.set(xlabel=AZIMUTH, ylabel=r"fitted $-$ measured force [N]", xlim=(0, 360), title="residual")
    ax_r.set_xticks(np.arange(0, 361, 90))
    for ax in (ax_x, ax_v):
        ax.grid(alpha=0.3)
        ax.legend(loc="upper left", fontsize=8)
    ax_r.grid(alpha=0.3)
    rms = float(np.sqrt(np.mean(residual ** 2)))
    fig.suptitle(f"{record.name} at {record.frequency:.4g} Hz: rms error {rms:.4g} N "
                 f"({100 * rms / np.max(np.abs(record.force)):.2f} % of the peak)")
    return fig
