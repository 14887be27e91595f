"""The paper's case studies: every statement it makes is a test on the computed numbers."""

import numpy as np
import pytest

from semidamp import paper


@pytest.fixture(scope="module")
def study():
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        return paper.compute(workers=2)


def figure(study, number):
    return next(f for f in study.figures if f.number == number)


def test_every_figure_of_the_paper_is_there(study):
    assert [f.number for f in study.figures] == list(range(4, 14))
    assert len(study.results) >= 70
    assert all(r.solution.report.converged for r in study.results.values())


@pytest.mark.parametrize(("number", "index"), [(4, 0), (4, 1), (5, 0), (5, 1), (8, 0), (10, 0), (10, 1), (11, 0),
                                               (11, 1), (13, 0), (13, 1)])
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


def test_fig13_points_are_the_eq30_sweep(study):
    data = figure(study, 13)
    assert len(data.results) == 30
    phases = [r.case.valve.activity.phase for r in data.results.values()]
    assert np.allclose(np.degrees(phases), np.arange(30) * 12.0)
    assert data.extra["diameter"][2] > 3 * data.extra["diameter"][3]


def test_the_project_choices_are_stated(study):
    assert "3.5 mm" in figure(study, 4).choices
    assert "10 beta0" in figure(study, 5).choices
    assert "as written" in figure(study, 13).choices
