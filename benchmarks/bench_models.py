"""What the real damper's parts cost on the compiled path, at the same accuracy.

Run as ``python benchmarks/bench_models.py`` (``--quick``: fewer tolerances). The ladder of
models, all on the Table 1 schedule at Table 2 values:

1. single-state (the paper's model);
2. two chambers at 3 MPa with 1 % air;
3. + a pair of dynamic relief poppets (Fig. 14's: 4 g, 260 Hz), once with the damping
   ratio 0.7 of Fig. 14, at which the poppets buzz against the chambers (about 130 lift-offs
   and seatings a cycle), and once well damped (4), at which they lift and seat once;
4. + a second-order valve actuator (50 Hz, damping ratio 0.7);
5. the single-state and the two-chamber damper on the lag hinge of the reference blade
   (``[rotor]``: the blade moves the damper; two more states).

For each model a reference is computed by an independent integrator (SciPy's DOP853,
marched to its periodic state at rtol 1e-10); then semidamp's compiled shooting at a ladder
of tolerances; every tolerance whose harmonics are within 1e-6 of the peak force of the
reference is timed, and the cheapest is the cost "at the same accuracy". The peer beside it
is what a user of SciPy would run on the same model: semidamp's SciPy time marching
(``solve_ivp`` with events for every switch) at rtol 1e-8.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import semidamp as sd
from semidamp.solvers import TimeMarching
from semidamp.solvers.compiled import CompiledShooting

TABLE1 = {"kind": "piecewise", "azimuth_deg": [0, 45, 75, 105, 135, 360], "perturbation": [0, 0, -0.75, -0.75, 0, 0]}
TWO = {"activity": TABLE1, "damper": {"model": "two-chamber", "charge_pressure": 3e6}, "fluid": {"air_fraction": 0.01}}
POPPETS = {"model": "dynamic", "max_area": 3e-5, "crack_pressure": 3.0e6, "full_open_pressure": 3.6e6, "mass": 0.004,
           "seat_diameter": 0.006}
ACTUATOR = {"kind": "second-order", "natural_frequency": 50.0, "damping_ratio": 0.7}
TARGET = 1e-6  # max harmonic error / peak force


def ladder() -> dict[str, dict]:
    out = {"single-state": {"activity": TABLE1}, "two-chamber, 1 % air": TWO}
    for zeta, label in ((0.7, "buzzing"), (4.0, "damped")):
        relief = dict(TWO, relief=dict(POPPETS, damping_ratio=zeta))
        out[f"+ relief poppets, zeta {zeta:g} ({label})"] = relief
        out[f"+ relief ({label}) + 2nd-order actuator"] = dict(relief, actuator=ACTUATOR)
    # the damper on the lag hinge of the reference blade (MODEL.md section 9): moved by the
    # blade, whose lag angle and rate are two more states
    out["rotor: blade + single-state damper"] = {"activity": TABLE1, "rotor": {}}
    out["rotor: blade + two-chamber, 1 % air"] = dict(TWO, rotor={})
    return out


def timed(function, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        out = function()
        times.append(time.perf_counter() - start)
    return statistics.median(times), out


def harmonic_error(summary, reference) -> float:
    gap = np.hypot(summary.harmonics.cos[1:9] - reference.harmonics.cos[1:9],
                   summary.harmonics.sin[1:9] - reference.harmonics.sin[1:9])
    return float(np.max(gap) / reference.peak_force)


def at_the_same_accuracy(model, reference, integrator: str, tolerances, repeats: int):
    """(rtol, seconds, error, report) at the cheapest rtol whose harmonics meet TARGET: what a
    user tuning the tolerance for this accuracy would pick. The loosest one that meets it is
    not always the cheapest: at rtol = tolerance the periodicity test sits at the integrator's
    noise, and a first Newton window just above it costs two more."""
    best = None
    for rtol in tolerances:
        solver = CompiledShooting(rtol=rtol, tolerance=rtol, integrator=integrator, raise_on_failure=False)
        solution = solver.solve(model)  # compiles on first use, outside the timing
        if not solution.report.converged:  # e.g. stalled at the integrator's noise: tighter
            continue
        error = harmonic_error(solution.summary(8), reference)
        if error <= TARGET:
            seconds, solution = timed(lambda s=solver, m=model: s.solve(m), repeats)
            if best is None or seconds < best[1]:
                best = (rtol, seconds, error, solution.report)
            elif seconds > 2 * best[1]:
                break  # tighter only costs more from here
    return best  # None: no tolerance of the ladder meets the target


def cell(pick, tolerances) -> str:
    """'rtol, ms' of a pick, or why there is none."""
    if pick is None:
        return f"none down to {tolerances[-1]:.0e}"
    return f"{pick[0]:.0e}, {pick[1] * 1e3:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="fewer tolerances and repeats")
    args = parser.parse_args()
    tolerances = (1e-5, 1e-6, 1e-7, 1e-8) if args.quick else (1e-4, 1e-5, 1e-6, 1e-7, 1e-8, 1e-9)
    repeats = 3 if args.quick else 7
    cases = ladder()
    print(f"semidamp {sd.__version__}: the real damper's parts at the same accuracy "
          f"(max harmonic error <= {TARGET:g} of the peak force)\n")
    rows = []
    for name, mapping in cases.items():
        model = sd.load_case(mapping).model()
        # a blade's lightly damped lag mode does not settle to 1e-10 from cycle to cycle within
        # the 200 marched periods: the rotor's reference is periodic to 1e-8 of the state scale,
        # a hundredth of the accuracy asked of the solutions
        settled = 1e-8 if "rotor" in mapping else 1e-10
        print(f"{name}: reference (SciPy DOP853 marching, rtol 1e-10, periodic to {settled:g}) ...", flush=True)
        reference = TimeMarching(rtol=1e-10, tolerance=settled, integrator="DOP853").solve(model).summary(8)
        try:
            peer, _ = timed(lambda m=model: TimeMarching(rtol=1e-8, tolerance=1e-8, integrator="DOP853").solve(m), 1)
        except sd.ConvergenceError:  # not periodic within its 200 periods
            peer = float("nan")
        picks = {integrator: at_the_same_accuracy(model, reference, integrator, tolerances, repeats)
                 for integrator in ("DOP853", "Radau")}
        # auto is one of the two: its pick is that integrator's (timing it again only added
        # the run-to-run noise, and a second tolerance at the same cost)
        chosen = "Radau" if CompiledShooting(integrator="auto").stiff(model.compiled()) else "DOP853"
        picks["auto"] = picks[chosen]
        rows.append((name, model.compiled().n_states, picks, peer))

    single = rows[0][2]["auto"][1]
    print("\n| model | states | auto: integrator, rtol | ms / solution | vs single-state | harmonic err / peak | "
          "events / cycle | DOP853: rtol, ms | Radau: rtol, ms | SciPy marching rtol 1e-8, ms |")
    print("| --- | ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |")
    for name, n, picks, peer in rows:
        if picks["auto"] is None:
            raise SystemExit(f"{name}: no tolerance down to {tolerances[-1]:g} meets the accuracy target")
        rtol, seconds, error, report = picks["auto"]
        others = " | ".join(cell(picks[k], tolerances) for k in ("DOP853", "Radau"))
        print(f"| {name} | {n} | {report.integrator.split()[0]}, {rtol:.0e} | {seconds * 1e3:.2f} | "
              f"{seconds / single:.1f}x | {error:.1e} | {report.events} | {others} | {peer * 1e3:.0f} |")
    print("\ntarget: each model at most 5x the single-state case")
    if not args.quick:
        crossover(repeats)


def crossover(repeats: int) -> None:
    """Which integrator for fast poppets: DOP853 and Radau at the same accuracy as the poppets'
    natural frequency rises (the mass falls as 1/f^2), damped and buzzing. The reference is
    the compiled DOP853 at rtol 1e-11 (periodic to 1e-10), and beside it how far Radau at
    1e-8 is from it (its quadratures are error-controlled per unit step: at 1e-10 a buzzing
    poppet takes it beyond its step budget)."""
    print("\n## Integrator choice against the poppets' natural frequency (two chambers, Table 1)\n")
    print("| poppet frequency, Hz | zeta | stiffness per rad | references' gap / peak | DOP853: rtol, ms | "
          "Radau: rtol, ms | faster |")
    print("| ---: | ---: | ---: | ---: | ---: | ---: | --- |")
    base = sd.load_case(dict(TWO, relief=POPPETS)).relief.natural_frequency
    for frequency in (base, 4 * base, 16 * base):
        for zeta in (4.0, 0.7):
            mass = POPPETS["mass"] * (base / frequency) ** 2
            model = sd.load_case(dict(TWO, relief=dict(POPPETS, mass=mass, damping_ratio=zeta))).model()
            reference = CompiledShooting(rtol=1e-11, tolerance=1e-10, integrator="DOP853").solve(model).summary(8)
            check = CompiledShooting(rtol=1e-8, tolerance=1e-9, integrator="Radau").solve(model).summary(8)
            ladder_of_tolerances = (1e-4, 1e-5, 1e-6, 1e-7, 1e-8)
            picks = {k: at_the_same_accuracy(model, reference, k, ladder_of_tolerances, repeats)
                     for k in ("DOP853", "Radau")}
            cells = " | ".join(cell(picks[k], ladder_of_tolerances) for k in ("DOP853", "Radau"))
            met = [k for k in picks if picks[k] is not None]
            faster = min(met, key=lambda k: picks[k][1]) if met else "neither"
            print(f"| {frequency:.0f} | {zeta:g} | {model.compiled().stiffness:.0f} | "
                  f"{harmonic_error(check, reference):.1e} | {cells} | {faster} |", flush=True)


if __name__ == "__main__":
    main()
