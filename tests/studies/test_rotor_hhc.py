"""Semi-active HHC in the rotor: the iteration on a synthetic linear plant, the estimators, the
rotor optimiser's constraints as stated, and the closed loop on the reference rotor."""

import numpy as np
import pytest
import xarray as xr

import semidamp as sd
from semidamp.studies.rotor_hhc import (
    ControllerSettings,
    Estimator,
    control,
    hhc_loop,
    load_rotor_problem,
    optimize_rotor,
)

RNG = np.random.default_rng(7)
T = RNG.normal(size=(6, 4)) * 100.0
Z0 = RNG.normal(size=6) * 500.0


def linear_plant(u, update):
    return Z0 + T @ u


@pytest.mark.parametrize("weight", [0.0, 2.0e3])
def test_the_iteration_reaches_the_closed_form_optimum_of_a_linear_plant(weight):
    # min |z0 + T u|^2 + w |u|^2: u* = -(T'T + w I)^-1 T' z0
    expected = -np.linalg.solve(T.T @ T + weight * np.eye(4), T.T @ Z0)
    settings = ControllerSettings(updates=40, relaxation=0.5, weight=weight)
    history = hhc_loop(linear_plant, T, np.zeros(4), settings, np.full(4, -1e3), np.full(4, 1e3))
    np.testing.assert_allclose(history["design"][-1], expected, rtol=1e-9, atol=1e-12)
    # relaxation 0.5 on a linear plant: the distance to the optimum halves each update
    distance = [np.linalg.norm(u - expected) for u in history["design"][:5]]
    np.testing.assert_allclose(np.array(distance[1:]) / np.array(distance[:-1]), 0.5, rtol=1e-9)


def test_with_relaxation_one_a_known_plant_is_solved_in_one_update():
    expected = -np.linalg.lstsq(T, Z0, rcond=None)[0]
    history = hhc_loop(linear_plant, T, np.zeros(4), ControllerSettings(updates=1, relaxation=1.0),
                       np.full(4, -1e3), np.full(4, 1e3))
    np.testing.assert_allclose(history["design"][1], expected, rtol=1e-10)


def test_the_design_bounds_are_kept_by_the_bounded_least_squares():
    history = hhc_loop(linear_plant, T, np.zeros(4), ControllerSettings(updates=10, relaxation=1.0),
                       np.full(4, -0.5), np.full(4, 0.5))
    final = history["design"][-1]
    assert np.all(np.abs(final) <= 0.5 + 1e-12)
    # the bounded optimum of the linear model (SciPy's own)
    from scipy.optimize import lsq_linear

    np.testing.assert_allclose(final, lsq_linear(T, -Z0, bounds=(-0.5, 0.5)).x, atol=1e-9)


def test_an_unacceptable_step_is_halved_until_acceptable():
    def acceptable(u):
        return np.linalg.norm(u) <= 0.3

    history = hhc_loop(linear_plant, T, np.zeros(4), ControllerSettings(updates=3, relaxation=1.0),
                       np.full(4, -1e3), np.full(4, 1e3), acceptable)
    assert all(np.linalg.norm(u) <= 0.3 for u in history["design"])
    assert 0.0 < history["step_scale"][0] < 1.0


@pytest.mark.parametrize("kind", ["rls", "kalman"])
def test_the_estimators_recover_t_from_measured_pairs(kind):
    wrong = T * 0.3 + 50.0
    estimator = Estimator(wrong, kind, forgetting=1.0, process_noise=0.0, noise_variance=1e-12, covariance=1e8)
    for _ in range(12):
        du = RNG.normal(size=4)
        estimator.update(du, T @ du)
    np.testing.assert_allclose(estimator.t, T, rtol=1e-5, atol=1e-5 * np.max(np.abs(T)))


def test_the_rls_controller_identifies_the_plant_while_it_controls():
    wrong = T * 0.6
    settings = ControllerSettings(updates=30, relaxation=0.5, estimation="rls", forgetting=1.0)
    history = hhc_loop(linear_plant, wrong, np.zeros(4), settings, np.full(4, -1e3), np.full(4, 1e3))
    expected = -np.linalg.lstsq(T, Z0, rcond=None)[0]
    np.testing.assert_allclose(history["design"][-1], expected, rtol=1e-6, atol=1e-9)


ROTOR_PROBLEM = {
    "case": {"rotor": {}},
    "design": {"kind": "multiharmonic", "orders": [2, 3]},
    "objective": {"minimize": "hub_force"},
    "constraints": {"lag_damping_min": 0.05, "opening_min": 0.2},
    "controller": {"updates": 8, "wait": 20, "relaxation": 0.5, "estimation": "model"},
    "flight": [{"update": 5, "lag_moment": {"mean": 1500.0, "cos": [75000.0, 4000.0, 1500.0],
                                            "sin": [25000.0, -3000.0, 800.0]}}],
}


def test_the_closed_loop_cuts_the_hub_force_keeps_its_floor_and_follows_a_new_flight_condition(tmp_path):
    history = control(ROTOR_PROBLEM, out=tmp_path / "history.nc")
    objective = history["objective"].values
    assert objective[4] < 0.05 * objective[0]  # the 4R hub force down by more than 4.5x in four updates
    assert objective[5] > objective[4]  # the new flight condition: the old schedule is no longer right
    assert objective[-1] < 0.3 * objective[5]  # ...and the controller adapts
    assert np.all(history["lag_damping_ratio"].values >= 0.05)
    assert list(history["flight_condition"].values) == [0, 0, 0, 0, 0, 1, 1, 1, 1]
    opening = 1 + sum(history["design"].values[:, [2 * i, 2 * i + 1]] @ np.array(
        [np.cos(k * np.linspace(0, 2 * np.pi, 720)), np.sin(k * np.linspace(0, 2 * np.pi, 720))])
        for i, k in enumerate((2, 3)))
    assert np.min(opening) >= 0.2
    saved = xr.open_dataset(tmp_path / "history.nc")
    np.testing.assert_array_equal(saved["objective"].values, objective)
    assert saved.attrs["estimation"] == "model" and list(saved["parameter"].values) == ["cos[2]", "sin[2]",
                                                                                        "cos[3]", "sin[3]"]
    saved.close()


def test_the_rotor_optimum_meets_its_constraints_as_stated():
    # the constant aperture that minimises the damper's peak load while the lag mode keeps 15 %
    # damping (the passive aperture gives 12 %): the floor is active at the optimum
    problem = {"case": {"rotor": {}}, "design": {"kind": "constant"}, "objective": {"minimize": "damper_peak_force"},
               "constraints": {"lag_damping_min": 0.15, "opening_min": 0.3}, "method": {"starts": 1}}
    optimum = optimize_rotor(problem)
    assert optimum.feasible and optimum.violation == 0.0
    assert 0.15 <= optimum.lag_damping_ratio < 0.1505
    assert optimum.design["aperture"] < 1.0  # more damping needs a narrower valve
    re_solved = sd.solve_rotor(optimum.case, solver=sd.solvers.AutoSolver(rtol=1e-12, tolerance=1e-12))
    assert re_solved.lag_mode.damping_ratio >= 0.15
    assert re_solved.damper.peak_force == pytest.approx(optimum.damper_peak_force, rel=1e-9)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"objective": {"minimize": "hub"}}, "objective.minimize = 'hub' is unknown"),
        ({"design": {"kind": "piecewise"}}, "design.kind = 'piecewise' is unknown"),
        ({"design": {"bound": 1.2}}, r"design.bound = 1.2 must be in \(0, 1\)"),
        ({"constraints": {"lag_damping": 0.1}}, "did you mean 'lag_damping_min'"),
        ({"case": {"rotor": {}, "activity": {"kind": "harmonic", "order": 2, "amplitude": 0.2}}}, "must not hold"),
        ({"case": {"rotor": {"blades": 1}}}, "rotor.blades"),
    ],
)
def test_bad_rotor_problems_name_the_key(change, message):
    with pytest.raises(sd.InputError, match=message):
        load_rotor_problem(dict(ROTOR_PROBLEM, **change))


@pytest.mark.parametrize(("controller", "message"),
                         [({"estimation": "ekf"}, "controller.estimation = 'ekf' is unknown"),
                          ({"relaxation": 0.0}, r"must be in \(0, 1\]"), ({"wiat": 3}, "did you mean 'wait'")])
def test_bad_controller_settings_name_the_key(controller, message):
    with pytest.raises(sd.InputError, match=message):
        control(dict(ROTOR_PROBLEM, controller=controller))


def test_an_optimiser_stopped_on_an_infeasible_point_reports_the_best_feasible_iterate():
    from semidamp.studies import rotor_hhc

    problem = rotor_hhc.load_rotor_problem({"case": {"rotor": {}}, "design": {"kind": "constant"},
                                            "objective": {"minimize": "damper_peak_force"},
                                            "constraints": {"lag_damping_min": 0.15, "opening_min": 0.3}})

    class Evaluator:  # damping falls as the aperture opens, the floor at 0.9
        @staticmethod
        def outputs(u):
            return {"lag_damping_ratio": 0.15 + 0.5 * (0.9 - float(u[0])), "damper_peak_force": 1e4 / float(u[0])}

    history = [{"design": [0.8], "objective": 12500.0}, {"design": [0.89], "objective": 11236.0},
               {"design": [0.95], "objective": 10526.0}]
    u, message = rotor_hhc._best_feasible_iterate(problem, Evaluator(), np.array([0.93]), history, "limit")
    assert u.tolist() == [0.89] and "best feasible iterate" in message
    # a feasible end point stands; with no feasible iterate the end point stands too
    assert rotor_hhc._best_feasible_iterate(problem, Evaluator(), np.array([0.85]), history, "m")[0].tolist() == [0.85]
    none = [{"design": [0.95], "objective": 10526.0}, {"error": "valve shut"}]
    assert rotor_hhc._best_feasible_iterate(problem, Evaluator(), np.array([0.93]), none, "m")[0].tolist() == [0.93]
