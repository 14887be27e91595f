"""The memoryless limit against the closed forms of MODEL.md section 2."""

import numpy as np
import pytest

import semidamp as sd

OMEGA = 2 * np.pi * 3.0
Y = 0.01


def c_d(area=0.005 * 0.0019, piston=0.0035, rho=820.0, cd=0.65):
    return rho * piston**3 / (2 * (cd * area) ** 2)


def test_quadratic_orifice_force_work_and_peak():
    r = sd.solve({"fluid": {"compressibility": 0.0}})
    s = r.summary
    assert s.work_per_cycle == pytest.approx(8 / 3 * c_d() * OMEGA**2 * Y**3, rel=1e-12)
    assert s.peak_force == pytest.approx(c_d() * OMEGA**2 * Y**2, rel=1e-12)
    grid = r.grid(181)
    v = grid["velocity"]
    assert np.allclose(grid["force"], c_d() * v * np.abs(v), rtol=1e-13, atol=1e-9)
    assert r.solution.report.method == "memoryless"


def test_quadratic_damper_harmonics_are_those_of_cos_abs_cos():
    # cos|cos| = sum over odd n of 8 sin(n pi/2) / (pi n (4 - n^2)) cos(n psi)
    s = sd.solve({"fluid": {"compressibility": 0.0}, "output": {"harmonics": 9}}).summary
    scale = c_d() * OMEGA**2 * Y**2
    n = np.arange(10)
    expected = np.zeros(10)
    odd = n[1::2]
    expected[odd] = 8 * np.sin(odd * np.pi / 2) / (np.pi * odd * (4.0 - odd**2))
    assert np.allclose(s.harmonics.cos / scale, expected, atol=1e-13)
    assert np.allclose(s.harmonics.sin / scale, 0.0, atol=1e-13)


def test_linear_law_gives_a_linear_viscous_damper():
    # Eq. 8, alpha = 1: F_D = q_E A_P^2 v
    q_e = 2e9
    r = sd.solve({"fluid": {"compressibility": 0.0}, "valve": {"kind": "polynomial", "coefficient": q_e,
                                                             "exponent": 1.0}})
    assert r.summary.work_per_cycle == pytest.approx(np.pi * q_e * 0.0035**2 * OMEGA * Y**2, rel=1e-12)


def test_friction_law_works_in_the_incompressible_limit():
    # alpha = 0: |F_D| = q_E A_P everywhere but at the reversals; W_PC = 4 q_E A_P Y
    r = sd.solve({"fluid": {"compressibility": 0.0}, "valve": {"kind": "polynomial", "coefficient": 3e6,
                                                             "exponent": 0.0}})
    assert r.summary.work_per_cycle == pytest.approx(4 * 3e6 * 0.0035 * Y, rel=1e-12)


def test_compressible_model_tends_to_the_incompressible_one_as_beta_vanishes():
    limit = sd.solve({"fluid": {"compressibility": 0.0}}).summary
    gaps = []
    for factor in (1.0, 0.5, 0.25):
        s = sd.solve({"fluid": {"compressibility": 1.39e-9 * factor}}).summary
        gaps.append((limit.work_per_cycle - s.work_per_cycle, limit.peak_force - s.peak_force))
    gaps = np.array(gaps)
    assert np.all(gaps > 0)  # compressibility lowers the peak and the work
    order = np.log2(gaps[:-1] / gaps[1:])
    # the gap shrinks like beta^2 for W_PC and like beta^2 for the peak: order 2
    assert np.allclose(order, 2.0, atol=0.15), order
