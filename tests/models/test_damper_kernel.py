"""The compiled damper's analytic Jacobian against central differences of its right-hand
side, for every part that enters it, and the mixture's dE/dP."""

import math

import numba as nb
import numpy as np
import pytest

import semidamp as sd
from semidamp.models import components as cp
from semidamp.models import damper_kernel as dk

from ..conftest import assert_fused_kernel_matches

T1 = {"kind": "piecewise", "azimuth_deg": [0, 45, 75, 105, 135, 360], "perturbation": [0, 0, -0.75, -0.75, 0, 0]}
TWO = {"model": "two-chamber", "charge_pressure": 3e6}
POPPETS = {"model": "dynamic", "max_area": 3e-5, "crack_pressure": 2.0e6, "full_open_pressure": 3.6e6, "mass": 0.004,
           "seat_diameter": 0.006, "damping_ratio": 0.7}
CASES = {
    "single-state": {"activity": T1},
    "single-state, actuator, poppets": {"activity": T1, "actuator": {"kind": "second-order", "natural_frequency": 40.0},
                                        "relief": POPPETS},
    "two chambers with air": {"activity": T1, "damper": TWO, "fluid": {"air_fraction": 0.02}},
    "two chambers, leakage, static relief": {"damper": dict(TWO, leakage=3e-12),
                                             "relief": {"max_area": 3e-5, "crack_pressure": 2e6,
                                                        "full_open_pressure": 3e6}},
    "two chambers, check valves": {"damper": {"model": "two-chamber", "charge_pressure": 0.6e6},
                                   "replenishment": {"pressure": 0.5e6, "crack_pressure": 2e4, "area": 1e-4}},
    "two chambers, rate-limited actuator": {"activity": T1, "damper": TWO, "fluid": {"air_fraction": 0.01},
                                            "actuator": {"kind": "first-order", "bandwidth": 30.0,
                                                         "rate_limit": 20.0}},
    "two chambers, air, poppets, actuator": {"activity": T1, "damper": TWO, "fluid": {"air_fraction": 0.01},
                                             "relief": POPPETS,
                                             "actuator": {"kind": "second-order", "natural_frequency": 50.0}},
    "Reynolds orifice": {"valve": {"kind": "orifice", "diameter": 0.0035, "transition": "reynolds"}, "damper": TWO},
}


def differences(system, psi, x, mode):
    """Central differences of the compiled rhs, steps of 1e-6 of each state's scale."""
    n = system.n_states
    jac = np.zeros((n, n))
    up, down = np.zeros(n), np.zeros(n)
    for j in range(n):
        h = 1e-6 * max(abs(x[j]), system.state_scale[j])
        shifted = x.copy()
        shifted[j] += h
        dk.rhs(psi, math.cos(psi), math.sin(psi), shifted, mode, system.params, up)
        shifted[j] -= 2 * h
        dk.rhs(psi, math.cos(psi), math.sin(psi), shifted, mode, system.params, down)
        jac[:, j] = (up - down) / (2 * h)
    return jac


def states_on_the_orbit(case):
    """(system, [(psi, x, mode)]) along the periodic orbit; poppets lifted half-way and
    free, so that every entry of the Jacobian is exercised away from the seats."""
    result = sd.solve(case)
    system = result.solution.model.compiled()
    psi = np.linspace(0.05, 2 * np.pi - 0.05, 19)
    states = np.asarray(result.solution.state(psi)).reshape(system.n_states, psi.size)
    points = []
    for k, angle in enumerate(psi):
        x = np.ascontiguousarray(states[:, k])
        mode = np.zeros(dk.N_MODES, dtype=np.int64)
        if "lift_a" in system.state_names:
            i = system.state_names.index("lift_a")
            x[i] = x[i + 2] = 0.5 * system.state_scale[i]
            mode[dk.MODE_A] = mode[dk.MODE_B] = dk.FREE
        points.append((float(angle), x, mode))
    return system, points


@pytest.mark.parametrize("name", list(CASES))
def test_the_analytic_jacobian_is_the_derivative_of_the_rhs(name):
    system, points = states_on_the_orbit(CASES[name])
    scale = np.asarray(system.state_scale)
    worst = 0.0
    for psi, x, mode in points:
        if abs(x[0] - (x[1] if system.n_states > 1 and system.state_names[1] == "pressure_2" else 0.0)) < 1e3:
            continue  # at the sqrt corner the derivative is the regularized secant, not a limit
        analytic = np.zeros((system.n_states, system.n_states))
        dk.jacobian(psi, math.cos(psi), math.sin(psi), x, mode, system.params, analytic)
        numeric = differences(system, psi, x, mode)
        # in the states' scales: J_ij s_j / s_i, relative to the largest entry
        a = analytic * scale[None, :] / scale[:, None]
        b = numeric * scale[None, :] / scale[:, None]
        worst = max(worst, float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    assert worst < 1e-6


def test_the_jacobian_at_the_sqrt_corner_is_finite_and_steep():
    system, points = states_on_the_orbit(CASES["single-state"])
    x = np.zeros(1)
    mode = np.zeros(dk.N_MODES, dtype=np.int64)
    at_corner = np.zeros((1, 1))
    dk.jacobian(1.0, math.cos(1.0), math.sin(1.0), x, mode, system.params, at_corner)
    away = np.zeros((1, 1))
    dk.jacobian(1.0, math.cos(1.0), math.sin(1.0), x + 0.01 * system.state_scale[0], mode, system.params, away)
    assert np.isfinite(at_corner[0, 0]) and at_corner[0, 0] < 10 * away[0, 0] < 0


@pytest.mark.parametrize("alpha, n", [(0.0, 1.0), (0.005, 1.0), (0.02, 1.4)])
def test_the_modulus_slope_is_the_derivative_of_the_modulus(alpha, n):
    import numba as nb

    modulus = nb.njit(lambda p, a, k: cp.bulk_modulus(p, 1.5e9, a, k, 101325.0))
    @nb.njit
    def slope(p, a, k):
        liquid, gas = cp.fluid_terms(p, 1.5e9, a, k, 101325.0)
        return cp.modulus_slope_of(p, liquid, gas, 1.5e9, k)

    for pressure in (2e5, 1e6, 5e6, 3e7):
        h = 1e-5 * pressure
        numeric = (modulus(pressure + h, alpha, n) - modulus(pressure - h, alpha, n)) / (2 * h)
        assert slope(pressure, alpha, n) == pytest.approx(numeric, rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("name", list(CASES))
def test_the_fused_kernel_is_the_rhs_and_the_signals(name):
    """rhs_signals shares one operating point: it must give exactly what the two kernels do."""
    system, points = states_on_the_orbit(CASES[name])
    for psi, x, mode in points + [(1.0, np.zeros(system.n_states) + system.state_scale, points[0][2])]:
        assert_fused_kernel_matches(dk, system, psi, x, mode)


@pytest.mark.parametrize("name", ["single-state", "two chambers, air, poppets, actuator"])
def test_a_solve_without_the_fused_kernel_gives_the_same_orbit(name):
    """The integrator calls rhs and signals when a model has no rhs_signals: same numbers."""
    import dataclasses

    from semidamp.solvers.compiled import CompiledShooting

    system = sd.load_case(CASES[name]).model().compiled()
    plain = dataclasses.replace(system, kernels=dataclasses.replace(system.kernels, rhs_signals=None))
    solver = CompiledShooting(rtol=1e-6, tolerance=1e-6)
    fused, separate = solver.run(system), solver.run(plain)
    np.testing.assert_array_equal(fused.quad, separate.quad)
    np.testing.assert_array_equal(fused.periodic_state, separate.periodic_state)
    np.testing.assert_array_equal(fused.extremes, separate.extremes)
    assert fused.nfev == separate.nfev


def test_a_free_poppets_flow_has_no_corner_at_the_seat():
    """Trial steps overshoot the seat before the landing finds it: the free mode's flow must
    continue linearly through lift = 0, or each overshoot reads as a huge error."""
    system, points = states_on_the_orbit(CASES["two chambers, air, poppets, actuator"])
    i = system.state_names.index("lift_a")
    psi, x, mode = points[5]
    d = 1e-3 * system.state_scale[i]
    rows = {}
    for lift in (-d, 0.0, d):
        shifted = x.copy()
        shifted[i] = shifted[i + 2] = lift
        f = np.zeros(system.n_states)
        dk.rhs(psi, math.cos(psi), math.sin(psi), shifted, mode, system.params, f)
        rows[lift] = f[:2]  # the chamber pressures' rates
    slope_below = rows[0.0] - rows[-d]
    slope_above = rows[d] - rows[0.0]
    assert np.all(np.abs(slope_above) > 0)
    np.testing.assert_allclose(slope_below, slope_above, rtol=1e-9)


def test_the_wrapped_azimuth_is_python_s_remainder_bit_for_bit():
    """components.wrapped skips the library call on [0, 4 pi); elsewhere it is % itself."""
    rng = np.random.default_rng(3)
    two_pi = 2.0 * math.pi
    angles = np.concatenate([
        rng.uniform(-3.0 * two_pi, 5.0 * two_pi, 20_000),
        [0.0, -0.0, two_pi, np.nextafter(two_pi, 0.0), np.nextafter(two_pi, 10.0), 2.0 * two_pi,
         np.nextafter(2.0 * two_pi, 0.0), -1e-300, 1e-300, 4.0 * two_pi + 1e-9],
    ])
    wrapped = nb.njit(lambda angle: cp.wrapped(angle))  # (an inner helper has no Python wrapper)
    for angle in angles:
        got, expected = wrapped(float(angle)), float(angle) % two_pi
        assert got == expected, (angle, got, expected)
        if 0.0 <= angle < 2.0 * two_pi:  # (outside, % itself may round up to 2 pi: -1e-300 % 2 pi)
            assert 0.0 <= got < two_pi
