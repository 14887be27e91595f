"""Pieces of the compiled integrator against closed forms."""

import math

import numba as nb
import numpy as np
import pytest

import semidamp as sd
from semidamp.solvers import integrator as it

from ..conftest import PAPER_CASES


@nb.njit
def _partial_step_quadrature(QI, h, theta, out):
    it.partial_step_quadrature(QI, h, theta, QI.shape[1], out)


def _partial_integral(h: float, theta: float, psi0: float = 0.4) -> tuple[float, float]:
    """(dense quadrature, exact) of cos over the first theta of a step [psi0, psi0 + h], the
    integrand sampled at DOP853's twelve stages, its end and the dense output's three
    extra stages (rows 0..15 as the integrator fills them)."""
    QI = np.ascontiguousarray(np.cos(psi0 + it.C * h)[:, None])  # C[12] = 1: the stage at the end
    out = np.zeros(1)
    _partial_step_quadrature(QI, h, theta, out)
    return out[0], math.sin(psi0 + theta * h) - math.sin(psi0)


@pytest.mark.parametrize("theta", [0.13, 0.5, 0.87])
def test_the_dense_quadrature_of_a_partial_step_converges_at_the_dense_outputs_order(theta):
    errors = [abs(np.subtract(*_partial_integral(h, theta))) for h in (1.6, 0.8, 0.4)]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:], strict=False)]
    # the dense output is of order 7: the partial integral's error falls as h^8
    assert min(orders) > 7.5, (errors, orders)
    assert errors[-1] < 1e-10


def test_the_dense_quadrature_of_a_whole_step_is_the_steps_own():
    h = 0.3
    value, _ = _partial_integral(h, 1.0)
    nodes = it.C[: it.N_STAGES]
    assert value == pytest.approx(h * float(np.dot(it.B, np.cos(0.4 + nodes * h))), rel=1e-14)


@nb.njit
def _expm(M, out):
    """exp(M) from :func:`expm_rows` of M's nonzero rows (the others the identity's)."""
    n = M.shape[0]
    rows = np.zeros(2 * n, dtype=np.int64)
    m = it.active_rows(M, M, rows)
    T, E, w1, w2, w3 = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
    for a in range(m):
        T[a] = M[rows[a]]
    it.expm_rows(T, m, rows, E, w1, w2, w3)
    out[:] = np.eye(n)
    for a in range(m):
        out[rows[a]] = E[a]
    return m


@pytest.mark.parametrize("norm", [0.01, 0.2, 3.0, 40.0])
@pytest.mark.parametrize("held", [(), (0,), (1, 3), (0, 1, 2, 3)])
def test_the_small_matrix_exponential_is_scipys_with_rows_held(norm, held):
    """Rows of zeros (states held still: a seated poppet's lift and rate) are skipped and
    give the identity's rows; the rest is exp(M) to the Pade approximant's accuracy."""
    from scipy.linalg import expm

    rng = np.random.default_rng(7)
    for n in (1, 2, 4, 8):
        M = rng.standard_normal((n, n))
        M[[i for i in held if i < n]] = 0.0
        if not M.any():
            continue
        M *= norm / np.abs(M).sum(axis=0).max()
        out = np.zeros((n, n))
        moving = _expm(np.ascontiguousarray(M), out)
        assert moving == n - len([i for i in held if i < n])
        reference = expm(M)
        # Pade [3/3] at norm 1/4 truncates at about 6e-10 (36 / (6! 7!) 4^-7), amplified by
        # the squarings: far below the fourth-order Magnus step it serves
        assert np.abs(out - reference).max() <= 1e-8 * max(1.0, np.abs(reference).max()), (n, norm, held)


# ----------------------------------------------------------------------------- the sqrt law's crossings
def _through_crossings(mapping: dict, integrator: str):
    """(march(rtol, psi) -> (pressure difference, evaluations), azimuths just past each
    crossing of dp = 0, the pressure scale): the compiled integrator's march over one
    period from the periodic state, landing on the crossings as a solve does."""
    from semidamp.solvers import periodic as pr
    from semidamp.solvers.compiled import CompiledShooting, settings

    model = sd.load_case(mapping).model()
    system = model.compiled()
    orbit = CompiledShooting(rtol=1e-12, tolerance=1e-12).solve(model)
    x0, mode0 = orbit.periodic_state, orbit.periodic_mode

    def march(rtol: float, psi: np.ndarray) -> tuple[np.ndarray, float]:
        solver = CompiledShooting(rtol=rtol, tolerance=rtol, integrator=integrator)
        pi, pf, harm, integ, ext = settings(solver, system, 0)
        states = np.zeros((psi.size, system.n_states))
        modes = np.zeros((psi.size, mode0.size), dtype=np.int64)
        signals = np.zeros((psi.size, len(system.signal_names)))
        info = np.zeros(it.N_INFO)
        pr.sample(system.kernels, system.params, x0.copy(), mode0.copy(), np.asarray(system.stops, float),
                  np.ascontiguousarray(psi), pi, pf, np.asarray(system.state_scale, float), harm, integ, ext,
                  np.asarray(system.signal_scale, float), np.array(system.switch_kinds, dtype=np.int64),
                  np.asarray(system.switch_scale, float), states, modes, signals, info, np.zeros(4, np.int64),
                  stiff=solver.stiff(system))
        return states[:, 0], float(info[it.INFO_NFEV])

    fine = np.linspace(0.0, 2.0 * math.pi, 7201)
    dp, _ = march(1e-12, fine)
    crossings = fine[np.flatnonzero(np.sign(dp[:-1]) != np.sign(dp[1:]))]
    assert crossings.size == 2
    past = np.concatenate([c + np.radians([0.3, 3.0]) for c in crossings])
    return march, past, float(system.state_scale[0])


# The soft passive orifice (its crossings 35 deg past the velocity reversals, where dp leaves
# zero as a t + b t^(3/2)) and the Table 1 perturbation (one crossing 3.5 deg past a reversal).
CROSSINGS = {"soft orifice": PAPER_CASES["orifice-50beta0"], "Table 1": PAPER_CASES["table1-perturbed"]}


@pytest.mark.parametrize("integrator", ["DOP853", "Radau"])
@pytest.mark.parametrize("name", list(CROSSINGS))
def test_the_integrators_keep_their_tolerance_and_order_through_the_crossings(name, integrator):
    """Past each crossing of dp = 0 the error stays within a few tolerances at every rtol
    from 1e-5 to 1e-11, and falls with the work at the method's order. Measured before the
    corner steps were checked by step doubling: DOP853 was 52 x rtol off past the soft
    orifice's crossings (11 x on Table 1), its embedded estimate being too small there."""
    march, past, scale = _through_crossings(CROSSINGS[name], integrator)
    reference, _ = march(1e-14, past)
    rtols = np.geomspace(1e-5, 1e-11, 13)
    errors, work = [], []
    for rtol in rtols:
        dp, nfev = march(rtol, past)
        errors.append(np.max(np.abs(dp - reference)) / scale)
        work.append(nfev)
    errors, work = np.array(errors), np.array(work)
    assert np.max(errors / rtols) < 3.0, errors / rtols
    order = -np.polyfit(np.log(work), np.log(errors), 1)[0]
    assert order > (6.5 if integrator == "DOP853" else 4.0), order  # the methods' orders: 8 and 5


# ----------------------------------------------------------------------------- grazing events
@nb.njit
def _dip_at(kinds, g_old, g_mid, g_new, sw_tol):
    return it.dip_at(kinds, g_old, g_mid, g_new, sw_tol)


def test_a_dip_of_an_event_switch_inside_a_step_is_found_from_its_middle():
    event = np.array([it.EVENT])
    land = np.array([it.LAND])

    def dip(g0, gm, g1, kinds=event, tolerance=1e-9):
        return _dip_at(kinds, np.array([g0]), np.array([gm]), np.array([g1]), np.array([tolerance]))

    assert dip(1.0, -0.1, 1.0) == (0.5, True)  # below zero at the middle
    assert dip(1.0, 0.5, 1.0)[0] > 1.0  # the parabola stays well above zero
    # it comes down to a fifth of the ends: only an estimate of the lowest point, to be checked
    # on the step's interpolant (a ringing poppet's seating was stepped over, see below)
    assert dip(1.0, 0.2, 1.0) == (0.5, False)
    assert dip(5.635e-5, 4.323e-6, 1.129e-5)[0] == pytest.approx(0.691, abs=1e-3)
    theta, certain = dip(0.1, 0.05, 0.9)  # its lowest point, 0.278, is below zero: to be checked there
    assert theta == pytest.approx(1.0 / 3.6) and not certain
    assert dip(-1.0, -2.0, -1.0)[0] > 1.0  # below zero at both ends: no crossing of an EVENT switch
    assert dip(1.0, -0.1, 1.0, land)[0] > 1.0  # LAND switches are landed on where their ends show it
    # a dip within the switch's tolerance is no crossing: a poppet resting at its seat
    assert dip(1e-12, -1e-15, 1e-12)[0] > 1.0
    assert dip(1e-12, -1e-15, 1e-12, tolerance=1e-16) == (0.5, True)
    assert dip(0.1, 0.05, 0.9, tolerance=0.1)[0] > 1.0  # the parabola's lowest point, -0.0125, is within it


# a chattering poppet (1 g, damping ratio 0.7) whose lift grazes the seat: the case the
# cross-check study (benchmarks/study_crosscheck.py, seed 11) found DOP853 and Radau to differ on
GRAZING = {"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.075, "phase_deg": 291.9},
           "damper": {"model": "two-chamber", "charge_pressure": 2e6, "leakage": 1e-11},
           "fluid": {"air_fraction": 0.02},
           "relief": {"model": "dynamic", "max_area": 3e-5, "crack_pressure": 4e6, "full_open_pressure": 4.8e6,
                      "mass": 0.001, "seat_diameter": 0.006, "damping_ratio": 0.7},
           "replenishment": {"pressure": 5e5, "crack_pressure": 2e4, "area": 2e-5}}


def test_the_explicit_integrator_does_not_step_over_a_poppet_grazing_its_seat():
    """DOP853 at rtol 1e-8 stepped over two seatings a cycle (the lift back above zero at the
    step's end): its peak force was 3.7e-4 above Radau's at 1e-10, and it met it only at 1e-11."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(GRAZING).model()
    reference = CompiledShooting(rtol=1e-10, tolerance=1e-10, integrator="Radau").solve(model).summary(8)
    for rtol in (1e-8, 1e-9):
        summary = CompiledShooting(rtol=rtol, tolerance=rtol, integrator="DOP853").solve(model).summary(8)
        assert summary.peak_force == pytest.approx(reference.peak_force, rel=1e-7), rtol
        gap = np.hypot(summary.harmonics.cos - reference.harmonics.cos, summary.harmonics.sin - reference.harmonics.sin)
        assert gap.max() <= 1e-7 * reference.peak_force, rtol
        assert summary.work_per_cycle == pytest.approx(reference.work_per_cycle, rel=1e-7), rtol


# an overdamped poppet (4 g, damping ratio 2) ringing with the chambers after it lifts, seating
# and lifting again every 3 deg (benchmarks/study_crosscheck.py --rtol 1e-6, seed 73)
RINGING = {"activity": {"kind": "piecewise", "azimuth_deg": [0, 20, 235, 360],
                        "perturbation": [0.0, -0.72, -0.46, 0.0]},
           "damper": {"model": "two-chamber", "charge_pressure": 2e6},
           "relief": {"model": "dynamic", "max_area": 3e-5, "crack_pressure": 2e6, "full_open_pressure": 2.4e6,
                      "mass": 0.004, "seat_diameter": 0.006, "damping_ratio": 2.0},
           "actuator": {"kind": "first-order", "bandwidth": 10.0},
           "replenishment": {"pressure": 5e5, "crack_pressure": 2e4, "area": 2e-5}}


def test_the_explicit_integrator_does_not_step_over_a_seating_whose_parabola_stays_above_the_seat():
    """DOP853 at rtol 1e-6 stepped over the last seating at 134.68 deg (in one step the lift fell
    from 5.6e-5 to 1.1e-5 m; the parabola through its start, middle and end stayed above the seat,
    its cubic did not): the poppet rang on and the force's minimum came out 1.1 % off, the
    harmonics 5.3e-5 of the peak. Four such cases of that study came out 4e-4 to 1.1e-2 off."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(RINGING).model()
    reference = CompiledShooting(rtol=1e-10, tolerance=1e-10, integrator="DOP853").solve(model).summary(8)
    summary = CompiledShooting(rtol=1e-6, tolerance=1e-6, integrator="DOP853").solve(model).summary(8)
    assert summary.peak_force == pytest.approx(reference.peak_force, rel=1e-5)
    gap = np.hypot(summary.harmonics.cos - reference.harmonics.cos, summary.harmonics.sin - reference.harmonics.sin)
    assert gap.max() <= 1e-6 * reference.peak_force
    assert summary.work_per_cycle == pytest.approx(reference.work_per_cycle, rel=1e-6)


def test_one_basin_of_nearly_equal_extremes_does_not_take_every_slot():
    """Eight steps about a flat minimum (estimates 9.0 to 9.9) after one step holding a deeper
    one (10): the deeper one's step stays kept, and the flat basin holds PER_BASIN slots."""
    choose = it.choose_slot.py_func
    values = np.full(it.SLOTS, -math.inf)
    basin_of = np.zeros(it.SLOTS)
    basins = np.zeros((1, 3))
    it.reset_basins.py_func(basin_of, basins)
    kept = {}
    estimates = [5.0, 10.0, 6.0, 4.0] + [9.0, 9.5, 9.7, 9.8, 9.9, 9.85, 9.6, 9.2] + [3.0]
    for step, estimate in enumerate(estimates):
        row = choose(values, basin_of, basins, 0, estimate)
        if row >= 0:
            kept[row] = step
    steps = set(kept.values())
    assert 1 in steps  # the deeper extreme's step
    assert {8, 9} <= steps  # the flat basin's best two (9.9, 9.85)
    flat = basin_of[next(row for row, step in kept.items() if step == 8)]
    assert np.sum((basin_of == flat) & np.isfinite(values)) == it.PER_BASIN


# seal friction and a damped relief poppet: two minima of the force 27 degrees apart and
# 1.1e-6 of the peak apart in depth (benchmarks/study_crosscheck.py, seed 29)
TWO_MINIMA = {"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.06, "phase_deg": 254.1},
              "relief": {"model": "dynamic", "max_area": 3e-5, "crack_pressure": 3e6, "full_open_pressure": 3.6e6,
                         "mass": 0.001, "seat_diameter": 0.006, "damping_ratio": 4.0},
              "damper": {"model": "two-chamber", "charge_pressure": 3e6},
              "friction": {"coulomb": 200.0, "viscous": 100.0, "smoothing_velocity": 0.01}}


def test_the_deeper_of_two_nearly_equal_minima_is_found():
    """The small steps about the shallower minimum (170 deg) took every kept step from the one
    holding the deeper (143 deg): DOP853 reported -10888.3996 N at rtol 1e-8 and 1e-9 against
    Radau's -10888.4116 N."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(TWO_MINIMA).model()
    reference = CompiledShooting(rtol=1e-11, tolerance=1e-11, integrator="Radau").solve(model).summary(8)
    for integrator in ("DOP853", "Radau"):
        for rtol in (1e-8, 1e-9):
            summary = CompiledShooting(rtol=rtol, tolerance=rtol, integrator=integrator).solve(model).summary(8)
            assert summary.min_force == pytest.approx(reference.min_force, rel=1e-8), (integrator, rtol)
            assert summary.max_force == pytest.approx(reference.max_force, rel=1e-8), (integrator, rtol)


# a buzzing 1 g relief poppet with check valves and seal friction: the force's minimum is the
# deepest of 34 ripples within 1 % of it, the two deepest 0.055 N (6.5e-6 of the peak) apart
# (benchmarks/study_crosscheck.py, seed 59)
RIPPLED_MINIMUM = {"activity": {"kind": "multiharmonic", "cos": [0.25, -0.201, -0.247], "sin": [-0.296, 0.039, 0.117]},
                   "damper": {"model": "two-chamber", "charge_pressure": 2e6},
                   "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 2e6, "full_open_pressure": 2.4e6,
                              "mass": 0.001, "seat_diameter": 0.006, "damping_ratio": 0.7},
                   "replenishment": {"pressure": 5e5, "crack_pressure": 2e4, "area": 2e-05},
                   "friction": {"coulomb": 50.0, "viscous": 0.0, "smoothing_velocity": 0.01}}


def test_the_deepest_of_many_rippled_minima_is_found():
    """With six kept steps (three basins) DOP853 at rtol 1e-9 kept the steps of three shallower
    ripples, whose samples happened to lie nearer their bottoms, and reported -8540.2632 N at
    166.93 deg against -8540.3188 N at 165.32 deg (Radau at 1e-9, DOP853 at 1e-11)."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(RIPPLED_MINIMUM).model()
    reference = CompiledShooting(rtol=1e-11, tolerance=1e-11, integrator="DOP853").solve(model).summary(8)
    summary = CompiledShooting(rtol=1e-9, tolerance=1e-9, integrator="DOP853").solve(model).summary(8)
    assert summary.min_force == pytest.approx(reference.min_force, rel=1e-9)
    assert summary.azimuth_min_deg == pytest.approx(reference.azimuth_min_deg, abs=1e-3)


# a 4 g poppet at zeta = 2 (benchmarks/study_crosscheck.py, seed 103, rtol 1e-6): the first step
# after its lift-off sits at DOP853's stability limit (0.78 deg, h lambda about 5)
LIFT_OFF_AT_THE_LIMIT = {"activity": {"kind": "harmonic", "order": 4, "amplitude": 0.473, "phase_deg": 170.3},
                         "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 4e6,
                                    "full_open_pressure": 4.8e6, "mass": 0.004, "seat_diameter": 0.006,
                                    "damping_ratio": 2.0},
                         "damper": {"model": "two-chamber", "charge_pressure": 3e6}}


def test_the_peak_after_a_lift_off_is_a_value_of_the_trajectory():
    """A step rule that shrank a step leaving a crossing at the corner's order (h^2.5) took the
    step after the lift-off at the stability limit; its dense output, which no error estimate
    controls, holds a bump 6 N above the trajectory, and the extremes' refinement reported it:
    14524.53 N at 305.82 deg against 14518.41 N at 308.87 deg (4.2e-4 of the peak)."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(LIFT_OFF_AT_THE_LIMIT).model()
    reference = CompiledShooting(rtol=1e-10, tolerance=1e-10, integrator="Radau").solve(model).summary(8)
    for rtol in (1e-6, 1e-7):
        summary = CompiledShooting(rtol=rtol, tolerance=rtol, integrator="DOP853").solve(model).summary(8)
        assert summary.max_force == pytest.approx(reference.max_force, rel=10 * rtol), rtol
        assert summary.azimuth_max_deg == pytest.approx(reference.azimuth_max_deg, abs=0.01), rtol


# the same poppet behind a 10 Hz actuator (benchmarks/study_crosscheck.py --rtol 1e-6, seed 103)
BUMP_AFTER_A_LIFT_OFF = {"activity": {"kind": "harmonic", "order": 4, "amplitude": 0.333, "phase_deg": 216.0},
                         "damper": {"model": "two-chamber", "charge_pressure": 5e6}, "fluid": {"air_fraction": 0.005},
                         "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 4e6,
                                    "full_open_pressure": 4.8e6, "mass": 0.004, "seat_diameter": 0.006,
                                    "damping_ratio": 2.0},
                         "actuator": {"kind": "first-order", "bandwidth": 10.0}}


def test_an_extreme_from_a_step_at_the_stability_limit_is_checked_by_a_real_step():
    """The dense output of the step after a lift-off (h |lambda| = 5.6) held a bump 476 force
    tolerances deep: the minimum came out -14158.49 N at 142.29 deg, where the orbit's is
    -14151.91 N at 142.45 deg (4.7e-4 of the peak; the harmonics agreed to 1e-8)."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(BUMP_AFTER_A_LIFT_OFF).model()
    reference = CompiledShooting(rtol=1e-10, tolerance=1e-10, integrator="DOP853").solve(model).summary(8)
    rtol = 1e-6
    summary = CompiledShooting(rtol=rtol, tolerance=rtol, integrator="DOP853").solve(model).summary(8)
    assert abs(summary.min_force - reference.min_force) <= 100 * rtol * reference.peak_force
    assert summary.azimuth_min_deg == pytest.approx(reference.azimuth_min_deg, abs=0.05)
    assert summary.max_force == pytest.approx(reference.max_force, rel=10 * rtol)


def test_a_landing_short_of_a_crossing_counts_only_for_a_switch_that_started_beyond_its_tolerance():
    lands = it.lands_on.py_func
    assert lands(-5e-10, 1.0, 1e-9, 1e-6)  # past the crossing, within the allowance
    assert not lands(-5e-6, 1.0, 1e-9, 1e-6)
    assert lands(5e-10, 1.0, 1e-9, 1e-6)  # short of it, within the tolerance of a switch that came from afar
    assert not lands(1e-12, 1e-12, 1e-9, 1e-6)  # a switch resting within its tolerance: no progress


# an overdamped relief poppet on a blade (benchmarks/study_crosscheck.py --rtol 1e-6, seed 37):
# it lifts off at the crack pressure with no net force on it and its lift stays near 0
RESTING_AT_THE_SEAT = {"activity": {"kind": "harmonic", "order": 4, "amplitude": 0.083, "phase_deg": 216.3},
                       "rotor": {}, "damper": {"model": "two-chamber", "charge_pressure": 5e6},
                       "fluid": {"air_fraction": 0.001},
                       "relief": {"model": "dynamic", "max_area": 3e-5, "crack_pressure": 3e6,
                                  "full_open_pressure": 3.6e6, "mass": 0.004, "seat_diameter": 0.006,
                                  "damping_ratio": 2.0}}


@pytest.mark.parametrize("rtol", [1e-5, 1e-6, 1e-7])
def test_a_poppet_lifted_off_with_no_net_force_does_not_chatter_at_its_seat(rtol):
    """DOP853 landed short of the seat crossing, where the lift had not moved from 0: the poppet
    seated, lifted again at once, 3.5e-10 rad later again: more than 10,000 mode changes."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(RESTING_AT_THE_SEAT).model()
    reference = CompiledShooting(rtol=1e-10, tolerance=1e-10, integrator="Radau").solve(model).summary(8)
    solution = CompiledShooting(rtol=rtol, tolerance=rtol, integrator="DOP853").solve(model)
    assert solution.report.events <= 20
    assert solution.summary(8).peak_force == pytest.approx(reference.peak_force, rel=10 * rtol)


# a 4 g poppet at zeta = 2 on a damper with seal friction and leakage (benchmarks/study_crosscheck.py
# --rtol 1e-6, seed 103): it lifts off just above its crack pressure and rises more slowly than
# the integrator's error
RISING_SLOWER_THAN_THE_ERROR = {
    "activity": {"kind": "piecewise", "azimuth_deg": [0, 35, 295, 360], "perturbation": [0.0, -0.05, -0.64, 0.0]},
    "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 4e6, "full_open_pressure": 4.8e6,
               "mass": 0.004, "seat_diameter": 0.006, "damping_ratio": 2.0},
    "damper": {"model": "two-chamber", "charge_pressure": 3e6, "leakage": 1e-11},
    "friction": {"coulomb": 200.0, "viscous": 0.0, "smoothing_velocity": 0.01}}


@pytest.mark.parametrize("integrator", ["Radau", "DOP853"])
def test_a_poppet_rising_slower_than_the_error_does_not_chatter_at_its_seat(integrator):
    """Radau's step after the lift-off ended 1.2 tolerances below the seat: the poppet seated
    there, lifted again at once, and did so every 4.6e-9 rad, more than 10,000 mode changes in
    one period. A switch its own transition leaves within its noise now holds a hysteresis
    band (integrator.NOISE_BAND)."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(RISING_SLOWER_THAN_THE_ERROR).model()
    reference = CompiledShooting(rtol=1e-10, tolerance=1e-10, integrator="DOP853").solve(model).summary(8)
    rtol = 1e-6
    solution = CompiledShooting(rtol=rtol, tolerance=rtol, integrator=integrator).solve(model)
    assert solution.report.events <= 20
    summary = solution.summary(8)
    assert summary.peak_force == pytest.approx(reference.peak_force, rel=10 * rtol)
    assert summary.work_per_cycle == pytest.approx(reference.work_per_cycle, rel=10 * rtol)


def test_a_switch_left_within_its_noise_by_its_own_transition_holds_a_band_until_it_leaves_it():
    hold, arm = it.hold_band.py_func, it.arm.py_func
    sw_tol = np.array([1e-9, 1e-9, 1e-9])
    band = it.NOISE_BAND * 1e-9
    shift = np.zeros(4)
    g = np.array([0.5, 1e-12, 0.3])  # the model's switches after switch 1's transition
    hold(1, g, shift, sw_tol)
    assert shift.tolist() == [0.0, band, 0.0, 1.0]
    assert g[1] == band + 1e-12  # as the integrator sees it: a dip of less than the band is no crossing
    g[1] = band + 0.5 * band  # half a band above zero: still held
    arm(g, shift)
    assert shift[1] == band and shift[3] == 1.0
    g[1] = band + 1.5 * band  # a band and a half above zero: dropped
    arm(g, shift)
    assert shift.tolist() == [0.0, 0.0, 0.0, 0.0]
    assert g[1] == pytest.approx(1.5 * band)
    g = np.array([0.5, 0.3, 0.3])  # a transition that leaves its switch far from zero holds nothing
    hold(1, g, shift, sw_tol)
    assert shift.tolist() == [0.0, 0.0, 0.0, 0.0] and g[1] == 0.3
    shift = np.array([band, 0.0, 0.0, 1.0])  # another transition drops the bands held before it
    g = np.array([1e-12, 0.3, 0.3])
    hold(2, g, shift, sw_tol)
    assert shift.tolist() == [0.0, 0.0, 0.0, 0.0] and g[0] == 1e-12


# a blade with a static relief and a rate-limited actuator (benchmarks/study_crosscheck.py,
# seed 41): a switch within its tolerance crosses within 1e-14 rad of a step's start
CROSSING_AT_ONCE = {"activity": {"kind": "harmonic", "order": 1, "amplitude": 0.253, "phase_deg": 295.1},
                    "rotor": {}, "relief": {"model": "static", "max_area": 3e-5, "crack_pressure": 3e6,
                                            "full_open_pressure": 3.6e6},
                    "actuator": {"kind": "second-order", "natural_frequency": 20.0, "damping_ratio": 0.7,
                                 "rate_limit": 5.0}}


def test_radau_lands_a_crossing_at_once_where_its_steps_cannot_follow_it():
    """With the explicit integrator's rule (lands_on) Radau's landing steps shrank to 1e-18 rad
    there and it failed with a step too small at rtol 1e-9; a landing short of the crossing,
    within the switch's tolerance, applies the event where the step starts."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(CROSSING_AT_ONCE).model()
    peaks = [CompiledShooting(rtol=1e-9, tolerance=1e-9, integrator=integrator).solve(model).summary(8).peak_force
             for integrator in ("Radau", "DOP853")]
    assert peaks[0] == pytest.approx(peaks[1], rel=1e-8)


# a blade with a rate-limited actuator (benchmarks/study_crosscheck.py --rtol 1e-6, seed 71)
RATE_LIMIT_AT_ONCE = {"activity": {"kind": "harmonic", "order": 4, "amplitude": 0.498, "phase_deg": 114.8},
                      "rotor": {}, "actuator": {"kind": "second-order", "natural_frequency": 50.0,
                                                "damping_ratio": 0.7, "rate_limit": 5.0}}


@pytest.mark.parametrize("rtol", [1e-6, 1e-8])
def test_radau_s_step_after_an_event_is_the_old_dynamics_not_the_landing_s(rtol):
    """The actuator left its rate limit and entered it again 2e-15 rad later: Radau's next
    step grew from that landing's length, stayed below 1e-14 rad and failed (step too small).
    After a mode change it now starts from the step the old dynamics accepted, as DOP853 does."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(RATE_LIMIT_AT_ONCE).model()
    reference = CompiledShooting(rtol=1e-10, tolerance=1e-10, integrator="DOP853").solve(model).summary(8)
    solution = CompiledShooting(rtol=rtol, tolerance=rtol, integrator="Radau").solve(model).summary(8)
    assert solution.peak_force == pytest.approx(reference.peak_force, rel=10 * rtol)
    assert np.max(np.abs(solution.harmonics.cos - reference.harmonics.cos)) < 10 * rtol * reference.peak_force
