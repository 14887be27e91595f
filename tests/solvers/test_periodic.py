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
