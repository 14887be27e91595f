"""The two-chamber damper: reduction to the single-state model, mass conservation, the
modulus of the oil with air, the Maxwell closed form and the pressure floor."""

import math

import numba as nb
import numpy as np
import pytest

import semidamp as sd
from semidamp.models import components as cp
from semidamp.models import damper_kernel as dk
from semidamp.solvers import TimeMarching
from semidamp.solvers.compiled import CompiledShooting

TWO = {"damper": {"model": "two-chamber", "charge_pressure": 3e6}}


def with_fluid(mapping, **fluid):
    return {**mapping, "fluid": {**mapping.get("fluid", {}), **fluid}}


def test_two_chambers_reduce_to_the_single_state_model_to_first_order_in_dp_over_e():
    """Constant modulus, no leakage, no check valves: the forces differ by O(max dp / E)
    (0.6 % at Table 2 values), and the difference halves when E doubles."""
    gaps = []
    for factor in (1.0, 2.0, 4.0):
        beta = 1.39e-9 / factor
        two = sd.solve(with_fluid(TWO, compressibility=beta)).summary
        one = sd.solve({"fluid": {"compressibility": beta}}).summary
        gaps.append(abs(two.peak_force - one.peak_force) / one.peak_force)
    assert gaps[0] == pytest.approx(16330.37 / 16226.53 - 1, rel=0.05)  # MODEL.md: 16,227 N vs 16,330 N
    order = np.log2(np.array(gaps[:-1]) / np.array(gaps[1:]))
    assert np.all(np.abs(order - 1.0) < 0.1), (gaps, order)


def test_total_mass_is_constant_along_the_orbit():
    result = sd.solve(with_fluid(TWO, air_fraction=0.004))
    mass = result.grid(721)["mass"]
    target = result.solution.model.compiled().params[dk.H_MASS0]  # both chambers filled at p0
    assert np.max(np.abs(mass - target)) / target < 1e-10
    assert result.summary.chamber_pressure_min > 0 and result.summary.chamber_pressure_max > 3e6


#: A quasi-static drop at psi = 0 (10.1 MPa) far above what the damper's relief poppet lets
#: the orbit reach, on a 3 MPa charge (benchmarks/study_crosscheck.py --against shooting, seed 61).
DROP_ABOVE_THE_CHARGE = {
    "activity": {"kind": "multiharmonic", "cos": [-0.297, -0.136], "sin": [0.27, 0.208], "saturate": True,
                 "minimum": 0.5},
    "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 2e6, "full_open_pressure": 2.4e6,
               "mass": 0.001, "seat_diameter": 0.006, "damping_ratio": 4.0},
    "damper": {"model": "two-chamber", "charge_pressure": 3e6},
    "actuator": {"kind": "first-order", "bandwidth": 10.0, "rate_limit": 60.0},
}


def test_the_guess_has_the_charge_s_mass_even_where_the_quasi_static_drop_does_not_fit_it():
    """The guess spread the quasi-static drop about the charge pressure and held the low chamber
    at 5 % of the charge: its mass came out 0.3 % high, and the marching solver, which keeps the
    mass it starts with, found the orbit of that mass, 2.2 MPa above the charge's (chamber
    pressures 4.08-6.32 MPa against 1.85-4.09). The spread is now narrowed until the charge's
    mass fits above that margin."""
    model = sd.load_case(DROP_ABOVE_THE_CHARGE).model()
    x0 = model.initial_state()
    assert abs(model.invariants(0.0, x0, model.initial_mode())[0]) <= 1e-12 * model.invariant_scale()[0]
    assert min(x0[:2]) > 0.05 * 3e6
    assert x0[0] - x0[1] > 2e6  # still a spread, beyond the crack pressure


def test_the_modulus_of_oil_with_air():
    fluid = sd.Fluid(1.0 / 1.5e9, air_fraction=0.005, polytropic_index=1.0)
    assert fluid.modulus(1e6) == pytest.approx(853e6, abs=1e6)  # MODEL.md section 8
    assert fluid.modulus(0.2e6) == pytest.approx(75e6, rel=0.02)
    pressures = np.geomspace(1e3, 1e9, 400)
    values = fluid.modulus(pressures)
    assert np.all(np.diff(values) > 0)  # monotone in P
    assert values[-1] == pytest.approx(1.5e9, rel=1e-4)  # -> E_l for P -> infinity
    assert sd.Fluid(1.0 / 1.5e9).modulus(2e6) == 1.5e9  # no air: E_l
    # the kernel's modulus is the same law, and rho(P) is consistent with it: d rho / rho = dP / E
    # (the compiled blocks are called from compiled code only: wrap them)
    bulk = nb.njit(lambda p, n: cp.bulk_modulus(p, 1.5e9, 0.005, n, 101325.0))
    volume = nb.njit(lambda p, n: cp.specific_volume(p, 1.5e9, 0.005, n, 101325.0))
    for p in (2e4, 3e5, 1e6, 2e7):
        assert bulk(p, 1.0) == pytest.approx(fluid.modulus(p), rel=1e-14)
        h = 1e-6 * p
        modulus = -volume(p, 1.2) * 2 * h / (volume(p + h, 1.2) - volume(p - h, 1.2))
        assert modulus == pytest.approx(bulk(p, 1.2), rel=1e-6)


@nb.njit
def _fluid_from_shared_terms(pa, pb, alpha, n):
    e_l, p_atm = 1.5e9, 101325.0
    liquid_a, gas_a = cp.fluid_terms(pa, e_l, alpha, n, p_atm)
    liquid_b, gas_b = cp.fluid_terms(pb, e_l, alpha, n, p_atm)
    return (cp.volume_of(liquid_a, gas_a, alpha), cp.modulus_of(pa, liquid_a, gas_a, e_l, n),
            cp.modulus_slope_of(pa, liquid_a, gas_a, e_l, n),
            cp.potential_difference(pa, pb, liquid_a, liquid_b, e_l, alpha, n, p_atm))


@nb.njit
def _modulus_slope_by_differences(pa, e_l, alpha, n, p_atm):
    h = 1e-4 * pa
    return (cp.bulk_modulus(pa + h, e_l, alpha, n, p_atm) - cp.bulk_modulus(pa - h, e_l, alpha, n, p_atm)) / (2 * h)


@nb.njit
def _fluid_from_each_law(pa, alpha, n):
    e_l, p_atm = 1.5e9, 101325.0
    return (cp.specific_volume(pa, e_l, alpha, n, p_atm), cp.bulk_modulus(pa, e_l, alpha, n, p_atm),
            _modulus_slope_by_differences(pa, e_l, alpha, n, p_atm))


@pytest.mark.parametrize("n", [1.0, 1.2, 1.4])
@pytest.mark.parametrize("alpha", [0.0, 0.005, 0.05])
def test_the_kernels_shared_fluid_terms_are_the_laws_one_by_one(alpha, n):
    """The two-chamber kernel takes the specific volume, the modulus, its slope and the
    potential difference across a restrictor from one exp and one power a chamber; each is
    the law written alone: the slope the modulus's central difference, the potential
    difference the integral of the specific volume, H(pa) - H(pb) = int_pb^pa v dP."""
    from scipy.integrate import quad

    volume = nb.njit(lambda pressure: cp.specific_volume(pressure, 1.5e9, alpha, n, 101325.0))
    for pa, pb in ((2e4, 3e5), (1e6, 4e6), (2e7, 1e5), (3e6, 3e6)):
        shared = _fluid_from_shared_terms(pa, pb, alpha, n)
        alone = _fluid_from_each_law(pa, alpha, n)
        assert shared[0] == pytest.approx(alone[0], rel=1e-14) and shared[1] == pytest.approx(alone[1], rel=1e-14)
        assert shared[2] == pytest.approx(alone[2], rel=1e-6, abs=1e-9)
        integral, _ = quad(volume, pb, pa, epsabs=0.0, epsrel=1e-13, limit=200)
        assert shared[3] == pytest.approx(integral, rel=1e-10, abs=1e-9)


def test_a_laminar_restrictor_with_two_chambers_is_a_maxwell_element():
    """dp = D1 Q between chambers of constant modulus: spring k = E A^2 (1/V1 + 1/V2), dashpot
    c = D1 A^2 in series; W_PC = pi K'' Y^2, K'' = k^2 omega c / (k^2 + omega^2 c^2), to O(dp/E)."""
    e, area, v0, y, omega = 7.2e8, 0.0035, 3e-4, 0.001, 2 * math.pi * 3.0
    d1 = 2 * e / v0 / omega  # relaxation rate k/c equal to the forcing frequency
    case = {"damper": {"model": "two-chamber", "charge_pressure": 2e7}, "fluid": {"bulk_modulus": e},
            "valve": {"kind": "polynomial", "coefficient": d1, "exponent": 1.0}, "excitation": {"amplitude": y}}
    s = sd.solve(case).summary
    k = e * area**2 * 2 / v0
    c = d1 * area**2
    loss = k**2 * omega * c / (k**2 + (omega * c) ** 2)
    expected = math.pi * loss * y**2
    peak_dp = s.peak_force / area
    assert s.work_per_cycle == pytest.approx(expected, rel=5 * peak_dp / e)
    assert abs(s.work_per_cycle / expected - 1) > 1e-6  # not the linear model itself: O(dp/E) is there


def test_low_charge_with_air_stays_above_the_floor_and_the_loop_flattens():
    def dead_band(result):
        """The fraction of the cycle where the force is below 5 % of its peak."""
        force = result.grid(3601)["force"]
        return np.mean(np.abs(force) < 0.05 * result.summary.peak_force)

    low = sd.solve(with_fluid({"damper": {"model": "two-chamber", "charge_pressure": 0.15e6}}, air_fraction=0.05))
    high = sd.solve(with_fluid(TWO, air_fraction=0.05))
    assert low.summary.chamber_pressure_min > 1.0  # the gas's modulus vanishes near P = 0: a barrier
    # at the stroke's ends the expanded gas of the low-pressure chamber must be compressed
    # again before the force builds: the loop is flat there, and the work per cycle drops
    assert dead_band(low) > 1.4 * dead_band(high)
    assert low.summary.work_per_cycle < 0.9 * high.summary.work_per_cycle


def test_a_chamber_below_the_floor_without_air_is_an_error_naming_it():
    case = {"damper": {"model": "two-chamber", "charge_pressure": 0.6e6}}
    with pytest.raises(sd.InputError, match=r"pressure of chamber \d falls below fluid.min_pressure .* psi = "):
        sd.solve(case)
    # and in a sweep it is a failed point with its reason, not an exception
    solution = CompiledShooting(raise_on_failure=False).solve(sd.load_case(case).model())
    assert not solution.report.converged and solution.report.status == "invalid-input"


def test_check_valves_keep_a_low_charged_damper_from_the_floor():
    case = {"damper": {"model": "two-chamber", "charge_pressure": 0.6e6},
            "replenishment": {"pressure": 0.5e6, "crack_pressure": 2e4, "area": 1e-4}}
    result = sd.solve(case)
    s = result.summary
    # the valves fill the low chamber until its lowest pressure is where they just crack
    assert s.chamber_pressure_min == pytest.approx(0.5e6 - 2e4, rel=1e-8)
    assert s.energy["relative_residual"] < 1e-8
    # the orbit passes nothing through the valves, so their fast relaxation is not the orbit's:
    # auto integrates it with DOP853 (22 times cheaper than Radau here, the same peak to 2e-13)
    assert s.energy["check_valves"] == 0.0
    assert "DOP853" in result.solution.report.integrator
    model = sd.load_case(case).model()
    # no fast part on the orbit; the SciPy solvers still see the valves' rate, E / V dQ/dp (a
    # march from p0 fills the chambers through them)
    assert model.compiled().stiffness == 0.0 and model.stiffness() > 1000.0
    # the orbit a damper charged at p0 reaches: marched (SciPy) from both chambers at p0
    marched = TimeMarching(rtol=1e-9, tolerance=1e-9, max_periods=400).solve(model, np.array([0.6e6, 0.6e6]))
    assert marched.summary(8).chamber_pressure_min == pytest.approx(s.chamber_pressure_min, rel=1e-6)
    assert marched.summary(8).peak_force == pytest.approx(s.peak_force, rel=1e-6)


def test_check_valves_whose_shut_orbits_stall_at_the_integrators_noise_still_find_their_mass():
    """Finding the replenished mass solves orbits with the valves shut at rtol = tolerance =
    1e-10; on this plain case Newton stalled at 2.5e-10 and the case could not be built. Those
    solves now take the second, tighter integration that ``auto`` takes."""
    case = {"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.118, "phase_deg": 98.7},
            "damper": {"model": "two-chamber", "charge_pressure": 2e6},
            "replenishment": {"pressure": 1e6, "crack_pressure": 2e4, "area": 2e-5}}
    s = sd.solve(case).summary
    assert s.chamber_pressure_min == pytest.approx(1e6 - 2e4, rel=1e-8)
    assert s.energy["relative_residual"] < 1e-8


def test_a_charge_above_what_the_valves_need_keeps_its_mass():
    case = {"damper": {"model": "two-chamber", "charge_pressure": 3e6},
            "replenishment": {"pressure": 0.5e6, "crack_pressure": 2e4, "area": 1e-4}}
    with_valves = sd.solve(case).summary
    without = sd.solve({"damper": case["damper"]}).summary
    assert with_valves.chamber_pressure_min > 0.5e6  # they never open
    assert with_valves.peak_force == pytest.approx(without.peak_force, rel=1e-9)


@pytest.mark.parametrize("changes", [{"damper": {"leakage": 2e-12}}, {"valve": {"transition": "reynolds"}},
                                     {"friction": {"coulomb": 300.0, "viscous": 2000.0}}])
def test_the_two_chamber_energy_identity_includes_every_dissipating_element(changes):
    case = {**TWO, **changes, "damper": {**TWO["damper"], **changes.get("damper", {})}}
    s = sd.solve(case).summary
    assert s.energy["relative_residual"] < 1e-8
    assert s.work_per_cycle > 0 and s.energy["dissipated"] > 0


def test_compiled_and_marching_agree_on_two_chambers_with_air():
    case = with_fluid(TWO, air_fraction=0.003)
    fast = sd.solve(case).summary
    ref = sd.solve({**case, "solver": {"method": "marching", "rtol": 1e-11}}).summary
    peak = ref.peak_force
    assert abs(fast.peak_force - peak) < 1e-7 * peak
    assert np.max(np.abs(fast.harmonics.cos - ref.harmonics.cos)) < 1e-7 * peak
    assert abs(fast.chamber_pressure_min - ref.chamber_pressure_min) < 1e-7 * ref.chamber_pressure_max
