"""The compiled periodic solver's Newton shooting (semidamp.solvers.periodic)."""

import numpy as np
import pytest

import semidamp as sd
from semidamp.errors import InputError
from semidamp.solvers.compiled import CompiledShooting

#: Found by benchmarks/study_crosscheck.py (seed 23): a blade whose valve is nearly closed for
#: most of the cycle, so the quasi-static pressure scale is 72 MPa against a 3 MPa charge.
NEARLY_CLOSED_ON_A_BLADE = {
    "activity": {"kind": "piecewise", "azimuth_deg": [0, 70, 315, 340, 360],
                 "perturbation": [0.0, -0.79, -0.46, -0.16, 0.0]},
    "rotor": {},
    "damper": {"model": "two-chamber", "charge_pressure": 3e6},
    "fluid": {"air_fraction": 0.001},
}


def chamber_pressures(solution) -> np.ndarray:
    grid = solution.grid(1441)
    return np.stack([grid["pressure_1"], grid["pressure_2"]])


@pytest.fixture(scope="module")
def nearly_closed_solutions():
    model = sd.load_case(NEARLY_CLOSED_ON_A_BLADE).model()
    return {integrator: CompiledShooting(rtol=1e-8, tolerance=1e-8, integrator=integrator).solve(model)
            for integrator in ("DOP853", "Radau")}


@pytest.mark.parametrize("integrator", ["DOP853", "Radau"])
def test_newton_keeps_the_window_s_start_inside_the_model_s_domain(nearly_closed_solutions, integrator):
    """Newton's steps of one pressure scale took both chambers below zero absolute, where the
    air-laden modulus vanishes and nothing moves: DOP853 converged on that spurious orbit
    (about -190 Pa all round the cycle), Radau not at all. The steps are now halved where they
    would leave the domain, and both find the orbit whose chambers stay above the floor."""
    solution = nearly_closed_solutions[integrator]
    pressures = chamber_pressures(solution)
    floor = solution.model.fluid.min_pressure
    assert pressures.min() > 1e3 * floor
    assert pressures.max() > 10e6  # the orbit itself, not a standstill: 45 MPa in chamber 1


def test_both_integrators_find_the_same_orbit_near_the_floor(nearly_closed_solutions):
    dop, radau = (nearly_closed_solutions[k].summary(8) for k in ("DOP853", "Radau"))
    assert abs(dop.peak_force - radau.peak_force) <= 1e-7 * radau.peak_force
    gap = max(np.max(np.abs(dop.harmonics.cos - radau.harmonics.cos)),
              np.max(np.abs(dop.harmonics.sin - radau.harmonics.sin)))
    assert gap <= 1e-7 * radau.peak_force


def test_a_start_beyond_the_pressure_floor_is_an_error_naming_the_chamber():
    """A window that starts beyond a FAIL switch crosses none, so no integrator would see it:
    the start itself is checked."""
    model = sd.load_case({"damper": {"model": "two-chamber", "charge_pressure": 3e6},
                          "fluid": {"air_fraction": 0.01}}).model()
    with pytest.raises(InputError, match=r"chamber 1 falls below fluid.min_pressure .* at psi = 0.00 deg: the air"):
        CompiledShooting(rtol=1e-6, tolerance=1e-6).solve(model, np.array([-100.0, 3e6]))


def test_the_floor_message_without_air_says_the_liquid_cavitates():
    model = sd.load_case({"damper": {"model": "two-chamber", "charge_pressure": 3e6}}).model()
    with pytest.raises(InputError, match=r"chamber 2 falls below .*a liquid without air .* would cavitate"):
        CompiledShooting(rtol=1e-6, tolerance=1e-6).solve(model, np.array([3e6, 0.5]))


#: Found by benchmarks/study_crosscheck.py (seed 47, rtol 1e-6): a blade, a lightly damped
#: relief poppet that never lifts on the orbit, a rate-limited actuator, check valves and
#: seal friction. Far from the orbit, poppet a lifts inside Newton's first windows, so its
#: lift's row of the monodromy matrix is not held although the poppet is seated where the
#: window starts.
SEATED_AT_THE_START = {
    "activity": {"kind": "piecewise", "azimuth_deg": [0, 30, 50, 95, 275, 360],
                 "perturbation": [0.0, -0.28, -0.34, 0.43, 0.7, 0.0]},
    "rotor": {},
    "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 4e6, "full_open_pressure": 4.8e6,
               "mass": 0.004, "seat_diameter": 0.006, "damping_ratio": 0.7},
    "damper": {"model": "two-chamber", "charge_pressure": 3e6},
    "actuator": {"kind": "second-order", "natural_frequency": 50.0, "damping_ratio": 0.7, "rate_limit": 5.0},
    "replenishment": {"pressure": 1e6, "crack_pressure": 2e4, "area": 2e-05},
    "friction": {"coulomb": 200.0, "viscous": 0.0, "smoothing_velocity": 0.01},
}


@pytest.fixture(scope="module")
def seated_solutions():
    model = sd.load_case(SEATED_AT_THE_START).model()
    return {(integrator, rtol): CompiledShooting(rtol=rtol, tolerance=rtol, integrator=integrator).solve(model)
            for integrator, rtol in (("DOP853", 1e-6), ("DOP853", 1e-9), ("Radau", 1e-8))}


@pytest.mark.parametrize("key", [("DOP853", 1e-6), ("DOP853", 1e-9), ("Radau", 1e-8)])
def test_newton_leaves_a_seated_poppet_s_lift_on_its_seat(seated_solutions, key):
    """Newton moved that lift as a free parameter of the orbit: the poppet stayed seated at a
    lift of -4.7e-5 m (its flow area negative, a leak through the seat), by an amount that
    changed with the integrator and rtol, and so did the force (by 3 %). A state its mode holds
    at the window's start (zero derivative, independent of every state) is no unknown of
    Newton's, and it keeps the value that mode gives it."""
    solution = seated_solutions[key]
    names = solution.system.state_names
    x0, mode0 = solution.periodic_state, solution.periodic_mode
    assert mode0[0] == 0 and mode0[1] == 0  # both poppets seated at psi = 0 (SEATED)
    for name in ("lift_a", "lift_rate_a", "lift_b", "lift_rate_b"):
        assert x0[names.index(name)] == 0.0


def test_the_orbit_with_seated_poppets_does_not_depend_on_the_integrator(seated_solutions):
    reference = seated_solutions[("Radau", 1e-8)].summary(8)
    for key in (("DOP853", 1e-6), ("DOP853", 1e-9)):
        summary = seated_solutions[key].summary(8)
        limit = 100 * max(key[1], 1e-8) * reference.peak_force
        assert abs(summary.peak_force - reference.peak_force) <= limit
        gap = max(np.max(np.abs(summary.harmonics.cos - reference.harmonics.cos)),
                  np.max(np.abs(summary.harmonics.sin - reference.harmonics.sin)))
        assert gap <= limit


#: Found by benchmarks/study_crosscheck.py (seed 47, rtol 1e-6): a liquid without air at 5 MPa
#: charge, moved by a two-harmonic stroke; chamber 1 dips below zero absolute near 171 deg.
DIPS_BELOW_THE_FLOOR = {
    "activity": {"kind": "harmonic", "order": 3, "amplitude": 0.265, "phase_deg": 48.8},
    "excitation": {"kind": "multiharmonic", "frequency": 3.0, "cos": [0.0, -0.00179], "sin": [0.01, 0.0]},
    "damper": {"model": "two-chamber", "charge_pressure": 5e6},
}


@pytest.mark.parametrize("integrator", ["DOP853", "Radau"])
@pytest.mark.parametrize("rtol", [1e-6, 1e-8])
def test_a_chamber_that_dips_below_the_floor_inside_one_step_is_an_error(integrator, rtol):
    """The floor is positive at both ends of the step that holds the dip: DOP853 at rtol 1e-6
    and 1e-8 stepped over it and reported a converged orbit through negative absolute pressure
    (peak force 35,022 N), where Radau and DOP853 at 1e-10 stopped at 170.78 deg. A FAIL switch
    is now looked for inside a step as an EVENT switch is."""
    model = sd.load_case(DIPS_BELOW_THE_FLOOR).model()
    with pytest.raises(InputError, match=r"chamber 1 falls below fluid.min_pressure .* at psi = 170.78 deg"):
        CompiledShooting(rtol=rtol, tolerance=rtol, integrator=integrator).solve(model)
