import json

import numpy as np

import semidamp as sd


def test_solve_accepts_a_case_a_mapping_a_path_or_nothing(tmp_path):
    path = tmp_path / "c.toml"
    path.write_text("[excitation]\namplitude = 0.008\n")
    by_path = sd.solve(path)
    by_mapping = sd.solve({"excitation": {"amplitude": 0.008}})
    by_case = sd.solve(sd.load_case(path))
    assert by_path.peak_force == by_mapping.peak_force == by_case.peak_force
    assert sd.solve().peak_force > by_path.peak_force  # larger stroke, larger force


def test_to_dict_is_json_ready():
    data = sd.solve().to_dict()
    assert json.loads(json.dumps(data)) == data


def test_solve_many_keeps_the_order_of_the_cases():
    cases = [{"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": p}} for p in (0, 120, 240)]
    many = sd.solve_many(cases)
    one = [sd.solve(c) for c in cases]
    assert [r.peak_force for r in many] == [r.peak_force for r in one]
    assert len({round(r.peak_force, 3) for r in many}) == 3


def test_shooting_and_marching_are_both_available():
    case = sd.load_case({})
    a = sd.solve(case, sd.Shooting())
    b = sd.solve(case, sd.TimeMarching())
    assert np.isclose(a.work_per_cycle, b.work_per_cycle, rtol=1e-9)
    assert a.solution.report.method == "shooting" and b.solution.report.method == "marching"


def test_the_study_verbs_are_on_the_package():
    s = sd.sensitivity({"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.2}}, ["amplitude"])
    assert s.matrix.shape == (2 * 9 + 2, 1)
    ds = sd.sweep({"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.2},
                   "sweep": {"activity.amplitude": [0.1, 0.2]}})
    assert float(ds["peak_force"].sel({"activity.amplitude": 0.2})) == sd.solve(
        {"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.2}}).peak_force


def test_summaries_of_cases_asking_for_different_harmonics_are_refused_before_they_are_solved():
    import pytest

    cases = [{"output": {"harmonics": 8}}, {"output": {"harmonics": 4}}]
    with pytest.raises(sd.InputError, match="one output.harmonics for all cases, got 8 and 4"):
        sd.solve_many(cases, summaries_only=True)
    few = sd.solve_many([{"output": {"harmonics": 4}}] * 2, summaries_only=True)
    assert few.harmonics_cos.shape == (2, 5) and few.converged.all()
    assert len(sd.solve_many([], summaries_only=True)) == 0
