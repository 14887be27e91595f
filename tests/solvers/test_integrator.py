"""Pieces of the compiled integrator against closed forms."""

import math

import numba as nb
import numpy as np
import pytest

from semidamp.solvers import integrator as it


@nb.njit
def _partial_step_quadrature(QI, h, theta, out):
    it.partial_step_quadrature(QI, h, theta, QI.shape[1], out)


def _partial_integral(h: float, theta: float, psi0: float = 0.4) -> tuple[float, float]:
    """(dense quadrature, exact) of cos over the first theta of a step [psi0, psi0 + h], the
    integrand sampled at DOP853's twelve stages, its end and the dense output's three
    extra stages (rows 0..15 as the integrator fills them)."""
    QI = np.ascontiguousarray(np.cos(psi0 + it.C * h)[:, None])  # C[12] = 1: the stage at the end
    out = np.zeros(1)
    _partial_step_quadrature(QI, h, theta, out)
    return out[0], math.sin(psi0 + theta * h) - math.sin(psi0)


@pytest.mark.parametrize("theta", [0.13, 0.5, 0.87])
def test_the_dense_quadrature_of_a_partial_step_converges_at_the_dense_outputs_order(theta):
    errors = [abs(np.subtract(*_partial_integral(h, theta))) for h in (1.6, 0.8, 0.4)]
    orders = [math.log2(a / b) for a, b in zip(errors, errors[1:], strict=False)]
    # the dense output is of order 7: the partial integral's error falls as h^8
    assert min(orders) > 7.5, (errors, orders)
    assert errors[-1] < 1e-10


def test_the_dense_quadrature_of_a_whole_step_is_the_steps_own():
    h = 0.3
    value, _ = _partial_integral(h, 1.0)
    nodes = it.C[: it.N_STAGES]
    assert value == pytest.approx(h * float(np.dot(it.B, np.cos(0.4 + nodes * h))), rel=1e-14)


@nb.njit
def _expm(M, out, w1, w2, w3, w4):
    it.expm_small(M, out, w1, w2, w3, w4)


@pytest.mark.parametrize("norm", [0.01, 0.2, 3.0, 40.0])
def test_the_small_matrix_exponential_is_scipys(norm):
    from scipy.linalg import expm

    rng = np.random.default_rng(7)
    for n in (1, 2, 4, 8):
        M = rng.standard_normal((n, n))
        M *= norm / np.abs(M).sum(axis=0).max()
        out, w1, w2, w3, w4 = (np.zeros((n, n)) for _ in range(5))
        _expm(np.ascontiguousarray(M), out, w1, w2, w3, w4)
        reference = expm(M)
        # Pade [3/3] at norm 1/4 truncates at about 6e-10 (36 / (6! 7!) 4^-7), amplified by
        # the squarings: far below the fourth-order Magnus step it serves
        assert np.abs(out - reference).max() <= 1e-8 * max(1.0, np.abs(reference).max()), (n, norm)
