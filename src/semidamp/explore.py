"""``semidamp explore``: design a valve schedule by hand, in the browser, live.

A Bokeh server application on 127.0.0.1: the controls (schedule family and its harmonics
or control points, valve opening, compressibility or air fraction, stroke, and for a rotor
case the lag-moment harmonics) change a case mapping; each change solves the periodic state
on the compiled path and updates the views (force and opening over azimuth as the paper's
Fig. 7, the loops of Figs. 8-9 with the passive loop behind, the force harmonics as bars and on
an Argand diagram as Fig. 10, the numbers, and for a rotor the hub's N_b/rev vector and the
lag damping). Bokeh serves its own JavaScript and CSS, so the page needs no internet.

The computing part (:class:`Controls`, :func:`case_mapping`, :func:`evaluate`) knows nothing
of Bokeh; :func:`build_document` lays out the page, :func:`serve` runs it.
"""

from __future__ import annotations

import base64
import copy
import io
import math
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from semidamp.cases import SCHEMA, load_case
from semidamp.errors import ConvergenceError, InputError

FAMILIES = {"passive": "passive (constant opening)", "harmonic": "harmonic (Eq. 30)",
            "multiharmonic": "multiharmonic (cos/sin, orders 1-6)", "piecewise": "piecewise (control points)"}
ORDERS = 6  # multiharmonic orders on the page
PIECEWISE_DEG = tuple(range(0, 361, 45))  # control points; the one at 360 deg repeats the one at 0
LAG_ORDERS = 4  # lag-moment harmonics on the page for a rotor case
HARMONICS = 8
#: An axis is re-ranged only when the data leave it or fill less than this fraction of it.
RANGE_FILL = 0.6
POINTS = 181  # 2 deg: smooth curves, and a redraw the browser does in a few ms
BETA_UNIT = 1e-9  # the compressibility control is in 1e-9 1/Pa


@dataclass
class Controls:
    """The page's values in the page's units (mm, Hz, deg, 1e-9 1/Pa, %, N m)."""

    family: str = "passive"
    order: int = 3
    amplitude: float = 0.0  # X_V of Eq. 30, normalized
    phase_deg: float = 0.0
    cos: list[float] = field(default_factory=lambda: [0.0] * ORDERS)
    sin: list[float] = field(default_factory=lambda: [0.0] * ORDERS)
    points: list[float] = field(default_factory=lambda: [0.0] * (len(PIECEWISE_DEG) - 1))
    opening_mm: float | None = None  # None: the valve has no opening key
    compressibility: float = 1.39  # 1e-9 1/Pa
    air_percent: float | None = None  # None: single-state damper (no air)
    stroke_mm: float | None = None  # None: not a harmonic stroke (a rotor, or a sampled record)
    frequency_hz: float | None = None
    lag_cos: list[float] | None = None  # N m, orders 1..LAG_ORDERS, rotor cases only
    lag_sin: list[float] | None = None
    note: str = ""  # why the page starts passive although the case has a schedule


def controls_from_case(mapping: Mapping[str, Any], schedule: bool = False) -> Controls:
    """The controls of a base case: its valve schedule when ``schedule`` and the page has
    controls for it (Eq. 30 harmonic, normalized multiharmonic up to order 6, piecewise on the
    page's 45 deg grid), else passive."""
    spec = load_case(copy.deepcopy(dict(mapping))).mapping

    def value(table, key):
        given = spec.get(table, {}).get(key)
        return SCHEMA[table][key].default if given is None else given

    valve_kind = value("valve", "kind")
    fluid = spec.get("fluid", {})
    beta = 1.0 / fluid["bulk_modulus"] if "bulk_modulus" in fluid else value("fluid", "compressibility")
    controls = Controls(compressibility=beta / BETA_UNIT)
    if valve_kind in ("slot", "orifice"):
        controls.opening_mm = 1e3 * value("valve", "opening")
    if value("damper", "model") == "two-chamber":
        controls.air_percent = 100.0 * value("fluid", "air_fraction")
    if is_rotor(spec):
        lag = spec.get("rotor.lag_moment")
        if lag is None:
            from semidamp.models.rotor import DEFAULT_LAG_MOMENT

            cos, sin = list(DEFAULT_LAG_MOMENT.cos), list(DEFAULT_LAG_MOMENT.sin)
        else:
            cos, sin = list(lag.get("cos", [])), list(lag.get("sin", []))
        controls.lag_cos = [float(c) for c in (cos + [0.0] * LAG_ORDERS)[:LAG_ORDERS]]
        controls.lag_sin = [float(s) for s in (sin + [0.0] * LAG_ORDERS)[:LAG_ORDERS]]
    elif value("excitation", "kind") == "harmonic":
        controls.stroke_mm = 1e3 * value("excitation", "amplitude")
        controls.frequency_hz = float(value("excitation", "frequency"))
    if schedule:
        _schedule_controls(controls, spec.get("activity", {}))
    return controls


def _schedule_controls(controls: Controls, activity: Mapping[str, Any]) -> None:
    """Set the schedule controls from a case's [activity], where the page can show it."""
    kind = activity.get("kind", "constant")
    if kind == "harmonic" and activity.get("phase_convention", "eq30") == "eq30":
        controls.family, controls.order = "harmonic", int(activity["order"])
        controls.amplitude, controls.phase_deg = float(activity["amplitude"]), float(activity.get("phase_deg", 0.0))
    elif (kind == "multiharmonic" and activity.get("form", "normalized") == "normalized" and "amplitude" not in activity
          and max(len(activity.get("cos", [])), len(activity.get("sin", []))) <= ORDERS):
        controls.family = "multiharmonic"
        controls.cos = [float(c) for c in (list(activity.get("cos", [])) + [0.0] * ORDERS)[:ORDERS]]
        controls.sin = [float(c) for c in (list(activity.get("sin", [])) + [0.0] * ORDERS)[:ORDERS]]
    elif kind == "piecewise" and [float(a) for a in activity["azimuth_deg"]] == [float(a) for a in PIECEWISE_DEG]:
        controls.family = "piecewise"
        controls.points = [float(v) for v in activity["perturbation"][:-1]]
    elif kind != "constant":
        controls.note = (f"The case's valve schedule (activity.kind = '{kind}', as given) has no controls on this "
                         "page (they are: Eq. 30 harmonic, normalized cos/sin of orders 1-6, piecewise at every "
                         "45 deg); the page starts from the passive case.")


def case_mapping(base: Mapping[str, Any], controls: Controls) -> dict:
    """The case mapping the controls describe: the base case with its activity, valve opening,
    fluid, stroke and lag moment replaced (SI units, as a case file has them)."""
    mapping = copy.deepcopy(dict(base))
    family = controls.family
    if family not in FAMILIES:
        raise InputError(f"schedule family '{family}' is unknown; allowed: {', '.join(FAMILIES)}.")
    parameter = mapping.get("activity", {}).get("parameter")
    if family == "passive":
        activity: dict[str, Any] = {"kind": "constant"}
    elif family == "harmonic":
        activity = {"kind": "harmonic", "order": int(controls.order), "amplitude": float(controls.amplitude),
                    "phase_deg": float(controls.phase_deg)}
    elif family == "multiharmonic":
        activity = {"kind": "multiharmonic", "cos": [float(c) for c in controls.cos],
                    "sin": [float(s) for s in controls.sin]}
    else:
        points = [float(p) for p in controls.points]
        activity = {"kind": "piecewise", "azimuth_deg": [float(a) for a in PIECEWISE_DEG],
                    "perturbation": points + points[:1]}
    if parameter:
        activity["parameter"] = parameter
    mapping["activity"] = activity
    if controls.opening_mm is not None:
        mapping.setdefault("valve", {})["opening"] = 1e-3 * float(controls.opening_mm)
    fluid = mapping.setdefault("fluid", {})
    fluid.pop("bulk_modulus", None)
    fluid["compressibility"] = float(controls.compressibility) * BETA_UNIT
    if controls.air_percent is not None:
        fluid["air_fraction"] = 1e-2 * float(controls.air_percent)
    if controls.stroke_mm is not None:
        mapping["excitation"] = {"kind": "harmonic", "amplitude": 1e-3 * float(controls.stroke_mm),
                                 "frequency": float(controls.frequency_hz)}
    if controls.lag_cos is not None:
        from semidamp.models.rotor import DEFAULT_LAG_MOMENT

        rotor = mapping.setdefault("rotor", {})
        lag = rotor.pop("lag_moment", None) or mapping.pop("rotor.lag_moment", None)
        if lag is None:  # the reference rotor's lag moment, as the case has it by default
            lag = {"mean": DEFAULT_LAG_MOMENT.mean, "cos": list(DEFAULT_LAG_MOMENT.cos),
                   "sin": list(DEFAULT_LAG_MOMENT.sin)}
        lag = dict(lag)
        for key, values in (("cos", controls.lag_cos), ("sin", controls.lag_sin)):
            beyond = list(lag.get(key, []))[LAG_ORDERS:]  # orders the page has no control for stay
            lag[key] = [float(v) for v in values] + beyond
        rotor["lag_moment"] = lag
    return mapping


def is_rotor(mapping: Mapping[str, Any]) -> bool:
    return any(t == "rotor" or t.startswith("rotor.") for t in mapping)


@dataclass
class View:
    """What the page shows of one solution (SI units; azimuth in deg)."""

    azimuth_deg: np.ndarray
    force: np.ndarray
    opening: np.ndarray  # the valve's normalized opening command p_bar(psi)
    velocity: np.ndarray
    displacement: np.ndarray
    harmonics_cos: np.ndarray
    harmonics_sin: np.ndarray
    peak_force: float
    work_per_cycle: float
    energy_residual: float
    iterations: int
    solve_ms: float
    message: str
    hub: dict | None = None  # the N_b/rev hub force: order, H_cos, H_sin, Y_cos, Y_sin
    lag_damping_ratio: float | None = None
    result: Any = None

    @property
    def harmonics_amplitude(self) -> np.ndarray:
        return np.hypot(self.harmonics_cos, self.harmonics_sin)


def evaluate(mapping: Mapping[str, Any]) -> View:
    """Solve the case and collect the views' data; a bad case raises InputError, a solver that
    fails ConvergenceError (both with the message the page shows)."""
    from semidamp.api import solve
    from semidamp.rotor import solve_rotor

    case = load_case(copy.deepcopy(dict(mapping)), name="explore")
    start = time.perf_counter()
    result = solve_rotor(case) if case.rotor is not None else solve(case)
    grid = result.grid(POINTS)
    summary = result.damper if case.rotor is not None else result.summary
    elapsed = 1e3 * (time.perf_counter() - start)
    report = result.solution.report
    psi = grid["azimuth"]
    view = View(np.degrees(psi), grid["force"], np.asarray(case.valve.activity.value(psi), dtype=float),
                grid["velocity"], grid["displacement"], np.asarray(summary.harmonics.cos[:HARMONICS + 1]),
                np.asarray(summary.harmonics.sin[:HARMONICS + 1]), float(summary.peak_force),
                float(summary.work_per_cycle), float(summary.energy["relative_residual"]) if hasattr(
                    summary, "energy") else float(result.energy["relative_residual"]),
                int(report.iterations), elapsed, report.message, result=result)
    if case.rotor is not None:
        blades = case.rotor.blades
        view.hub = next((h for h in result.hub_forces if h["order"] == blades), None)
        view.lag_damping_ratio = float(result.lag_mode.damping_ratio)
    return view


def figure_bytes(view: View, fmt: str) -> bytes:
    """The current solution as the command line draws it (``semidamp solve --plot``), PNG or SVG."""
    buffer = io.BytesIO()
    view.result.plot().savefig(buffer, format=fmt, dpi=120)
    return buffer.getvalue()


def case_text(mapping: Mapping[str, Any]) -> str:
    """The case as a case file (TOML) that ``semidamp solve`` reproduces exactly."""
    import tomli_w

    return "# written by semidamp explore\n" + tomli_w.dumps(_toml_ready(mapping))


def _toml_ready(mapping: Mapping[str, Any]) -> dict:
    """Flat sub-tables ("rotor.lag_moment") nested as TOML has them."""
    out: dict[str, Any] = {}
    for table, content in mapping.items():
        if "." in table and table != "rotor.blade":
            outer, inner = table.split(".", 1)
            out.setdefault(outer, {})[inner] = copy.deepcopy(content)
        elif table == "rotor.blade":
            out.setdefault("rotor", {})["blade"] = copy.deepcopy(content)
        else:
            out.setdefault(table, {}).update(copy.deepcopy(content))
    return out


# ----------------------------------------------------------------------------------------------
# The page (Bokeh)

_DOWNLOAD_JS = """
const data = source.data;
if (!data.name || data.name.length === 0) { return; }
const bytes = Uint8Array.from(atob(data.content[0]), c => c.charCodeAt(0));
const blob = new Blob([bytes], {type: data.mime[0]});
const link = document.createElement("a");
link.href = URL.createObjectURL(blob);
link.download = data.name[0];
document.body.appendChild(link);
link.click();
setTimeout(() => { URL.revokeObjectURL(link.href); link.remove(); }, 1000);
"""

PASSIVE_COLOUR = "#9a9a9a"
CURRENT_COLOUR = "#1f77b4"


def _numbers_html(view: View | None, passive: View) -> str:
    def row(label, quantity, value, unit, reference=None):
        ref = "" if reference is None else f'<td class="passive">{reference}</td>'
        return (f'<tr><th>{label}</th><td class="value" data-quantity="{quantity}">{value}</td><td>{unit}</td>'
                f"{ref}</tr>")

    if view is None:
        return "<p>no solution yet</p>"
    rows = [row("peak force", "peak_force", f"{view.peak_force:.6g}", "N", f"{passive.peak_force:.6g}"),
            row("work per cycle W_PC", "work_per_cycle", f"{view.work_per_cycle:.6g}", "J",
                f"{passive.work_per_cycle:.6g}"),
            row("energy residual", "energy_residual", f"{view.energy_residual:.1e}", ""),
            row("solver iterations", "iterations", f"{view.iterations}", ""),
            row("solve time", "solve_ms", f"{view.solve_ms:.1f}", "ms")]
    if view.hub is not None:
        amplitude = math.hypot(math.hypot(view.hub["H_cos"], view.hub["H_sin"]),
                               math.hypot(view.hub["Y_cos"], view.hub["Y_sin"]))
        rows.append(row(f"hub {view.hub['order']}/rev force", "hub_force", f"{amplitude:.6g}", "N",
                        f"{_hub_amplitude(passive):.6g}"))
        rows.append(row("lag damping ratio", "lag_damping_ratio", f"{100 * view.lag_damping_ratio:.4g}", "%",
                        f"{100 * passive.lag_damping_ratio:.4g}"))
    return ('<table class="numbers"><tr><th></th><th>current</th><th></th><th>passive</th></tr>'
            + "".join(rows) + "</table>")


def nice_bounds(low: float, high: float) -> tuple[float, float]:
    """[low, high] padded by 8 % and rounded outwards to a round step (a tenth of the span's
    decade), so that small changes of the data leave the axes alone."""
    span = high - low
    if not span > 0.0:
        span = max(abs(high), 1.0)
        low, high = low - 0.5 * span, high + 0.5 * span
    low, high = low - 0.08 * (high - low), high + 0.08 * (high - low)
    step = 10.0 ** math.floor(math.log10(high - low)) / 10.0
    return math.floor(low / step) * step, math.ceil(high / step) * step


def _hub_amplitude(view: View) -> float:
    h = view.hub or {"H_cos": 0.0, "H_sin": 0.0, "Y_cos": 0.0, "Y_sin": 0.0}
    return math.hypot(math.hypot(h["H_cos"], h["H_sin"]), math.hypot(h["Y_cos"], h["Y_sin"]))


class Explorer:
    """One browser session's page: its controls, views and callbacks."""

    def __init__(self, doc, base: Mapping[str, Any]) -> None:
        from bokeh.models import ColumnDataSource

        self.doc = doc
        self.base = copy.deepcopy(dict(base))
        self.initial = controls_from_case(self.base)  # what reset returns to: the passive case
        self.controls = controls_from_case(self.base, schedule=True)  # the case's own schedule, if the page has it
        self.passive = evaluate(case_mapping(self.base, self.initial))
        self.view: View | None = None
        self.busy = False  # set while reset() moves the widgets: one solve at its end, not one per widget
        self.curve = ColumnDataSource(self._curve_data(self.passive))
        self.passive_curve = ColumnDataSource(self._curve_data(self.passive))
        # one source for the bars and the Argand points: one message to the browser per redraw
        self.harmonics = ColumnDataSource(self._harmonic_data(self.passive))
        self.hub = ColumnDataSource(self._hub_data(self.passive))
        self.download = ColumnDataSource({"name": [], "content": [], "mime": []})
        self.widgets: dict[str, Any] = {}
        self._build()
        self.update()

    # -- data for the sources
    @staticmethod
    def _curve_data(view: View) -> dict:
        return {"azimuth": view.azimuth_deg, "force": view.force, "opening": view.opening,
                "velocity": view.velocity, "displacement_mm": 1e3 * view.displacement}

    def _harmonic_data(self, view: View) -> dict:
        """Orders 0..8: amplitudes for the bars, and F_C,k, F_S,k for the Argand points (order 0,
        the mean, is not a point of the Argand diagram: NaN there)."""
        orders = np.arange(view.harmonics_cos.size)
        mean_free = orders > 0
        return {"order": [str(k) for k in orders], "current": view.harmonics_amplitude,
                "passive": self.passive.harmonics_amplitude,
                "cos": np.where(mean_free, view.harmonics_cos, np.nan),
                "sin": np.where(mean_free, view.harmonics_sin, np.nan),
                "passive_cos": np.where(mean_free, self.passive.harmonics_cos, np.nan),
                "passive_sin": np.where(mean_free, self.passive.harmonics_sin, np.nan),
                "label": ["" if k == 0 else f"{k}R" for k in orders]}

    @staticmethod
    def _hub_data(view: View) -> dict:
        h = view.hub or {"H_cos": 0.0, "H_sin": 0.0, "Y_cos": 0.0, "Y_sin": 0.0}
        return {"x0": [0.0, 0.0], "y0": [0.0, 0.0], "x1": [h["H_cos"], h["Y_cos"]], "y1": [h["H_sin"], h["Y_sin"]],
                "name": ["H", "Y"], "colour": ["#d62728", "#2ca02c"]}

    # -- layout
    def _slider(self, name, title, start, end, step, value, column):
        from bokeh.models import Slider

        slider = Slider(title=title, start=start, end=end, step=step, value=value, name=name,
                        sizing_mode="stretch_width", css_classes=[f"sd-{name}"])
        slider.on_change("value", lambda attr, old, new, name=name: self.changed(name, new))
        self.widgets[name] = slider
        column.append(slider)
        return slider

    def _build(self) -> None:
        from bokeh.layouts import column, row
        from bokeh.models import Button, CustomJS, Div, HoverTool, LabelSet, LinearAxis, Range1d, Segment, Select
        from bokeh.plotting import figure

        c = self.controls
        family = Select(title="valve schedule", value=c.family, options=list(FAMILIES.items()), name="family",
                        sizing_mode="stretch_width", css_classes=["sd-family"])
        family.on_change("value", lambda attr, old, new: self.changed("family", new))
        self.widgets["family"] = family
        harmonic, multi, piecewise, common, lag = [], [], [], [], []
        self._slider("order", "order k of the schedule [-]", 1, 6, 1, c.order, harmonic)
        self._slider("amplitude", "amplitude X_V of the opening [-]", 0.0, 1.5, 0.01, c.amplitude, harmonic)
        self._slider("phase_deg", "phase phi_X [deg]", -180.0, 180.0, 1.0, c.phase_deg, harmonic)
        for k in range(1, ORDERS + 1):
            self._slider(f"cos{k}", f"cos {k}psi coefficient [-]", -0.5, 0.5, 0.01, c.cos[k - 1], multi)
            self._slider(f"sin{k}", f"sin {k}psi coefficient [-]", -0.5, 0.5, 0.01, c.sin[k - 1], multi)
        for j, azimuth in enumerate(PIECEWISE_DEG[:-1]):
            self._slider(f"point{j}", f"opening change at {azimuth} deg [-]", -0.9, 1.5, 0.01, c.points[j], piecewise)
        if c.opening_mm is not None:
            self._slider("opening_mm", "valve opening x_V [mm]", 0.2, max(10.0, 3 * c.opening_mm), 0.01,
                         c.opening_mm, common)
        self._slider("compressibility", "compressibility beta [1e-9 1/Pa]", 0.05, 50.0, 0.01, c.compressibility,
                     common)
        if c.air_percent is not None:
            self._slider("air_percent", "air fraction at p_atm [%]", 0.0, 10.0, 0.01, c.air_percent, common)
        if c.stroke_mm is not None:
            self._slider("stroke_mm", "stroke amplitude [mm]", 0.5, 40.0, 0.1, c.stroke_mm, common)
            self._slider("frequency_hz", "stroke frequency [Hz]", 0.5, 20.0, 0.05, c.frequency_hz, common)
        if c.lag_cos is not None:
            span = max(5000.0, 3 * max(abs(v) for v in c.lag_cos + c.lag_sin))
            for k in range(1, LAG_ORDERS + 1):
                self._slider(f"lag_cos{k}", f"lag moment cos {k}psi [N m]", -span, span, span / 500,
                             c.lag_cos[k - 1], lag)
                self._slider(f"lag_sin{k}", f"lag moment sin {k}psi [N m]", -span, span, span / 500,
                             c.lag_sin[k - 1], lag)
        self.panels = {"harmonic": column(*harmonic, sizing_mode="stretch_width"),
                       "multiharmonic": column(*multi, sizing_mode="stretch_width"),
                       "piecewise": column(*piecewise, sizing_mode="stretch_width")}
        reset = Button(label="reset to the passive case", name="reset", css_classes=["sd-reset"], button_type="warning")
        reset.on_click(self.reset)
        export_case = Button(label="export case (TOML)", name="export_case", css_classes=["sd-export_case"])
        export_case.on_click(lambda: self.export("case"))
        export_png = Button(label="figure PNG", name="export_png", css_classes=["sd-export_png"])
        export_png.on_click(lambda: self.export("png"))
        export_svg = Button(label="figure SVG", name="export_svg", css_classes=["sd-export_svg"])
        export_svg.on_click(lambda: self.export("svg"))
        self.download.js_on_change("data", CustomJS(args={"source": self.download}, code=_DOWNLOAD_JS))
        self.error = Div(text="", name="error", visible=False, css_classes=["sd-error"],
                         styles={"color": "#b00020", "font-weight": "bold"},
                         sizing_mode="stretch_width")
        # a fixed size: new numbers then redraw the table without laying out the whole page again
        self.numbers = Div(text="", name="numbers", width=340, height=230, css_classes=["sd-numbers"])
        notice = Div(text=self.controls.note, visible=bool(self.controls.note), css_classes=["sd-notice"],
                     styles={"color": "#555555"}, sizing_mode="stretch_width")

        # ranges set by the server with the data, in round steps: the browser then neither
        # re-ranges (and sends the ranges back) nor re-lays out the axes on every change
        self.ranges = {name: Range1d(0.0, 1.0) for name in ("force", "velocity", "displacement_mm", "amplitude",
                                                             "cos", "sin", "hub_x", "hub_y")}
        history = figure(title="damper force and valve opening over azimuth (Fig. 7)", height=300,
                         sizing_mode="stretch_width", x_range=(0, 360), y_range=self.ranges["force"],
                         x_axis_label="azimuth psi [deg]",
                         y_axis_label="damper force F_D [N]", tools="pan,wheel_zoom,box_zoom,reset,save")
        history.line("azimuth", "force", source=self.passive_curve, color=PASSIVE_COLOUR, line_dash="dashed",
                     legend_label="passive")
        history.line("azimuth", "force", source=self.curve, color=CURRENT_COLOUR, line_width=2,
                     legend_label="F_D")
        history.extra_y_ranges = {"opening": Range1d(0.0, 2.0)}
        history.add_layout(LinearAxis(y_range_name="opening", axis_label="normalized opening p_bar [-]"), "right")
        history.line("azimuth", "opening", source=self.curve, y_range_name="opening", color="#ff7f0e",
                     legend_label="opening")
        history.xaxis.ticker = list(range(0, 361, 45))
        history.legend.location = "top_right"
        self.opening_range = history.extra_y_ranges["opening"]
        loops = []
        for x, label, title in (("velocity", "piston velocity [m/s]", "force-velocity loop (Fig. 8)"),
                                ("displacement_mm", "piston displacement [mm]", "force-displacement loop (Fig. 9)")):
            fig = figure(title=title, height=300, sizing_mode="stretch_width", x_axis_label=label,
                         x_range=self.ranges[x], y_range=self.ranges["force"],
                         y_axis_label="damper force F_D [N]", tools="pan,wheel_zoom,box_zoom,reset,save")
            fig.line(x, "force", source=self.passive_curve, color=PASSIVE_COLOUR, line_dash="dashed",
                     legend_label="passive")
            fig.line(x, "force", source=self.curve, color=CURRENT_COLOUR, line_width=2, legend_label="current")
            fig.legend.location = "top_left"
            loops.append(fig)
        bars = figure(title="force harmonics", height=300, sizing_mode="stretch_width",
                      x_range=[str(k) for k in range(HARMONICS + 1)], y_range=self.ranges["amplitude"],
                      x_axis_label="order k [per rev]",
                      y_axis_label="amplitude |F_k| [N]", tools="save,reset")
        bars.vbar(x="order", top="passive", source=self.harmonics, width=0.8, color=PASSIVE_COLOUR, alpha=0.5,
                  legend_label="passive")
        bars.vbar(x="order", top="current", source=self.harmonics, width=0.45, color=CURRENT_COLOUR,
                  legend_label="current")
        bars.add_tools(HoverTool(tooltips=[("order", "@order"), ("current", "@current{0.0} N"),
                                           ("passive", "@passive{0.0} N")]))
        argand = figure(title="harmonics on the Argand plane (Fig. 10): filled current, open passive", height=300,
                        sizing_mode="stretch_width",
                        x_axis_label="F_C,k [N]", y_axis_label="F_S,k [N]", x_range=self.ranges["cos"],
                        y_range=self.ranges["sin"], tools="pan,wheel_zoom,box_zoom,reset,save")
        argand.scatter("passive_cos", "passive_sin", source=self.harmonics, marker="circle", size=8, fill_color=None,
                       line_color=PASSIVE_COLOUR)
        argand.scatter("cos", "sin", source=self.harmonics, marker="circle", size=8, color=CURRENT_COLOUR)
        argand.add_layout(LabelSet(x="cos", y="sin", text="label", source=self.harmonics, x_offset=5, y_offset=3,
                                   text_font_size="9pt"))
        views = [history, row(*loops, sizing_mode="stretch_width"), row(bars, argand, sizing_mode="stretch_width")]
        if c.lag_cos is not None:
            hub = figure(title="hub N_b/rev force: H longitudinal, Y lateral (fixed frame)", height=300, width=380,
                         x_axis_label="cos part [N]", y_axis_label="sin part [N]", x_range=self.ranges["hub_x"],
                         y_range=self.ranges["hub_y"], tools="pan,wheel_zoom,reset,save")
            hub.add_glyph(self.hub, Segment(x0="x0", y0="y0", x1="x1", y1="y1", line_color="colour",
                                            line_width=3))
            hub.scatter("x1", "y1", source=self.hub, color="colour", size=8)
            hub.add_layout(LabelSet(x="x1", y="y1", text="name", source=self.hub, x_offset=6, y_offset=4,
                                    text_font_size="9pt"))
            views.append(hub)
        exports = row(export_case, export_png, export_svg)
        left = column(Div(text="<h2>semidamp explore</h2>"), notice, family, self.panels["harmonic"],
                      self.panels["multiharmonic"], self.panels["piecewise"], *common, *lag, reset, exports,
                      self.error, self.numbers, width=360)
        self.doc.add_root(row(left, column(*views, sizing_mode="stretch_width"), sizing_mode="stretch_width"))
        self.doc.add_root(self.download)  # not drawn; a root so that the browser has it and its callback
        self.doc.title = "semidamp explore"
        self._show_panel()

    def _show_panel(self) -> None:
        for name, panel in self.panels.items():
            panel.visible = name == self.controls.family

    # -- callbacks
    def changed(self, name: str, value) -> None:
        c = self.controls
        if name == "family":
            c.family = value
            self._show_panel()
        elif name in ("order",):
            c.order = int(value)
        elif name.startswith("cos") or name.startswith("sin"):
            getattr(c, name[:3])[int(name[3:]) - 1] = float(value)
        elif name.startswith("lag_cos") or name.startswith("lag_sin"):
            getattr(c, name[:7])[int(name[7:]) - 1] = float(value)
        elif name.startswith("point"):
            c.points[int(name[5:])] = float(value)
        else:
            setattr(c, name, float(value))
        if not self.busy:
            self.update()

    def reset(self) -> None:
        """Every control back to the base case, the schedule passive; one solve."""
        self.busy = True
        try:
            self.controls = copy.deepcopy(self.initial)
            c = self.controls
            values = {"family": c.family, "order": c.order, "amplitude": c.amplitude, "phase_deg": c.phase_deg,
                      "opening_mm": c.opening_mm, "compressibility": c.compressibility,
                      "air_percent": c.air_percent, "stroke_mm": c.stroke_mm, "frequency_hz": c.frequency_hz}
            values.update({f"cos{k}": c.cos[k - 1] for k in range(1, ORDERS + 1)})
            values.update({f"sin{k}": c.sin[k - 1] for k in range(1, ORDERS + 1)})
            values.update({f"point{j}": p for j, p in enumerate(c.points)})
            if c.lag_cos is not None:
                values.update({f"lag_cos{k}": c.lag_cos[k - 1] for k in range(1, LAG_ORDERS + 1)})
                values.update({f"lag_sin{k}": c.lag_sin[k - 1] for k in range(1, LAG_ORDERS + 1)})
            for name, value in values.items():
                if name in self.widgets and value is not None:
                    self.widgets[name].value = value
            self.controls = c  # the widgets' callbacks wrote the same values back
            self._show_panel()
        finally:
            self.busy = False
        self.update()

    def mapping(self) -> dict:
        return case_mapping(self.base, self.controls)

    def update(self) -> None:
        """Solve the current case and redraw; a failure shows its message and keeps the last plots."""
        try:
            view = evaluate(self.mapping())
        except (InputError, ConvergenceError) as exc:
            self.error.text = f"Not solved: {exc} The plots show the last solution."
            self.error.visible = True
            return
        except Exception as exc:  # never take the server down: say what happened, keep serving
            self.error.text = f"Not solved (unexpected {type(exc).__name__}): {exc}"
            self.error.visible = True
            return
        self.view = view
        if self.error.visible:
            self.error.update(visible=False, text="")
        self.curve.data = self._curve_data(view)
        self.harmonics.data = self._harmonic_data(view)
        if view.hub is not None:
            self.hub.data = self._hub_data(view)
        self._set_ranges(view)
        self.numbers.text = _numbers_html(view, self.passive)  # last: the page's sign that the redraw is done

    def _set_ranges(self, view: View) -> None:
        both = (view, self.passive)
        extent = {"force": [v.force for v in both], "velocity": [v.velocity for v in both],
                  "displacement_mm": [1e3 * v.displacement for v in both],
                  "amplitude": [[0.0], *(v.harmonics_amplitude for v in both)],
                  "cos": [v.harmonics_cos[1:] for v in both], "sin": [v.harmonics_sin[1:] for v in both]}
        hub = self._hub_data(view)
        extent["hub_x"] = [[0.0], hub["x1"]]
        extent["hub_y"] = [[0.0], hub["y1"]]
        extent["opening"] = [[0.0, 2.0], view.opening]
        for name, arrays in extent.items():
            values = np.concatenate([np.ravel(a) for a in arrays])
            values = values[np.isfinite(values)]
            low, high = float(np.min(values)), float(np.max(values))
            target = self.opening_range if name == "opening" else self.ranges[name]
            inside = target.start <= low and high <= target.end
            if inside and (high - low) >= RANGE_FILL * (target.end - target.start):
                continue  # the axes stay while the data fill them: no redraw of the frame
            start, end = nice_bounds(low, high)
            target.update(start=start, end=end)

    def export(self, what: str) -> None:
        """Send a file to the browser: the case that was solved last, or its figure."""
        if self.view is None:
            return
        if what == "case":
            content, name, mime = case_text(self.last_good_mapping()).encode(), "semidamp-case.toml", "application/toml"
        else:
            content, name = figure_bytes(self.view, what), f"semidamp-figure.{what}"
            mime = "image/png" if what == "png" else "image/svg+xml"
        self.download.data = {"name": [name], "content": [base64.b64encode(content).decode()], "mime": [mime]}

    def last_good_mapping(self) -> dict:
        """The mapping of the solution on the page (not of controls that failed to solve)."""
        return self.view.result.case.mapping if self.view is not None else self.mapping()


def build_document(doc, base: Mapping[str, Any]) -> Explorer:
    """Lay out the explorer on a Bokeh document (one per browser session)."""
    return Explorer(doc, base)


def _stop_on_sigint() -> None:
    """Make SIGINT (Ctrl-C, or ``kill -INT``) stop the server even where the process was started
    with SIGINT ignored: a shell starts a background job (``semidamp explore &`` in a script) so,
    and Python then installs no KeyboardInterrupt handler, so the server ran on. Measured: the
    browser tests' servers, started from a test run in the background, ignored the signal their
    fixture stops them with."""
    import signal
    import threading

    if threading.current_thread() is threading.main_thread() and signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def serve(case: str | None = None, port: int = 5006, open_browser: bool = True, address: str = "127.0.0.1",
          ready=None) -> None:
    """Run the explorer on ``address:port`` until Ctrl-C (or until ``ready(server)`` stops it).

    The base case is checked before the server starts, so a bad case file is an InputError
    naming its key, not a broken page.
    """
    from bokeh.application import Application
    from bokeh.application.handlers.function import FunctionHandler
    from bokeh.server.server import Server

    from semidamp.cases import read_toml

    if case is None:
        base: dict = {}
    else:
        from pathlib import Path

        base = read_toml(Path(case), "case file")
        if base.get("excitation", {}).get("kind") == "sampled":
            file = Path(base["excitation"]["file"])
            if not file.is_absolute():
                base["excitation"]["file"] = str((Path(case).parent / file).resolve())
    checked = load_case(copy.deepcopy(base)).mapping  # a bad case file fails here, on the terminal
    if not is_rotor(base):  # a rotor case keeps its sub-tables nested, as its file has them
        base = checked
    controls = controls_from_case(base, schedule=True)
    evaluate(case_mapping(base, controls))  # a bad case fails here, on the terminal
    if controls.note:
        print(f"semidamp explore: {controls.note}", flush=True)
    application = Application(FunctionHandler(lambda doc: build_document(doc, base)))
    try:
        server = Server({"/": application}, port=port, address=address, num_procs=1,
                        allow_websocket_origin=[f"{address}:{port}", f"localhost:{port}"])
    except OSError as exc:
        raise InputError(f"--port {port}: cannot listen on {address}:{port} ({exc.strerror or exc}); choose "
                         "another port.") from None
    server.start()
    url = f"http://{address}:{server.port}/"
    print(f"semidamp explore: serving {url} (Ctrl-C stops it)", flush=True)
    if open_browser:
        import webbrowser

        server.io_loop.add_callback(lambda: webbrowser.open(url))
    if ready is not None:
        ready(server)
    _stop_on_sigint()
    try:
        server.io_loop.start()
    except KeyboardInterrupt:
        print("semidamp explore: stopped", flush=True)
    finally:
        server.stop()

