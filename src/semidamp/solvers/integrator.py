"""The compiled integrator: one period of any model of :mod:`semidamp.models.kernels`.

Explicit DOP853 with SciPy's tableau, error norm and dense output (the same numbers as
``solve_ivp(method="DOP853")`` step for step), extended with what periodic damper
problems need:

- **stops**: steps end exactly on given azimuths (kinks of the inputs, 2 pi, output grids);
- **switches**: after each step the model's switching functions are checked; where one
  changed sign the crossing is located on the step's dense output, the step ends there
  on that dense output (seventh order, like the step's error estimate; the quadratures
  ride through the same interpolant) and, for an EVENT switch, the model's transition is
  applied there;
- **quadratures**: harmonics of some signals and cycle integrals of others are carried
  through the same stages and error-controlled like states, each step adding at most
  rtol x scale x h / 2 pi of error, so they have the method's order without any grid;
- **extremes** of chosen signals, refined on the dense output of the steps next to the
  largest and smallest samples;
- **the variational equation** dPhi/dpsi = J Phi, for the monodromy matrix, by a
  fourth-order Magnus step per integration step (two Gauss points, Hermite-interpolated
  states); unlike the stages of an explicit method it stays stable where J is large
  (a sqrt law near dp = 0), and an EVENT applies its saltation matrix to Phi.

Everything is written for a handful of states; work arrays are allocated once per call.
"""

from __future__ import annotations

import importlib.util
import math
import os
import pathlib
import subprocess
import sys
import threading

import numba as nb
import numpy as np
from numba import types

from semidamp.models.kernels import (
    ALLOCATING,
    EVENT,
    FAIL,
    INNER,
    JACOBIAN_TYPE,
    LAND,
    RHS_TYPE,
    TRANSITION_TYPE,
    compile_for,
    from_addresses_of,
)

TWO_PI = 2.0 * math.pi


def _dop853_tableau():
    """SciPy's DOP853 coefficients, read from SciPy's own module file: importing it as
    ``scipy.integrate._ivp.dop853_coefficients`` would first import all of
    scipy.integrate (half a second), which the compiled path never uses."""
    scipy_dir = pathlib.Path(importlib.util.find_spec("scipy").origin).parent
    path = scipy_dir / "integrate" / "_ivp" / "dop853_coefficients.py"
    spec = importlib.util.spec_from_file_location("semidamp._dop853_coefficients", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_dop = _dop853_tableau()

N_STAGES = _dop.N_STAGES  # 12
N_EXTENDED = _dop.N_STAGES_EXTENDED  # 16
A = np.ascontiguousarray(_dop.A)
B = np.ascontiguousarray(_dop.B)
C = np.ascontiguousarray(_dop.C)
E3 = np.ascontiguousarray(_dop.E3)
E5 = np.ascontiguousarray(_dop.E5)
D = np.ascontiguousarray(_dop.D)
#: The stages whose quadrature integrands are used: stages 1 to 4 have no weight in the
#: step's result, its error estimates or its dense output (B, E5, E3 and D are 0 there),
#: so they need the right-hand side only, not the signals.
QUAD_STAGE = np.array([B[st] != 0.0 or E5[st] != 0.0 or E3[st] != 0.0 or bool(np.any(D[:, st] != 0.0))
                       for st in range(N_STAGES)])

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0  # DOP853's error estimator is of order 7
PI_BETA = 0.04
GAUSS = 0.5 / math.sqrt(3.0)  # Gauss-Legendre nodes 1/2 -+ GAUSS on [0, 1]

# status codes
OK, STEP_TOO_SMALL, TOO_MANY_STEPS, NOT_FINITE, FAILED_SWITCH, TOO_MANY_EVENTS, NOT_CONVERGED, STALLED = range(8)

# integer settings (``ci``)
CI_ORDERS, CI_HAS_JAC, CI_VARIATIONAL, CI_STOP_SWITCH, CI_MAX_STEPS, CI_MAX_EVENTS, CI_BOTH = range(7)
N_CI = 7
# float settings (``cf``)
CF_RTOL, CF_H0, CF_DECAY = range(3)
N_CF = 3
# info (``info``)
INFO_PSI, INFO_H, INFO_NFEV, INFO_STATUS, INFO_SWITCH, INFO_FAIL_PSI, INFO_EVENTS, INFO_NJEV = range(8)
N_INFO = 8
# counters
COUNT_ACCEPTED, COUNT_REJECTED, COUNT_LANDINGS, COUNT_EXTREMA = range(4)


@nb.njit(**INNER)
def rotate(c0, s0, delta):
    """(cos, sin) of psi0 + delta from c0 = cos psi0, s0 = sin psi0.

    The stages of a step share its start's sine and cosine, rotated by their offset. The
    offset's own cosine and sine come from the math library: measured, that is faster
    than a Taylor series whose terms divide (0.08 against 0.24 us for a step's twelve)."""
    cd, sd = math.cos(delta), math.sin(delta)
    return c0 * cd - s0 * sd, s0 * cd + c0 * sd


# ----------------------------------------------------------------------------- quadratures
@nb.njit(**INNER)
def quadrature_integrands(sig, c, s, harm, integ, n_orders, out):
    """Integrands per dpsi of the quadratures: for each harmonic signal its value times
    cos k psi and sin k psi, k = 0..n_orders, then each integral signal's value."""
    width = 2 * (n_orders + 1)
    for j in range(harm.size):
        v = sig[harm[j]]
        base = j * width
        ck, sk = 1.0, 0.0
        for k in range(n_orders + 1):
            out[base + k] = v * ck
            out[base + n_orders + 1 + k] = v * sk
            ck, sk = ck * c - sk * s, sk * c + ck * s
    base = harm.size * width
    for j in range(integ.size):
        out[base + j] = sig[integ[j]]


@nb.njit(**INNER)
def quadrature_tolerances(harm, integ, n_orders, sig_tol, out):
    width = 2 * (n_orders + 1)
    for j in range(harm.size):
        for i in range(width):
            out[j * width + i] = sig_tol[harm[j]]
    base = harm.size * width
    for j in range(integ.size):
        out[base + j] = sig_tol[integ[j]]


# ----------------------------------------------------------------------------- one step
@nb.njit(**INNER)
def dop853_step(rhs, signals, both, psi, c0, s0, x, f0, h, mode, p, K, xs, x_new, sig, QI, harm, integ, n_orders,
                n_quad, buf):
    """One DOP853 step from (psi, x), f0 = f(psi, x): stages into K[0..12] (K[12] is f at
    the end, FSAL), the new state into ``x_new`` and, when ``n_quad`` > 0, the quadrature
    integrands of the stages that use them (QUAD_STAGE) and of the end into QI[0..12] (QI[0]
    must hold those at the start; the rows of the other stages are left as they are)."""
    n = x.size
    for i in range(n):
        K[0, i] = f0[i]
    for st in range(1, N_STAGES):
        for i in range(n):
            acc = 0.0
            for j in range(st):
                acc += A[st, j] * K[j, i]
            xs[i] = x[i] + h * acc
        cs, sn = rotate(c0, s0, C[st] * h)
        quadrature = n_quad > 0 and QUAD_STAGE[st]
        if not quadrature or buf.size == 0:
            rhs(psi + C[st] * h, cs, sn, xs, mode, p, K[st])
            if quadrature:
                signals(psi + C[st] * h, cs, sn, xs, mode, p, sig)
        else:  # the model's rhs_signals: both in one call
            both(psi + C[st] * h, cs, sn, xs, mode, p, buf)
            for i in range(n):
                K[st, i] = buf[i]
            for i in range(buf.size - n):
                sig[i] = buf[n + i]
        if quadrature:
            quadrature_integrands(sig, cs, sn, harm, integ, n_orders, QI[st])
    for i in range(n):
        acc = 0.0
        for j in range(N_STAGES):
            acc += B[j] * K[j, i]
        x_new[i] = x[i] + h * acc
    cs, sn = rotate(c0, s0, h)
    if n_quad == 0 or buf.size == 0:
        rhs(psi + h, cs, sn, x_new, mode, p, K[N_STAGES])
        if n_quad > 0:
            signals(psi + h, cs, sn, x_new, mode, p, sig)
    else:
        both(psi + h, cs, sn, x_new, mode, p, buf)
        for i in range(n):
            K[N_STAGES, i] = buf[i]
        for i in range(buf.size - n):
            sig[i] = buf[n + i]
    if n_quad > 0:
        quadrature_integrands(sig, cs, sn, harm, integ, n_orders, QI[N_STAGES])


@nb.njit(**INNER)
def error_norm(K, h, x, x_new, atol, rtol, QI, q_tol, n_quad, q5, q3):
    """SciPy's DOP853 error norm of the states, and of each quadrature per unit step
    (``q5``, ``q3``: work arrays of n_quad values)."""
    n = x.size
    e5sum = 0.0
    e3sum = 0.0
    for i in range(n):
        scale = atol[i] + rtol * max(abs(x[i]), abs(x_new[i]))
        e5 = 0.0
        e3 = 0.0
        for j in range(N_STAGES + 1):
            e5 += E5[j] * K[j, i]
            e3 += E3[j] * K[j, i]
        e5 /= scale
        e3 /= scale
        e5sum += e5 * e5
        e3sum += e3 * e3
    worst = 0.0
    if e5sum != 0.0 or e3sum != 0.0:
        worst = abs(h) * e5sum / math.sqrt((e5sum + 0.01 * e3sum) * n)
    # the stages' sums row by row: contiguous in QI, so the loops vectorize
    for i in range(n_quad):
        q5[i] = 0.0
        q3[i] = 0.0
    for j in range(N_STAGES + 1):
        w5, w3 = E5[j], E3[j]
        if w5 == 0.0 and w3 == 0.0:
            continue
        for i in range(n_quad):
            q5[i] += w5 * QI[j, i]
            q3[i] += w3 * QI[j, i]
    # each quadrature's h e5^2 / sqrt(e5^2 + 0.01 e3^2), e = q / (q_tol h / 2 pi), is
    # h q5^2 / (u sqrt(q5^2 + 0.01 q3^2)) with u its unit: the largest is found by comparing
    # fractions of squares (no division or root per quadrature: 25 of each a step for the
    # damper's harmonics and energy terms) and only it is evaluated
    best_num, best_den = 0.0, 1.0
    for i in range(n_quad):
        unit = q_tol[i]
        if unit <= 0.0:
            continue
        a = q5[i] * q5[i]
        num = a * a
        den = unit * unit * (a + 0.01 * q3[i] * q3[i])
        if num * best_den > best_num * den:
            best_num, best_den = num, den
    if best_num > 0.0:
        value = TWO_PI * math.sqrt(best_num / best_den)
        if value > worst:
            worst = value
    return worst


@nb.njit(**INNER)
def extended_stage_state(x, h, K, st, xs):
    """xs = the state at stage ``st`` of the step, x + h sum_{j < st} A[st, j] K[j]."""
    for i in range(x.size):
        acc = 0.0
        for j in range(st):
            acc += A[st, j] * K[j, i]
        xs[i] = x[i] + h * acc


@nb.njit(**INNER)
def dense_coefficients(rhs, psi, c0, s0, x, x_new, h, mode, p, K, xs, F):
    """DOP853's seventh-order dense output of the last step (three more stages, into
    K[13..15]) as SciPy builds it: F (7 x N) for :func:`dense_value`."""
    n = x.size
    for st in range(N_STAGES + 1, N_EXTENDED):
        extended_stage_state(x, h, K, st, xs)
        cs, sn = rotate(c0, s0, C[st] * h)
        rhs(psi + C[st] * h, cs, sn, xs, mode, p, K[st])
    for i in range(n):
        dy = x_new[i] - x[i]
        F[0, i] = dy
        F[1, i] = h * K[0, i] - dy
        F[2, i] = 2.0 * dy - h * (K[N_STAGES, i] + K[0, i])
        for r in range(D.shape[0]):
            acc = 0.0
            for j in range(N_EXTENDED):
                acc += D[r, j] * K[j, i]
            F[3 + r, i] = h * acc


@nb.njit(**INNER)
def dense_value(F, x, theta, out):
    """The dense output at theta in [0, 1] of the step, into ``out``."""
    n = x.size
    rows = F.shape[0]
    for i in range(n):
        y = 0.0
        for r in range(rows):
            y += F[rows - 1 - r, i]
            if r % 2 == 0:
                y *= theta
            else:
                y *= 1.0 - theta
        out[i] = x[i] + y


@nb.njit(**INNER)
def extended_integrands(signals, psi, c0, s0, x, h, mode, p, K, xs, sig, QI, harm, integ, n_orders):
    """The quadrature integrands at the dense output's three extra stages (K[13..15] made by
    :func:`dense_coefficients`), into QI[13..15]."""
    for st in range(N_STAGES + 1, N_EXTENDED):
        extended_stage_state(x, h, K, st, xs)
        cs, sn = rotate(c0, s0, C[st] * h)
        signals(psi + C[st] * h, cs, sn, xs, mode, p, sig)
        quadrature_integrands(sig, cs, sn, harm, integ, n_orders, QI[st])


@nb.njit(**INNER)
def partial_step_quadrature(QI, h, theta, n_quad, out):
    """The quadratures over the first ``theta`` of the step, into ``out``: each carried as a
    state through DOP853's dense output (its stages' integrands in QI[0..15] in place of
    the stages' derivatives), so of the same seventh order as the states there."""
    for i in range(n_quad):
        dq = 0.0
        for j in range(N_STAGES):
            dq += B[j] * QI[j, i]
        dq *= h
        rows = (dq, h * QI[0, i] - dq, 2.0 * dq - h * (QI[N_STAGES, i] + QI[0, i]))
        y = 0.0
        for r in range(D.shape[0] - 1, -1, -1):  # the rows 3.. of dense_value, from the last
            acc = 0.0
            for j in range(N_EXTENDED):
                acc += D[r, j] * QI[j, i]
            y += h * acc
            y *= theta if (D.shape[0] - 1 - r) % 2 == 0 else 1.0 - theta
        for r in range(2, -1, -1):
            y += rows[r]
            y *= theta if (D.shape[0] + 2 - r) % 2 == 0 else 1.0 - theta
        out[i] = y


# ----------------------------------------------------------------------------- variational equation
@nb.njit(**INNER)
def jacobian_at(rhs, jac, has_jac, psi, c, s, x, mode, p, J, xs, f0, f1, xscale):
    """J = d(dx/dpsi)/dx at (psi, x): the model's, or central differences of ``rhs`` with
    steps of 1e-7 of each state's magnitude (or of its scale, where it is near zero)."""
    if has_jac:
        jac(psi, c, s, x, mode, p, J)
        return 0
    n = x.size
    for j in range(n):
        for i in range(n):
            xs[i] = x[i]
        h = 1e-7 * max(abs(x[j]), xscale[j])
        xs[j] = x[j] + h
        rhs(psi, c, s, xs, mode, p, f0)
        xs[j] = x[j] - h
        rhs(psi, c, s, xs, mode, p, f1)
        for i in range(n):
            J[i, j] = (f0[i] - f1[i]) / (2.0 * h)
    return 2 * n


@nb.njit(**INNER)
def matmul(a, b, out):
    """out = a @ b for small square matrices (a loop: LAPACK's and BLAS's set-up cost more
    than the product, and compiling them takes seconds)."""
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            acc = 0.0
            for k in range(n):
                acc += a[i, k] * b[k, j]
            out[i, j] = acc


@nb.njit(**INNER)
def active_rows(J1, J2, rows):
    """Write into ``rows`` the rows where J1 or J2 has an entry and into ``rows[n:]`` each
    state's place among them (-1: none); returns how many. A state held still (a seated
    poppet, a stopped actuator) has a zero row: the Magnus exponent's row is zero there."""
    n = J1.shape[0]
    m = 0
    for i in range(n):
        rows[n + i] = -1
        for j in range(n):
            if J1[i, j] != 0.0 or J2[i, j] != 0.0:
                rows[m] = i
                rows[n + i] = m
                m += 1
                break
    return m


@nb.njit(**INNER)
def expm_rows(T, m, rows, out, A2, A3, D):
    """The rows ``rows[:m]`` of exp(M) into ``out[:m]``, for a matrix M whose other rows are
    zero, given its nonzero rows ``T[:m]`` (overwritten): exp(M)'s other rows are the
    identity's. Pade [3/3] after scaling to norm <= 1/4, then squaring.

    Every power of such an M has the same zero rows, so each product is M's m rows times M,
    m^2 n operations, not n^3 (measured: with a seated poppet's two states held, the
    monodromy cost a quarter of a solve). The denominator D = I - A/2 + A^2/10 - A^3/120 is
    within 0.14 of the identity at that norm, so D^-1 N is solved by elimination without
    pivoting: a pivoting solve compiled for 0.7 s more of a cold start. D = [[D_A, D_B], [0,
    I]] in the rows and columns that are (are not) among ``rows``, and so is N: the
    solution's rows are D_A^-1 [N_A, N_B - D_B]."""
    n = T.shape[1]
    norm = 0.0
    for j in range(n):
        col = 0.0
        for a in range(m):
            col += abs(T[a, j])
        norm = max(norm, col)
    squarings = 0
    if norm > 0.25:
        squarings = int(math.ceil(math.log2(norm / 0.25)))
    scale = 0.5**squarings
    for a in range(m):
        for j in range(n):
            T[a, j] *= scale
    for target, left in ((A2, T), (A3, A2)):  # A^2 = A A, A^3 = A A^2 (their nonzero rows)
        for a in range(m):
            for j in range(n):
                acc = 0.0
                for b in range(m):
                    acc += T[a, rows[b]] * left[b, j]
                target[a, j] = acc
    for a in range(m):
        for j in range(n):
            even = 0.1 * A2[a, j]
            odd = 0.5 * T[a, j] + A3[a, j] / 120.0
            if j == rows[a]:
                even += 1.0
            out[a, j] = even + odd
            D[a, j] = even - odd
            if rows[n + j] < 0:  # N_B - D_B
                out[a, j] -= D[a, j]
    for b in range(m):  # Gauss-Jordan on D_A, the pivots on its diagonal
        pivot = rows[b]
        inv = 1.0 / D[b, pivot]
        for j in range(n):
            D[b, j] *= inv
            out[b, j] *= inv
        for r in range(m):
            if r != b:
                factor = D[r, pivot]
                if factor != 0.0:
                    for j in range(n):
                        D[r, j] -= factor * D[b, j]
                        out[r, j] -= factor * out[b, j]
    for _ in range(squarings):  # X^2's rows: X_A X + [0, X_B]
        for a in range(m):
            for j in range(n):
                acc = out[a, j] if rows[n + j] < 0 else 0.0
                for b in range(m):
                    acc += out[a, rows[b]] * out[b, j]
                A2[a, j] = acc
        for a in range(m):
            for j in range(n):
                out[a, j] = A2[a, j]


@nb.njit(**INNER)
def magnus_step(rhs, jac, has_jac, psi, c0, s0, h, x, x_new, f_old, f_new, mode, p, phi, J1, J2, omega, E,
                xs, xg, fa, fb, w1, w2, w3, rows, xscale):
    """Advance Phi over one step by the fourth-order Magnus method on the two Gauss points;
    the state there is the cubic Hermite interpolant of the step (fourth order too).
    Only the rows of Phi whose states move change (:func:`expm_rows`). Returns the
    function evaluations the Jacobians cost."""
    n = x.size
    evals = 0
    for g in range(2):
        theta = 0.5 - GAUSS if g == 0 else 0.5 + GAUSS
        h00 = (1.0 + 2.0 * theta) * (1.0 - theta) ** 2
        h10 = theta * (1.0 - theta) ** 2
        h01 = theta * theta * (3.0 - 2.0 * theta)
        h11 = theta * theta * (theta - 1.0)
        for i in range(n):
            xg[i] = h00 * x[i] + h10 * h * f_old[i] + h01 * x_new[i] + h11 * h * f_new[i]
        cs, sn = rotate(c0, s0, theta * h)
        evals += jacobian_at(rhs, jac, has_jac, psi + theta * h, cs, sn, xg, mode, p, J1 if g == 0 else J2, xs,
                             fa, fb, xscale)
    if n == 1:
        factor = math.exp(0.5 * h * (J1[0, 0] + J2[0, 0]))
        phi[0, 0] *= factor
        return evals
    m = active_rows(J1, J2, rows)
    if m == 0:
        return evals
    k = math.sqrt(3.0) / 12.0 * h * h
    # Omega = h/2 (J1 + J2) + k [J2, J1], its nonzero rows, in the states' scales: D^-1 Omega D
    # with D = diag(xscale) has the same exponential, but the norm that sets the squarings
    # is the dynamics' (h |lambda|), not that of the units (Pa per m of poppet lift would
    # cost thirty squarings a step)
    for a in range(m):
        i = rows[a]
        for j in range(n):
            commutator = 0.0
            for b in range(m):
                q = rows[b]
                commutator += J2[i, q] * J1[q, j] - J1[i, q] * J2[q, j]
            omega[a, j] = (0.5 * h * (J1[i, j] + J2[i, j]) + k * commutator) * xscale[j] / xscale[i]
    expm_rows(omega, m, rows, E, w1, w2, w3)
    for a in range(m):
        for j in range(n):
            E[a, j] *= xscale[rows[a]] / xscale[j]
    for a in range(m):  # Phi's moving rows <- exp(Omega)'s rows times Phi
        for j in range(n):
            acc = 0.0
            for q in range(n):
                acc += E[a, q] * phi[q, j]
            w1[a, j] = acc
    for a in range(m):
        for j in range(n):
            phi[rows[a], j] = w1[a, j]
    return evals


@nb.njit(**ALLOCATING)
def saltation(rhs, switches, transition, k, psi, c, s, x_before, mode_before, x_after, mode_after, p, phi,
              f_before, f_after, g0, g1, xs, ms, n_switches):
    """Phi <- S Phi at EVENT ``k``: S = R_x + (f+ - R_x f-) grad g' / (grad g . f- + dg/dpsi),
    with R the transition's map of the state, all by differences. Returns evaluations."""
    n = x_before.size
    rhs(psi, c, s, x_before, mode_before, p, f_before)
    rhs(psi, c, s, x_after, mode_after, p, f_after)
    grad = np.zeros(n)
    Rx = np.zeros((n, n))
    for j in range(n):
        h = 1e-7 * max(abs(x_before[j]), 1e-8)
        for i in range(n):
            xs[i] = x_before[i]
        xs[j] += h
        switches(psi, c, s, xs, mode_before, p, g0)
        xs[j] -= 2.0 * h
        switches(psi, c, s, xs, mode_before, p, g1)
        grad[j] = (g0[k] - g1[k]) / (2.0 * h)
        for i in range(n):
            xs[i] = x_before[i]
        xs[j] += h
        for i in range(ms.size):
            ms[i] = mode_before[i]
        transition(k, psi, c, s, xs, ms, p)
        for i in range(n):
            Rx[i, j] = (xs[i] - x_after[i]) / h
    dpsi = 1e-7
    cs, sn = math.cos(psi + dpsi), math.sin(psi + dpsi)
    switches(psi + dpsi, cs, sn, x_before, mode_before, p, g0)
    cs, sn = math.cos(psi - dpsi), math.sin(psi - dpsi)
    switches(psi - dpsi, cs, sn, x_before, mode_before, p, g1)
    gpsi = (g0[k] - g1[k]) / (2.0 * dpsi)
    rate = gpsi
    for j in range(n):
        rate += grad[j] * f_before[j]
    S = np.zeros((n, n))
    for i in range(n):
        jump = f_after[i]
        for j in range(n):
            jump -= Rx[i, j] * f_before[j]
        for j in range(n):
            S[i, j] = Rx[i, j] + (jump * grad[j] / rate if rate != 0.0 and math.isfinite(rate) else 0.0)
    new = np.zeros((n, n))
    matmul(S, phi, new)
    for i in range(n):
        for j in range(n):
            phi[i, j] = new[i, j]
    return 2 + 4 * n + 2


# ----------------------------------------------------------------------------- the integrator
#: Hysteresis of an EVENT switch that its own transition leaves within this many switch
#: tolerances of zero (NOISE_BAND x 1e-3 rtol: ten times the absolute tolerance of the state
#: it measures): it counts as crossed again only once it is a band below zero, and the band is
#: dropped once the switch is a band above zero. A poppet lifted off just above its crack
#: pressure has its seat switch at its margin (1e-12) and rises from it more slowly than the
#: step's error: measured on a 4 g poppet at zeta = 2 (Radau at rtol 1e-6), the next step ended
#: 1.2 tolerances below the seat, the poppet seated there, lifted again at once, and did so
#: every 4.6e-9 rad: more than 10,000 mode changes in one period.
NOISE_BAND = 1e4


@nb.njit(**INNER)
def switch_values(switches, psi, c, s, x, mode, p, g, shift):
    """The switches as the integrator sees them: the model's, each plus its hysteresis band
    ``shift[k]`` (0 where it has none; ``shift[-1]`` counts the bands held)."""
    switches(psi, c, s, x, mode, p, g)
    if shift[shift.size - 1] > 0.0:
        for k in range(shift.size - 1):
            g[k] += shift[k]


@nb.njit(**INNER)
def arm(g, shift):
    """Drop the bands of the switches that are a band above zero (``g`` as seen, with them)."""
    if shift[shift.size - 1] > 0.0:
        held = 0
        for k in range(shift.size - 1):
            if shift[k] > 0.0:
                if g[k] >= 2.0 * shift[k]:
                    g[k] -= shift[k]
                    shift[k] = 0.0
                else:
                    held += 1
        shift[shift.size - 1] = held


@nb.njit(**INNER)
def hold_band(k, g, shift, sw_tol):
    """After EVENT ``k``'s transitions (``g`` the model's switches there): drop every band (the
    modes changed) and give switch k one where it is left within it of zero."""
    for j in range(shift.size):
        shift[j] = 0.0
    band = NOISE_BAND * sw_tol[k]
    if 0.0 <= g[k] < band:
        shift[k] = band
        shift[shift.size - 1] = 1.0
        g[k] += band

@nb.njit(**INNER)
def _crossed(kind, g_old, g_new):
    if kind == LAND:
        return (g_old > 0.0 and g_new <= 0.0) or (g_old < 0.0 and g_new >= 0.0)
    return g_old > 0.0 and g_new <= 0.0


@nb.njit(**INNER)
def dips(kind):
    """Whether a switch of this kind is looked for inside a step as well as at its ends: an
    EVENT (a poppet grazing its seat) and a FAIL (a chamber of a liquid without air dipping
    below zero absolute and back: measured on a plain two-chamber damper at 5 MPa charge,
    DOP853 at rtol 1e-6 and 1e-8 stepped over the floor that Radau and DOP853 at 1e-10 met at
    170.78 deg, and reported a converged orbit through negative pressure)."""
    return kind == EVENT or kind == FAIL


@nb.njit(**INNER)
def may_dip(sw_kind, g_old, g_new):
    """Whether some EVENT or FAIL switch is above zero at both ends of a step: it may have
    dipped to zero and back inside it, which the ends do not show."""
    for k in range(sw_kind.size):
        if dips(sw_kind[k]) and g_old[k] > 0.0 and g_new[k] > 0.0:
            return True
    return False


#: A dip whose parabola through a step's start, middle and end comes down to this part of the
#: lower end's value (an end beyond the switch's tolerance) is checked on the step's
#: interpolant at the parabola's lowest point.
DIP_SUSPECT = 0.25


@nb.njit(**INNER)
def dip_at(sw_kind, g_old, g_mid, g_new, sw_tol):
    """(fraction of the step, certain) of the first dip of an EVENT or FAIL switch below minus its
    tolerance inside a step, from its values at the step's start, middle and end: the middle
    itself when it is that low (certain), else the lowest point of the parabola through the
    three when that is, or comes within DIP_SUSPECT of the lower end (to be checked there on the
    step's interpolant); (2, False) when none.

    A dip shallower than the switch's tolerance is no crossing, as a landing within it is no
    crossing yet (:func:`lands_on`): a poppet resting at its seat, lifted off with no net
    force on it, has its seat switch at its margin, and rounding alone would dip it."""
    best, certain = 2.0, False
    for k in range(sw_kind.size):
        g0, gm, g1 = g_old[k], g_mid[k], g_new[k]
        if not dips(sw_kind[k]) or not (g0 > 0.0 and g1 > 0.0):
            continue
        if gm <= -sw_tol[k]:  # (a dip before the middle, of another switch, is looked for in the shorter step)
            best, certain = 0.5, True
            continue
        a = 2.0 * g0 - 4.0 * gm + 2.0 * g1  # g = g0 + b theta + a theta^2
        b = -3.0 * g0 + 4.0 * gm - g1
        if a > 0.0:
            theta = -b / (2.0 * a)
            # the parabola only estimates the lowest point: one that comes down to a small part
            # of the ends' values is looked at too (measured: a ringing poppet's lift fell from
            # 5.6e-5 m to 1.1e-5 in one step of DOP853 at rtol 1e-6; the parabola's lowest
            # value was +1e-7 m, the cubic's -4e-7 m, and the seating that Radau and DOP853 at
            # 1e-10 find there was stepped over: the force's minimum came out 1.1 % off)
            low = g0 + theta * (b + a * theta)
            lower_end = min(g0, g1)
            suspect = lower_end > sw_tol[k] and low <= DIP_SUSPECT * lower_end
            if 0.0 < theta < 1.0 and (low <= -sw_tol[k] or suspect) and theta < best and not certain:
                best = theta
    return best, certain


@nb.njit(**INNER)
def cubic_at(Q, x, theta, out):
    """x(theta) = x + Q @ (theta, theta^2, theta^3): a step's cubic interpolant (Radau's
    collocation polynomial, or :func:`hermite_cubic`'s)."""
    t2 = theta * theta
    for i in range(x.size):
        out[i] = x[i] + Q[i, 0] * theta + Q[i, 1] * t2 + Q[i, 2] * t2 * theta


@nb.njit(**INNER)
def hermite_cubic(x, f0, x1, f1, h, Q):
    """Q of :func:`cubic_at` for the cubic Hermite interpolant of a step from (x, f0) to
    (x1, f1) over h (no evaluations)."""
    for i in range(x.size):
        change = x1[i] - x[i]
        Q[i, 0] = h * f0[i]
        Q[i, 1] = 3.0 * change - h * (2.0 * f0[i] + f1[i])
        Q[i, 2] = -2.0 * change + h * (f0[i] + f1[i])


@nb.njit(**INNER)
def grazed(switches, psi, c0, s0, x, Q, h, mode, p, sw_kind, sw_tol, g_old, g_new, xs, g_mid, shift):
    """The fraction of a step to take instead, so that it ends in a dip of an EVENT or FAIL switch
    (see :func:`dip_at`), or 0: its switches at the middle and at the dip's lowest point on
    the step's cubic interpolant ``Q`` (:func:`cubic_at`), one or two evaluations of the
    switches and none of the right-hand side."""
    cubic_at(Q, x, 0.5, xs)
    cs, sn = rotate(c0, s0, 0.5 * h)
    switch_values(switches, psi + 0.5 * h, cs, sn, xs, mode, p, g_mid, shift)
    theta, certain = dip_at(sw_kind, g_old, g_mid, g_new, sw_tol)
    if theta > 1.0:
        return 0.0
    if certain:
        return theta
    cubic_at(Q, x, theta, xs)
    cs, sn = rotate(c0, s0, theta * h)
    switch_values(switches, psi + theta * h, cs, sn, xs, mode, p, g_mid, shift)
    for k in range(sw_kind.size):
        if dips(sw_kind[k]) and g_old[k] > 0.0 and g_mid[k] <= -sw_tol[k]:
            return theta
    return 0.0


@nb.njit(**INNER)
def _settle(switches, transition, psi, c, s, x, mode, p, g, sw_kind):
    """Apply the transitions of EVENT switches at or below zero (a start on a switching
    surface, or a transition that lands on another one), a bounded number of times.
    Returns the number applied."""
    applied = 0
    for _ in range(8):
        again = -1
        for k in range(sw_kind.size):
            if sw_kind[k] == EVENT and g[k] <= 0.0:
                again = k
                break
        if again < 0:
            break
        transition(again, psi, c, s, x, mode, p)
        switches(psi, c, s, x, mode, p, g)
        applied += 1
    return applied


@nb.njit(**INNER)
def _stiffness(K, x_new, x_last, atol):
    """|lambda|, the largest rate of the dynamics over the step just taken, by Hairer's
    estimate (his DOP853's stiffness detection): the difference of the derivatives at the
    step's end and at its last stage (both at psi + h) over that of the states, in the
    states' tolerances; 0 where the two states agree to rounding."""
    num = 0.0
    den = 0.0
    for i in range(x_new.size):
        df = (K[N_STAGES, i] - K[N_STAGES - 1, i]) / atol[i]
        dx = (x_new[i] - x_last[i]) / atol[i]
        num += df * df
        den += dx * dx
    return math.sqrt(num / den) if den > 1e-20 else 0.0


@nb.njit(**INNER)
def _controlled_step(rhs, signals, both, psi, c0, s0, x, f, h_try, mode, p, K, xs, x_new, sig, QI, harm, integ,
                     n_orders, n_quad, buf, atol, rtol, q_tol, q5, q3, steps_left, counters):
    """Take the step from psi with h_try, shrinking it until its error is at most 1.
    Returns (status, step taken, its error, whether it was shortened, attempts)."""
    attempts = 0
    shortened = False
    while True:
        attempts += 1
        if attempts > steps_left:
            return TOO_MANY_STEPS, h_try, math.inf, shortened, attempts
        dop853_step(rhs, signals, both, psi, c0, s0, x, f, h_try, mode, p, K, xs, x_new, sig, QI, harm, integ,
                    n_orders, n_quad, buf)
        finite = True
        for i in range(x.size):
            if not (math.isfinite(x_new[i]) and math.isfinite(K[N_STAGES, i])):
                finite = False
        err = error_norm(K, h_try, x, x_new, atol, rtol, QI, q_tol, n_quad, q5, q3) if finite else math.inf
        if err <= 1.0:
            return OK, h_try, err, shortened, attempts
        counters[COUNT_REJECTED] += 1
        h_try *= max(MIN_FACTOR, SAFETY * err**ERROR_EXPONENT) if math.isfinite(err) else MIN_FACTOR
        shortened = True
        if h_try < 1e-14 * (1.0 + abs(psi)):
            return STEP_TOO_SMALL, h_try, err, shortened, attempts


#: The local order of a step that ends on or leaves a sqrt-law corner: the solution goes
#: as a t + b |t|^(3/2) about it, and a step of length h errs by about h^(5/2).
CORNER_ORDER = 2.5
#: A step next to a corner that changes the state by at most this many of its tolerances
#: is not checked: its error is a small part of that change (measured, leaving the sqrt
#: law's corner: 6e-5 of it), so well within one tolerance. Near a velocity reversal the
#: pressure difference wanders about zero by about its tolerance and crosses it several
#: times a reversal; checking each of those cost 17 % more evaluations on the paper's cases.
CORNER_INCREMENT = 10.0


@nb.njit(**INNER)
def _halves_error(rhs, psi, c0, s0, x, f, h, x_full, mode, p, K2, xs, x_half, x_two, sig, QI, harm, integ, buf, atol,
                  rtol):
    """The error of the step x -> ``x_full`` over h next to a corner of the right-hand side
    (a LAND switch), by step doubling: its difference from two half steps (RMS over the
    states in their tolerances, as the step's own error norm). Returns (error, evaluations).

    DOP853's embedded estimate assumes a smooth solution; next to a sqrt law's corner it is
    not (a t + b |t|^(3/2)), and that estimate is too small: measured on the soft passive
    damper of benchmarks/bench_periodic.py, SciPy's DOP853 leaving the crossing with a step
    of 1e-4 rad errs by 3.3e-9 of the pressure scale whatever rtol, and accepts it at rtol
    1e-9; the compiled one, landing and leaving on its own estimate, was up to 127 x rtol
    off just past the crossings (rtol 1e-5 to 1e-11). The difference of the two results
    bounds the error whatever the local order."""
    n = x.size
    increment = 0.0
    for i in range(n):
        d = (x_full[i] - x[i]) / (atol[i] + rtol * max(abs(x[i]), abs(x_full[i])))
        increment += d * d
    if math.sqrt(increment / n) <= CORNER_INCREMENT:
        return 0.0, 0
    dop853_step(rhs, rhs, rhs, psi, c0, s0, x, f, 0.5 * h, mode, p, K2, xs, x_half, sig, QI, harm, integ, 0, 0, buf)
    for i in range(n):  # f at the middle, where the second half's stages do not overwrite it
        K2[N_EXTENDED - 1, i] = K2[N_STAGES, i]
    cs, sn = rotate(c0, s0, 0.5 * h)
    dop853_step(rhs, rhs, rhs, psi + 0.5 * h, cs, sn, x_half, K2[N_EXTENDED - 1], 0.5 * h, mode, p, K2, xs, x_two,
                sig, QI, harm, integ, 0, 0, buf)
    err = 0.0
    for i in range(n):
        scale = atol[i] + rtol * max(abs(x[i]), abs(x_full[i]))
        d = (x_full[i] - x_two[i]) / scale
        err += d * d
    # the full step's error is the difference over 1 - 2^-order (1.2 at CORNER_ORDER)
    return 1.2 * math.sqrt(err / n), 2 * N_STAGES


@nb.njit(**INNER)
def _corner_factor(err):
    """How much to shorten a step next to a corner whose doubling error is ``err`` > 1."""
    if not math.isfinite(err):
        return 0.1
    return max(0.1, SAFETY * err ** (-1.0 / CORNER_ORDER))


@nb.njit(**INNER)
def _at_corner(sw_kind, g, sw_tol):
    """Whether a LAND switch is at zero (within the landing's tolerance) at these values."""
    for k in range(sw_kind.size):
        if sw_kind[k] == LAND and abs(g[k]) <= 1e3 * sw_tol[k]:
            return True
    return False


@nb.njit(**INNER)
def lands_on(v, g_start, tol, past):
    """Whether a point where a switch is ``v`` ends a step on its crossing, the switch being
    ``g_start`` at the step's start: past the crossing by at most ``past``, or short of it by
    at most ``tol`` where the switch started farther from zero than that.

    Short of it only then: a switch that starts within its tolerance (a poppet just lifted
    off at the crack pressure, its seat switch at its margin of 1e-12, flat) is within it
    all along, and a landing short of the crossing ended the step where it began; the poppet
    seated there, lifted again at once, and did so 3.5e-10 rad later again: more than 10,000
    mode changes in a cycle of an overdamped poppet on a blade, at rtol 1e-5 to 1e-7."""
    if (v > 0.0) != (g_start > 0.0) or v == 0.0:
        return abs(v) <= past
    return abs(v) <= tol < abs(g_start)


@nb.njit(**INNER)
def _root_on_dense(switches, F, x, psi, c0, s0, h, mode, p, k, g_start, g_end, tol, xs, g_work, shift):
    """theta in (0, 1] where switch k crosses zero on the step's dense output (Illinois),
    taken on the far side of the crossing."""
    ta, va, tb, vb = 0.0, g_start, 1.0, g_end
    side = 0
    theta = 1.0
    v = g_end
    for _ in range(60):
        theta = tb - vb * (tb - ta) / (vb - va) if vb != va else 0.5 * (ta + tb)
        if not (ta < theta < tb):
            theta = 0.5 * (ta + tb)
        dense_value(F, x, theta, xs)
        cs, sn = rotate(c0, s0, theta * h)
        switch_values(switches, psi + theta * h, cs, sn, xs, mode, p, g_work, shift)
        v = g_work[k]
        if v == 0.0 or tb - ta < 1e-13:
            break
        if (v > 0.0) == (va > 0.0):
            ta, va = theta, v
            if side == -1:
                vb *= 0.5
            side = -1
        else:
            tb, vb = theta, v
            if side == 1:
                va *= 0.5
            side = 1
        if lands_on(v, g_start, tol, tol):
            break
    if (v > 0.0) == (g_start > 0.0) and v != 0.0:
        theta = tb
    return theta


@nb.njit(**INNER)
def _land(rhs, signals, both, switches, psi, c0, s0, x, f, h_full, mode, p, K, xs, x_new, sig, QI, harm, integ,
          n_orders, n_quad, buf, sw_kind, sw_tol, g_old, g_new, F, g_work, x_land, f_land, q_part, counters, shift):
    """After an accepted step from psi over h_full: if a switch changed sign, find the first
    crossing on the dense output and end the step just past it. Returns (switch or -1,
    step length, evaluations, dense).

    Dense (the usual case): the step ends on its dense output, of seventh order like the
    step's own error estimate; ``x_land`` and ``f_land`` receive the state and its
    derivative there, ``q_part`` the quadratures over the part of the step taken (carried
    through the same dense output), QI[16] the integrands there, ``g_new`` the switches.
    Measured on the buzzing relief poppets of benchmarks/bench_models.py, whose 130 seatings
    and lift-offs a cycle each cost a second full step before: 10 % fewer evaluations
    (15,544 -> 13,991 a solve at rtol 1e-5).
    Otherwise (the dense output's end misses the switch's tolerance), the step is taken
    again with the length that ends just past the crossing (full steps, refined by Illinois
    until the switch is within its tolerance); ``x_new``, ``K``, ``QI`` and ``g_new`` then
    describe that step."""
    n_sw = sw_kind.size
    found = False
    for k in range(n_sw):
        if _crossed(sw_kind[k], g_old[k], g_new[k]):
            found = True
    if not found:
        return -1, h_full, 0, False
    dense_coefficients(rhs, psi, c0, s0, x, x_new, h_full, mode, p, K, xs, F)
    nfev = 3
    event = -1
    theta_best = 2.0
    for k in range(n_sw):
        if _crossed(sw_kind[k], g_old[k], g_new[k]):
            theta = _root_on_dense(switches, F, x, psi, c0, s0, h_full, mode, p, k, g_old[k], g_new[k], sw_tol[k],
                                   xs, g_work, shift)
            if theta < theta_best:
                theta_best, event = theta, k
    k = event
    dense_value(F, x, theta_best, x_land)
    h_land = theta_best * h_full
    psi_land = psi + h_land
    cs, sn = rotate(c0, s0, h_land)
    switch_values(switches, psi_land, cs, sn, x_land, mode, p, g_work, shift)
    v = g_work[k]
    if ((v > 0.0) != (g_old[k] > 0.0) or v == 0.0) and abs(v) <= 1e3 * sw_tol[k]:
        if n_quad == 0 or buf.size == 0:
            rhs(psi_land, cs, sn, x_land, mode, p, f_land)
            if n_quad > 0:
                signals(psi_land, cs, sn, x_land, mode, p, sig)
        else:
            both(psi_land, cs, sn, x_land, mode, p, buf)
            for i in range(x.size):
                f_land[i] = buf[i]
            for i in range(buf.size - x.size):
                sig[i] = buf[x.size + i]
        nfev += 1
        if n_quad > 0:
            quadrature_integrands(sig, cs, sn, harm, integ, n_orders, QI[N_EXTENDED])
            extended_integrands(signals, psi, c0, s0, x, h_full, mode, p, K, xs, sig, QI, harm, integ, n_orders)
            nfev += N_EXTENDED - N_STAGES - 1
            partial_step_quadrature(QI, h_full, theta_best, n_quad, q_part)
        for i in range(n_sw):
            g_new[i] = g_work[i]
        return event, h_land, nfev, True
    ha, va, hb, vb = 0.0, g_old[k], h_full, g_new[k]
    side = 0
    for _ in range(30):
        dop853_step(rhs, signals, both, psi, c0, s0, x, f, h_land, mode, p, K, xs, x_new, sig, QI, harm, integ,
                    n_orders, n_quad, buf)
        nfev += N_STAGES
        counters[COUNT_LANDINGS] += 1
        cs, sn = rotate(c0, s0, h_land)
        switch_values(switches, psi + h_land, cs, sn, x_new, mode, p, g_new, shift)
        v = g_new[k]
        after = (v > 0.0) != (g_old[k] > 0.0) or v == 0.0
        if lands_on(v, g_old[k], sw_tol[k], 1e3 * sw_tol[k]):
            break
        if after:
            hb, vb = h_land, v
            if side == 1:
                va *= 0.5
            side = 1
        else:
            ha, va = h_land, v
            if side == -1:
                vb *= 0.5
            side = -1
        h_land = hb - vb * (hb - ha) / (vb - va) if vb != va else 0.5 * (ha + hb)
        if not (ha < h_land < hb):
            h_land = 0.5 * (ha + hb)
        if hb - ha <= 1e-15 * (1.0 + abs(psi)):
            h_land = hb
    return event, h_land, nfev, False


# Extremes: for each extreme signal and sense (0 minimum, 1 maximum) the SLOTS steps with
# the highest estimate of their extreme (the largest of the signal at the step's two ends
# and, for a harmonic signal, at its stages) are kept, a row each of ``store``:
# [psi, h, x (n), K (13 n)] and its modes; at the end those near the best are refined on
# their dense output. A ripple of several nearly equal maxima (a chattering poppet) is
# then found wherever its highest peak is, not only next to the highest sample. Twelve slots
# keep six basins: with six (three basins) a buzzing poppet's force, whose minimum is the
# deepest of 34 ripples within 1 % of it, the two deepest 6.5e-6 of the peak apart, lost the
# deepest to three ripples whose samples lay nearer their bottoms (DOP853 at rtol 1e-9:
# -8540.2632 N at 166.93 deg against -8540.3188 N at 165.32 deg); the refinements cost 0.3-0.7 %
# more evaluations on the buzzing poppets of benchmarks/bench_models.py, none elsewhere, and
# the longer search 1.4-2.0 % of the time of a single-state or two-chamber solve.
SLOTS = 12
#: Steps kept per basin of an extreme (the steps between two turns of the signal the other
#: way): the step of the basin's best sample and the next best, one of which holds its
#: extreme. Without the limit the small steps about one flat minimum took every slot: on a
#: relief poppet with seal friction, six steps about a minimum at 170 deg evicted the one
#: holding the deeper minimum at 143 deg (0.012 N deeper, 1.1e-6 of the peak), and DOP853
#: reported the shallower one at rtol 1e-9.
PER_BASIN = 2


@nb.njit(**INNER)
def choose_slot(slot_value, slot_basin, basins, k, estimate):
    """The slot (row of ``slot_value``) in which a step whose estimate of extreme ``k`` (=
    2 e + sense) is ``estimate`` is kept, or -1 when it is not. ``basins[k]`` is [the current
    basin's number, the last step's estimate, 1 once the estimates have fallen since the
    basin began]: a step that improves on the last after a fall starts a new basin. A basin
    that holds PER_BASIN slots already gives up its weakest only; otherwise the weakest of
    all goes."""
    last = basins[k, 1]
    if estimate > last and basins[k, 2] > 0.0:
        basins[k, 0] += 1.0
        basins[k, 2] = 0.0
    elif estimate < last:
        basins[k, 2] = 1.0
    basins[k, 1] = estimate
    current = basins[k, 0]
    base = k * SLOTS
    held = 0
    weakest_here = -1
    weakest = base
    for r in range(base, base + SLOTS):
        if slot_value[r] > -math.inf and slot_basin[r] == current:
            held += 1
            if weakest_here < 0 or slot_value[r] < slot_value[weakest_here]:
                weakest_here = r
        if slot_value[r] < slot_value[weakest]:
            weakest = r
    target = weakest_here if held >= PER_BASIN else weakest
    if estimate > slot_value[target]:
        slot_value[target] = estimate
        slot_basin[target] = current
        return target
    return -1


@nb.njit(**INNER)
def reset_basins(slot_basin, basins):
    """The state of :func:`choose_slot` before a window's first step."""
    for r in range(slot_basin.size):
        slot_basin[r] = -1.0
    for k in range(basins.shape[0]):
        basins[k, 0] = 0.0
        basins[k, 1] = -math.inf
        basins[k, 2] = 0.0


@nb.njit(**INNER)
def _keep_step(store, store_mode, row, psi, h, x, K, mode, theta_end):
    n = x.size
    store[row, 0] = psi
    store[row, 1] = h
    store[row, store.shape[1] - 1] = theta_end  # a step ended on its dense output: the part taken
    for i in range(n):
        store[row, 2 + i] = x[i]
    for st in range(N_STAGES + 1):
        for i in range(n):
            store[row, 2 + n + st * n + i] = K[st, i]
    for i in range(mode.size):
        store_mode[row, i] = mode[i]


@nb.njit(**INNER)
def _track_extremes(signals, psi, c0, s0, x, x_start, psi_start, h, theta_end, K, mode, p, sig, ext, ext_harm, QI,
                    width, n_stages, end_row, extremes, store, store_mode, slot_value, slot_basin, basins,
                    previous):
    """Record the new samples, and keep the step just taken (from psi_start over h, of which
    the first theta_end was taken) where its estimate of an extreme beats the weakest kept
    one. ``end_row`` is the row of QI with the integrands at the step's end, or -1: when
    every extreme signal is a harmonic one its value there is read from it, not computed again."""
    if end_row < 0:
        signals(psi, c0, s0, x, mode, p, sig)
    for e in range(ext.size):
        v = sig[ext[e]] if end_row < 0 else QI[end_row, ext_harm[e] * width]
        if v < extremes[e, 1]:
            extremes[e, 0], extremes[e, 1] = psi, v
        if v > extremes[e, 3]:
            extremes[e, 2], extremes[e, 3] = psi, v
        for sense in range(2):
            sign = 1.0 if sense == 1 else -1.0
            estimate = max(sign * v, sign * previous[e])
            j = ext_harm[e]
            if j >= 0:  # the value at every stage is the order-0 integrand of the quadrature
                for st in range(1, n_stages):
                    # not the stages past the part taken of a step that ended on a switch: they
                    # run on in the old mode (measured: a poppet past its seat gave an estimate
                    # above the true peak, and the steps within 1 % of the true one went unrefined);
                    # nor those without integrands (QUAD_STAGE)
                    if C[st] <= theta_end and (st == N_STAGES or QUAD_STAGE[st]):
                        estimate = max(estimate, sign * QI[st, j * width])
            row = choose_slot(slot_value, slot_basin, basins, e * 2 + sense, estimate)
            if row >= 0:
                _keep_step(store, store_mode, row, psi_start, h, x_start, K, mode, theta_end)
        previous[e] = v


#: A refined extreme from a step taken at h |lambda| >= SUSPECT_STEP (half DOP853's stability
#: limit on the real axis) is reported only once a real step from that step's start to it
#: gives the same value within VERIFIED_WITHIN of the signal's tolerances; otherwise that step
#: is searched again on real steps. The dense output inside a step is not error-controlled:
#: after a lift-off, in a step at h |lambda| = 5.6, it held a bump that no point of the
#: trajectory has, 476 tolerances deep (a 4 g poppet at zeta = 2 behind a 10 Hz actuator,
#: DOP853 at rtol 1e-6, benchmarks/study_crosscheck.py seed 103: minimum force -14158.49 N at
#: 142.29 deg, where the orbit's is -14151.91 N at 142.45 deg, 4.7e-4 of the peak). Measured
#: on the rows of benchmarks/bench_models.py and the paper's cases at rtol 1e-5 to 1e-8, the
#: dense output and a real step agree within 2.2 tolerances elsewhere (0.5 at h |lambda| up to 8
#: on the damped poppets); the winning steps of the single-state and two-chamber cases are at
#: h |lambda| <= 2.9 and pay nothing.
SUSPECT_STEP = 3.0
VERIFIED_WITHIN = 10.0

#: Golden-section iterations of :func:`_refine_on_steps`: the kept step's extreme to 1e-4 of
#: its length.
REFINE_ON_STEPS = 20


@nb.njit(**ALLOCATING)
def _refine_extremes(rhs, signals, ext, extremes, store, store_mode, slot_value, p, K, xs, x0, x_end, F, sig,
                     sig_tol, K2, atol, counters):
    """Refine on the dense output every kept step whose estimate is within 1 % of the best
    one, and report the most extreme of them, checked by a real step where its step was
    taken near the stability limit (SUSPECT_STEP). Returns evaluations."""
    nfev = 0
    cand_v = np.empty(SLOTS)
    cand_t = np.empty(SLOTS)
    cand_r = np.zeros(SLOTS, dtype=np.int64)
    checked = np.zeros(SLOTS, dtype=np.bool_)
    none = np.zeros(0, dtype=np.int64)  # (the real steps compute no quadratures)
    for e in range(ext.size):
        index = ext[e]
        for sense in range(2):
            sign = 1.0 if sense == 1 else -1.0
            base = (e * 2 + sense) * SLOTS
            best = -math.inf
            for r in range(base, base + SLOTS):
                best = max(best, slot_value[r])
            m = 0
            for r in range(base, base + SLOTS):
                if slot_value[r] == -math.inf or slot_value[r] < best - 0.01 * abs(best):
                    continue
                _load_kept(store, r, x0, K)
                theta, value = refine_extreme(rhs, signals, index, sense, store[r, 0], store[r, 1],
                                              store[r, store.shape[1] - 1], x0, K, store_mode[r], p, xs, x_end, F,
                                              sig, counters)
                nfev += 3
                cand_v[m], cand_t[m], cand_r[m], checked[m] = value, theta, r, False
                m += 1
            current = sign * extremes[e, 2 * sense + 1]  # the samples' (the steps' ends: on the trajectory)
            while True:
                j = -1
                for c in range(m):
                    if cand_v[c] > current and (j < 0 or cand_v[c] > cand_v[j]):
                        j = c
                if j < 0:
                    break
                r = cand_r[j]
                psi, h = store[r, 0], store[r, 1]
                if not checked[j]:
                    _load_kept(store, r, x0, K)
                    if _kept_stiffness(x0, K, h, atol, xs, x_end) >= SUSPECT_STEP:
                        stepped = sign * _stepped_signal(rhs, signals, psi, h, cand_t[j], x0, K, store_mode[r], p, K2,
                                                         xs, x_end, sig, index, none)
                        nfev += N_STAGES
                        if abs(stepped - cand_v[j]) > VERIFIED_WITHIN * sig_tol[index]:
                            theta, value = _refine_on_steps(rhs, signals, index, sense, psi, h,
                                                            store[r, store.shape[1] - 1], x0, K, store_mode[r], p, K2,
                                                            xs, x_end, sig, none)
                            nfev += N_STAGES * (REFINE_ON_STEPS + 2)
                            cand_v[j], cand_t[j], checked[j] = value, theta, True
                            continue
                extremes[e, 2 * sense] = psi + cand_t[j] * h
                extremes[e, 2 * sense + 1] = sign * cand_v[j]
                break
    return nfev


@nb.njit(**INNER)
def _kept_stiffness(x0, K, h, atol, xs, x_end):
    """h |lambda| of a kept step (Hairer's estimate, as :func:`_stiffness`) from its start and
    stages: how near DOP853's stability limit (about 6 on the real axis) it was taken."""
    n = x0.size
    for i in range(n):
        last = 0.0
        end = 0.0
        for j in range(N_STAGES):
            last += A[N_STAGES - 1, j] * K[j, i]
            end += B[j] * K[j, i]
        xs[i] = x0[i] + h * last
        x_end[i] = x0[i] + h * end
    return h * _stiffness(K, x_end, xs, atol)


@nb.njit(**INNER)
def _load_kept(store, r, x0, K):
    """The start state and stages of kept step ``r`` into ``x0`` and ``K``."""
    n = x0.size
    for i in range(n):
        x0[i] = store[r, 2 + i]
    for st in range(N_STAGES + 1):
        for i in range(n):
            K[st, i] = store[r, 2 + n + st * n + i]


@nb.njit(**INNER)
def _stepped_signal(rhs, signals, psi, h, theta, x0, K, mode, p, K2, xs, x_end, sig, index, none):
    """Signal ``index`` at theta of the kept step (start ``x0``, stages ``K``) by one real
    DOP853 step of theta h from its start."""
    c0, s0 = math.cos(psi), math.sin(psi)
    dop853_step(rhs, signals, signals, psi, c0, s0, x0, K[0], theta * h, mode, p, K2, xs, x_end, sig, K2, none, none,
                0, 0, sig[:0])
    cs, sn = rotate(c0, s0, theta * h)
    signals(psi + theta * h, cs, sn, x_end, mode, p, sig)
    return sig[index]


@nb.njit(**INNER)
def _refine_on_steps(rhs, signals, index, sense, psi, h, theta_end, x0, K, mode, p, K2, xs, x_end, sig, none):
    """(theta, value in the sense's sign) of the extreme of signal ``index`` over the first
    ``theta_end`` of a kept step whose dense output is off, by golden-section search on real
    steps from its start, its end included."""
    sign = 1.0 if sense == 1 else -1.0
    ratio = 0.6180339887498949
    a, b = 0.0, theta_end
    best_t = b
    best_v = sign * _stepped_signal(rhs, signals, psi, h, b, x0, K, mode, p, K2, xs, x_end, sig, index, none)
    t1 = b - ratio * (b - a)
    t2 = a + ratio * (b - a)
    v1 = sign * _stepped_signal(rhs, signals, psi, h, t1, x0, K, mode, p, K2, xs, x_end, sig, index, none)
    v2 = sign * _stepped_signal(rhs, signals, psi, h, t2, x0, K, mode, p, K2, xs, x_end, sig, index, none)
    for _ in range(REFINE_ON_STEPS - 1):
        if v1 > best_v:
            best_t, best_v = t1, v1
        if v2 > best_v:
            best_t, best_v = t2, v2
        if v1 > v2:
            b, t2, v2 = t2, t1, v1
            t1 = b - ratio * (b - a)
            v1 = sign * _stepped_signal(rhs, signals, psi, h, t1, x0, K, mode, p, K2, xs, x_end, sig, index, none)
        else:
            a, t1, v1 = t1, t2, v2
            t2 = a + ratio * (b - a)
            v2 = sign * _stepped_signal(rhs, signals, psi, h, t2, x0, K, mode, p, K2, xs, x_end, sig, index, none)
    if v1 > best_v:
        best_t, best_v = t1, v1
    if v2 > best_v:
        best_t, best_v = t2, v2
    return best_t, best_v


@nb.njit(**ALLOCATING)
def _event(rhs, switches, transition, event, sw_kind, psi, c0, s0, x, mode, p, f, g_old, g_new, variational, phi,
           x_before, mode_before, fa, fb, g_a, g_b, xs, mode_work, sw_tol, shift):
    """What happens at the switch just landed on. Returns (status, events, evaluations)."""
    kind = sw_kind[event]
    if kind == FAIL:
        return FAILED_SWITCH, 1, 0
    if kind == EVENT:
        for i in range(mode.size):
            mode_before[i] = mode[i]
        for i in range(x.size):
            x_before[i] = x[i]
        transition(event, psi, c0, s0, x, mode, p)
        evals = 0
        if variational:
            evals += saltation(rhs, switches, transition, event, psi, c0, s0, x_before, mode_before, x, mode, p, phi,
                               fa, fb, g_a, g_b, xs, mode_work, sw_kind.size)
        switches(psi, c0, s0, x, mode, p, g_new)
        applied = _settle(switches, transition, psi, c0, s0, x, mode, p, g_new, sw_kind)
        hold_band(event, g_new, shift, sw_tol)
        rhs(psi, c0, s0, x, mode, p, f)
        return OK, 1 + applied, evals + 1
    # LAND: the crossing sits on the step boundary and the next step starts on its far side,
    # so a value a hair short of zero does not count as a second crossing
    if ((g_new[event] > 0.0) == (g_old[event] > 0.0) or g_new[event] == 0.0) and g_old[event] != 0.0:
        g_new[event] = -math.copysign(1e-300, g_old[event])
    return OK, 1, 0


@nb.njit(**INNER)
def _record_grid(signals, psi, c, s, x, mode, p, sig, grid, g, grid_x, grid_mode, grid_sig):
    """Record state, modes and signals at the grid azimuths reached; returns the next index."""
    while g < grid.size and grid[g] <= psi + 1e-13 * (1.0 + abs(psi)):
        if abs(grid[g] - psi) <= 1e-13 * (1.0 + abs(psi)):
            signals(psi, c, s, x, mode, p, sig)
            for i in range(x.size):
                grid_x[g, i] = x[i]
            for i in range(mode.size):
                grid_mode[g, i] = mode[i]
            for i in range(grid_sig.shape[1]):
                grid_sig[g, i] = sig[i]
        g += 1
    return g


@nb.njit(**dict(ALLOCATING, no_cfunc_wrapper=False))
def integrate(rhs, jac, signals, switches, transition, both, p, x, mode, psi0, stops, ci, cf, atol, harm, integ, ext,
              sig_tol, sw_kind, sw_tol, quad, extremes, phi, grid, grid_x, grid_mode, grid_sig, info, counters):
    """Integrate from (psi0, x, mode) to the last of ``stops`` (or to the first crossing of
    switch ``ci[CI_STOP_SWITCH]``); ``x`` and ``mode`` end as the final state.

    ``stops`` (sorted, after psi0) are azimuths every step lands on; at each ``grid``
    azimuth the state, modes and signals go into ``grid_x``, ``grid_mode`` and
    ``grid_sig``. ``quad`` receives the quadratures (see :func:`quadrature_integrands`),
    ``extremes`` [psi_min, min, psi_max, max] of each ``ext`` signal, ``phi`` (given the
    identity) the variational matrix when ``ci[CI_VARIATIONAL]``. ``info`` and
    ``counters`` are described by the INFO_* and COUNT_* names.
    """
    n = x.size
    n_sig = sig_tol.size
    n_sw = sw_kind.size
    n_orders = ci[CI_ORDERS]
    n_quad = harm.size * 2 * (n_orders + 1) + integ.size
    has_jac = ci[CI_HAS_JAC] != 0
    variational = ci[CI_VARIATIONAL] != 0
    stop_switch = ci[CI_STOP_SWITCH]
    rtol = cf[CF_RTOL]
    xscale = atol / rtol
    K = np.zeros((N_EXTENDED, n))
    xs = np.zeros(n)
    x_new = np.zeros(n)
    f = np.zeros(n)
    F = np.zeros((7, n))
    sig = np.zeros(max(n_sig, 1))
    QI = np.zeros((N_EXTENDED + 1, max(n_quad, 1)))  # the stages', the dense output's, a landing's
    buf = np.zeros(n + n_sig if ci[CI_BOTH] != 0 else 0)  # for the model's rhs_signals
    q_tol = np.zeros(max(n_quad, 1))
    quadrature_tolerances(harm, integ, n_orders, sig_tol, q_tol)
    q5 = np.zeros(max(n_quad, 1))
    q3 = np.zeros(max(n_quad, 1))
    g_old = np.zeros(max(n_sw, 1))
    g_new = np.zeros(max(n_sw, 1))
    g_a = np.zeros(max(n_sw, 1))
    g_b = np.zeros(max(n_sw, 1))
    shift = np.zeros(n_sw + 1)  # the switches' hysteresis bands (see NOISE_BAND), the last their count
    x_start = np.zeros(n)
    mode_before = mode.copy()
    mode_work = mode.copy()
    mats = np.zeros((7, n, n))
    moving = np.zeros(2 * n, dtype=np.int64)  # the monodromy's moving rows (magnus_step)
    cubic = np.zeros((n, 3))  # a step's Hermite interpolant, for the switches inside it
    fa = np.zeros(n)
    fb = np.zeros(n)
    xg = np.zeros(n)
    n_ext = ext.size
    store = np.zeros((max(n_ext, 1) * 2 * SLOTS, 2 + n + (N_STAGES + 1) * n + 1))
    x_land = np.zeros(n)
    f_land = np.zeros(n)
    q_part = np.zeros(max(n_quad, 1))
    store_mode = np.zeros((max(n_ext, 1) * 2 * SLOTS, mode.size), dtype=np.int64)
    slot_value = np.full(max(n_ext, 1) * 2 * SLOTS, -math.inf)
    slot_basin = np.zeros(max(n_ext, 1) * 2 * SLOTS)
    basins = np.zeros((max(n_ext, 1) * 2, 3))
    reset_basins(slot_basin, basins)
    previous = np.zeros(max(n_ext, 1))
    ext_harm = np.full(max(n_ext, 1), -1, dtype=np.int64)
    for e in range(n_ext):
        for j in range(harm.size):
            if harm[j] == ext[e]:
                ext_harm[e] = j
    read_ends = n_quad > 0  # every extreme signal's value at a step's end is in its integrands there
    for e in range(n_ext):
        if ext_harm[e] < 0:
            read_ends = False
    x0_work = np.zeros(n)
    x_half = np.zeros(n)
    x_two = np.zeros(n)
    K2 = np.zeros((N_EXTENDED, n))  # the stages of the doubling checks next to a corner
    departing = False  # the step leaves a LAND switch: its length is checked by step doubling
    for i in range(n_quad):
        quad[i] = 0.0
    status = OK
    nfev = 0
    njev = 0
    events = 0
    fail_switch = -1
    fail_psi = math.nan
    psi = psi0
    c0, s0 = math.cos(psi), math.sin(psi)
    if n_sw > 0:
        switches(psi, c0, s0, x, mode, p, g_old)
        _settle(switches, transition, psi, c0, s0, x, mode, p, g_old, sw_kind)
        departing = _at_corner(sw_kind, g_old, sw_tol)  # (the Newton window starts on a crossing)
    rhs(psi, c0, s0, x, mode, p, f)
    nfev += 1
    signals(psi, c0, s0, x, mode, p, sig)
    for e in range(n_ext):
        v = sig[ext[e]]
        extremes[e, 0], extremes[e, 1], extremes[e, 2], extremes[e, 3] = psi, v, psi, v
        previous[e] = v
    g = _record_grid(signals, psi, c0, s0, x, mode, p, sig, grid, 0, grid_x, grid_mode, grid_sig)
    psi_end = stops[stops.size - 1]
    h = cf[CF_H0]
    err_old = 1e-4
    next_stop = 0
    steps = 0
    start_ready = False  # QI[0] holds the integrands at the step's start (the last step's end)
    decay_limit = cf[CF_DECAY]  # > 0: stop once the stiff part of a transient has decayed by exp(-decay_limit)
    decay = 0.0
    stiffness = 0.0
    while psi < psi_end:
        # a stop within rounding of where we are is where we are (a grid point on a kink)
        while stops[next_stop] <= psi + 1e-13 * (1.0 + abs(psi)) and next_stop < stops.size - 1:
            next_stop += 1
        stop = stops[next_stop]
        if stop - psi <= 1e-13 * (1.0 + abs(psi)):
            psi = stop
            continue
        lands = psi + h >= stop - 1e-12 * (1.0 + abs(stop))
        h_try = stop - psi if lands else h
        if n_quad > 0 and not start_ready:
            signals(psi, c0, s0, x, mode, p, sig)
            quadrature_integrands(sig, c0, s0, harm, integ, n_orders, QI[0])
        status, h_try, err, shortened, attempts = _controlled_step(
            rhs, signals, both, psi, c0, s0, x, f, h_try, mode, p, K, xs, x_new, sig, QI, harm, integ, n_orders, n_quad,
            buf, atol, rtol, q_tol, q5, q3, ci[CI_MAX_STEPS] - steps, counters)
        steps += attempts
        nfev += attempts * N_STAGES
        if status != OK:
            break
        if decay_limit > 0.0:
            stiffness = _stiffness(K, x_new, xs, atol)
        lands = lands and not shortened
        # PI step control (Hairer's DOP853, beta = 0.04): remembering the last error damps
        # the accept/reject cycles of a step at the stability limit.
        if err == 0.0:
            h_next = h_try * MAX_FACTOR
        else:
            factor = SAFETY * err ** (ERROR_EXPONENT + 0.2 * PI_BETA) * err_old**PI_BETA
            h_next = h_try * min(MAX_FACTOR, max(MIN_FACTOR, factor))
        if shortened and h_next > h_try:
            # as in Hairer's codes, no growth right after a rejection: at the stability limit
            # (a poppet ringing at hundreds of Hz, the chambers next to a reversal) growing
            # again at once is rejected again (measured: DOP853 on the damped relief poppets
            # of benchmarks/bench_models.py 8.7 -> 3.9 ms a solve)
            h_next = h_try
        event = -1
        h_full = h_try
        dense = False
        if n_sw > 0:
            cs, sn = rotate(c0, s0, h_try)
            switch_values(switches, psi + h_try, cs, sn, x_new, mode, p, g_new, shift)
            if may_dip(sw_kind, g_old, g_new):
                # an EVENT or FAIL switch above zero at both ends may have dipped through zero in
                # between: measured on a buzzing poppet at rtol 1e-9, DOP853 stepped over two
                # seatings a cycle that Radau found, and its peak force was 3.7e-4 off
                hermite_cubic(x, f, x_new, K[N_STAGES], h_try, cubic)
                fraction = grazed(switches, psi, c0, s0, x, cubic, h_try, mode, p, sw_kind, sw_tol, g_old, g_new, xs,
                                  g_b, shift)
                if fraction > 0.0:
                    counters[COUNT_REJECTED] += 1
                    h = fraction * h_try
                    continue
            event, h_land, evals, dense = _land(rhs, signals, both, switches, psi, c0, s0, x, f, h_try, mode, p, K,
                                                xs, x_new, sig, QI, harm, integ, n_orders, n_quad, buf, sw_kind,
                                                sw_tol, g_old, g_new, F, g_a, x_land, f_land, q_part, counters, shift)
            nfev += evals
            # A step next to a corner: from one, onto one, or onto a stop at one (the end of a
            # Newton window that started on a crossing). Its own error estimate falls short there,
            # so it is checked by step doubling and, where that fails, taken again shorter (it then
            # ends before the corner, and the next step lands on it).
            corner = departing or (event >= 0 and sw_kind[event] == LAND)
            if lands and not corner:
                corner = _at_corner(sw_kind, g_new, sw_tol)
            if corner:
                h_end = h_land if event >= 0 else h_try
                corner_err, evals = _halves_error(rhs, psi, c0, s0, x, f, h_end, x_land if dense else x_new, mode, p,
                                                  K2, xs, x_half, x_two, sig, QI, harm, integ, buf, atol, rtol)
                nfev += evals
                if corner_err > 1.0:
                    counters[COUNT_REJECTED] += 1
                    h = h_end * _corner_factor(corner_err)
                    if h < 1e-14 * (1.0 + abs(psi)):
                        status = STEP_TOO_SMALL
                        break
                    continue  # (departing still holds)
            if event >= 0:
                h_try = h_land
                lands = False
                h_next = max(h_next, h_try)
        departing = False
        counters[COUNT_ACCEPTED] += 1
        err_old = max(err, 1e-4)
        if dense:  # the step ends on its dense output: x_new and f_new are the landing's
            for i in range(n):
                x_new[i] = x_land[i]
            for i in range(n_quad):
                quad[i] += q_part[i]
        else:
            for i in range(n_quad):
                acc = 0.0
                for st in range(N_STAGES):
                    acc += B[st] * QI[st, i]
                quad[i] += h_try * acc
        f_new = f_land if dense else K[N_STAGES]
        if variational:
            njev += magnus_step(rhs, jac, has_jac, psi, c0, s0, h_try, x, x_new, K[0], f_new, mode, p, phi,
                                mats[0], mats[1], mats[2], mats[3], xs, xg, fa, fb, mats[4], mats[5], mats[6],
                                moving, xscale)
        psi_start = psi
        psi = stop if lands else psi + h_try
        for i in range(n):
            x_start[i] = x[i]
            x[i] = x_new[i]
            f[i] = f_new[i]
        c0, s0 = (math.cos(psi), math.sin(psi)) if lands else rotate(c0, s0, h_try)
        if n_ext > 0:
            _track_extremes(signals, psi, c0, s0, x, x_start, psi_start, h_full if dense else h_try,
                            h_try / h_full if dense else 1.0, K, mode, p, sig, ext, ext_harm, QI, 2 * (n_orders + 1),
                            N_STAGES + 1 if n_quad > 0 else 0, (N_EXTENDED if dense else N_STAGES) if read_ends else -1,
                            extremes, store, store_mode, slot_value, slot_basin, basins, previous)
        stop_now = False
        if decay_limit > 0.0:
            decay += stiffness * h_try
            stop_now = decay >= decay_limit
        if event >= 0:
            status, applied, evals = _event(rhs, switches, transition, event, sw_kind, psi, c0, s0, x, mode, p, f,
                                            g_old, g_new, variational, phi, x_start, mode_before, fa, fb, g_a, g_b, xs,
                                            mode_work, sw_tol, shift)
            events += applied
            nfev += evals
            if status != OK:
                fail_switch = event
                fail_psi = psi
                break
            stop_now = stop_now or event == stop_switch
            departing = sw_kind[event] == LAND
            if sw_kind[event] == EVENT:
                # the mode changed, and with it the dynamics: restart the step control from
                # the step the old dynamics accepted, with no memory of its errors
                h_next = h_full
                err_old = 1e-4
            if events > ci[CI_MAX_EVENTS]:
                status = TOO_MANY_EVENTS
                break
        # the next step starts where this one ended, with the same state and modes unless
        # a transition changed them: its integrands there are this step's last stage's
        start_ready = event < 0 or sw_kind[event] != EVENT
        if n_quad > 0 and start_ready:
            end = N_EXTENDED if dense else N_STAGES  # the row of the integrands at the step's end
            for i in range(n_quad):
                QI[0, i] = QI[end, i]
        arm(g_new, shift)
        for k in range(n_sw):
            g_old[k] = g_new[k]
        g = _record_grid(signals, psi, c0, s0, x, mode, p, sig, grid, g, grid_x, grid_mode, grid_sig)
        h = h_next
        if stop_now:
            break
    if status == OK and n_ext > 0 and stop_switch < 0:
        nfev += _refine_extremes(rhs, signals, ext, extremes, store, store_mode, slot_value, p, K, xs, x0_work,
                                 x_new, F, sig, sig_tol, K2, atol, counters)
    for e in range(n_ext):
        extremes[e, 0] = extremes[e, 0] % TWO_PI
        extremes[e, 2] = extremes[e, 2] % TWO_PI
    for i in range(n):
        if not math.isfinite(x[i]) and status == OK:
            status = NOT_FINITE
    info[INFO_PSI] = psi
    info[INFO_H] = h
    info[INFO_NFEV] = nfev
    info[INFO_STATUS] = status
    info[INFO_SWITCH] = fail_switch
    info[INFO_FAIL_PSI] = fail_psi
    info[INFO_EVENTS] = events
    info[INFO_NJEV] = njev


@nb.njit(**INNER)
def refine_extreme(rhs, signals, index, sense, psi, h, theta_end, x0, K, mode, p, xs, x_end, F, sig, counters):
    """Golden-section search of signal ``index`` on the dense output of one kept step (its
    stages in K[0..12]) over the first ``theta_end`` of it: (theta, value in the sense's
    sign) of its extreme (sense 0: minimum, 1: maximum), at 3 evaluations."""
    n = x0.size
    for i in range(n):
        acc = 0.0
        for j in range(N_STAGES):
            acc += B[j] * K[j, i]
        x_end[i] = x0[i] + h * acc
    c0, s0 = math.cos(psi), math.sin(psi)
    dense_coefficients(rhs, psi, c0, s0, x0, x_end, h, mode, p, K, xs, F)
    sign = 1.0 if sense == 1 else -1.0
    ratio = 0.6180339887498949
    a, b = 0.0, theta_end
    t1 = b - ratio * (b - a)
    t2 = a + ratio * (b - a)
    v1 = sign * _signal_at(signals, F, x0, psi, c0, s0, h, t1, mode, p, xs, sig, index)
    v2 = sign * _signal_at(signals, F, x0, psi, c0, s0, h, t2, mode, p, xs, sig, index)
    best_t, best_v = (t1, v1) if v1 > v2 else (t2, v2)
    for _ in range(30):
        if v1 > v2:
            b, t2, v2 = t2, t1, v1
            t1 = b - ratio * (b - a)
            v1 = sign * _signal_at(signals, F, x0, psi, c0, s0, h, t1, mode, p, xs, sig, index)
            if v1 > best_v:
                best_t, best_v = t1, v1
        else:
            a, t1, v1 = t1, t2, v2
            t2 = a + ratio * (b - a)
            v2 = sign * _signal_at(signals, F, x0, psi, c0, s0, h, t2, mode, p, xs, sig, index)
            if v2 > best_v:
                best_t, best_v = t2, v2
        if b - a < 1e-9:
            break
    counters[COUNT_EXTREMA] += 1
    return best_t, best_v


@nb.njit(**INNER)
def _signal_at(signals, F, x0, psi, c0, s0, h, theta, mode, p, xs, sig, index):
    dense_value(F, x0, theta, xs)
    cs, sn = rotate(c0, s0, theta * h)
    signals(psi + theta * h, cs, sn, xs, mode, p, sig)
    return sig[index]


_V = types.float64[::1]
_I = types.int64[::1]
_M = types.float64[:, ::1]
#: The signature of :func:`integrate`: the periodic solvers take it as a first-class
#: function, so that its code is compiled once and not linked (and optimized again) into
#: every solver that calls it.
INTEGRATE_SIGNATURE = types.void(RHS_TYPE, JACOBIAN_TYPE, RHS_TYPE, RHS_TYPE, TRANSITION_TYPE, RHS_TYPE, _V, _V,
                                 _I, types.float64, _V, _I, _V, _V, _I, _I, _I, _V, _I, _V, _V, _M, _M, _V, _M,
                                 types.int64[:, ::1], _M, _V, _I)
INTEGRATE_TYPE = types.FunctionType(INTEGRATE_SIGNATURE)
integrate_from_addresses = from_addresses_of(INTEGRATE_TYPE)


_BACKGROUND: list = []
_READY: list = []  # holds True once :func:`integrate` is compiled in this process


def _cached(dispatcher, signature) -> bool:
    """True when Numba's on-disk cache holds ``dispatcher`` compiled for ``signature``."""
    try:
        return dispatcher._cache.load_overload(signature, dispatcher.targetctx) is not None
    except Exception:  # an unreadable cache is a cold one
        return False


def start_background_compile() -> None:
    """On a cold cache, compile :func:`integrate` in a second process.

    The integrator is the largest piece of compiled code; while a child process compiles
    it (and writes it to the cache), this one compiles the model's kernels and the
    periodic solver, so a first run takes about half as long on two cores. A warm cache,
    a child of this very mechanism or ``SEMIDAMP_NO_BACKGROUND_COMPILE`` skip it.
    """
    if _READY:  # asked on every solve: Numba's ``signatures`` costs tens of microseconds a look
        return
    if integrate.signatures:
        _READY.append(True)
        return
    if _BACKGROUND or os.environ.get("SEMIDAMP_COMPILING") or os.environ.get("SEMIDAMP_NO_BACKGROUND_COMPILE"):
        return
    with COMPILE_LOCK:
        if _BACKGROUND or integrate.signatures:
            return
        if _cached(integrate, INTEGRATE_SIGNATURE):
            compiled_integrate()  # load it now: a second look into the cache costs nothing more
            return
        _spawn()


def _spawn() -> None:
    """Start the child that compiles :func:`integrate` into the cache."""
    env = dict(os.environ, SEMIDAMP_COMPILING="1")
    code = "from semidamp.solvers.integrator import compiled_integrate; compiled_integrate()"
    try:
        _BACKGROUND.append(subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.DEVNULL,
                                            stderr=subprocess.DEVNULL))
    except OSError:
        pass


#: One compilation at a time: solves in several threads may ask for an entry point at once.
COMPILE_LOCK = threading.RLock()


def compiled_integrate():
    """:func:`integrate` compiled (or loaded from the cache) for its one signature."""
    if not integrate.signatures:
        with COMPILE_LOCK:
            if not integrate.signatures:
                while _BACKGROUND:
                    _BACKGROUND.pop().wait()  # then the cache has it, unless the child failed
                compile_for(integrate, INTEGRATE_SIGNATURE)
    return integrate
