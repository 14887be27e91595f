"""The paper's case studies: every statement it makes is a test on the computed numbers."""

import numpy as np
import pytest

import semidamp as sd
from semidamp import paper


@pytest.fixture(scope="module")
def study():
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        return paper.compute(workers=2)


def figure(study, number):
    return next(f for f in study.figures if f.number == number)


def test_every_figure_of_the_paper_is_there(study):
    assert [f.number for f in study.figures] == list(range(4, 17))
    assert len(study.results) >= 70
    assert all(r.solution.report.converged for r in study.results.values())


@pytest.mark.parametrize(("number", "index"), [(4, 0), (4, 1), (5, 0), (5, 1), (8, 0), (10, 0), (10, 1), (11, 0),
                                               (11, 1), (13, 0), (13, 1), (13, 2), (13, 3)])
def test_the_papers_statement_holds(study, number, index):
    statement = figure(study, number).statements[index]
    assert statement.holds, f"{statement.text}: {statement.evidence}"


def test_fig4_numbers_follow_the_physics(study):
    r = figure(study, 4).results
    peaks = [r[k].peak_force for k in ("fig4-beta1", "fig4-beta10", "fig4-beta50")]
    assert peaks[0] > 1.1 * peaks[1] > 1.1 * peaks[2]  # not a marginal ordering
    # beta0 is close to the incompressible quadratic damper, c_D omega^2 Y^2 with d_o = 3.5 mm
    c_d = 820 * 0.0035**3 / (2 * (0.65 * np.pi * 0.0035**2 / 4) ** 2)
    assert peaks[0] == pytest.approx(c_d * (2 * np.pi * 3 * 0.01) ** 2, rel=0.05)


def test_fig10_perturbation_breaks_the_half_wave_symmetry(study):
    r = figure(study, 10).results
    assert np.all(r["nominal"].harmonics.amplitude[2::2] < 1e-6 * r["nominal"].peak_force)
    assert r["perturbed"].harmonics.amplitude[2] > 0.1 * r["perturbed"].peak_force


def test_fig13_holds_both_readings_of_eq30(study):
    data = figure(study, 13)
    assert len(data.results) == 60
    for convention in ("shift", "eq30"):
        activities = [data.results[k].case.valve.activity for k in data.extra[convention]["keys"]]
        assert {a.convention for a in activities} == {convention}
        assert np.allclose(np.degrees([a.phase for a in activities]), np.arange(30) * 12.0)
        diameter = data.extra[convention]["diameter"]
        assert diameter[2] > 3 * diameter[3] and diameter[4] > 3 * diameter[5]


def test_fig13_shift_reading_closes_the_loops_and_eq30_does_not():
    """Under cos(k psi + phi_X) phi_X = 360 deg is phi_X = 0 again (a closed loop); Eq. 30 as
    printed, cos(k psi + phi_X / k), is a third of the way round the 3R activity's own phase."""
    def second_harmonic(phase, convention):
        return sd.solve(paper.harmonic(3, phase, convention=convention)).harmonics

    start, end = second_harmonic(0.0, "shift"), second_harmonic(360.0, "shift")
    assert np.allclose(end.cos[1:9], start.cos[1:9], rtol=0, atol=1e-7 * np.max(start.amplitude))
    literal = second_harmonic(360.0, "eq30")
    assert abs(literal.cos[2] - start.cos[2]) > 1000.0  # N: an open arc


def test_figs11_12_neighbours_of_zero_phase_are_minus_and_plus_20_deg(study):
    data = figure(study, 11)
    for k in paper.ORDERS:
        main, plus, minus = (data.results[key] for key in data.extra["cells"][(k, 0.0)])
        assert np.degrees(plus.case.valve.activity.phase) == pytest.approx(20.0)
        assert np.degrees(minus.case.valve.activity.phase) == pytest.approx(-20.0)
    # under Eq. 30 as printed phi_X = -20 deg is a neighbour of 0 and 340 deg is not (issue numbers)
    main, _, minus = (data.results[key] for key in data.extra["cells"][(2, 0.0)])
    assert minus.peak_force == pytest.approx(10759, rel=1e-3)
    assert minus.peak_force / main.peak_force < 1.05
    far = sd.solve(paper.harmonic(2, 340.0))
    assert far.peak_force > 2.5 * main.peak_force


def test_the_figures_say_which_reading_of_eq30_they_use(study):
    assert "as printed" in figure(study, 11).choices and "Fig. 13" in figure(study, 11).choices
    assert "shift" in figure(study, 13).choices and "eq30" not in figure(study, 13).choices.split("(")[0]
    texts = [s.text for s in figure(study, 13).statements]
    assert sum("2R and 4R" in t for t in texts) == 2  # checked under both readings


def test_the_project_choices_are_stated(study):
    assert "3.5 mm" in figure(study, 4).choices
    assert "10 beta0" in figure(study, 5).choices
    assert "as printed" in figure(study, 13).choices
