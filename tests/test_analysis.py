import numpy as np
import pytest

import semidamp as sd
from semidamp.analysis import Harmonics, loop_area


def test_harmonic_convention_and_phase():
    h = Harmonics(np.arange(3), np.array([1.0, 3.0, 0.0]), np.array([0.0, 4.0, -2.0]))
    assert np.allclose(h.amplitude, [1, 5, 2])
    assert h.phase_deg[1] == pytest.approx(np.degrees(np.arctan2(4, 3)))
    assert h.phase_deg[2] == pytest.approx(-90)
    assert h.synthesize(np.array([0.0]))[0] == pytest.approx(1 + 3)


def test_fourier_resynthesis_and_parseval(paper_results):
    r = paper_results["table1-perturbed"]["shooting"]
    psi = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    force = r.solution.outputs(psi)["force"]
    errors = []
    for orders in (100, 400):
        h = sd.Analysis(r.solution, orders=orders).harmonics
        errors.append(np.max(np.abs(h.synthesize(psi) - force)) / r.peak_force)
    # F_D is C^1 with |tau|^1.5 terms where dp crosses zero: coefficients decay like
    # k^-2.5 and the truncation error like N^-1.5, a factor 8 from 100 to 400 orders.
    assert errors[1] < errors[0] / 5 and errors[1] < 5e-4
    analysis = sd.Analysis(r.solution, orders=400)
    q = analysis.quadrature
    mean_square = q.integral(q.outputs["force"] ** 2) / (2 * np.pi)
    h = analysis.harmonics
    parseval = h.cos[0] ** 2 + 0.5 * np.sum(h.amplitude[1:] ** 2)
    assert parseval == pytest.approx(mean_square, rel=1e-8)


def test_extremes_are_true_extremes(paper_results):
    r = paper_results["eq30-3R-90deg"]["shooting"]
    psi = np.linspace(0, 2 * np.pi, 200_001)
    force = r.solution.outputs(psi)["force"]
    s = r.summary
    assert s.max_force >= force.max() - 1e-9 * s.peak_force
    assert s.max_force - force.max() < 1e-6 * s.peak_force
    assert s.min_force <= force.min() + 1e-9 * s.peak_force
    assert s.peak_force == max(abs(s.max_force), abs(s.min_force))


def test_work_per_cycle_equals_the_force_displacement_loop_area(paper_results):
    r = paper_results["table1-perturbed"]["marching"]
    g = r.grid(20001)
    area = loop_area(g["displacement"][:-1], g["force"][:-1])
    # the loop runs clockwise in (y_P, F_D) for positive dissipation
    assert -area == pytest.approx(r.work_per_cycle, rel=1e-6)


def test_loop_area_of_a_circle():
    t = np.linspace(0, 2 * np.pi, 10001)[:-1]
    assert loop_area(2 * np.cos(t), 2 * np.sin(t)) == pytest.approx(4 * np.pi, rel=1e-6)


def test_perturbation_raises_the_work_per_cycle(paper_results):
    # paper Fig. 8: the Table 1 perturbation increases W_PC
    nominal = paper_results["table2-passive"]["shooting"].work_per_cycle
    perturbed = paper_results["table1-perturbed"]["shooting"].work_per_cycle
    assert perturbed > nominal
