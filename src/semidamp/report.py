"""`semidamp reproduce`: Figs. 4-16 (the paper's 4-13 and three beyond it) as PNG, SVG and CSV,
and a self-contained HTML report."""

from __future__ import annotations

import base64
import csv
import html
import io
import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from semidamp import paper
from semidamp.analysis import ZERO_FACTOR
from semidamp.api import GRID_COLUMNS, progress_bar
from semidamp.text import DIGITS, number

SUMMARY_COLUMNS = ["case", "peak_force_N", "max_force_N", "min_force_N", "work_per_cycle_J"] + [
    f"{k}R_{part}" for k in range(1, 9) for part in ("cos_N", "sin_N", "amplitude_N", "phase_deg")
]


def _summary_row(key, result) -> list:
    s = result.summary
    h = s.harmonics
    row = [key, s.peak_force, s.max_force, s.min_force, s.work_per_cycle]
    for k in range(1, 9):
        row += [h.cos[k], h.sin[k], h.amplitude[k], h.phase_deg[k]]
    return row


def _write_csv(path: Path, header: list[str], rows) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(header)
        for row in rows:
            writer.writerow([v if isinstance(v, str) else f"{float(v):.10g}" for v in row])


def _grid_rows(data, points: int = 361):
    for key, result in data.results.items():
        grid = result.grid(points)
        grid = dict(grid, azimuth=np.degrees(grid["azimuth"]))
        for values in zip(*(grid[name] for name, _ in GRID_COLUMNS), strict=True):
            yield [key, *values]


def _figure_png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return buffer.getvalue()


def _cells(values) -> str:
    return "".join(f"<td>{c}</td>" for c in values)


def harmonic_cell(summary, k: int) -> str:
    """'amplitude (phase)' of harmonic k, or 0 with no phase when it is zero to the solver's accuracy."""
    h = summary.harmonics
    if h.amplitude[k] <= summary.zero_level:
        return "0 (&mdash;)"
    return f"{number(h.amplitude[k])} ({number(h.phase_deg[k])})"


def _numbers_table(data) -> str:
    head = "".join(f"<th>{h}</th>" for h in ["case", "peak [N]", "max [N]", "min [N]", "W_PC [J]"]
                   + [f"{k}R [N] ([deg])" for k in range(1, 9)])
    rows = []
    for key, result in data.results.items():
        s = result.summary
        cells = [html.escape(key), number(s.peak_force), number(s.max_force), number(s.min_force),
                 number(s.work_per_cycle)] + [harmonic_cell(s, k) for k in range(1, 9)]
        rows.append(f"<tr>{_cells(cells)}</tr>")
    note = ("<p class='note'>Harmonics: amplitude (phase atan2(S, C)); 0 (&mdash;) where the amplitude is below "
            f"{ZERO_FACTOR:g} x rtol x the peak force, zero to the solver's accuracy, whose phase means nothing.</p>")
    return f"<div class='scroll'><table class='numbers'><tr>{head}</tr>{''.join(rows)}</table></div>{note}"


def _activity_table(data) -> str:
    result = data.results["perturbed"]
    activity = result.case.valve.activity
    reference = result.case.valve.reference
    head = "<tr><th>point</th><th>azimuth [deg]</th><th>perturbation [-]</th><th>opening x_V [mm]</th></tr>"
    names = ["", "A", "B", "C", "D", ""]
    rows = []
    for i, (psi, p) in enumerate(zip(activity.azimuth, activity.perturbation, strict=True)):
        name = names[i] if len(activity.azimuth) == len(names) else ""
        rows.append(f"<tr>{_cells([name, number(np.degrees(psi)), number(p), number(reference * (1 + p) * 1e3)])}</tr>")
    return f"<div class='scroll'><table class='numbers'>{head}{''.join(rows)}</table></div>"


def _table(data) -> str:
    """The figure's numbers: its cases, or the control points of an input signal, or a pointer to
    the figure whose table already holds the same cases."""
    if data.extra.get("table") == "activity":
        return f"<h3>Control points</h3>{_activity_table(data)}"
    shared = paper.SHARED_TABLE.get(data.number)
    if shared is not None:
        return f"<h3>Numbers</h3><p>The same two cases as <a href='#fig{shared}'>Fig. {shared}</a>: see its table.</p>"
    return f"<h3>Numbers</h3>{_numbers_table(data)}"


def _statements(data) -> str:
    if not data.statements:
        return ""
    rows = "".join(
        f"<tr><td>{html.escape(s.text)}</td><td class='{'ok' if s.holds else 'no'}'>"
        f"{'holds' if s.holds else 'does not hold'}</td><td class='evidence'>{html.escape(s.evidence)}</td></tr>"
        for s in data.statements)
    head = "<tr><th>statement</th><th>verdict</th><th>numbers</th></tr>"
    title = "This project's findings (beyond the paper)" if data.beyond else "The paper's statements"
    return f"<h3>{title}</h3><div class='scroll'><table class='statements'>{head}{rows}</table></div>"


STYLE = """body{font-family:sans-serif;max-width:1200px;margin:1.5em auto;padding:0 1.5em;line-height:1.45;
color:#222}
table{border-collapse:collapse;margin:.5em 0;font-size:.85em}td,th{border:1px solid #bbb;padding:2px 6px;
vertical-align:top}th{background:#f2f2f2}
.numbers td{text-align:right;white-space:nowrap}.numbers td:first-child{text-align:left}
.statements td.evidence{min-width:18em}
.scroll{overflow-x:auto;max-width:100%}
.ok{color:#070;font-weight:bold;white-space:nowrap}.no{color:#b00;font-weight:bold;white-space:nowrap}
img{max-width:100%;height:auto}.choice{background:#fff6dd;padding:.4em}.note{font-size:.8em;color:#555}
section{border-top:2px solid #444;margin-top:2em}
@media (max-width:900px){body{padding:0 .8em;font-size:15px}table{font-size:.8em}h1{font-size:1.4em}}"""


def _html(study, images: dict[int, bytes], elapsed: float) -> str:
    statements = study.statements
    held = sum(s.holds for s in statements)
    parts = [f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>"
             "<meta name='viewport' content='width=device-width, initial-scale=1'>"
             f"<title>semidamp: the paper's case studies</title><style>{STYLE}</style></head><body>",
             "<h1>Semi-active damper in a periodic working environment: the paper's case studies</h1>",
             f"<p>Figures 4-13 of the source paper regenerated by semidamp, and Figs. 14-16 beyond it "
             f"({len(study.results)} periodic "
             f"solutions, compiled shooting at rtol 1e-10, {number(elapsed)} s). Conventions: F_D = A_P dp, positive "
             "when it resists a positive piston velocity; harmonics F_D = F_0 + sum_k [F_C,k cos k psi + "
             "F_S,k sin k psi], phase atan2(S, C). Figs. 1-3 of the paper are measurements and schematics. "
             f"Numbers are given to {DIGITS} significant digits (the CSV files hold them in full).</p>",
             "<p><b>Readings of Eq. 30.</b> The paper prints x_V = x_V,mean [1 + X_V cos(k psi + phi_X / k)] but "
             "describes Fig. 13 as closed loops over phi_X in [0, 2 pi), which fits cos(k psi + phi_X). Both are "
             "available (case key activity.phase_convention = \"eq30\" or \"shift\"). Figs. 11-12 use Eq. 30 as "
             "printed; Fig. 13 shows both, side by side.</p>",
             f"<p><b>{held} of {len(statements)} statements hold.</b> Numeric meanings used: "
             f"\"markedly\" = a rise of at least {paper.MARKEDLY * 100:.0f} % of the peak force; a phase "
             f"\"changes\" by at least {paper.PHASE_CHANGE_DEG:.0f} deg; \"barely varies\" = loop diameter "
             f"below {paper.BARELY * 100:.0f} % of the mean amplitude; \"largest\" loops = the two largest loop "
             "diameters (the largest distance between two points of a loop); hysteresis = force-velocity loop "
             "area divided by peak force times peak velocity.</p><ul>"]
    parts += [f"<li><a href='#fig{f.number}'>Fig. {f.number}: {html.escape(f.title)}</a></li>" for f in study.figures]
    parts.append("</ul>")
    for f in study.figures:
        if f.number == 14:
            parts.append("<h1 id='beyond'>Beyond the paper: the real damper</h1><p>Figs. 14-16 are not in the "
                         "paper. They take its damper to the device of its Fig. 1: two chambers at a charge pressure, "
                         "air in the oil, relief valves and a valve actuator of finite bandwidth (MODEL.md section "
                         "8), solved on the same compiled path.</p>")
        parts.append(f"<section id='fig{f.number}'><h2>Fig. {f.number}: {html.escape(f.title)}</h2>"
                     f"<p>{html.escape(f.description)}</p><p><b>Settings:</b> {html.escape(f.settings)}</p>")
        if f.choices:
            parts.append(f"<p class='choice'><b>This project's choice:</b> {html.escape(f.choices)}</p>")
        encoded = base64.b64encode(images[f.number]).decode()
        parts.append(f"<img alt='Fig. {f.number}' src='data:image/png;base64,{encoded}'>")
        parts.append(_statements(f))
        parts.append(f"{_table(f)}</section>")
    parts.append("</body></html>")
    return "".join(parts)


def reproduce(out: str | Path = "semidamp-paper", progress: bool = True, vector: str = "svg") -> Path:
    """Solve the paper's cases and write figures, data and ``report.html`` into ``out``.

    Files are written into a temporary folder first and moved into ``out`` one by one,
    each move atomic, so an interrupted run leaves no half-written file behind.
    """
    from semidamp.plotting import paper_figure

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    study = paper.compute(progress=progress)
    staging = Path(tempfile.mkdtemp(prefix=".semidamp-", dir=out))
    images: dict[int, bytes] = {}
    try:
        bar = progress_bar(len(study.figures), progress, unit="figure")
        for data in study.figures:
            stem = f"fig{data.number:02d}"
            fig = paper_figure(data)
            images[data.number] = _figure_png(fig)
            (staging / f"{stem}.png").write_bytes(images[data.number])
            fig.savefig(staging / f"{stem}.{vector}", format=vector)
            _write_csv(staging / f"{stem}.csv", ["case"] + [h for _, h in GRID_COLUMNS], _grid_rows(data))
            _write_csv(staging / f"{stem}_summary.csv", SUMMARY_COLUMNS,
                       (_summary_row(k, r) for k, r in data.results.items()))
            bar.update(1)
        bar.close()
        (staging / "report.html").write_text(_html(study, images, time.perf_counter() - start))
        for item in sorted(staging.iterdir()):
            os.replace(item, out / item.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return out
