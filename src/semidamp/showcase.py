"""``semidamp showcase``: the damper in its rotor, passive against semi-active.

On the reference rotor with the Table 2 damper in its default flight condition, four valve
schedules side by side: the passive valve, the best constant aperture, a schedule modulated
with the azimuth (both minimising the damper's peak load while the lag mode keeps a damping
floor), and a schedule that minimises the 4/rev hub force instead. For each: the damper's peak
load, the hub's N_b/rev force and the lag damping ratio, as a table (CSV, JSON, HTML) and a
figure, with the published anchor beside them: Bottasso, Cacciola, Croce and Dozio (JAHS 2012)
cut the lead-lag damper loads of an A109E-class rotor to 30-60 % of passive with a speed-
scheduled constant bypass aperture and to about 20-25 % with an azimuth-modulated aperture,
keeping the required damping. What fraction of passive each reaches here is computed, whatever
it is.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

import numpy as np

from semidamp.api import atomic_write_rows
from semidamp.text import number

#: The lag damping every schedule must keep (the passive damper gives about 12 %).
DAMPING_FLOOR = 0.08
ANCHOR = {
    "constant aperture": "30-60 % of passive damper load (speed-scheduled constant bypass aperture)",
    "modulated schedule": "about 20-25 % of passive damper load (azimuth-modulated aperture, harmonic feedback)",
}


def showcase(out: str | Path, orders: tuple[int, ...] = (1, 2), starts: int = 2, quiet: bool = False) -> dict:
    """Compute the comparison and write ``showcase.csv``, ``showcase.json``, ``showcase.html``
    and ``showcase.png`` / ``.svg`` into ``out``; returns the rows."""
    from semidamp.rotor import solve_rotor
    from semidamp.solvers.auto import AutoSolver
    from semidamp.studies.rotor_hhc import optimize_rotor

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    solver = AutoSolver(rtol=1e-12, tolerance=1e-12)
    floor = {"lag_damping_min": DAMPING_FLOOR, "opening_min": 0.2}
    problems = {
        "constant aperture": {"design": {"kind": "constant"}, "objective": {"minimize": "damper_peak_force"}},
        "modulated schedule": {"design": {"kind": "multiharmonic", "orders": list(orders), "mean": True},
                               "objective": {"minimize": "damper_peak_force"}},
        "hub-force schedule": {"design": {"kind": "multiharmonic", "orders": [2, 3]},
                               "objective": {"minimize": "hub_force"}},
    }
    cases = {"passive": {"rotor": {}}}
    designs = {"passive": {}}
    for label, problem in problems.items():
        if not quiet:
            print(f"optimising: {label}", flush=True)
        optimum = optimize_rotor(dict(problem, case={"rotor": {}}, constraints=floor, method={"starts": starts}))
        cases[label] = optimum.case
        designs[label] = optimum.design
    results = {label: solve_rotor(case, solver=solver) for label, case in cases.items()}
    passive = results["passive"]
    rows = []
    for label, result in results.items():
        hub = next(f for f in result.hub_forces if f["order"] == result.rotor.blades)
        rows.append({
            "schedule": label,
            "damper_peak_force_N": result.damper.peak_force,
            "damper_load_fraction_of_passive": result.damper.peak_force / passive.damper.peak_force,
            "hub_force_NbR_N": hub["amplitude"],
            "hub_force_fraction_of_passive": hub["amplitude"] / next(
                f for f in passive.hub_forces if f["order"] == passive.rotor.blades)["amplitude"],
            "lag_damping_ratio": result.lag_mode.damping_ratio,
            "stroke_max_m": result.stroke_max,
            "work_per_cycle_J": result.damper.work_per_cycle,
            "design": designs[label],
            "published_anchor": ANCHOR.get(label, ""),
        })
    columns = [k for k in rows[0] if k not in ("design",)]
    atomic_write_rows(out / "showcase.csv", columns, [[r[k] for k in columns] for r in rows])
    (out / "showcase.json").write_text(json.dumps({"damping_floor": DAMPING_FLOOR, "rows": rows}, indent=2))
    fig = _figure(results, rows)
    for suffix in ("png", "svg"):
        from semidamp.cli import save_figure

        save_figure(fig, out / f"showcase.{suffix}")
    (out / "showcase.html").write_text(_html(rows))
    return {"damping_floor": DAMPING_FLOOR, "rows": rows}


def _figure(results, rows):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(12, 6), layout="constrained")
    FigureCanvasAgg(fig)
    bars, loops = fig.subplots(1, 2)
    labels = [r["schedule"] for r in rows]
    x = np.arange(len(labels))
    width = 0.27
    for i, (key, name) in enumerate((("damper_load_fraction_of_passive", "damper peak load"),
                                     ("hub_force_fraction_of_passive", "hub N_b/rev force"))):
        values = [100 * r[key] for r in rows]
        b = bars.bar(x + (i - 1) * width, values, width, label=f"{name} [% of passive]")
        bars.bar_label(b, fmt="%.0f", fontsize="small")
    damping = [100 * r["lag_damping_ratio"] for r in rows]
    b = bars.bar(x + width, damping, width, label="lag damping ratio [%]", color="C3")
    bars.bar_label(b, fmt="%.1f", fontsize="small")
    bars.axhline(100 * DAMPING_FLOOR, color="C3", ls="--", lw=0.8, label=f"damping floor {100 * DAMPING_FLOOR:g} %")
    bars.axhspan(30, 60, color="C0", alpha=0.08, label="published: constant aperture 30-60 %")
    bars.axhspan(20, 25, color="C1", alpha=0.15, label="published: modulated 20-25 %")
    bars.set_xticks(x, labels, rotation=10)
    bars.set_ylabel("percent")
    bars.legend(fontsize="x-small", loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    bars.set_title("reference rotor, Table 2 damper")
    for label, result in results.items():
        g = result.solution.grid(361)
        loops.plot(1e3 * g["displacement"], 1e-3 * g["force"], label=label)
    loops.set_xlabel("damper displacement y_P [mm]")
    loops.set_ylabel("damper force F_D [kN]")
    loops.set_title("damper loops")
    loops.grid(alpha=0.3)
    loops.legend(fontsize="small")
    return fig


def _html(rows) -> str:
    head = ("<tr><th>schedule</th><th>damper peak load</th><th>% of passive</th><th>hub N_b/rev force</th>"
            "<th>% of passive</th><th>lag damping</th><th>published anchor (Bottasso et al., JAHS 2012)</th></tr>")
    body = "".join(
        f"<tr><td>{html.escape(r['schedule'])}</td><td>{number(r['damper_peak_force_N'])} N</td>"
        f"<td>{100 * r['damper_load_fraction_of_passive']:.1f}</td><td>{number(r['hub_force_NbR_N'])} N</td>"
        f"<td>{100 * r['hub_force_fraction_of_passive']:.1f}</td><td>{100 * r['lag_damping_ratio']:.2f} %</td>"
        f"<td>{html.escape(r['published_anchor'])}</td></tr>" for r in rows)
    return ("<!doctype html><html><head><meta charset='utf-8'><title>semidamp showcase</title>"
            "<style>body{font-family:sans-serif;margin:2em;max-width:70em}table{border-collapse:collapse}"
            "td,th{border:1px solid #ccc;padding:.3em .6em;text-align:right}td:first-child,td:last-child"
            "{text-align:left}img{max-width:100%}</style></head><body>"
            "<h1>The damper in its rotor: passive against semi-active</h1>"
            f"<p>Reference rotor (4 blades, 3 Hz, &nu; = 0.253/rev), Table 2 damper, default flight condition. "
            f"Every schedule keeps the lag damping ratio at or above {100 * DAMPING_FLOOR:g} % and the opening "
            "above 0.2 of its reference; each optimum is re-solved at rtol 1e-12.</p>"
            f"<table>{head}{body}</table><p><img src='showcase.svg' alt='showcase figure'></p>"
            "<p>The published numbers are for another rotor and another damper; they are quoted as the anchor "
            "the field knows, not as a target this model was tuned to.</p></body></html>")
