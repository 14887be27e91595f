"""Speed and accuracy of semidamp's periodic solvers against the paper's method.

Run as ``python benchmarks/bench_periodic.py`` (``--quick`` for a smaller run). Everything
is measured in this one run on the same cases:

- baseline: ``scipy.integrate.solve_ivp`` with LSODA at rtol 1e-6, marching 10 cycles from
  dp = 0 and analysing the last one on a 1024-point grid, as a user of the paper's method
  would write it (a plain NumPy right-hand side, independent of semidamp);
- reference: semidamp's SciPy time marching at rtol 1e-12 (the accuracy yardstick);
- semidamp ``solve`` one case at a time, and ``solve_many`` on the batch and on a 64 x 64
  amplitude-phase grid.

Cases: the 30-point 3R phase sweep of Fig. 13 (X_V = 0.25), the Table 1 perturbation and
the passive orifice (d_o = 3.5 mm) at 50 beta0. Ratios are against the baseline of this run.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

import semidamp as sd
from semidamp.solvers import TimeMarching
from semidamp.solvers.compiled import CompiledShooting

TABLE1 = {"kind": "piecewise", "azimuth_deg": [0, 45, 75, 105, 135, 360], "perturbation": [0, 0, -0.75, -0.75, 0, 0]}


def paper_cases() -> list[dict]:
    sweep = [{"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": float(p)}}
             for p in np.arange(30) * 12.0]
    return sweep + [{"activity": TABLE1},
                    {"valve": {"kind": "orifice", "diameter": 0.0035}, "fluid": {"compressibility": 50 * 1.39e-9}}]


def grid_cases(n: int = 64) -> list[dict]:
    return [{"activity": {"kind": "harmonic", "order": 3, "amplitude": float(a), "phase_deg": float(p)}}
            for a in np.linspace(0.02, 0.5, n) for p in np.linspace(0.0, 360.0, n, endpoint=False)]


# ----------------------------------------------------------------------------- the baseline
def baseline_solve(mapping: dict) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The paper's method as a user writes it: LSODA, 10 cycles from dp = 0, FFT of the last."""
    case = sd.load_case(mapping)
    g, fl, exc = case.geometry, case.fluid, case.excitation
    area, v01, v02, beta = g.piston_area, g.chamber_volume, g.chamber_volume_2, fl.compressibility
    omega = 2 * np.pi * exc.frequency
    y_amp = exc.amplitude
    restrictor = case.valve.restrictor
    cd, rho = restrictor.discharge_coefficient, restrictor.density
    base_area = restrictor.area
    activity = case.valve.activity

    def rhs(t, p):
        psi = omega * t
        y = y_amp * np.sin(psi)
        v = y_amp * omega * np.cos(psi)
        a_v = base_area * activity.value(psi)
        q = np.sign(p) * cd * a_v * np.sqrt(2 * np.abs(p) / rho)
        return (1 / (v01 - area * y) + 1 / (v02 + area * y)) / beta * (area * v - q)

    period = 1 / exc.frequency
    sol = solve_ivp(rhs, (0, 10 * period), [0.0], method="LSODA", rtol=1e-6, dense_output=True)
    n = 1024
    t = 9 * period + np.arange(n) * period / n
    force = area * sol.sol(t)[0]
    spectrum = np.fft.rfft(force) / (n / 2)
    cos, sin = spectrum.real[:9].copy(), -spectrum.imag[:9].copy()
    cos[0] /= 2
    psi = omega * (t - 9 * period)
    rate = y_amp * np.cos(psi)
    work = float(np.sum(force * rate) * 2 * np.pi / n)
    return cos, sin, float(np.max(np.abs(force))), work


# ----------------------------------------------------------------------------- helpers
def errors(cos, sin, peak, work, ref) -> tuple[float, float]:
    """(max harmonic error over orders 1-8 / peak force, relative W_PC error)."""
    gap = np.hypot(cos[1:9] - ref.harmonics.cos[1:9], sin[1:9] - ref.harmonics.sin[1:9])
    return float(np.max(gap) / ref.peak_force), abs(work / ref.work_per_cycle - 1.0)


def timed(function, repeats: int) -> tuple[float, object]:
    times = []
    out = None
    for _ in range(repeats):
        start = time.perf_counter()
        out = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def row(label: str, seconds: float, baseline: float, error: float, work_error: float) -> str:
    return (f"| {label:<44} | {seconds * 1e3:10.3f} | {1 / seconds:10.0f} | {baseline / seconds:8.0f}x "
            f"| {error:9.1e} | {work_error:9.1e} |")


HEADER = ("| method | ms / solution | solutions / s | speed-up | max harmonic err / peak | W_PC rel. err |\n"
          "| --- | ---: | ---: | ---: | ---: | ---: |")


def cli_time(cache_dir: str | None) -> float:
    env = dict(os.environ)
    if cache_dir:
        env["NUMBA_CACHE_DIR"] = cache_dir
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "semidamp.cli", "solve"], env=env, check=True, capture_output=True)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer cases and repeats")
    args = parser.parse_args()
    cases = paper_cases()
    if args.quick:
        cases = cases[::5] + cases[-2:]
    repeats = 3 if args.quick else 5
    print(f"semidamp {sd.__version__}: {len(cases)} paper cases, {os.cpu_count()} cores\n")

    # warm the compile cache so compilation is not timed below
    sd.solve_many(cases[:2], summaries_only=True)

    print("reference (SciPy DOP853 marching, rtol 1e-12) ...", flush=True)
    refs = [TimeMarching(rtol=1e-12, tolerance=1e-12).solve(sd.load_case(c).model()).summary(8) for c in cases]

    print("baseline (solve_ivp LSODA rtol 1e-6, 10 cycles) ...", flush=True)
    base_times, base_err, base_werr = [], [], []
    for c, ref in zip(cases, refs, strict=True):
        seconds, out = timed(lambda c=c: baseline_solve(c), 1)
        base_times.append(seconds)
        e, w = errors(*out, ref)
        base_err.append(e)
        base_werr.append(w)
    baseline = statistics.median(base_times)

    print("\n## One case at a time\n")
    print(HEADER)
    print(row("baseline: LSODA rtol 1e-6, 10 cycles", baseline, baseline, max(base_err), max(base_werr)))
    models = [sd.load_case(c).model() for c in cases]
    tolerances = (1e-4, 1e-5, 1e-6, 1e-8, 1e-10)
    cost = np.zeros((len(tolerances), len(cases)))
    error = np.zeros_like(cost)
    for i, rtol in enumerate(tolerances):
        solver = CompiledShooting(rtol=rtol, tolerance=rtol)
        werrs = []
        for j, (model, ref) in enumerate(zip(models, refs, strict=True)):
            cost[i, j], s = timed(lambda m=model, s=solver: s.solve(m).summary(8), repeats)
            error[i, j], w = errors(s.harmonics.cos, s.harmonics.sin, s.peak_force, s.work_per_cycle, ref)
            werrs.append(w)
        print(row(f"semidamp solve, compiled, rtol {rtol:.0e}", float(np.median(cost[i])), baseline,
                  float(error[i].max()), max(werrs)))
    reference_path = statistics.median(
        timed(lambda m=m: sd.Shooting(rtol=1e-8, tolerance=1e-8).solve(m).summary(8), 1)[0] for m in models[:3])
    print(row("semidamp solve, SciPy shooting, rtol 1e-8", reference_path, baseline, float("nan"), float("nan")))
    # per case, the loosest tolerance whose answer is within 1e-6 of the peak force
    pick = np.argmax(error <= 1e-6, axis=0)
    chosen = cost[pick, np.arange(len(cases))]
    single = float(np.median(chosen))
    print(f"\nsingle solve at max harmonic error <= 1e-6 of peak (per case the loosest rtol that meets it: "
          f"{', '.join(f'{tolerances[k]:.0e}' for k in sorted(set(pick)))}): median {single * 1e3:.3f} ms, "
          f"{baseline / single:.0f}x the baseline (target >= 300x); "
          f"the 50 beta0 case needs rtol {tolerances[pick[-1]]:.0e}: {chosen[-1] * 1e3:.3f} ms")
    rtol = tolerances[int(np.median(pick))]

    print("\n## Batches (solve_many, summaries only)\n")
    solver = CompiledShooting(rtol=rtol, tolerance=rtol)
    grid = grid_cases(16 if args.quick else 64)
    print("| batch | cases | workers | s | solutions / s | vs baseline |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    throughput = {}
    for label, batch in (("paper cases", cases), (f"{int(len(grid) ** 0.5)}^2 amplitude-phase grid", grid)):
        prepared = [sd.load_case(c) for c in batch]
        for workers in (1, os.cpu_count() or 1):
            seconds, summary = timed(lambda p=prepared, w=workers: sd.solve_many(p, solver, workers=w,
                                                                                summaries_only=True), 1)
            rate = len(batch) / seconds
            throughput[(label, workers)] = rate
            print(f"| {label} | {len(batch)} | {workers} | {seconds:.2f} | {rate:.0f} | {rate * baseline:.0f}x |")
    sample = np.random.default_rng(1).choice(len(grid), 8, replace=False)
    grid_refs = [TimeMarching(rtol=1e-12, tolerance=1e-12).solve(sd.load_case(grid[i]).model()).summary(8)
                 for i in sample]
    grid_errs = []
    for i, ref in zip(sample, grid_refs, strict=True):
        s = solver.solve(sd.load_case(grid[i]).model()).summary(8)
        grid_errs.append(errors(s.harmonics.cos, s.harmonics.sin, s.peak_force, s.work_per_cycle, ref)[0])
    print(f"\ngrid accuracy on 8 sampled points: max harmonic error / peak {max(grid_errs):.1e}")
    per_case_bytes = summary.nbytes / len(summary)
    print(f"summary memory: {per_case_bytes:.0f} B per case, {per_case_bytes * 1e5 / 2**20:.1f} MiB for 1e5 cases; "
          f"peak RSS of this run {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")

    print("\n## Growth with the number of cases (all cores)\n")
    print("| cases | s | solutions / s |")
    print("| ---: | ---: | ---: |")
    for n in (64, 256, 1024, len(grid)) if not args.quick else (16, 64, len(grid)):
        prepared = [sd.load_case(c) for c in grid[:n]]
        seconds, _ = timed(lambda p=prepared: sd.solve_many(p, solver, summaries_only=True), 1)
        print(f"| {n} | {seconds:.3f} | {n / seconds:.0f} |")

    print("\n## The command line, as a fresh process\n")
    warm = statistics.median(cli_time(None) for _ in range(3))
    with tempfile.TemporaryDirectory() as empty:
        cold = cli_time(empty)
    print(f"`semidamp solve`: warm compile cache {warm:.2f} s (target <= 1.5 s), "
          f"cold cache {cold:.2f} s (target <= 15 s)")
    grid_rate = throughput[(f"{int(len(grid) ** 0.5)}^2 amplitude-phase grid", os.cpu_count() or 1)]
    print(f"\nsolve_many on the grid: {grid_rate:.0f} solutions/s (target >= 5000), "
          f"{grid_rate * baseline:.0f}x the baseline")


if __name__ == "__main__":
    main()
