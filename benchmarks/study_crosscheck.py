"""The compiled integrators against each other on random real dampers.

Run as ``python benchmarks/study_crosscheck.py [--seed N] [--seconds S]``. It draws cases of
the real damper (two chambers at a charge pressure, air, static or dynamic relief, actuators
with rate limits, check valves, leakage, seal friction; a harmonic, piecewise cubic or
multiharmonic schedule, saturated or not; a two-harmonic stroke, or the reference blade's
lag hinge moving the damper) and solves each
with the compiled DOP853 and the compiled Radau at rtol = tolerance = 1e-9 (``--rtol``: another,
where users run, 1e-6 say; ``--against shooting``: the compiled DOP853 against SciPy's shooting,
an independent implementation of the model's equations, events and Newton, far slower, so
fewer cases). Two independent integrations of one orbit agree to about that, so a
case whose harmonics, W_PC or peak force differ by more than 1e-6, or 100 rtol where that is
more (of the peak, relative), is a defect or an ill-conditioned orbit
(a Floquet multiplier within 1e-3 of 1); those cases are printed as case mappings to solve again.
A case that fails on both with the same reason (a chamber below the floor without air or check
valves, which the model reports by design) is counted apart.

It found, in this order: Newton moving a seated poppet's lift (spurious orbits up to 0.9 of
the peak away), the extreme estimate of a step that ended on a switch, a second-order actuator
chattering at its rate limit, check-valve cases that could not be built, and (seed 11) a
chattering poppet grazing its seat inside one step, which DOP853 stepped over (its peak force
3.7e-4 off Radau's at rtol 1e-9), (seed 23) Newton's steps taking a blade's two-chamber
damper below zero absolute pressure, where DOP853 converged on a spurious standstill, (seed 29)
the small steps about one flat minimum of the force crowding out the step that held a deeper
one, (seed 37, --rtol 1e-6) an overdamped poppet chattering at its seat, landed short of each
crossing where its switch rested within tolerance, and (seed 41) Radau's steps failing to follow
a crossing within 1e-14 rad of a step's start under that landing rule. At --rtol 1e-6, seed 47:
Newton moving the lift of a poppet seated at the window's start that lifted inside its first
windows (16-22 % off), a chamber dipping below the floor inside one step (a converged orbit
through negative pressure), DOP853's Newton not converging on an overdamped poppet with a
rate-limited actuator (auto now retries with Radau); seed 59 at 1e-9: the deepest of 34 rippled
minima of a buzzing poppet's force lost from the kept steps (6.5e-6 of the peak); seed 61
against shooting at 1e-8: SciPy's solvers not changing a seated poppet's mode at a start
beyond its switch, and a guess whose mass was 0.3 % off the charge's, which the marching
solver kept (its orbit 2.2 MPa high); seed 71 at 1e-6: on a blade, the check valves' replenished
charge found from the damper's orbit on the guessed motion, not the blade's (the valves passed
fluid on the orbit and Newton stalled), and Radau's step after an event growing from a landing
of 2e-15 rad (a rate limit left and entered again at once); seed 73 at 1e-6: a ringing poppet's
seating stepped over where the parabola of its switch over a step stayed above the seat while
the step's cubic went below it (peaks 4e-4 to 1.1e-2 off); seed 79 against shooting at 1e-8:
SciPy's shooting taking every damper's monodromy from differences of the period map (a blade
near 10 kPa stalled; two orbits came out 1.4e-6 and 1.9e-6 off at the peak). Left as they are: a poppet whose lift
only touches its seat (a graze 100 times the lift's tolerance deep) seats or not depending on the
global error before it; DOP853 at rtol 1e-6 misses such touches (seed 71: peaks 9.3e-4 and
1.3e-3 off), from 1e-7 it is within 4e-7. Seeds 89 (1e-7) and 97 (1e-6): nothing new (7910 and
8640 cases agree, none differ, 7 and 7 noise stalls that auto solves). Seed 103 (1e-6): a change
to DOP853's step after a crossing, then reverted (a peak 4.2e-4 high from the dense output of a
step at the stability limit after a lift-off); a touch as above, 5.3e-3 of the peak; and Radau
seating and freeing a poppet just above its crack pressure more than 10000 times, its lift 1.2
tolerances below the seat in one step (now a switch just fired holds a hysteresis band), and
DOP853's minimum force 4.7e-4 of the peak too deep from a bump in the dense output of a step at
its stability limit after a lift-off (an extreme from such a step is now checked by a real step).
Seed 107 (1e-9): Radau's steps falling below 1e-14 rad at a static relief's crack pressure on a
blade with check valves, after 37,000 steps of 2.5e-4 rad (auto takes DOP853 there). Seeds 109
(1e-6) and 113 (1e-8), 131 (1e-7): only touches as above (DOP853 1.7e-3 and 1.4e-3 off at 1e-6,
5.0e-6 at 1e-8, 8.6e-4 at 1e-7 where the orbit's lift stays 1.5e-11 m above the seat); seed 127
against shooting at 1e-8: SciPy's shooting 5.2e-3 off (right at 1e-10), and its crossings
chattering on a 1 g poppet at zeta = 4.
"""

from __future__ import annotations

import argparse
import json
import random
import time

import numpy as np

import semidamp as sd
from semidamp.errors import ConvergenceError, InputError
from semidamp.solvers.compiled import CompiledShooting

TOLERANCE = 1e-6


def random_activity(rng: random.Random) -> dict:
    """A valve schedule: one harmonic (Eq. 30), a piecewise cubic one with kinks (Table 1's kind),
    or several harmonics, these sometimes saturated at a minimum opening."""
    draw = rng.random()
    if draw < 0.5:
        return {"kind": "harmonic", "order": rng.randint(1, 4), "amplitude": round(rng.uniform(0, 0.5), 3),
                "phase_deg": round(rng.uniform(0, 360), 1)}
    if draw < 0.8:
        inner = sorted(rng.sample(range(10, 350, 5), rng.randint(2, 4)))
        return {"kind": "piecewise", "azimuth_deg": [0, *inner, 360],
                "perturbation": [0.0, *(round(rng.uniform(-0.8, 0.8), 2) for _ in inner), 0.0]}
    orders = rng.randint(2, 3)
    activity = {"kind": "multiharmonic", "cos": [round(rng.uniform(-0.3, 0.3), 3) for _ in range(orders)],
                "sin": [round(rng.uniform(-0.3, 0.3), 3) for _ in range(orders)]}
    if rng.random() < 0.5:
        activity.update(saturate=True, minimum=rng.choice([0.3, 0.5]))
    return activity


def random_case(rng: random.Random) -> dict:
    """One real-damper case; every part is drawn independently. About one case in eight puts
    the damper on the reference blade's lag hinge ([rotor]: the blade moves it), one in five
    of the others moves it by two harmonics."""
    case: dict = {"activity": random_activity(rng)}
    if rng.random() < 0.125:
        case["rotor"] = {}
    elif rng.random() < 0.2:
        case["excitation"] = {"kind": "multiharmonic", "frequency": 3.0,
                              "cos": [0.0, round(rng.uniform(-1, 1) * 2e-3, 5)], "sin": [0.01, 0.0]}
    if rng.random() < 0.7:
        case["damper"] = {"model": "two-chamber", "charge_pressure": rng.choice([1e6, 2e6, 3e6, 5e6])}
        if rng.random() < 0.6:
            case["fluid"] = {"air_fraction": rng.choice([0.001, 0.005, 0.01, 0.02])}
    draw = rng.random()
    if draw < 0.3:
        crack = rng.choice([2e6, 3e6, 4e6])
        case["relief"] = {"model": "dynamic", "max_area": 3e-5, "crack_pressure": crack,
                          "full_open_pressure": 1.2 * crack, "mass": rng.choice([0.001, 0.004]), "seat_diameter": 0.006,
                          "damping_ratio": rng.choice([0.7, 2.0, 4.0])}
        case.setdefault("damper", {"model": "two-chamber", "charge_pressure": 3e6})
    elif draw < 0.5:
        case["relief"] = {"model": "static", "max_area": 3e-5, "crack_pressure": 3e6, "full_open_pressure": 3.6e6}
    if rng.random() < 0.3:
        case["actuator"] = rng.choice([{"kind": "first-order", "bandwidth": rng.choice([10.0, 30.0, 100.0])},
                                       {"kind": "second-order", "natural_frequency": rng.choice([20.0, 50.0]),
                                        "damping_ratio": 0.7}])
        if rng.random() < 0.5:
            case["actuator"]["rate_limit"] = rng.choice([5.0, 20.0, 60.0])
    two = case.get("damper", {}).get("model") == "two-chamber"
    if two and rng.random() < 0.35:
        case["replenishment"] = {"pressure": rng.choice([2e5, 5e5, 1e6]), "crack_pressure": 2e4, "area": 2e-5}
    if two and rng.random() < 0.2:
        case["damper"]["leakage"] = rng.choice([1e-12, 1e-11])
    if rng.random() < 0.3:
        case["friction"] = {"coulomb": rng.choice([50.0, 200.0]), "viscous": rng.choice([0.0, 100.0]),
                            "smoothing_velocity": 0.01}
    return case


def gaps(a, b) -> tuple[float, float, float]:
    """(harmonics / peak, W_PC relative, peak relative) between two summaries."""
    harmonics = max(np.max(np.abs(a.harmonics.cos - b.harmonics.cos)),
                    np.max(np.abs(a.harmonics.sin - b.harmonics.sin))) / a.peak_force
    work = abs(a.work_per_cycle - b.work_per_cycle) / max(abs(a.work_per_cycle), 1e-9)
    return float(harmonics), float(work), abs(a.peak_force - b.peak_force) / a.peak_force


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=300.0)
    parser.add_argument("--rtol", type=float, default=1e-9, help="rtol = tolerance of both solves (1e-9)")
    parser.add_argument("--against", choices=("radau", "shooting"), default="radau",
                        help="the second solver: the compiled Radau (default) or SciPy's shooting, an independent "
                             "implementation of the model's equations and of Newton (slower: fewer cases)")
    args = parser.parse_args()
    threshold = max(TOLERANCE, 100 * args.rtol)
    rng = random.Random(args.seed)
    counts = {"agree": 0, "differ": 0, "fail on both": 0, "fail on one": 0, "not buildable": 0}
    end = time.time() + args.seconds
    while time.time() < end:
        case = random_case(rng)
        try:
            model = sd.load_case(case).model()
        except InputError as exc:
            counts["not buildable"] += 1
            print(f"not buildable: {json.dumps(case)}: {exc}", flush=True)
            continue
        summaries, reasons = [], []
        second = (CompiledShooting(rtol=args.rtol, tolerance=args.rtol, integrator="Radau") if args.against == "radau"
                  else sd.Shooting(rtol=args.rtol, tolerance=args.rtol))
        for solver in (CompiledShooting(rtol=args.rtol, tolerance=args.rtol, integrator="DOP853"), second):
            try:
                summaries.append(solver.solve(model).summary(8))
            except (ConvergenceError, InputError) as exc:
                reasons.append(str(exc))
        if reasons:
            both = len(reasons) == 2
            counts["fail on both" if both else "fail on one"] += 1
            if not both:
                print(f"fails on one: {json.dumps(case)}: {reasons[0][:200]}", flush=True)
            continue
        found = gaps(*summaries)
        if max(found) > threshold:
            counts["differ"] += 1
            print(f"differ (harmonics {found[0]:.1e}, W_PC {found[1]:.1e}, peak {found[2]:.1e}): {json.dumps(case)}",
                  flush=True)
        else:
            counts["agree"] += 1
    print(", ".join(f"{key} {value}" for key, value in counts.items()))


if __name__ == "__main__":
    main()
