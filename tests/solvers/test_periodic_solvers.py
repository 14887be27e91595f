"""Shooting and marching: agreement, convergence order, reports, failures, N states."""

from dataclasses import dataclass

import numpy as np
import pytest

import semidamp as sd
from semidamp.analysis import Analysis
from semidamp.models.base import AbstractDamperModel
from semidamp.solvers import Shooting, TimeMarching

from ..conftest import PAPER_CASES


@pytest.mark.parametrize("name", list(PAPER_CASES))
def test_both_solvers_agree_to_1e8_of_the_peak_force(paper_results, name):
    a = paper_results[name]["shooting"].summary
    b = paper_results[name]["marching"].summary
    peak = a.peak_force
    assert np.max(np.abs(a.harmonics.cos - b.harmonics.cos)) < 1e-8 * peak
    assert np.max(np.abs(a.harmonics.sin - b.harmonics.sin)) < 1e-8 * peak
    assert abs(a.peak_force - b.peak_force) < 1e-8 * peak
    assert abs(a.work_per_cycle - b.work_per_cycle) < 1e-8 * abs(a.work_per_cycle)


@pytest.mark.parametrize("name", list(PAPER_CASES))
def test_shooting_converges_in_few_iterations_within_a_work_budget(paper_results, name):
    report = paper_results[name]["shooting"].solution.report
    assert report.converged and report.residual <= report.tolerance
    assert report.iterations <= 4
    assert report.nfev < 60_000
    assert "converged" in report.message


def test_integrator_choice_agrees_with_radau():
    radau = sd.solve({"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.3, "phase_deg": 40},
                      "solver": {"method": "marching", "integrator": "Radau"}}).summary
    dop = sd.solve({"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.3, "phase_deg": 40}}).summary
    assert np.max(np.abs(radau.harmonics.cos - dop.harmonics.cos)) < 1e-7 * dop.peak_force
    assert abs(radau.work_per_cycle / dop.work_per_cycle - 1) < 1e-7


@pytest.mark.parametrize("activity", [{}, {"activity": {"kind": "piecewise", "perturbation": [0, 0, -0.75, -0.75, 0, 0],
                                                    "azimuth_deg": [0, 45, 75, 105, 135, 360]}}],
                         ids=["passive", "table1"])
def test_marching_error_falls_in_proportion_to_its_tolerance(activity):
    model = sd.load_case(activity).model()
    reference = Analysis(TimeMarching(rtol=1e-13, tolerance=1e-13).solve(model)).summary()
    tolerances = np.array([1e-4, 1e-5, 1e-6, 1e-7])
    errors = []
    for tol in tolerances:
        s = Analysis(TimeMarching(rtol=tol, tolerance=1e-12).solve(model)).summary()
        gap = np.hypot(s.harmonics.cos - reference.harmonics.cos, s.harmonics.sin - reference.harmonics.sin)
        errors.append(np.max(gap) / reference.peak_force)
    errors = np.array(errors)
    slope = np.polyfit(np.log10(tolerances), np.log10(errors), 1)[0]
    assert 0.8 < slope < 1.6, (slope, errors)  # error proportional to the tolerance
    assert np.all(errors < 0.1 * tolerances)


def test_marching_from_zero_finds_the_same_orbit():
    case = sd.load_case({"fluid": {"compressibility": 50 * 1.39e-9}})
    model = case.model()
    cold = TimeMarching(start="zero").solve(model)
    warm = TimeMarching().solve(model)
    assert cold.report.periods >= 3  # at 50 beta0 the transient lasts several periods
    assert abs(cold.state(0.0)[0] - warm.state(0.0)[0]) < 1e-9 * model.state_scale()[0]


def test_non_convergence_raises_by_default_and_is_reported_on_request():
    model = sd.load_case({"fluid": {"compressibility": 50 * 1.39e-9}}).model()
    with pytest.raises(sd.ConvergenceError, match="Raise solver.max_periods") as info:
        TimeMarching(start="zero", max_periods=1).solve(model)
    assert not info.value.report.converged
    outcome = Shooting(max_iterations=1, raise_on_failure=False).solve(model)
    assert not outcome.report.converged and outcome.report.residual > outcome.report.tolerance
    assert "max_iterations" in outcome.report.message


def test_bad_solver_settings_are_input_errors():
    with pytest.raises(sd.InputError, match="rtol"):
        Shooting(rtol=0.0)
    with pytest.raises(sd.InputError, match="integrator"):
        TimeMarching(integrator="Euler")


@dataclass(frozen=True)
class ForcedOscillator(AbstractDamperModel):
    """x'' + 2 zeta x' + x = cos(psi) in psi: a two-state model with a closed form."""

    zeta: float
    excitation: sd.HarmonicMotion = sd.HarmonicMotion()
    state_names = ("position", "rate")

    def rhs(self, psi, x):
        return np.array([x[1], np.cos(psi) - 2 * self.zeta * x[1] - x[0] * 4.0])

    def jacobian(self, psi, x):
        return np.array([[0.0, 1.0], [-4.0, -2 * self.zeta]])

    def outputs(self, psi, x, dxdpsi=None):
        return {"force": x[0], "displacement": np.sin(psi), "velocity": np.cos(psi) * self.angular_frequency}

    def initial_state(self):
        return np.zeros(2)

    def state_scale(self):
        return np.ones(2)


@pytest.mark.parametrize("solver", [Shooting(), TimeMarching()], ids=["shooting", "marching"])
def test_solvers_handle_any_number_of_states(solver):
    # x'' + 2 zeta x' + 4 x = cos psi: x = Re[e^{i psi} / (4 - 1 + 2 i zeta)]
    model = ForcedOscillator(zeta=0.3)
    solution = solver.solve(model)
    z = 1 / (3 + 0.6j)
    assert solution.state(0.0)[0] == pytest.approx(z.real, abs=1e-9)
    h = Analysis(solution, orders=3).harmonics
    assert h.cos[1] == pytest.approx(z.real, abs=1e-9)
    assert h.sin[1] == pytest.approx(-z.imag, abs=1e-9)


# Two-chamber dampers with well-damped relief poppets whose orbits keep one poppet (or both)
# seated all cycle; found by cross-checking DOP853 against Radau over random cases.
HELD_POPPETS = {
    "both seated, friction": {
        "activity": {"kind": "harmonic", "order": 2, "amplitude": 0.334, "phase_deg": 2.1},
        "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 3e6, "full_open_pressure": 3.6e6,
                   "mass": 0.004, "seat_diameter": 0.006, "damping_ratio": 4.0},
        "damper": {"model": "two-chamber", "charge_pressure": 3e6},
        "friction": {"coulomb": 200.0, "viscous": 0.0, "smoothing_velocity": 0.01}},
    "one seated, one lifting": {
        "activity": {"kind": "harmonic", "order": 1, "amplitude": 0.496, "phase_deg": 293.9},
        "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 4e6, "full_open_pressure": 4.8e6,
                   "mass": 0.001, "seat_diameter": 0.006, "damping_ratio": 4.0},
        "damper": {"model": "two-chamber", "charge_pressure": 3e6}},
}


@pytest.mark.parametrize("name", list(HELD_POPPETS))
def test_newton_leaves_a_poppet_its_mode_holds_on_the_seat(name):
    """A seated poppet's lift is held by its mode, yet acts on the relief's flow area, so a
    Newton step can use it as a free parameter of the orbit. It did: on the first case Radau
    found an orbit with poppet a held open on its seat at 91 % of its lift (peak force 1126 N
    against 9405 N) and SciPy's shooting one 0.2 % off with both lifts at -3.6e-7 m; on the
    second Radau's rounding moved the held lift by 4e-30 m, enough to lose it, and W_PC came out
    2.5 % low. Every shooting solver now agrees with marching (no Newton step), and a lift that
    is seated all cycle stays at zero."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(HELD_POPPETS[name]).model()
    reference = TimeMarching(rtol=1e-8, tolerance=1e-8, integrator="Radau").solve(model).summary(8)
    solvers = [CompiledShooting(rtol=1e-9, tolerance=1e-9, integrator=kind) for kind in ("DOP853", "Radau")]
    if name == "both seated, friction":
        solvers.append(Shooting(rtol=1e-8, tolerance=1e-8))
    lift_scale = model.state_scale()[2]
    for solver in solvers:
        solution = solver.solve(model)
        summary = solution.summary(8)
        assert summary.peak_force == pytest.approx(reference.peak_force, rel=1e-6), solver.name
        assert summary.work_per_cycle == pytest.approx(reference.work_per_cycle, rel=1e-6), solver.name
        gap = np.hypot(summary.harmonics.cos - reference.harmonics.cos, summary.harmonics.sin - reference.harmonics.sin)
        assert np.max(gap) <= 1e-6 * reference.peak_force, solver.name
        if name == "both seated, friction":
            assert np.all(np.abs(solution.state(0.0)[2:]) <= 1e-12 * lift_scale), solver.name


def test_a_held_state_gets_no_newton_step():
    """The SciPy shooting's step: a state whose monodromy row is e_i (held by its mode over the
    period) is not moved even where it acts on the others (its column); without the mask the
    least-squares step would use it."""
    from semidamp.solvers.shooting import held_states, newton_step

    monodromy = np.array([[0.5, 0.3], [0.0, 1.0]])  # state 1 held, acting on state 0
    gap = np.array([1.0, 0.0])
    scale = np.ones(2)
    no_invariants = np.zeros(0)
    held = held_states(monodromy, scale, 1e-12)
    assert held.tolist() == [False, True]
    free = newton_step(monodromy, gap, no_invariants, np.zeros((0, 2)), scale, no_invariants)
    kept = newton_step(monodromy, gap, no_invariants, np.zeros((0, 2)), scale, no_invariants, held)
    assert abs(free[1]) > 0.1
    assert kept[1] == 0.0
    assert kept[0] == pytest.approx(2.0)  # (0.5 - 1) dx0 = -1


def test_the_states_a_mode_holds_at_the_period_s_start_are_found_from_the_model():
    """The SciPy shooting's rule for a poppet seated at the start that lifts later in the
    period (its monodromy row is then not e_i): its lift and rate are held by the mode there,
    a chamber pressure and a free poppet's states are not."""
    from semidamp.solvers.shooting import held_by_mode

    model = sd.load_case(HELD_POPPETS["both seated, friction"]).model()
    x = model.initial_state().astype(float)
    seated = model.initial_mode()
    names = model.compiled().state_names
    held = held_by_mode(model, 0.0, x, seated)
    assert [names[i] for i in np.flatnonzero(held)] == ["lift_a", "lift_rate_a", "lift_b", "lift_rate_b"]
    free = seated.copy()
    free[0] = 1  # poppet a FREE: its lift and rate move with the pressures
    held = held_by_mode(model, 0.0, x, free)
    assert [names[i] for i in np.flatnonzero(held)] == ["lift_b", "lift_rate_b"]


TWO_CHAMBERS = {"activity": PAPER_CASES["table1-perturbed"]["activity"],
                "damper": {"model": "two-chamber", "charge_pressure": 3e6}, "fluid": {"air_fraction": 0.01}}


@pytest.mark.parametrize("mapping", [TWO_CHAMBERS, dict(TWO_CHAMBERS, rotor={})], ids=["damper", "on the blade"])
@pytest.mark.parametrize("rtol", [1e-4, 1e-5])
def test_the_compiled_monodromy_keeps_the_two_chamber_mass_and_newton_converges_fast(mapping, rtol):
    """A two-chamber damper conserves its mass and has an orbit for each total mass, so one
    Floquet multiplier is exactly 1. The compiled solver's monodromy now keeps the invariant;
    measured before, at rtol 1e-4 and 1e-5 that multiplier was 0.99915 and 0.99935 (damper)
    and 0.907 and 0.95 (on the blade), and on the blade Newton against it crept down by a few
    percent a window: six windows and not converged at rtol 1e-5."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(mapping).model()
    report = CompiledShooting(rtol=rtol, tolerance=rtol, integrator="DOP853").solve(model).report
    multipliers = np.array([complex(*m) for m in report.floquet_multipliers])
    along_the_family = np.min(np.abs(multipliers - 1.0))
    assert along_the_family < (1e-5 if "rotor" not in mapping else 10 * rtol), multipliers
    assert report.converged and report.iterations <= 3, report.message


@pytest.mark.parametrize("name", ["table2-passive", "eq30-3R-90deg"])
def test_the_run_in_ends_once_the_guess_s_transient_has_decayed(name):
    """The run-in may end before the first crossing once the chambers have damped the guess's
    transient far below the tolerance: the Newton window then starts before the approach to
    the velocity reversal, the costliest part of a period. Same orbit, fewer evaluations
    (measured on the 32 paper cases of benchmarks/bench_periodic.py: 9-14 % fewer at rtol 1e-4
    to 1e-10); relief poppets keep the crossing (they took 3-5 windows otherwise)."""
    import dataclasses

    from semidamp.solvers import periodic as pr
    from semidamp.solvers.compiled import CompiledShooting

    system = sd.load_case(PAPER_CASES[name]).model().compiled()
    assert system.run_in_decay
    solver = CompiledShooting(rtol=1e-8, tolerance=1e-8)
    early = solver.run(system)
    at_the_crossing = solver.run(dataclasses.replace(system, run_in_decay=False))
    assert early.residual <= 1e-8 and at_the_crossing.residual <= 1e-8
    assert early.out[pr.OUT_PSI_W] < at_the_crossing.out[pr.OUT_PSI_W] - 0.2
    assert early.nfev < 0.95 * at_the_crossing.nfev
    scale = system.state_scale[0]
    assert abs(early.periodic_state[0] - at_the_crossing.periodic_state[0]) < 1e-7 * scale
    assert np.max(np.abs(early.quad - at_the_crossing.quad)) < 1e-7 * np.max(np.abs(at_the_crossing.quad))
    # Radau does not read the decay: its run-in lands on the crossing, as before
    radau = CompiledShooting(rtol=1e-8, tolerance=1e-8, integrator="Radau").run(system)
    assert abs(radau.out[pr.OUT_PSI_W] - at_the_crossing.out[pr.OUT_PSI_W]) < 1e-3

    poppets = {"damper": {"model": "two-chamber", "charge_pressure": 3e6},
               "relief": {"model": "dynamic", "max_area": 3e-5, "crack_pressure": 3.0e6,
                          "full_open_pressure": 3.6e6, "mass": 0.004, "seat_diameter": 0.006}}
    assert not sd.load_case(poppets).model().compiled().run_in_decay


def test_newton_removes_the_integrator_s_drift_off_the_chambers_mass():
    """The flow keeps the chambers' mass; an integrator drifts off it by its error, and that
    drift is a part of the periodicity gap no Newton step can remove (the mass gradient is a
    left null vector of M - I). Both shooting solvers now take it out of the gap. Measured
    before: SciPy's shooting of the two-chamber damper on the blade stopped at a gap of 3.6e-7
    after 30 iterations (rtol = tolerance = 1e-8), and the compiled DOP853 of the
    cross-check's two-chamber damper with seal friction stalled at 2.4e-9 after 7 (1e-9)."""
    from semidamp.solvers.compiled import CompiledShooting

    on_the_blade = sd.load_case(dict(TWO_CHAMBERS, rotor={})).model()
    report = Shooting(rtol=1e-8, tolerance=1e-8, raise_on_failure=False).solve(on_the_blade).report
    assert report.converged and report.iterations <= 6, report.message

    friction = {"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.497, "phase_deg": 345.9},
                "damper": {"model": "two-chamber", "charge_pressure": 2e6}, "fluid": {"air_fraction": 0.001},
                "friction": {"coulomb": 50.0, "viscous": 100.0, "smoothing_velocity": 0.01}}
    solver = CompiledShooting(rtol=1e-9, tolerance=1e-9, integrator="DOP853", raise_on_failure=False)
    report = solver.solve(sd.load_case(friction).model()).report
    assert report.converged and report.iterations <= 5, report.message


def test_the_compiled_monodromy_is_the_period_map_s_from_its_reported_azimuth():
    """The compiled solver's last Newton window starts at the end of its run-in, not at psi = 0;
    its monodromy M is that window's (report.monodromy_azimuth_deg). Against differences of the
    compiled marching from the orbit at psi = 0 (A = dx(psi_w)/dx(0), F = dx(2 pi)/dx(0)):
    M A = A F, since both are dx(psi_w + 2 pi)/dx(0). On this case M and F differ by 0.12
    (scaled), with the same eigenvalues; M A - A F is M's own error (fourth-order Magnus
    steps), measured 1.9e-4, 4.0e-5 and 6.5e-6 at rtol 1e-8, 1e-10 and 1e-12, whatever the
    differences' step (1e-5 or 1e-6 of the scale)."""
    import math

    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(TWO_CHAMBERS).model()
    system = model.compiled()
    solution = CompiledShooting(rtol=1e-10, tolerance=1e-10, integrator="DOP853").solve(model)
    psi_w = math.radians(solution.report.monodromy_azimuth_deg)
    assert 0.1 < psi_w < 2 * math.pi
    M = np.array(solution.report.monodromy)
    fine = CompiledShooting(rtol=1e-12, tolerance=1e-12, integrator="DOP853")
    x0, mode0 = solution.periodic_state, solution.periodic_mode
    scale = np.asarray(system.state_scale, dtype=float)
    A, F = np.zeros_like(M), np.zeros_like(M)
    for j in range(x0.size):
        h = 1e-6 * scale[j]
        up, down = x0.copy(), x0.copy()
        up[j] += h
        down[j] -= h
        ends_up, _ = fine.sample(system, up, mode0, np.array([psi_w, 2 * math.pi]))
        ends_down, _ = fine.sample(system, down, mode0, np.array([psi_w, 2 * math.pi]))
        A[:, j], F[:, j] = ((ends_up - ends_down) / (2 * h)).T
    scaled = np.diag(1.0 / scale)  # D^-1 X D: every entry in the states' scales
    A, F, M = (scaled @ X @ np.diag(scale) for X in (A, F, M))
    assert np.abs(M @ A - A @ F).max() < 1e-4
    assert np.abs(M - F).max() > 1e-2  # (the test tells the azimuths apart)


def test_shooting_halves_a_newton_step_that_would_leave_the_model_s_domain():
    from semidamp.solvers.shooting import step_inside

    model = sd.load_case({"damper": {"model": "two-chamber", "charge_pressure": 3e6},
                          "fluid": {"air_fraction": 0.01}}).model()
    x, mode = np.array([3e6, 3e6]), model.initial_mode()
    np.testing.assert_array_equal(step_inside(model, x, np.array([-1e6, 2e6]), mode), [2e6, 5e6])
    # -4 MPa would take chamber 1 below zero absolute: halved once, to -2 MPa
    np.testing.assert_array_equal(step_inside(model, x, np.array([-4e6, 2e6]), mode), [1e6, 4e6])


def test_shooting_from_a_start_beyond_the_pressure_floor_is_an_error_naming_the_chamber():
    model = sd.load_case({"damper": {"model": "two-chamber", "charge_pressure": 3e6},
                          "fluid": {"air_fraction": 0.01}}).model()
    with pytest.raises(sd.InputError, match=r"chamber 1 falls below fluid.min_pressure .* at psi = 0.00 deg"):
        Shooting(rtol=1e-6, tolerance=1e-6).solve(model, np.array([-100.0, 3e6]))


@pytest.mark.parametrize("solver", [Shooting(rtol=1e-6, tolerance=1e-6), TimeMarching(rtol=1e-6, tolerance=1e-6)],
                         ids=["shooting", "marching"])
def test_the_scipy_solvers_find_a_chamber_that_dips_below_the_floor_inside_one_step(solver):
    """solve_ivp's events compare step ends only: both reported a converged orbit through
    negative absolute pressure (see tests/solvers/test_periodic.py, DIPS_BELOW_THE_FLOOR)."""
    from .test_periodic import DIPS_BELOW_THE_FLOOR

    model = sd.load_case(DIPS_BELOW_THE_FLOOR).model()
    with pytest.raises(sd.InputError, match=r"chamber 1 falls below fluid.min_pressure .* at psi = 170.78 deg"):
        solver.solve(model)


def test_a_period_that_starts_beyond_a_seated_poppet_s_switch_lifts_it_at_once():
    """A seated poppet with more than its preload on it at psi = 0: the compiled integrators
    change its mode there, SciPy's events saw no crossing, and the period ran on with the
    poppet seated until chamber 2 reached the floor at 0.70 deg (shooting and marching both
    failed on a case whose orbit stays above 1.8 MPa). Started from the guess that showed it."""
    from ..models.test_two_chamber import DROP_ABOVE_THE_CHARGE

    model = sd.load_case(DROP_ABOVE_THE_CHARGE).model()
    start = np.array([1.02786721e7, 1.50000950e5, 0.567, 0.0, 0.0, 0.0, 0.0])
    solver = TimeMarching(rtol=1e-6, tolerance=1e-6)
    result = solver.integrate_period(model, model.rhs_in_mode, start, 1e-6 * model.state_scale(),
                                     solver.choose_integrator(model), jac=model.jacobian_in_mode)
    assert result.crossings > 0
    assert min(result.z_end[:2]) > 1e6


# a blade with a two-chamber damper whose chambers fall to 10 kPa (0.1 % air, 1 MPa charge):
# benchmarks/study_crosscheck.py --against shooting, seed 79
NEAR_VACUUM_ON_A_BLADE = {"activity": {"kind": "harmonic", "order": 4, "amplitude": 0.463, "phase_deg": 124.0},
                          "rotor": {}, "damper": {"model": "two-chamber", "charge_pressure": 1e6},
                          "fluid": {"air_fraction": 0.001}}


def test_shooting_takes_the_variational_monodromy_of_a_hybrid_model_whose_periods_change_no_mode():
    """The damper's layout has EVENT switches (poppets, actuator) that this case does not use:
    SciPy's shooting took its monodromy matrix from differences of the period map (good to about
    rtol / 1e-6) and stalled at 1.0e-7 for 30 iterations at rtol 1e-8. With the variational
    equation while no mode changes it converges as the compiled solvers do."""
    from semidamp.solvers.compiled import CompiledShooting

    model = sd.load_case(NEAR_VACUUM_ON_A_BLADE).model()
    solution = Shooting(rtol=1e-8, tolerance=1e-8).solve(model)
    assert solution.report.iterations <= 4
    compiled = CompiledShooting(rtol=1e-10, tolerance=1e-10).solve(model).summary(8)
    summary = solution.summary(8)
    assert summary.peak_force == pytest.approx(compiled.peak_force, rel=1e-7)
    assert summary.chamber_pressure_min == pytest.approx(compiled.chamber_pressure_min, rel=1e-6)
