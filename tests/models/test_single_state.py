"""The compressible single-state model (Eq. 16): closed forms and invariants."""

import numpy as np
import pytest
from scipy.integrate import quad

import semidamp as sd
from semidamp.models import SingleStateDamper

OMEGA = 2 * np.pi * 3.0
Y = 0.01
A = 0.0035


def maxwell_case(volume, beta, d1):
    return {"damper": {"chamber_volume": volume}, "fluid": {"compressibility": beta},
            "valve": {"kind": "polynomial", "coefficient": d1, "exponent": 1.0}}


def test_linear_restrictor_is_a_maxwell_element():
    # Chambers so large that K = 2 B0 / V0 is constant to 1e-15 while K keeps the
    # Table 2 value: then dp' + (K/D1) dp = K A v has the classic steady state.
    k = 2 / (1.39e-9 * 3e-4)
    volume = 1e3
    beta = 2 / (k * volume)
    d1 = k / OMEGA  # relaxation rate K/D1 equal to the forcing frequency: a fat loop
    # beyond the case files' envelope (a 1000 m^3 chamber): built with the Python API
    model = sd.SingleStateDamper(sd.DamperGeometry(A, volume), sd.Fluid(beta),
                                 sd.ActiveValve(sd.PolynomialLaw(d1, 1.0)), sd.HarmonicMotion(Y, 3.0))
    solution = sd.Shooting().solve(model)
    summary = solution.summary()
    a = k / d1
    c1 = A * k * A * OMEGA * Y * a / (a**2 + OMEGA**2)
    s1 = A * k * A * OMEGA * Y * OMEGA / (a**2 + OMEGA**2)
    h = summary.harmonics
    peak = np.hypot(c1, s1)
    assert h.cos[1] == pytest.approx(c1, abs=1e-9 * peak)
    assert h.sin[1] == pytest.approx(s1, abs=1e-9 * peak)
    assert np.all(np.abs(h.amplitude[np.arange(9) != 1]) < 1e-9 * peak)
    assert summary.peak_force == pytest.approx(peak, rel=1e-9)
    assert summary.work_per_cycle == pytest.approx(np.pi * A**2 * k * OMEGA * Y**2 * a / (a**2 + OMEGA**2),
                                                     rel=1e-9)


def test_linear_restrictor_with_moving_volumes_matches_the_periodic_formula():
    # dp' = -a(psi) dp + b(psi) has the periodic solution
    # dp(0) = int_0^2pi exp(-(G(2pi) - G(s))) b(s) ds / (1 - exp(-G(2pi))), G' = a.
    d1 = 4e11
    case = sd.load_case(maxwell_case(3e-4, 1.39e-9, d1))
    model = case.model()
    beta, v0 = 1.39e-9, 3e-4

    def k_of(psi):
        y = Y * np.sin(psi)
        return (1 / (v0 - A * y) + 1 / (v0 + A * y)) / beta

    def rate(psi):
        return k_of(psi) / d1 / OMEGA

    def source(psi):
        return k_of(psi) * A * OMEGA * Y * np.cos(psi) / OMEGA

    total = quad(rate, 0, 2 * np.pi, epsabs=0, epsrel=1e-13)[0]

    def integrand(s):
        return np.exp(-(total - quad(rate, 0, s, epsabs=0, epsrel=1e-13)[0])) * source(s)

    dp0 = quad(integrand, 0, 2 * np.pi, epsabs=0, epsrel=1e-13, limit=200)[0] / (1 - np.exp(-total))
    solution = case.solver.solve(model)
    assert solution.state(0.0)[0] == pytest.approx(dp0, rel=1e-8)


@pytest.mark.parametrize("name", ["table2-passive", "table1-perturbed", "eq30-3R-90deg", "orifice-50beta0"])
@pytest.mark.parametrize("method", ["shooting", "marching"])
def test_energy_identity_and_flow_balance_hold(paper_results, name, method):
    s = paper_results[name][method].summary
    assert s.energy["relative_residual"] < 1e-8
    assert s.work_per_cycle > 0  # a passive cycle dissipates
    assert s.energy["dissipated"] > 0
    assert s.flow_balance_residual < 1e-6


def test_flow_balance_exposes_a_wrong_solution():
    # A solution of another damper (different opening) violates this one's balance.
    good = sd.solve({})
    other = sd.load_case({"valve": {"opening": 0.0021}}).model()
    wrong = sd.PeriodicSolution(other, good.solution.trajectory, good.solution.report)
    from semidamp.analysis import Analysis

    assert Analysis(wrong).flow_balance_residual > 1e-2
    assert Analysis(wrong).energy["relative_residual"] > 1e-2


def test_force_resists_positive_velocity_and_sign_conventions():
    r = sd.solve({})
    g = r.grid(721)
    assert g["force"][0] > 0 and g["velocity"][0] > 0  # psi = 0: y_P = 0, moving into chamber 1
    assert np.allclose(g["force"], A * g["pressure_difference"])
    assert np.allclose(g["displacement"], Y * np.sin(g["azimuth"]))


def test_asymmetric_chambers_change_the_response():
    sym = sd.solve({}).summary
    asym = sd.solve({"damper": {"volume_ratio": 0.3}}).summary
    # a smaller chamber 2 stiffens the fluid column: less lag, a higher peak
    assert asym.peak_force > sym.peak_force
    assert asym.energy["relative_residual"] < 1e-8


def test_stroke_that_empties_a_chamber_is_rejected():
    with pytest.raises(sd.InputError, match="empties chamber 1"):
        sd.load_case({"excitation": {"amplitude": 0.1}})


def test_model_needs_compressibility():
    case = sd.load_case({"fluid": {"compressibility": 0.0}})
    with pytest.raises(sd.InputError, match="IncompressibleDamper"):
        SingleStateDamper(case.geometry, case.fluid, case.valve, case.excitation)


def test_a_wide_valve_tends_to_the_incompressible_damper():
    # slot ten times Table 2's width: the chambers settle through it ~2500 times per radian,
    # so the pressure follows the quasi-static law dp = q^-1(A_P v) to about 1/2500
    stiff = sd.solve({"valve": {"width": 0.05}, "solver": {"rtol": 1e-8}})
    memoryless = sd.solve({"valve": {"width": 0.05}, "fluid": {"compressibility": 0.0}})
    assert stiff.summary.peak_force == pytest.approx(memoryless.summary.peak_force, rel=1e-5)
    assert stiff.summary.work_per_cycle == pytest.approx(memoryless.summary.work_per_cycle, rel=1e-5)
    assert stiff.summary.peak_force != memoryless.summary.peak_force


def test_a_valve_too_wide_to_integrate_says_so():
    with pytest.raises(sd.ConvergenceError, match="settle through the valve 1e\\+06 times per radian"):
        sd.solve({"valve": {"width": 1.0}, "solver": {"rtol": 1e-6, "tolerance": 1e-6}})


@pytest.mark.parametrize("chambers", ["single-state", "two-chamber"])
def test_large_chambers_converge_from_a_guess_bounded_by_compression(chambers):
    # With 1 m^3 chambers the valve barely acts: the pressure is that of compressing the fluid,
    # A_P Y B0 (1/V01 + 1/V02) = 5.0e4 Pa, a hundredth of the quasi-static 4.7e6 Pa. Newton
    # from the quasi-static guess needed ~90 one-scale steps; from the bounded one it needs a few.
    case = {"damper": {"chamber_volume": 1.0, "model": chambers}, "solver": {"rtol": 1e-8, "tolerance": 1e-8}}
    if chambers == "single-state":
        model = sd.load_case(case).model()
        assert model.state_scale()[0] == pytest.approx(0.0035 * 0.01 * 2 / (1.39e-9 * 1.0), rel=1e-12)
    result = sd.solve(case)
    assert result.summary.solver.iterations <= 8
    # the reference: the single-state damper marched (the two-chamber model's mass balance moves
    # the small W_PC of this nearly inert damper by 3e-5)
    marched = sd.solve({"damper": {"chamber_volume": 1.0},
                        "solver": {"method": "marching", "rtol": 1e-8, "tolerance": 1e-7, "max_periods": 400}})
    same = 2e-5 if chambers == "single-state" else 1e-4
    assert result.summary.peak_force == pytest.approx(marched.summary.peak_force, rel=same)
    assert result.summary.work_per_cycle == pytest.approx(marched.summary.work_per_cycle, rel=same)


def test_a_guessed_scale_is_off_beyond_its_factor_and_only_for_a_positive_finite_actual_one():
    from semidamp.models.base import scale_is_off

    actual = np.array([1.0, 9.9, 10.1, 0.099, np.nan, 0.0, -5.0, np.inf])
    expected = [False, False, True, True, False, False, False, False]
    assert scale_is_off(actual, 1.0, 10.0).tolist() == expected
    assert [scale_is_off(float(a), 1.0, 10.0) for a in actual] == expected  # one solution's, without NumPy


def test_a_damper_whose_guessed_scale_is_far_off_is_solved_again_at_the_actual_one():
    case = sd.load_case({"activity": {"kind": "harmonic", "order": 1, "amplitude": 0.9999, "phase_deg": 90.0},
                         "fluid": {"compressibility": 1e-10}})
    model = case.model()
    scale, offset, area = model.scale_reference()
    assert offset == 0.0 and area == model.geometry.piston_area
    solution = sd.solve(case).solution
    actual = solution.summary().peak_force / area
    assert scale / actual > 10.0  # the quasi-static guess: the orbit's peak is 16 times below it
    # the solution is the rescaled model's: its scale is the first solve's peak, within its accuracy of this one's
    assert solution.model.scale_reference()[0] == pytest.approx(actual, rel=1e-6)
