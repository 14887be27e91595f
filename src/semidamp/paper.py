"""The source paper's case studies (Figs. 4-13) and three beyond it (Figs. 14-16: relief
valve dynamics, charge pressure with air, servo-valve bandwidth) as data, and the checks
of their statements.

Each figure is described by the cases it needs (case-file mappings) and a function that
turns their solutions into the numbers behind the figure and the paper's statements,
each checked as holds / does not hold. :func:`compute` solves every case once (the
compiled fast path, all cores) and returns a :class:`PaperStudy`; plotting and the HTML
report live in :mod:`semidamp.plotting` and :mod:`semidamp.report`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from semidamp.analysis import loop_area
from semidamp.api import Result, solve_many
from semidamp.cases import load_case
from semidamp.text import number, quantities, quantity

BETA0 = 1.39e-9
TABLE1 = {"kind": "piecewise", "azimuth_deg": [0, 45, 75, 105, 135, 360],
          "perturbation": [0, 0, -0.75, -0.75, 0, 0]}
#: Fig. 4: the paper gives no orifice diameter; 3.5 mm has about the reference slot area.
FIG4_DIAMETER = 0.0035
#: Fig. 5: the paper does not say which beta; this project uses 10 beta0.
FIG5_BETA = 10 * BETA0
FIG5_DIAMETERS = (0.0040, 0.0035, 0.0030)
ORDERS = (1, 2, 3)
PHASES_DEG = (0.0, 90.0, 180.0, 270.0)
DELTA_PHASE_DEG = 20.0
AMPLITUDE = 0.25
SWEEP_PHASES_DEG = tuple(np.arange(30) * 12.0)

#: Numeric meaning of the paper's words, stated in the report.
MARKEDLY = 0.02  # a harmonic grows "markedly" by at least 2 % of the peak force
PHASE_CHANGE_DEG = 10.0  # a phase "changes" by at least 10 degrees
BARELY = 0.05  # a loop "barely varies" when its diameter is below 5 % of its mean amplitude


def orifice(diameter: float, beta: float) -> dict:
    return {"valve": {"kind": "orifice", "diameter": diameter}, "fluid": {"compressibility": beta}}


def harmonic(order: int, phase_deg: float, amplitude: float = AMPLITUDE, convention: str = "eq30") -> dict:
    return {"activity": {"kind": "harmonic", "order": order, "amplitude": amplitude, "phase_deg": phase_deg,
                         "phase_convention": convention}}


def sweep_key(convention: str, phi: float) -> str:
    return f"{convention}-3R-{phi:g}"


def all_cases() -> dict[str, dict]:
    """Every case the figures need, by a readable key.

    Phases are never wrapped into [0, 360): Eq. 30 as printed divides phi_X by k, so
    phi_X = -20 deg and 340 deg are different activities, and the neighbours of phi_X = 0
    in Figs. 11-12 must be -20 and +20 deg.
    """
    cases = {f"fig4-beta{k}": orifice(FIG4_DIAMETER, k * BETA0) for k in (1, 10, 50)}
    cases.update({f"fig5-d{d * 1e3:.1f}mm": orifice(d, FIG5_BETA) for d in FIG5_DIAMETERS})
    cases["nominal"] = {}
    cases["perturbed"] = {"activity": TABLE1}
    for k in ORDERS:
        for phi in PHASES_DEG:
            for key, phase in zip(_grid_keys(k, phi), _grid_phases(phi), strict=True):
                cases[key] = harmonic(k, phase)
    for convention in ("shift", "eq30"):
        for phi in SWEEP_PHASES_DEG:
            cases.setdefault(sweep_key(convention, phi), harmonic(3, phi, convention=convention))
    cases.update(real_damper_cases())
    return cases


# ----------------------------------------------------------------------------- beyond the paper
#: Fig. 14: a lag damper with relief valves, as the measured loops of the paper's Fig. 1a
RELIEF_STATIC = {"max_area": 3e-5, "crack_pressure": 3.0e6, "full_open_pressure": 3.6e6}
RELIEF_DYNAMIC = dict(RELIEF_STATIC, model="dynamic", mass=0.004, seat_diameter=0.006, damping_ratio=0.7)
TWO_CHAMBERS = {"model": "two-chamber", "charge_pressure": 3.0e6}
#: Fig. 15: charge pressure (Pa) and air fraction on the Fig. 4a damper
CHARGES = ((3.0e6, 0.0), (3.0e6, 0.01), (0.5e6, 0.01), (0.2e6, 0.02))
#: Fig. 16: the Table 1 schedule through first-order actuators of these bandwidths (Hz)
BANDWIDTHS = (100.0, 30.0, 10.0)


def real_damper_cases() -> dict[str, dict]:
    """The cases of Figs. 14-16: the real damper's parts (MODEL.md section 8)."""
    cases = {"relief-none": {"damper": TWO_CHAMBERS},
             "relief-static": {"damper": TWO_CHAMBERS, "relief": RELIEF_STATIC},
             "relief-dynamic": {"damper": TWO_CHAMBERS, "relief": RELIEF_DYNAMIC}}
    for p0, alpha in CHARGES:
        cases[charge_key(p0, alpha)] = {"valve": {"kind": "orifice", "diameter": FIG4_DIAMETER},
                                        "damper": {"model": "two-chamber", "charge_pressure": p0},
                                        "fluid": {"air_fraction": alpha}}
    for bandwidth in BANDWIDTHS:
        cases[f"actuator-{bandwidth:g}Hz"] = {"activity": TABLE1,
                                              "actuator": {"kind": "first-order", "bandwidth": bandwidth}}
    return cases


def charge_key(p0: float, alpha: float) -> str:
    return f"charge-{p0 / 1e6:g}MPa-air{alpha:g}"


@dataclass
class Statement:
    """One of the paper's statements, checked against the computed numbers."""

    text: str
    holds: bool
    evidence: str


@dataclass
class FigureData:
    """What a figure shows: its solutions, settings, choices, table rows and statements.

    ``beyond`` marks a figure beyond the paper's scope (the real damper's parts): its
    statements are this project's findings, checked the same way.
    """

    number: int
    title: str
    description: str
    settings: str
    choices: str = ""
    results: dict[str, Result] = field(default_factory=dict)
    statements: list[Statement] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    beyond: bool = False


@dataclass
class PaperStudy:
    figures: list[FigureData]
    results: dict[str, Result]

    @property
    def statements(self) -> list[Statement]:
        return [s for f in self.figures for s in f.statements]


def hysteresis(result: Result) -> float:
    """Area of the force-velocity loop scaled by peak force x peak velocity (dimensionless)."""
    g = result.grid(721)
    area = abs(loop_area(g["velocity"][:-1], g["force"][:-1]))
    return area / (np.max(np.abs(g["force"])) * np.max(np.abs(g["velocity"])))


def _decreasing(values) -> bool:
    return all(a > b for a, b in zip(values[:-1], values[1:], strict=True))


def _increasing(values) -> bool:
    return all(a < b for a, b in zip(values[:-1], values[1:], strict=True))


def figure4(r: dict[str, Result]) -> FigureData:
    keys = ["fig4-beta1", "fig4-beta10", "fig4-beta50"]
    peaks = [r[k].peak_force for k in keys]
    hyst = [hysteresis(r[k]) for k in keys]
    return FigureData(
        4, "Compressibility effect in the force-velocity plane",
        "Force-velocity loops of a fixed circular orifice for three compressibilities; all three scaled "
        "by the maximum force and velocity of case a.",
        f"orifice d_o = {FIG4_DIAMETER * 1e3:.1f} mm, beta in {{beta0, 10 beta0, 50 beta0}} "
        f"(beta0 = {BETA0:g} 1/Pa), other parameters Table 2, y_P = 0.01 sin(psi) m at 3 Hz",
        f"The paper gives no orifice diameter: d_o = {FIG4_DIAMETER * 1e3:.1f} mm, whose area "
        f"({quantity(np.pi * FIG4_DIAMETER**2 / 4 * 1e6, 'mm^2')}) is close to the reference slot's 9.500 mm^2.",
        {k: r[k] for k in keys},
        [Statement("more compressibility gives a lower peak force", _decreasing(peaks),
                   f"peak force a, b, c = {quantities(peaks, 'N')}"),
         Statement("more compressibility gives a larger force-velocity loop (more hysteresis)", _increasing(hyst),
                   f"loop area / (F_max v_max) a, b, c = {quantities(hyst)}")],
    )


def figure5(r: dict[str, Result]) -> FigureData:
    keys = [f"fig5-d{d * 1e3:.1f}mm" for d in FIG5_DIAMETERS]
    peaks = [r[k].peak_force for k in keys]
    hyst = [hysteresis(r[k]) for k in keys]
    return FigureData(
        5, "Orifice size effect in the force-velocity plane",
        "Force-velocity loops for three orifice diameters at one compressibility, scaled by the maximum "
        "force and velocity of case c (the smallest orifice).",
        "orifice d_o in {4.0, 3.5, 3.0} mm for a, b, c; beta = 10 beta0; other parameters Table 2",
        "The paper does not state the compressibility of Fig. 5: this project uses 10 beta0, the middle "
        "value of Fig. 4, where the hysteresis is visible but not dominant.",
        {k: r[k] for k in keys},
        [Statement("a smaller orifice gives higher forces", _increasing(peaks),
                   f"peak force for d_o = 4.0, 3.5, 3.0 mm: {quantities(peaks, 'N')}"),
         Statement("a smaller orifice gives more hysteresis", _increasing(hyst),
                   f"loop area / (F_max v_max) for d_o = 4.0, 3.5, 3.0 mm: {quantities(hyst)}")],
    )


def figure6(r: dict[str, Result]) -> FigureData:
    return FigureData(
        6, "The valve activity of Table 1",
        "The opening x_V(psi) of the piecewise zero-slope cubic activity (Eqs. 22-25, 29) through the "
        "control points of Table 1 (A-D at 45, 75, 105, 135 deg). An input signal: its table lists the "
        "control points, not forces.",
        "x_V,0 = 1.9 mm, perturbation 0, 0, -75 %, -75 %, 0, 0 at 0, 45, 75, 105, 135, 360 deg",
        results={"perturbed": r["perturbed"]},
        extra={"table": "activity"},
    )


#: Figs. 7-10 show the same two cases: their numbers are tabulated once, with Fig. 7.
SHARED_TABLE = {8: 7, 9: 7, 10: 7}


def figure7(r: dict[str, Result]) -> FigureData:
    nominal, perturbed = r["nominal"], r["perturbed"]
    return FigureData(
        7, "Force, velocity and valve opening over the azimuth",
        "F_D(psi) in newtons, nominal passive regime dashed and Table 1 perturbation solid; the piston "
        "velocity and the valve opening are drawn on the force axis, each multiplied by the factor its "
        "legend entry states (the velocity is the same in both cases and drawn once). The table holds the "
        "numbers of both cases, also for Figs. 8-10.",
        "Table 2 slot valve; activity of Table 1",
        results={"nominal": nominal, "perturbed": perturbed},
    )


def figure8(r: dict[str, Result]) -> FigureData:
    w0, w1 = r["nominal"].work_per_cycle, r["perturbed"].work_per_cycle
    return FigureData(
        8, "Force-displacement and force-velocity loops, nominal vs perturbed",
        "The loops of Fig. 7; the force-displacement loop's area is the work per cycle W_PC, written on the plot.",
        "Table 2 slot valve; activity of Table 1",
        results={"nominal": r["nominal"], "perturbed": r["perturbed"]},
        statements=[Statement("the Table 1 perturbation increases W_PC", w1 > w0,
                              f"W_PC nominal {quantity(w0, 'J')}, perturbed {quantity(w1, 'J')} "
                              f"({'+' if w1 > w0 else ''}{number((w1 / w0 - 1) * 100)} %)")],
    )


def figure9(r: dict[str, Result]) -> FigureData:
    return FigureData(
        9, "Flow balance and pressure difference",
        "Q_beta, Q_V and Q_P over the azimuth (top) and dp (bottom); nominal dashed, perturbed solid; the "
        "control points A-D of Table 1 are marked. semidamp writes the balance as Q_P = Q_beta + Q_V with "
        "Q_P = A_P dy_P/dt the flow the piston displaces; the paper writes Q_beta + Q_V + Q_P = 0, the same "
        "balance with Q_P counted as a flow into the chamber (the opposite sign).",
        "Table 2 slot valve; activity of Table 1",
        results={"nominal": r["nominal"], "perturbed": r["perturbed"]},
    )


def figure10(r: dict[str, Result]) -> FigureData:
    h0, h1 = r["nominal"].harmonics, r["perturbed"].harmonics
    peak = r["perturbed"].peak_force
    grow2 = (h1.amplitude[2] - h0.amplitude[2]) / peak
    shrink3 = h1.amplitude[3] < h0.amplitude[3]
    turn3 = abs((h1.phase_deg[3] - h0.phase_deg[3] + 180) % 360 - 180)
    a2_nominal = shown_amplitude(r["nominal"], 2)
    return FigureData(
        10, "Argand diagram of the force harmonics, nominal vs perturbed",
        "Cosine (x) and sine (y) components of the force harmonics 1R-8R in newtons. Harmonics that are "
        "zero to the solver's accuracy (the passive case's even orders, by its half-wave symmetry) are "
        "neither drawn nor labelled.",
        "Table 2 slot valve; activity of Table 1",
        results={"nominal": r["nominal"], "perturbed": r["perturbed"]},
        statements=[
            Statement("the perturbation markedly increases 2R", bool(grow2 >= MARKEDLY),
                      f"2R amplitude {a2_nominal} -> {quantity(h1.amplitude[2], 'N')}, a rise of "
                      f"{number(grow2 * 100)} % of the peak force (markedly: >= {MARKEDLY * 100:.0f} %)"),
            Statement("the perturbation reduces 3R and changes its phase",
                      bool(shrink3 and turn3 >= PHASE_CHANGE_DEG),
                      f"3R amplitude {quantity(h0.amplitude[3], 'N')} -> {quantity(h1.amplitude[3], 'N')}, phase "
                      f"{quantity(h0.phase_deg[3], 'deg')} -> {quantity(h1.phase_deg[3], 'deg')} "
                      f"(a change: >= {PHASE_CHANGE_DEG:.0f} deg)"),
        ],
    )


def shown_amplitude(result: Result, order: int) -> str:
    """A harmonic amplitude as the report shows it: 0 when below the solution's numerical zero."""
    amplitude = result.harmonics.amplitude[order]
    return "0 N" if amplitude <= result.summary.zero_level else quantity(amplitude, "N")


def _grid_phases(phi: float) -> list[float]:
    """phi_X, phi_X + 20 deg, phi_X - 20 deg, not wrapped (see :func:`all_cases`)."""
    return [phi, phi + DELTA_PHASE_DEG, phi - DELTA_PHASE_DEG]


def _grid_keys(k: int, phi: float) -> list[str]:
    return [f"eq30-{k}R-{phase:g}" for phase in _grid_phases(phi)]


def figures11_12(r: dict[str, Result]) -> list[FigureData]:
    ref = r["nominal"]
    cells = {(k, phi): _grid_keys(k, phi) for k in ORDERS for phi in PHASES_DEG}
    main = {key: r[keys[0]] for key, keys in cells.items()}
    dw = {key: res.work_per_cycle / ref.work_per_cycle - 1 for key, res in main.items()}
    dpeak = {key: res.peak_force / ref.peak_force - 1 for key, res in main.items()}
    raise_w = [f"{k}R/{phi:.0f} deg" for (k, phi), v in dw.items() if v > 0]
    lower_w = [f"{k}R/{phi:.0f} deg" for (k, phi), v in dw.items() if v < 0]
    raise_peak = [f"{k}R/{phi:.0f} deg ({number(v * 100)} %)" for (k, phi), v in dpeak.items() if v > 0]
    results = {key: r[key] for keys in cells.values() for key in keys} | {"nominal": ref}
    settings = (f"Eq. 30 with X_V = {AMPLITUDE}, orders k in {{1, 2, 3}} (columns), phi_X in {{0, 90, 180, 270}} deg "
                f"(rows), each with phi_X +/- {DELTA_PHASE_DEG:.0f} deg (at phi_X = 0: -20 and +20 deg, not 340); "
                "reference: the passive Table 2 damper")
    choices = ("Reading of Eq. 30: as printed (phase_convention = \"eq30\"), x_V = x_V,mean [1 + X_V cos(k psi + "
               "phi_X / k)]; the other reading, cos(k psi + phi_X), is used in Fig. 13. All panels are scaled by the "
               "passive case's maximum force and velocity (or displacement).")
    statements = [
        Statement("some (order, phase) pairs raise W_PC and some lower it", bool(raise_w and lower_w),
                  f"W_PC above the passive {quantity(ref.work_per_cycle, 'J')} for {', '.join(raise_w) or 'none'}; "
                  f"below for {', '.join(lower_w) or 'none'}"),
        Statement("some (order, phase) pairs raise the peak force", bool(raise_peak),
                  f"peak above the passive {quantity(ref.peak_force, 'N')} for {', '.join(raise_peak) or 'none'}"),
    ]
    legend = ("thick solid the main phase, dotted phi_X + 20 deg, dashed phi_X - 20 deg, thin grey the passive "
              "reference (the key is in the figure)")
    fig11 = FigureData(11, "Force-velocity grid of harmonic activity",
                       f"Force-velocity loops: columns kR, rows phi_X; {legend}.",
                       settings, choices, results, statements, {"cells": cells})
    fig12 = FigureData(12, "Force-displacement grid of harmonic activity",
                       f"Force-displacement loops of the same cases ({legend}); the enclosed area is W_PC.",
                       settings, choices, results, [], {"cells": cells})
    return [fig11, fig12]


def argand_loop_sizes(results: list[Result]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(points [case, order], loop diameters, mean amplitudes) of harmonics 0-8 over a sweep.

    A loop's diameter is the largest distance between two of its points.
    """
    points = np.array([r.harmonics.cos[:9] + 1j * r.harmonics.sin[:9] for r in results])
    diameter = np.array([np.max(np.abs(points[:, n, None] - points[None, :, n])) for n in range(9)])
    return points, diameter, np.mean(np.abs(points), axis=0)


def figure13(r: dict[str, Result]) -> FigureData:
    readings = {"shift": r"as the paper describes it, $\cos(k\psi + \phi_X)$",
                "eq30": r"Eq. 30 as printed, $\cos(k\psi + \phi_X / k)$"}
    plain = {"shift": "as the paper describes it, cos(k psi + phi_X)",
             "eq30": "Eq. 30 as printed, cos(k psi + phi_X / k)"}
    results: dict[str, Result] = {}
    extra: dict[str, Any] = {"readings": readings}
    statements = []
    for convention, label in plain.items():
        keys = [sweep_key(convention, phi) for phi in SWEEP_PHASES_DEG]
        sweep = [r[k] for k in keys]
        results.update(zip(keys, sweep, strict=True))
        points, diameter, mean_amplitude = argand_loop_sizes(sweep)
        largest = sorted(range(2, 9), key=lambda n: -diameter[n])[:2]
        one_r = diameter[1] / mean_amplitude[1]
        sizes = ", ".join(f"{n}R {quantity(diameter[n], 'N')}" for n in range(1, 9))
        extra[convention] = {"keys": keys, "points": points, "diameter": diameter}
        statements += [
            Statement(f"over the 3R phase sweep the 2R and 4R loops are the largest ({label})",
                      sorted(largest) == [2, 4],
                      f"loop diameters (largest distance between two points): {sizes}; "
                      f"the two largest of 2R-8R: {', '.join(f'{n}R' for n in largest)}"),
            Statement(f"1R barely varies ({label})", bool(one_r <= BARELY),
                      f"1R loop diameter {quantity(diameter[1], 'N')} = {number(one_r * 100)} % of its mean "
                      f"amplitude {quantity(mean_amplitude[1], 'N')} (barely: <= {BARELY * 100:.0f} %)"),
        ]
    return FigureData(
        13, "Argand loops of the force harmonics over the 3R phase",
        "Each loop is one harmonic (2R-8R) of F_D as phi_X runs over 30 equidistant values in [0, 360) deg; "
        "physical force units; the filled circle marks phi_X = 0 and the arrow the direction in which phi_X "
        "increases. Left: the reading that closes every loop, as the paper's figure and text describe; right: "
        "Eq. 30 exactly as printed, whose sweep traces open arcs. 1R lies off the axes, as in the paper, and is "
        "given in the table.",
        f"3R activity, X_V = {AMPLITUDE}, phi_X = 0, 12, ..., 348 deg; Table 2 slot valve",
        "Eq. 30 as printed, cos(k psi + phi_X / k), moves the phase of the 3R activity itself over only "
        "[0, 2 pi / 3) as phi_X runs over [0, 2 pi): each harmonic traces an open arc (right). The paper's text "
        "says every curve is a closed loop and that 'phi_X / k is the actual relative phase angle', which fits "
        "x_V = x_V0 [1 + X_V cos(k (psi + phi_X / k))] = x_V0 [1 + X_V cos(k psi + phi_X)] (left, "
        "phase_convention = \"shift\"). Both readings are computed; the statements hold under both.",
        results=results,
        statements=statements,
        extra=extra,
    )


def figure14(r: dict[str, Result]) -> FigureData:
    keys = ["relief-none", "relief-static", "relief-dynamic"]
    none, static, dynamic = (r[k].summary for k in keys)
    cap = 0.0035 * RELIEF_STATIC["crack_pressure"]
    slopes = {k: loading_slopes(r[k]) for k in keys[1:]}
    return FigureData(
        14, "A lag damper with relief valves: static and dynamic poppets",
        "Force-velocity loops of the two-chamber damper (p0 = 3 MPa) without relief valves, with the static "
        "relief law and with a pair of relief poppets of finite mass: the curve rises steeply (the orifice's "
        "square law) and then shallowly once the relief opens, as the measured loops of the paper's Fig. 1a.",
        f"Table 2 slot valve, two chambers at 3 MPa; relief {RELIEF_STATIC['max_area'] * 1e6:g} mm^2, cracking "
        f"at 3.0 MPa, fully open at 3.6 MPa; poppets of {RELIEF_DYNAMIC['mass'] * 1e3:g} g, seat "
        f"{RELIEF_DYNAMIC['seat_diameter'] * 1e3:g} mm, damping ratio {RELIEF_DYNAMIC['damping_ratio']}",
        "The poppet's spring and preload follow from the static law's pressures (so a massless poppet is the "
        "static valve); its stroke is the lift whose curtain area is the maximum area.",
        results={k: r[k] for k in keys},
        statements=[
            Statement("the relief valves cap the force near A_P p_crack", bool(static.peak_force < 1.05 * cap
                                                                              < none.peak_force),
                      f"peak without relief {quantity(none.peak_force, 'N')}, static {quantity(static.peak_force, 'N')}"
                      f", A_P p_crack = {quantity(cap, 'N')}"),
            Statement("once open, the force-velocity curve is shallower than below the cracking pressure",
                      bool(all(after < 0.5 * before for before, after in slopes.values())),
                      "; ".join(f"{k}: dF/dv {quantity(b, 'N s/m')} below, {quantity(a, 'N s/m')} above"
                                for k, (b, a) in slopes.items())),
            Statement("the poppets' inertia lets the force overshoot the static relief",
                      bool(dynamic.peak_force > static.peak_force),
                      f"peak static {quantity(static.peak_force, 'N')}, dynamic {quantity(dynamic.peak_force, 'N')}; "
                      f"open {number(100 * static.relief_open_fraction)} % and "
                      f"{number(100 * dynamic.relief_open_fraction)} % of the cycle; the poppets ring on their "
                      f"seats ({r['relief-dynamic'].solution.report.events} lift-offs, seatings and switch "
                      "landings a cycle)"),
        ],
        beyond=True,
    )


def loading_slopes(result: Result) -> tuple[float, float]:
    """dF/dv of the loading branch (psi from 270 to 360 deg, v rising to its maximum) below
    and above the relief's cracking force, by least squares."""
    g = result.grid(1441)
    branch = slice(1080, 1441)
    v, f = g["velocity"][branch], g["force"][branch]
    crack = 0.0035 * RELIEF_STATIC["crack_pressure"]
    below = (f > 0.2 * crack) & (f < 0.8 * crack)
    above = f > 1.0 * crack
    return float(np.polyfit(v[below], f[below], 1)[0]), float(np.polyfit(v[above], f[above], 1)[0])


def figure15(r: dict[str, Result]) -> FigureData:
    keys = [charge_key(p0, a) for p0, a in CHARGES]
    hyst = [hysteresis(r[k]) for k in keys]
    peaks = [r[k].peak_force for k in keys]
    lows = [r[k].summary.chamber_pressure_min for k in keys]
    return FigureData(
        15, "Charge pressure and entrained air on the loops of Fig. 4a",
        "Force-velocity loops of the Fig. 4a damper (orifice 3.5 mm, beta0) with two chambers at a charge "
        "pressure p0 and the oil's entrained air alpha: a low charge lets the expanding chamber's air grow, "
        "whose modulus falls with the pressure, and the loop opens.",
        "orifice d_o = 3.5 mm, beta0, two chambers; (p0, alpha) = " + ", ".join(
            f"({number(p0 / 1e6)} MPa, {a:g})" for p0, a in CHARGES),
        "The modulus of oil with air: E = E_l (1 + r)/(1 + r E_l/(n P)), r the gas-to-liquid volume ratio at P "
        "(polytropic index n = 1).",
        results={k: r[k] for k in keys},
        statements=[
            Statement("less charge and more air give more hysteresis", _increasing(hyst),
                      f"loop area / (F_max v_max): {quantities(hyst)}"),
            Statement("the peak force hardly changes", bool(max(peaks) < 1.02 * min(peaks)),
                      f"peak force {quantities(peaks, 'N')}"),
            Statement("the air keeps the expanding chamber above the floor", bool(min(lows) > 1.0),
                      f"lowest chamber pressure {quantities(lows, 'Pa')}"),
        ],
        extra={"hysteresis": hyst},
        beyond=True,
    )


def figure16(r: dict[str, Result]) -> FigureData:
    base, ideal = r["nominal"].harmonics, r["perturbed"].harmonics
    keys = [f"actuator-{b:g}Hz" for b in BANDWIDTHS]
    kept = {}
    for k in ["perturbed", *keys]:
        h = r[k].harmonics
        kept[k] = ((h.amplitude[2] - base.amplitude[2]) / (ideal.amplitude[2] - base.amplitude[2]),
                   (base.amplitude[3] - h.amplitude[3]) / (base.amplitude[3] - ideal.amplitude[3]))
    text = "; ".join(f"{k.removeprefix('actuator-')}: 2R gain {number(100 * g)} %, 3R reduction {number(100 * d)} %"
                     for k, (g, d) in kept.items() if k != "perturbed")
    return FigureData(
        16, "The Table 1 schedule through a valve actuator",
        "The 2R and 3R force harmonics of the Table 1 schedule when the valve follows it through a first-order "
        "actuator of 100, 30 and 10 Hz bandwidth, against the ideal valve (and the passive damper): how much of "
        "the 2R gain and of the 3R reduction survives. The Argand diagram shows the harmonics; the table the "
        "fractions.",
        "Table 2 slot valve; activity of Table 1 as the command of du/dt = 2 pi f_b (u_cmd - u)",
        results={"nominal": r["nominal"], "perturbed": r["perturbed"], **{k: r[k] for k in keys}},
        statements=[
            Statement("a 100 Hz actuator keeps most of the 2R gain and the 3R reduction",
                      bool(abs(kept[keys[0]][0] - 1) < 0.1 and abs(kept[keys[0]][1] - 1) < 0.1), text),
            Statement("a 10 Hz actuator changes the harmonics markedly",
                      bool(abs(kept[keys[-1]][0] - 1) > 0.2 or abs(kept[keys[-1]][1] - 1) > 0.2), text),
        ],
        extra={"kept": kept},
        beyond=True,
    )


BUILDERS: list[Callable[[dict[str, Result]], FigureData | list[FigureData]]] = [
    figure4, figure5, figure6, figure7, figure8, figure9, figure10, figures11_12, figure13, figure14, figure15,
    figure16,
]


def compute(progress: bool = False, workers: int | None = None) -> PaperStudy:
    """Solve every case of Figs. 4-16 once and build the figures' data."""
    cases = all_cases()
    loaded = [load_case(mapping, name=key) for key, mapping in cases.items()]
    solved = solve_many(loaded, workers=workers, progress=progress)
    results = dict(zip(cases, solved, strict=True))
    figures: list[FigureData] = []
    for build in BUILDERS:
        out = build(results)
        figures.extend(out if isinstance(out, list) else [out])
    return PaperStudy(figures, results)
