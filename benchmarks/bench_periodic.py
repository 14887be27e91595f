"""Speed and accuracy of semidamp's periodic solvers against the paper's method.

Run as ``python benchmarks/bench_periodic.py`` (``--quick`` for a smaller run). Everything
is measured in this one run on the same cases:

- lean baseline: ``scipy.integrate.solve_ivp`` with LSODA at rtol 1e-6 and atol = rtol x the
  quasi-static pressure, a scalar ``math`` right-hand side, marching 10 cycles from dp = 0 and
  analysing the last one on a 1024-point grid: the leanest honest version of the paper's method
  (ratios are against it); the old baseline (NumPy on scalars, default atol) is kept beside it;
- peer: ``scipy.integrate.solve_bvp`` periodic collocation with an analytic Jacobian, at the
  loosest tol that reaches 1e-6 of the peak force;
- reference: semidamp's SciPy time marching at rtol 1e-12 (the accuracy yardstick);
- semidamp ``solve`` one case at a time, and ``solve_many`` on the batch and on a 64 x 64
  amplitude-phase grid.

Cases: the 30-point 3R phase sweep of Fig. 13 (X_V = 0.25), the Table 1 perturbation and
the passive orifice (d_o = 3.5 mm) at 50 beta0. Ratios are against the baseline of this run.
"""

from __future__ import annotations

import argparse
import bisect
import math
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
    return _analyse(sol, area, period, omega, y_amp)


def _lean_activity(activity):
    """The activity as a plain-Python function of psi, as a user would write it."""
    if isinstance(activity, sd.SingleHarmonicActivity):
        k, x, offset = activity.order, activity.amplitude, activity.offset
        return lambda psi: 1.0 + x * math.cos(k * psi + offset)
    if isinstance(activity, sd.PiecewiseCubicActivity):
        knots, values = list(activity.azimuth), list(activity.perturbation)

        def piecewise(psi):
            psi = psi % (2 * math.pi)
            j = min(max(bisect.bisect_right(knots, psi) - 1, 0), len(knots) - 2)
            u = (psi - knots[j]) / (knots[j + 1] - knots[j])
            return 1.0 + values[j] + (values[j + 1] - values[j]) * u * u * (3.0 - 2.0 * u)

        return piecewise
    return lambda psi: 1.0


def lean_baseline_solve(mapping: dict) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The same method written lean: scalar ``math`` in the right-hand side and an absolute
    tolerance scaled to the pressure (rtol x the quasi-static peak, which a user estimates from
    the orifice equation), LSODA rtol 1e-6, 10 cycles, FFT of the last."""
    case = sd.load_case(mapping)
    g, fl, exc = case.geometry, case.fluid, case.excitation
    area, v01, v02, beta = g.piston_area, g.chamber_volume, g.chamber_volume_2, fl.compressibility
    omega = 2 * math.pi * exc.frequency
    y_amp = exc.amplitude
    restrictor = case.valve.restrictor
    k = restrictor.discharge_coefficient * restrictor.area * math.sqrt(2.0 / restrictor.density)
    opening = _lean_activity(case.valve.activity)
    scale = (area * y_amp * omega / k) ** 2  # quasi-static peak dp of the nominal valve

    def rhs(t, p):
        psi = omega * t
        s, c = math.sin(psi), math.cos(psi)
        y = y_amp * s
        dp = p[0]
        q = k * opening(psi) * math.copysign(math.sqrt(abs(dp)), dp)
        return [(1.0 / (v01 - area * y) + 1.0 / (v02 + area * y)) / beta * (area * y_amp * omega * c - q)]

    period = 1 / exc.frequency
    sol = solve_ivp(rhs, (0, 10 * period), [0.0], method="LSODA", rtol=1e-6, atol=1e-6 * scale, dense_output=True)
    return _analyse(sol, area, period, omega, y_amp)


GRID = 1024  # points of the last cycle analysed by FFT


def _analyse(sol, area, period, omega, y_amp):
    """Harmonics 0-8, peak and W_PC of the last of 10 marched cycles."""
    t = 9 * period + np.arange(GRID) * period / GRID
    return _spectrum(area * sol.sol(t)[0], y_amp)


def _spectrum(force, y_amp):
    """(cos, sin, peak, W_PC) of a force sampled on GRID uniform azimuths of y_P = Y sin psi."""
    spectrum = np.fft.rfft(force) / (GRID / 2)
    cos, sin = spectrum.real[:9].copy(), -spectrum.imag[:9].copy()
    cos[0] /= 2
    psi = np.arange(GRID) * 2 * np.pi / GRID
    work = float(np.sum(force * y_amp * np.cos(psi)) * 2 * np.pi / GRID)
    return cos, sin, float(np.max(np.abs(force))), work


def bvp_solve(mapping: dict, tol: float) -> tuple[np.ndarray, np.ndarray, float, float]:
    """The strongest peer a user could pick: periodic collocation with ``solve_bvp`` (the
    periodicity dp(0) = dp(T) as its boundary condition) on the same ODE in azimuth, with an
    analytic Jacobian (its infinite slope at dp = 0 floored at 1e-9 of the scale)."""
    from scipy.integrate import solve_bvp

    case = sd.load_case(mapping)
    g, fl, exc = case.geometry, case.fluid, case.excitation
    area, v01, v02, beta = g.piston_area, g.chamber_volume, g.chamber_volume_2, fl.compressibility
    omega = 2 * math.pi * exc.frequency
    y_amp = exc.amplitude
    restrictor = case.valve.restrictor
    k = restrictor.discharge_coefficient * restrictor.area * math.sqrt(2.0 / restrictor.density)
    activity = case.valve.activity
    scale = (area * y_amp * omega / k) ** 2

    def capacity(psi):
        y = y_amp * np.sin(psi)
        return (1.0 / (v01 - area * y) + 1.0 / (v02 + area * y)) / beta / omega

    # in the state x = dp / scale: solve_bvp's tolerances are relative to O(1) quantities
    def fun(psi, x):
        dp = scale * x[0]
        q = k * activity.value(psi) * np.sign(dp) * np.sqrt(np.abs(dp))
        return (capacity(psi) * (area * y_amp * omega * np.cos(psi) - q) / scale)[None, :]

    def fun_jac(psi, x):
        dp = np.maximum(np.abs(scale * x[0]), 1e-9 * scale)
        return (-capacity(psi) * k * activity.value(psi) / (2.0 * np.sqrt(dp)))[None, None, :]

    def bc(a, b):
        return np.array([a[0] - b[0]])

    psi = np.linspace(0.0, 2 * np.pi, 181)
    quasi = np.sign(np.cos(psi)) * (area * y_amp * omega * np.cos(psi) / (k * activity.value(psi))) ** 2 / scale
    sol = solve_bvp(fun, bc, psi, quasi[None, :], fun_jac=fun_jac, tol=tol, max_nodes=200_000, bc_tol=tol)
    if not sol.success:
        raise RuntimeError(f"solve_bvp failed at tol {tol:g}: {sol.message}")
    return _spectrum(area * scale * sol.sol(np.arange(GRID) * 2 * np.pi / GRID)[0], y_amp)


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


def measure(method, cases, refs, repeats: int) -> tuple[float, list[float], list[float]]:
    """(median seconds, harmonic errors, W_PC errors) of ``method(case)`` over the cases."""
    times, errs, werrs = [], [], []
    for c, ref in zip(cases, refs, strict=True):
        seconds, out = timed(lambda c=c: method(c), repeats)
        times.append(seconds)
        e, w = errors(*out, ref)
        errs.append(e)
        werrs.append(w)
    return statistics.median(times), errs, werrs


def row(label: str, seconds: float, baseline: float, error: float, work_error: float, old: float) -> str:
    return (f"| {label:<44} | {seconds * 1e3:10.3f} | {1 / seconds:10.0f} | {baseline / seconds:8.1f}x "
            f"| {error:9.1e} | {work_error:9.1e} | {old / seconds:8.0f}x |")


HEADER = ("| method | ms / solution | solutions / s | vs lean baseline | max harmonic err / peak | W_PC rel. err "
          "| vs old baseline |\n| --- | ---: | ---: | ---: | ---: | ---: | ---: |")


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
    old_baseline, base_err, base_werr = measure(baseline_solve, cases, refs, 1)
    print("lean baseline (math, atol scaled, LSODA rtol 1e-6, 10 cycles) ...", flush=True)
    baseline, lean_err, lean_werr = measure(lean_baseline_solve, cases, refs, 3)

    print("peer (solve_bvp periodic collocation, analytic Jacobian) ...", flush=True)
    bvp = {}
    for tol in (1e-3, 1e-4, 1e-5, 1e-6):
        try:
            seconds, errs, werrs = measure(lambda c, tol=tol: bvp_solve(c, tol), cases, refs, 1)
            bvp[tol] = (seconds, max(errs), max(werrs))
        except RuntimeError:
            bvp[tol] = (float("nan"), float("nan"), float("nan"))
            continue
        if bvp[tol][1] <= 1e-6:
            break

    print("\n## One case at a time (ratios against the lean baseline; the old baseline's in the last column)\n")
    print(HEADER)
    print(row("old baseline: NumPy rhs, default atol", old_baseline, baseline, max(base_err), max(base_werr),
              old_baseline))
    print(row("lean baseline: math rhs, atol = rtol x scale", baseline, baseline, max(lean_err), max(lean_werr),
              old_baseline))
    for tol, (seconds, e, w) in bvp.items():
        print(row(f"peer: solve_bvp tol {tol:.0e}", seconds, baseline, e, w, old_baseline))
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
                  float(error[i].max()), max(werrs), old_baseline))
    reference_path = statistics.median(
        timed(lambda m=m: sd.Shooting(rtol=1e-8, tolerance=1e-8).solve(m).summary(8), 1)[0] for m in models[:3])
    print(row("semidamp solve, SciPy shooting, rtol 1e-8", reference_path, baseline, float("nan"), float("nan"),
              old_baseline))
    # per case, the loosest tolerance whose answer is within 1e-6 of the peak force
    pick = np.argmax(error <= 1e-6, axis=0)
    chosen = cost[pick, np.arange(len(cases))]
    single = float(np.median(chosen))
    print(f"\nsingle solve at max harmonic error <= 1e-6 of peak (per case the loosest rtol that meets it: "
          f"{', '.join(f'{tolerances[k]:.0e}' for k in sorted(set(pick)))}): median {single * 1e3:.3f} ms, "
          f"{baseline / single:.0f}x the lean baseline (target >= 300x), {old_baseline / single:.0f}x the old; "
          f"the 50 beta0 case needs rtol {tolerances[pick[-1]]:.0e}: {chosen[-1] * 1e3:.3f} ms")
    rtol = tolerances[int(np.median(pick))]

    print("\n## Batches (solve_many, summaries only)\n")
    solver = CompiledShooting(rtol=rtol, tolerance=rtol)
    grid = grid_cases(16 if args.quick else 64)
    print("| batch | cases | workers | s | solutions / s | vs lean baseline |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    throughput = {}
    for label, batch in (("paper cases", cases), (f"{int(len(grid) ** 0.5)}^2 amplitude-phase grid", grid)):
        # the mappings themselves: every run builds, checks and packs its cases inside the timing;
        # a batch of a few cases takes milliseconds, so the median of several runs
        for workers in (1, os.cpu_count() or 1):
            seconds, summary = timed(lambda p=batch, w=workers: sd.solve_many(p, solver, workers=w,
                                                                             summaries_only=True),
                                     7 if len(batch) < 1000 else 1)
            rate = len(batch) / seconds
            throughput[(label, workers)] = rate
            print(f"| {label} | {len(batch)} | {workers} | {seconds:.3f} | {rate:.0f} | {rate * baseline:.0f}x |")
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
    print("| cases | s | solutions / s | peak RSS, MiB |")
    print("| ---: | ---: | ---: | ---: |")
    large = grid_cases(317)[:100_000]  # the same amplitude-phase square, finer
    for n in (64, 256, 1024, len(grid), 10_000, 100_000) if not args.quick else (16, 64, len(grid)):
        batch = grid[:n] if n <= len(grid) else large[:n]
        seconds, _ = timed(lambda p=batch: sd.solve_many(p, solver, summaries_only=True), 1)
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(f"| {n} | {seconds:.3f} | {n / seconds:.0f} | {rss:.0f} |", flush=True)

    print("\n## The command line, as a fresh process\n")
    warm = statistics.median(cli_time(None) for _ in range(3))
    with tempfile.TemporaryDirectory() as empty:
        cold = cli_time(empty)
    print(f"`semidamp solve`: warm compile cache {warm:.2f} s (target <= 1.0 s), "
          f"cold cache {cold:.2f} s (target <= 15 s)")
    grid_rate = throughput[(f"{int(len(grid) ** 0.5)}^2 amplitude-phase grid", os.cpu_count() or 1)]
    print(f"\nsolve_many on the grid: {grid_rate:.0f} solutions/s (target >= 10000), "
          f"{grid_rate * baseline:.0f}x the lean baseline")


if __name__ == "__main__":
    main()
