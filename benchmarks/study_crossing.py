"""What limits the step next to a velocity reversal of the paper's damper: order or stability?

Run as ``python benchmarks/study_crossing.py``. On the 3R case of Fig. 13 (X_V = 0.25,
phase 36 deg) at Table 2 values, from its periodic state, with SciPy's integrators on the
NumPy model of Eq. 16 (independent of semidamp's compiled path):

1. DOP853 over one period at rtol 1e-4 (atol = rtol x the pressure scale): the step sizes,
   and h |d f / d dp| of every step of 1 degree or more (DOP853's stability limit on the
   negative real axis is about 6: a step near it is limited by stability, not accuracy);
2. where dp crosses zero, and how far that is from the velocity's zero;
3. the approach to the crossing integrated in w = sqrt|dp| as the independent variable
   (psi as a function of w, d psi / d w = 2 w / f(psi, +-w^2)), which removes a
   |psi - psi_c|^(3/2) corner if there is one, against the same stretch in psi;
4. Radau (SciPy's) on the same period: its step sizes;
5. the stiffness integral S = closed int |d f / d dp| d psi along the orbit: an explicit method
   whose stability interval on the negative real axis is beta needs about S / beta steps a
   period (DOP853: beta about 6, 12 evaluations a step), whatever its order or tolerance;
   against the attempts DOP853 made in 1.
6. the departure from the crossing, 30 degrees of it, integrated in psi and in
   sigma = sqrt(psi - psi_c) (psi = psi_c + sigma^2, d dp / d sigma = 2 sigma f: smooth in sigma
   where dp grows like psi - psi_c with a (psi - psi_c)^(3/2) term), DOP853 from dp = 0 at
   the crossing: evaluations and the error at the stretch's end against rtol 1e-13. On the
   3R case the crossing sits on the reversal (dp grows like (psi - psi_c)^2, no corner); on
   the soft passive case of benchmarks/bench_periodic.py (orifice 3.5 mm, 50 beta0) it lags
   the reversal and the corner is there.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.integrate import solve_ivp

import semidamp as sd

CASE = {"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": 36.0}}
SOFT = {"valve": {"kind": "orifice", "diameter": 0.0035}, "fluid": {"compressibility": 50 * 1.39e-9}}


def setup(mapping: dict):
    """(model, periodic state at psi = 0, pressure scale, right-hand side for solve_ivp) of a case."""
    case = sd.load_case(mapping)
    model = case.model()
    x0 = np.atleast_1d(sd.solve(case).solution.periodic_state)

    def f(psi, x):
        return model.rhs(psi, np.atleast_1d(x))

    return model, x0, float(model.state_scale()[0]), f


def main() -> None:
    model, x0, scale, f = setup(CASE)

    def slope(psi, x):
        return abs(float(model.jacobian(psi, np.atleast_1d(x))[0, 0]))

    run = solve_ivp(f, (0.0, 2 * math.pi), x0, method="DOP853", rtol=1e-4, atol=1e-4 * scale)
    steps = np.diff(run.t)
    large = np.degrees(steps) >= 1.0
    stiff = np.array([slope(t, run.y[:, k]) * h for k, (t, h) in enumerate(zip(run.t[:-1], steps, strict=True))])
    print(f"1. DOP853 rtol 1e-4, one period: {steps.size} steps, {run.nfev} evaluations; "
          f"{np.sum(~large)} steps shorter than 1 deg (covering {np.degrees(steps[~large]).sum():.1f} deg)")
    print(f"   h |df/d dp| of the {np.sum(large)} steps of 1 deg or more: median {np.median(stiff[large]):.1f}, "
          f"range {stiff[large].min():.1f}-{stiff[large].max():.1f}")

    def crossing(t, x):
        return x[0]

    crossing.terminal = True
    reference = solve_ivp(f, (0.0, 2 * math.pi), x0, method="DOP853", rtol=1e-13, atol=1e-13 * scale,
                          events=crossing, dense_output=True)
    psi_c = float(reference.t_events[0][0])
    print(f"2. dp crosses zero at {math.degrees(psi_c):.7f} deg; the velocity's zero is at 90 deg")

    print("3. the approach from |dp| = 0.3 of the scale to the crossing:")
    start = solve_ivp(f, (0.0, psi_c), x0, method="DOP853", rtol=1e-13, atol=1e-13 * scale,
                      events=lambda t, x: abs(x[0]) - 0.3 * scale, dense_output=True)
    psi_a = float(start.t_events[0][-1]) if start.t_events[0].size else 0.0
    dp_a = float(reference.sol(psi_a)[0])
    side, w_a = math.copysign(1.0, dp_a), math.sqrt(abs(dp_a))
    for rtol in (1e-4, 1e-6, 1e-8):
        in_w = solve_ivp(lambda w, y: [2 * side * w / f(y[0], [side * w * w])[0]], (w_a, 0.0), [psi_a],
                         method="DOP853", rtol=rtol, atol=rtol * 1e-2)
        in_psi = solve_ivp(f, (psi_a, psi_c), [dp_a], method="DOP853", rtol=rtol, atol=rtol * scale)
        print(f"   rtol {rtol:.0e}: in w {in_w.nfev} evaluations, crossing off by {in_w.y[0, -1] - psi_c:.1e} rad; "
              f"in psi {in_psi.nfev} evaluations, dp at the crossing {in_psi.y[0, -1] / scale:.1e} of the scale")

    for rtol in (1e-4, 1e-6):
        radau = solve_ivp(f, (0.0, 2 * math.pi), x0, method="Radau", rtol=rtol, atol=rtol * scale,
                          jac=lambda t, x: model.jacobian(t, np.atleast_1d(x)))
        h = np.degrees(np.diff(radau.t))
        print(f"4. Radau rtol {rtol:.0e}: {h.size} steps, {radau.nfev} evaluations, {radau.nlu} LU; "
              f"median step {np.median(h[h >= 1.0]):.2f} deg away from the reversals, {np.sum(h < 1.0)} below 1 deg")

    grid = np.linspace(0.0, 2 * math.pi, 200_001)
    orbit = solve_ivp(f, (0.0, 2 * math.pi), x0, method="DOP853", rtol=1e-12, atol=1e-12 * scale, t_eval=grid)
    stiffness = np.array([slope(t, orbit.y[:, k]) for k, t in enumerate(orbit.t)])
    total = float(np.trapezoid(stiffness, orbit.t))
    attempts = (run.nfev - 1) / 12
    print(f"5. stiffness integral over the period: {total:.0f}, {total / 6:.0f} steps' worth at DOP853's stability "
          f"interval of about 6 ({12 * total / 6:.0f} evaluations); in 1. DOP853 made {attempts:.0f} step attempts "
          f"({steps.size} accepted)")

    print("6. the departure from the crossing, 30 deg of it, DOP853 in psi and in sigma = sqrt(psi - psi_c):")
    for name, mapping in (("3R case", CASE), ("soft passive case", SOFT)):
        departure(name, mapping)


def departure(name: str, mapping: dict) -> None:
    """Item 6 on one case: from dp = 0 at its first crossing, 30 degrees on."""
    _, x0, scale, f = setup(mapping)

    def crossing(t, x):
        return x[0]

    crossing.terminal = True
    to_crossing = solve_ivp(f, (0.0, 2 * math.pi), x0, method="DOP853", rtol=1e-13, atol=1e-13 * scale,
                            events=crossing)
    psi_c = float(to_crossing.t_events[0][0])
    span = math.radians(30.0)
    end = solve_ivp(f, (psi_c, psi_c + span), [0.0], method="DOP853", rtol=1e-13, atol=1e-13 * scale).y[0, -1]
    slope = abs(float(f(psi_c, [0.0])[0])) * span / scale
    print(f"   {name}: crossing at {math.degrees(psi_c):.4f} deg, |d dp / d psi| there x 30 deg = {slope:.1e} "
          "of the scale")

    def in_sigma(sigma, x):
        return 2.0 * sigma * f(psi_c + sigma * sigma, x)

    for rtol in (1e-4, 1e-6, 1e-8):
        by_psi = solve_ivp(f, (psi_c, psi_c + span), [0.0], method="DOP853", rtol=rtol, atol=rtol * scale)
        by_sigma = solve_ivp(in_sigma, (0.0, math.sqrt(span)), [0.0], method="DOP853", rtol=rtol, atol=rtol * scale)
        print(f"     rtol {rtol:.0e}: in psi {by_psi.nfev} evaluations, error {abs(by_psi.y[0, -1] - end) / scale:.1e}"
              f" of the scale; in sigma {by_sigma.nfev}, error {abs(by_sigma.y[0, -1] - end) / scale:.1e}")


if __name__ == "__main__":
    main()
