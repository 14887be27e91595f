"""Optimal schedules, re-checked with the independent SciPy reference path."""

import json

import numpy as np
import pytest

import semidamp as sd
from semidamp.cli import main
from semidamp.solvers import TimeMarching
from semidamp.studies import load_problem, optimize

# To first order a kR activity moves the harmonics k +/- odd of the passive force: a 2R
# schedule acts on 3R linearly, a 3R one does not (Fig. 13: it moves 2R and 4R).
PROBLEM = {"design": {"kind": "multiharmonic", "orders": [2], "bound": 0.5},
           "objective": {"minimize": "amplitude", "orders": [3]},
           "constraints": {"peak_force_max": 20000.0, "work_per_cycle_min": 400.0, "opening_min": 0.2,
                           "opening_max": 2.0},
           "method": {"starts": 2}}


def recheck(activity):
    case = sd.load_case({"activity": activity})
    s = TimeMarching(rtol=1e-11, tolerance=1e-11).solve(case.model()).summary(8)
    (_, lo), (_, hi) = case.valve.activity.extremes()
    return s, lo, hi


def test_slsqp_schedule_meets_its_constraints_on_an_independent_re_solve():
    result = optimize(PROBLEM)
    assert result.feasible and result.converged
    s, lo, hi = recheck(result.activity)
    assert s.harmonics.amplitude[3] ** 2 == pytest.approx(result.objective, rel=1e-6, abs=1e-6 * s.peak_force)
    assert s.peak_force <= 20000.0 and s.work_per_cycle >= 400.0  # as stated, not to a tolerance
    assert 0.2 <= lo and hi <= 2.0
    passive = sd.solve().harmonics.amplitude[3]
    assert s.harmonics.amplitude[3] < 0.8 * passive
    # 3R is not cancelled because a constraint stops it: one of them is active
    active = [abs(s.peak_force / 20000.0 - 1), abs(s.work_per_cycle / 400.0 - 1), abs(lo - 0.2), abs(hi - 2.0)]
    assert min(active) < 1e-3
    assert result.history and result.history[-1]["objective"] == pytest.approx(result.objective, rel=1e-3, abs=1)


def test_hhc_iteration_cancels_the_harmonic_and_reports_feasibility_as_re_solved():
    result = optimize(PROBLEM, method="hhc")
    s, lo, hi = recheck(result.activity)
    assert s.harmonics.amplitude[3] < 1e-3 * sd.solve().harmonics.amplitude[3]
    holds = s.work_per_cycle >= 400.0 and s.peak_force <= 20000.0 and lo >= 0.2
    assert result.feasible == holds
    assert result.work_per_cycle == pytest.approx(s.work_per_cycle, rel=1e-8)


def test_maximizing_work_with_a_piecewise_design():
    problem = {"design": {"kind": "piecewise", "azimuth_deg": [0, 90, 180, 270, 360], "bound": 0.3},
               "objective": {"maximize": "work_per_cycle"}, "constraints": {"peak_force_max": 25000.0},
               "method": {"starts": 2}}
    result = optimize(problem)
    s, _, _ = recheck(result.activity)
    assert result.feasible and s.peak_force <= 25000.0
    assert s.work_per_cycle > sd.solve().work_per_cycle * 1.05
    assert s.work_per_cycle == pytest.approx(result.objective, rel=1e-8)


def test_optimize_command_prints_the_documented_json(tmp_path, capsys):
    path = tmp_path / "p.toml"
    path.write_text('[design]\nkind = "multiharmonic"\norders = [3]\nbound = 0.3\n[objective]\n'
                    'minimize = "amplitude"\norders = [3]\n[constraints]\nopening_min = 0.2\n[method]\nstarts = 1\n')
    assert main(["optimize", str(path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    for key in ("activity", "objective", "peak_force", "work_per_cycle", "harmonics", "converged", "history"):
        assert key in data
    assert data["activity"]["kind"] == "multiharmonic"
    sd.load_case({"activity": data["activity"]})  # pastes into a case as it is


@pytest.mark.parametrize(("mapping", "message"), [
    ({"objective": {"minimize": "noise"}}, "allowed: amplitude"),
    ({"objective": {"minimize": "amplitude", "maximize": "work_per_cycle"}}, "exactly one"),
    ({"objective": {"minimize": "amplitude"}, "constraints": {"peak_max": 1.0}}, "did you mean 'peak_force_max'"),
    ({"objective": {"minimize": "amplitude"}, "design": {"bound": 1.2}}, "design.bound"),
])
def test_bad_problems_are_input_errors(mapping, message):
    with pytest.raises(sd.InputError, match=message):
        load_problem(mapping)


def test_design_mapping_round_trips():
    problem = load_problem(PROBLEM)
    u = np.array([0.1, -0.2])
    activity = problem.mapping(u)["activity"]
    assert activity["cos"] == [0.0, 0.1] and activity["sin"] == [0.0, -0.2]
