"""The stiff integrator: implicit Radau IIA of order 5 (the method of SciPy's ``Radau``,
Hairer & Wanner's RADAU5), compiled, with the same interface as
:func:`semidamp.solvers.integrator.integrate` so the periodic solver takes either.

It is stiffly accurate and L-stable: a relief poppet ringing at 300-1000 Hz against a
3 Hz cycle, or a fast actuator, limits an explicit method's step by stability; Radau's
step follows the accuracy the tolerance asks. Each step solves the three-stage
collocation system by simplified Newton iterations on one real and one complex LU
factorisation of small matrices (loops: N is a handful), keeps the Jacobian while the
iterations converge fast, and estimates its error with SciPy's embedded formula. Switches
are located on the collocation polynomial (the dense output) and the step is taken again
to end on them; quadratures use the stages (weights of the stiffly accurate last row,
order 5) and are error-controlled with the states, the variational equation the same Magnus
step as the explicit integrator.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from semidamp.models.kernels import ALLOCATING, EVENT, INNER
from semidamp.solvers.integrator import (
    CF_H0,
    CF_RTOL,
    CI_HAS_JAC,
    CI_MAX_EVENTS,
    CI_MAX_STEPS,
    CI_ORDERS,
    CI_STOP_SWITCH,
    CI_VARIATIONAL,
    COUNT_ACCEPTED,
    COUNT_EXTREMA,
    COUNT_LANDINGS,
    COUNT_REJECTED,
    INFO_EVENTS,
    INFO_FAIL_PSI,
    INFO_H,
    INFO_NFEV,
    INFO_NJEV,
    INFO_PSI,
    INFO_STATUS,
    INFO_SWITCH,
    NOT_FINITE,
    OK,
    SLOTS,
    STEP_TOO_SMALL,
    TOO_MANY_EVENTS,
    TOO_MANY_STEPS,
    TWO_PI,
    _crossed,
    _event,
    _record_grid,
    _settle,
    arm,
    choose_slot,
    cubic_at,
    grazed,
    magnus_step,
    may_dip,
    quadrature_integrands,
    quadrature_tolerances,
    reset_basins,
    rotate,
    switch_values,
)

S6 = math.sqrt(6.0)
RC = np.array([(4.0 - S6) / 10.0, (4.0 + S6) / 10.0, 1.0])
RE = np.array([-13.0 - 7.0 * S6, -13.0 + 7.0 * S6, -1.0]) / 3.0
RB = np.array([(16.0 - S6) / 36.0, (16.0 + S6) / 36.0, 1.0 / 9.0])  # the last row of A: stiffly accurate
MU_REAL = 3.0 + 3.0 ** (2.0 / 3.0) - 3.0 ** (1.0 / 3.0)
MU_RE = 3.0 + 0.5 * (3.0 ** (1.0 / 3.0) - 3.0 ** (2.0 / 3.0))
MU_IM = -0.5 * (3.0 ** (5.0 / 6.0) + 3.0 ** (7.0 / 6.0))
RT = np.array([[0.09443876248897524, -0.14125529502095421, 0.03002919410514742],
               [0.25021312296533332, 0.20412935229379994, -0.38294211275726192],
               [1.0, 1.0, 0.0]])
RTI = np.array([[4.17871859155190428, 0.32768282076106237, 0.52337644549944951],
                [-4.17871859155190428, -0.32768282076106237, 0.47662355450055044],
                [0.50287263494578682, -2.57192694985560522, 0.59603920482822492]])
RP = np.array([[13.0 / 3.0 + 7.0 * S6 / 3.0, -23.0 / 3.0 - 22.0 * S6 / 3.0, 10.0 / 3.0 + 5.0 * S6],
               [13.0 / 3.0 - 7.0 * S6 / 3.0, -23.0 / 3.0 + 22.0 * S6 / 3.0, 10.0 / 3.0 - 5.0 * S6],
               [1.0 / 3.0, -8.0 / 3.0, 10.0 / 3.0]])
#: Radau IIA's Butcher matrix (its last row is RB).
RA = np.array([[(88.0 - 7.0 * S6) / 360.0, (296.0 - 169.0 * S6) / 1800.0, (-2.0 + 3.0 * S6) / 225.0],
               [(296.0 + 169.0 * S6) / 1800.0, (88.0 + 7.0 * S6) / 360.0, (-2.0 - 3.0 * S6) / 225.0],
               [(16.0 - S6) / 36.0, (16.0 + S6) / 36.0, 1.0 / 9.0]])
#: SciPy's error estimate applied to a quadrature q' = g carried as a state: its stages are
#: Z_r = h sum_j A_rj g_j, so Z' E / h = sum_j (A' E)_j g_j. (An embedded rule on the stages'
#: own values, one order below the stages' Radau rule, misses the error: the stages are only
#: of order 3, and their error is the quadratures' error next to a reversal; measured on the
#: paper's cases at rtol 1e-4: harmonics up to 5.6e-4 of the peak force off, against 1.5e-6
#: with this one.)
QE = RA.T @ RE
NEWTON_MAXITER = 6
LANDING_MAXITER = 40
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0


# ----------------------------------------------------------------------------- small LU factorisations
@nb.njit(**INNER)
def lu_factor(a, piv):
    """In-place LU with partial pivoting of a small real or complex matrix; False if singular."""
    n = a.shape[0]
    for col in range(n):
        best = col
        for r in range(col + 1, n):
            if abs(a[r, col]) > abs(a[best, col]):
                best = r
        piv[col] = best
        if best != col:
            for j in range(n):
                a[col, j], a[best, j] = a[best, j], a[col, j]
        d = a[col, col]
        if d == 0:
            return False
        for r in range(col + 1, n):
            a[r, col] /= d
            factor = a[r, col]
            if factor != 0:
                for j in range(col + 1, n):
                    a[r, j] -= factor * a[col, j]
    return True


@nb.njit(**INNER)
def lu_solve(a, piv, b):
    """Solve in place with the factors of :func:`lu_factor`."""
    n = a.shape[0]
    for i in range(n):
        j = piv[i]
        if j != i:
            b[i], b[j] = b[j], b[i]
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= a[i, k] * b[k]
        b[i] = acc
    for i in range(n - 1, -1, -1):
        acc = b[i]
        for k in range(i + 1, n):
            acc -= a[i, k] * b[k]
        b[i] = acc / a[i, i]


@nb.njit(**INNER)
def _factor_both(J, h, lu_r, piv_r, lu_c, piv_c):
    """LU of MU_REAL/h I - J and MU_COMPLEX/h I - J."""
    n = J.shape[0]
    mu_c = complex(MU_RE, MU_IM) / h
    for i in range(n):
        for j in range(n):
            lu_r[i, j] = -J[i, j]
            lu_c[i, j] = -J[i, j]
        lu_r[i, i] += MU_REAL / h
        lu_c[i, i] += mu_c
    return lu_factor(lu_r, piv_r) and lu_factor(lu_c, piv_c)


@nb.njit(**INNER)
def step_jacobian(rhs, jac, has_jac, psi, c, s, x, f, h, mode, p, J, xs, fa, fb, xscale):
    """The Jacobian for the Newton iterations of a step of length h: the model's, or
    central differences whose spread in state j is at least half the change h f_j the step
    will make. Over a sqrt law's corner (a step that starts on dp = 0) the derivative at the
    point is infinite; the secant over the step's own range is what Newton needs there.
    Returns the evaluations."""
    if has_jac:
        jac(psi, c, s, x, mode, p, J)
        return 0
    n = x.size
    for j in range(n):
        for i in range(n):
            xs[i] = x[i]
        d = max(1e-7 * max(abs(x[j]), xscale[j]), 0.5 * abs(h * f[j]))
        xs[j] = x[j] + d
        rhs(psi, c, s, xs, mode, p, fa)
        xs[j] = x[j] - d
        rhs(psi, c, s, xs, mode, p, fb)
        for i in range(n):
            J[i, j] = (fa[i] - fb[i]) / (2.0 * d)
    return 2 * n


@nb.njit(**INNER)
def _rms(values, scale, rows, n):
    acc = 0.0
    for r in range(rows):
        for i in range(n):
            v = values[r, i] / scale[i]
            acc += v * v
    return math.sqrt(acc / (rows * n))


# ----------------------------------------------------------------------------- the collocation system
@nb.njit(**INNER)
def collocation(rhs, psi, c0, s0, x, h, mode, p, Z, W, dW, F, xs, lu_r, piv_r, lu_c, piv_c, scale, tol, fr, fc,
                max_iter):
    """Solve for the stage increments Z (3 x N, x + Z_i at psi + c_i h) by simplified Newton
    (SciPy's solve_collocation_system, at most ``max_iter`` iterations). ``Z`` holds the
    guess. Returns (converged, iterations, rate of convergence)."""
    n = x.size
    mu_r = MU_REAL / h
    mu_c = complex(MU_RE, MU_IM) / h
    for r in range(3):
        for i in range(n):
            acc = 0.0
            for k in range(3):
                acc += RTI[r, k] * Z[k, i]
            W[r, i] = acc
    norm_old = -1.0
    rate = -1.0
    converged = False
    k = 0
    for k in range(max_iter):
        for r in range(3):
            for i in range(n):
                xs[i] = x[i] + Z[r, i]
            cs, sn = rotate(c0, s0, RC[r] * h)
            rhs(psi + RC[r] * h, cs, sn, xs, mode, p, F[r])
        finite = True
        for r in range(3):
            for i in range(n):
                if not math.isfinite(F[r, i]):
                    finite = False
        if not finite:
            break
        for i in range(n):
            fr[i] = RTI[0, 0] * F[0, i] + RTI[0, 1] * F[1, i] + RTI[0, 2] * F[2, i] - mu_r * W[0, i]
            fc[i] = (complex(RTI[1, 0], RTI[2, 0]) * F[0, i] + complex(RTI[1, 1], RTI[2, 1]) * F[1, i]
                     + complex(RTI[1, 2], RTI[2, 2]) * F[2, i] - mu_c * complex(W[1, i], W[2, i]))
        lu_solve(lu_r, piv_r, fr)
        lu_solve(lu_c, piv_c, fc)
        for i in range(n):
            dW[0, i] = fr[i]
            dW[1, i] = fc[i].real
            dW[2, i] = fc[i].imag
        norm = _rms(dW, scale, 3, n)
        if norm_old >= 0.0:
            rate = norm / norm_old if norm_old > 0.0 else 0.0
        if rate >= 0.0 and (rate >= 1.0 or rate ** (max_iter - k) / (1.0 - rate) * norm > tol):
            break
        for r in range(3):
            for i in range(n):
                W[r, i] += dW[r, i]
        for r in range(3):
            for i in range(n):
                acc = 0.0
                for q in range(3):
                    acc += RT[r, q] * W[q, i]
                Z[r, i] = acc
        if norm == 0.0 or (rate >= 0.0 and rate / (1.0 - rate) * norm < tol):
            converged = True
            break
        norm_old = norm
    return converged, k + 1, rate


@nb.njit(**INNER)
def dense_guess(Q, h_old, h_new, Z):
    """Stage guess from the previous step's collocation polynomial, extrapolated."""
    n = Q.shape[0]
    for r in range(3):
        theta = 1.0 + RC[r] * h_new / h_old
        t1 = theta
        t2 = theta * theta
        t3 = t2 * theta
        for i in range(n):
            # the polynomial of the last step gives x(theta) - x_old; we need x(theta) - x_new
            Z[r, i] = Q[i, 0] * t1 + Q[i, 1] * t2 + Q[i, 2] * t3 - (Q[i, 0] + Q[i, 1] + Q[i, 2])


@nb.njit(**INNER)
def dense_polynomial(Z, Q):
    """Q = Z' P: x(theta) = x_old + Q @ (theta, theta^2, theta^3) (SciPy's RadauDenseOutput)."""
    n = Z.shape[1]
    for i in range(n):
        for j in range(3):
            acc = 0.0
            for r in range(3):
                acc += Z[r, i] * RP[r, j]
            Q[i, j] = acc


@nb.njit(**INNER)
def dense_quadrature(signals, psi, c0, s0, x, Q, theta_end, h_part, mode, p, sig, harm, integ, n_orders, QI, quad, xs,
                     n_quad):
    """quad += the integral over the first ``theta_end`` of a step (h_part long) by 3-point
    Gauss-Legendre on its collocation polynomial (a step cut short at a switch)."""
    if n_quad == 0:
        return
    nodes = (0.5 - math.sqrt(0.15), 0.5, 0.5 + math.sqrt(0.15))
    weights = (5.0 / 18.0, 8.0 / 18.0, 5.0 / 18.0)
    for r in range(3):
        cubic_at(Q, x, nodes[r] * theta_end, xs)
        cs, sn = rotate(c0, s0, nodes[r] * h_part)
        signals(psi + nodes[r] * h_part, cs, sn, xs, mode, p, sig)
        quadrature_integrands(sig, cs, sn, harm, integ, n_orders, QI[r])
    for i in range(n_quad):
        quad[i] += h_part * (weights[0] * QI[0, i] + weights[1] * QI[1, i] + weights[2] * QI[2, i])


@nb.njit(**INNER)
def stage_integrands(signals, psi, c0, s0, x, Z, h, mode, p, sig, harm, integ, n_orders, QI, xs):
    """QI[r] = the quadrature integrands at stage r, (psi + c_r h, x + Z_r)."""
    for r in range(3):
        for i in range(x.size):
            xs[i] = x[i] + Z[r, i]
        cs, sn = rotate(c0, s0, RC[r] * h)
        signals(psi + RC[r] * h, cs, sn, xs, mode, p, sig)
        quadrature_integrands(sig, cs, sn, harm, integ, n_orders, QI[r])


@nb.njit(**INNER)
def quadrature_error(QE0, QI, h, q_tol, n_quad):
    """The largest quadrature error of a step, per its share rtol x scale x h / 2 pi of the
    cycle's tolerance (as the explicit integrator's). It is SciPy's error estimate of the
    quadratures carried as states, (h / MU_REAL) (g(x + e) + Z' E / h): ``QE0`` holds the
    integrands g at the start displaced by the states' own error estimate e, which carries
    that error into the quadratures (the coupling through the signals' slope), QI those at
    the stages."""
    worst = 0.0
    for i in range(n_quad):
        unit = q_tol[i] * abs(h) / TWO_PI
        if not unit > 0.0 or unit == math.inf:
            continue
        estimate = h / MU_REAL * (QE0[i] + QE[0] * QI[0, i] + QE[1] * QI[1, i] + QE[2] * QI[2, i])
        worst = max(worst, abs(estimate) / unit)
    return worst


@nb.njit(**INNER)
def stage_quadrature(signals, psi, c0, s0, x, Z, h, mode, p, sig, harm, integ, n_orders, QI, quad, xs, n_quad, ready):
    """quad += h sum_i b_i q(psi + c_i h, x + Z_i): the stage quadrature (order 5); ``ready``:
    QI holds the stages' integrands already."""
    if n_quad == 0:
        return
    if not ready:
        stage_integrands(signals, psi, c0, s0, x, Z, h, mode, p, sig, harm, integ, n_orders, QI, xs)
    for i in range(n_quad):
        quad[i] += h * (RB[0] * QI[0, i] + RB[1] * QI[1, i] + RB[2] * QI[2, i])


# ----------------------------------------------------------------------------- the stepper state
# ``rs`` (float): [h_old, error_old, has_lu, current_jac, lu_h, has_dense, dense_h, iterations, rate, safety,
# given_guess (Z already holds the stages' guess)]
(RS_H_OLD, RS_ERR_OLD, RS_HAS_LU, RS_CURRENT_JAC, RS_LU_H,
 RS_HAS_DENSE, RS_DENSE_H, RS_ITER, RS_RATE, RS_SAFETY, RS_GIVEN_GUESS) = range(11)
N_RS = 11
#: RS_CURRENT_JAC: 0 an older Jacobian, 1 the model's at this point, 2 the secant over the step
SECANT_JAC = 2.0


@nb.njit(**INNER)
def radau_step(rhs, jac, has_jac, psi, c0, s0, x, f, h, mode, p, atol, rtol, tol, J, lu_r, piv_r, lu_c, piv_c, Z, W,
               dW, F, xs, x_new, f_new, Q_old, rs, fr, fc, fa, fb, xscale, scale, err, fixed):
    """One Radau step from (psi, x) of length h, or shorter when it does not converge or
    its error is too large (unless ``fixed``: then the length is h or it fails).
    Returns (status, h, error, attempts, evaluations); ``rs`` keeps the stepper's state
    and receives the Newton iterations, their rate and the safety factor (RS_ITER ...)."""
    n = x.size
    attempts = 0
    evals = 0
    rejected = False
    while True:
        attempts += 1
        if h < 1e-14 * (1.0 + abs(psi)):
            return STEP_TOO_SMALL, h, math.inf, attempts, evals
        if rs[RS_GIVEN_GUESS] > 0.0:
            rs[RS_GIVEN_GUESS] = 0.0
        elif rs[RS_HAS_DENSE] > 0.0:
            dense_guess(Q_old, rs[RS_DENSE_H], h, Z)
        else:
            for r in range(3):
                for i in range(n):
                    Z[r, i] = 0.0
        for i in range(n):
            scale[i] = atol[i] + abs(x[i]) * rtol
        converged = False
        n_iter = 0
        rate = -1.0
        while not converged:
            if rs[RS_HAS_LU] == 0.0 or rs[RS_LU_H] != h:
                if not _factor_both(J, h, lu_r, piv_r, lu_c, piv_c):
                    break
                rs[RS_HAS_LU] = 1.0
                rs[RS_LU_H] = h
            # a step of fixed length (ending on a switch) cannot be shortened instead: let its
            # Newton iterations run longer
            converged, n_iter, rate = collocation(rhs, psi, c0, s0, x, h, mode, p, Z, W, dW, F, xs, lu_r, piv_r,
                                                  lu_c, piv_c, scale, tol, fr, fc,
                                                  LANDING_MAXITER if fixed else NEWTON_MAXITER)
            evals += 3 * n_iter
            if not converged:
                if rs[RS_CURRENT_JAC] >= SECANT_JAC or (rs[RS_CURRENT_JAC] > 0.0 and not has_jac):
                    break
                # a fresh Jacobian at the step's start, and if that one was fresh already (the
                # model's, at a sqrt corner whose slope is all but infinite) the secant over
                # the step's range
                secant = has_jac and rs[RS_CURRENT_JAC] > 0.0
                evals += step_jacobian(rhs, jac, has_jac and not secant, psi, c0, s0, x, f, h, mode, p, J, xs, fa,
                                       fb, xscale)
                rs[RS_CURRENT_JAC] = SECANT_JAC if secant else 1.0
                rs[RS_HAS_LU] = 0.0
                if rs[RS_HAS_DENSE] > 0.0:
                    dense_guess(Q_old, rs[RS_DENSE_H], h, Z)
                else:
                    for r in range(3):
                        for i in range(n):
                            Z[r, i] = 0.0
        if not converged:
            if fixed:
                return STEP_TOO_SMALL, h, math.inf, attempts, evals
            h *= 0.5
            rs[RS_HAS_LU] = 0.0
            continue
        for i in range(n):
            x_new[i] = x[i] + Z[2, i]
        # SciPy's error estimate: (MU_REAL/h - J)^-1 (f + Z' E / h)
        for i in range(n):
            err[i] = f[i] + (Z[0, i] * RE[0] + Z[1, i] * RE[1] + Z[2, i] * RE[2]) / h
        lu_solve(lu_r, piv_r, err)
        for i in range(n):
            scale[i] = atol[i] + max(abs(x[i]), abs(x_new[i])) * rtol
        error = 0.0
        for i in range(n):
            error += (err[i] / scale[i]) ** 2
        error = math.sqrt(error / n)
        if rejected and error > 1.0:
            for i in range(n):
                xs[i] = x[i] + err[i]
            rhs(psi, c0, s0, xs, mode, p, fa)
            evals += 1
            for i in range(n):
                err[i] = fa[i] + (Z[0, i] * RE[0] + Z[1, i] * RE[1] + Z[2, i] * RE[2]) / h
            lu_solve(lu_r, piv_r, err)
            error = 0.0
            for i in range(n):
                error += (err[i] / scale[i]) ** 2
            error = math.sqrt(error / n)
        safety = 0.9 * (2 * NEWTON_MAXITER + 1) / (2 * NEWTON_MAXITER + n_iter)
        if error > 1.0 and not fixed:
            factor = _predict(h, rs[RS_H_OLD], error, rs[RS_ERR_OLD])
            h *= max(MIN_FACTOR, safety * factor)
            rs[RS_HAS_LU] = 0.0
            rejected = True
            continue
        cs, sn = rotate(c0, s0, h)
        rhs(psi + h, cs, sn, x_new, mode, p, f_new)
        evals += 1
        # how the Newton iterations went, for the Jacobian's next update
        rs[RS_ITER] = n_iter
        rs[RS_RATE] = rate
        rs[RS_SAFETY] = safety
        return OK, h, error, attempts, evals


@nb.njit(**INNER)
def _predict(h, h_old, error, error_old):
    """SciPy's (Hairer's) step-size prediction with the two last errors."""
    if error_old <= 0.0 or h_old <= 0.0 or error == 0.0:
        multiplier = 1.0
    else:
        multiplier = h / h_old * (error_old / error) ** 0.25
    if error == 0.0:
        return MAX_FACTOR
    return min(1.0, multiplier) * error**-0.25


# ----------------------------------------------------------------------------- switches and extremes
@nb.njit(**INNER)
def _root(switches, Q, x, psi, c0, s0, h, mode, p, k, g_start, g_end, tol, xs, g_work, shift):
    """theta in (0, 1] where switch k crosses zero on the collocation polynomial (Illinois),
    on the far side of the crossing."""
    ta, va, tb, vb = 0.0, g_start, 1.0, g_end
    side = 0
    theta = 1.0
    v = g_end
    for _ in range(60):
        theta = tb - vb * (tb - ta) / (vb - va) if vb != va else 0.5 * (ta + tb)
        if not (ta < theta < tb):
            theta = 0.5 * (ta + tb)
        cubic_at(Q, x, theta, xs)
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
        if abs(v) <= tol:
            break
    if (v > 0.0) == (g_start > 0.0) and v != 0.0:
        theta = tb
    return theta


@nb.njit(**INNER)
def _land(rhs, jac, has_jac, switches, psi, c0, s0, x, f, h_full, theta, mode, p, atol, rtol, newton_tol, J, lu_r,
          piv_r, lu_c, piv_c, Z, W, dW, F, xs, x_new, f_new, Q_old, Q_full, rs, fr, fc, fa, fb, xscale, scale, err, k,
          g_old, g_new, sw_tol, counters, shift):
    """Radau steps from (psi, x) that end on the crossing of switch ``k``, first found at
    ``theta`` of the step h_full on its collocation polynomial ``Q_full``. Returns (landed,
    step length, evaluations); on success Z, x_new, f_new and g_new describe that step."""
    n = x.size
    evals = 0
    ha, va, hb, vb = 0.0, g_old[k], h_full, g_new[k]
    h_land = theta * h_full
    side = 0
    for _ in range(8):
        for r in range(3):
            cubic_at(Q_full, x, RC[r] * h_land / h_full, xs)
            for i in range(n):
                Z[r, i] = xs[i] - x[i]
        rs[RS_GIVEN_GUESS] = 1.0
        status, h_taken, error, attempts, e = radau_step(
            rhs, jac, has_jac, psi, c0, s0, x, f, h_land, mode, p, atol, rtol, newton_tol, J, lu_r, piv_r, lu_c, piv_c,
            Z, W, dW, F, xs, x_new, f_new, Q_old, rs, fr, fc, fa, fb, xscale, scale, err, True)
        evals += e
        counters[COUNT_LANDINGS] += 1
        rs[RS_GIVEN_GUESS] = 0.0
        if status != OK:
            return False, h_land, evals
        cs, sn = rotate(c0, s0, h_land)
        switch_values(switches, psi + h_land, cs, sn, x_new, mode, p, g_new, shift)
        v = g_new[k]
        after = (v > 0.0) != (g_old[k] > 0.0) or v == 0.0
        # (not lands_on: Radau's steps of fixed length cannot follow a crossing that a switch
        # within its tolerance makes within 1e-14 rad of the step's start, and such a landing
        # short of it applied the event there; measured on a blade with a static relief and a
        # rate-limited actuator at rtol 1e-9: step too small with lands_on, converged without)
        if (after and abs(v) <= 1e3 * sw_tol[k]) or abs(v) <= sw_tol[k]:
            return True, h_land, evals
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
    return False, h_land, evals


@nb.njit(**INNER)
def _keep(store, store_mode, row, psi, h, x, Q, mode):
    n = x.size
    store[row, 0] = psi
    store[row, 1] = h
    for i in range(n):
        store[row, 2 + i] = x[i]
        for j in range(3):
            store[row, 2 + n + 3 * i + j] = Q[i, j]
    for i in range(mode.size):
        store_mode[row, i] = mode[i]


@nb.njit(**INNER)
def _refine(signals, e, sense, index, row, store, store_mode, p, extremes, xs, x0, Q, sig, counters):
    n = x0.size
    psi, h = store[row, 0], store[row, 1]
    for i in range(n):
        x0[i] = store[row, 2 + i]
        for j in range(3):
            Q[i, j] = store[row, 2 + n + 3 * i + j]
    mode = store_mode[row]
    c0, s0 = math.cos(psi), math.sin(psi)
    sign = 1.0 if sense == 1 else -1.0
    ratio = 0.6180339887498949
    a, b = 0.0, 1.0
    best_t, best_v = 0.0, -math.inf
    t1 = b - ratio * (b - a)
    t2 = a + ratio * (b - a)
    cubic_at(Q, x0, t1, xs)
    cs, sn = rotate(c0, s0, t1 * h)
    signals(psi + t1 * h, cs, sn, xs, mode, p, sig)
    v1 = sign * sig[index]
    cubic_at(Q, x0, t2, xs)
    cs, sn = rotate(c0, s0, t2 * h)
    signals(psi + t2 * h, cs, sn, xs, mode, p, sig)
    v2 = sign * sig[index]
    for _ in range(40):
        if v1 > v2:
            if v1 > best_v:
                best_t, best_v = t1, v1
            b, t2, v2 = t2, t1, v1
            t1 = b - ratio * (b - a)
            cubic_at(Q, x0, t1, xs)
            cs, sn = rotate(c0, s0, t1 * h)
            signals(psi + t1 * h, cs, sn, xs, mode, p, sig)
            v1 = sign * sig[index]
        else:
            if v2 > best_v:
                best_t, best_v = t2, v2
            a, t1, v1 = t1, t2, v2
            t2 = a + ratio * (b - a)
            cubic_at(Q, x0, t2, xs)
            cs, sn = rotate(c0, s0, t2 * h)
            signals(psi + t2 * h, cs, sn, xs, mode, p, sig)
            v2 = sign * sig[index]
        if b - a < 1e-9:
            break
    counters[COUNT_EXTREMA] += 1
    if best_v > sign * extremes[e, 2 * sense + 1]:
        extremes[e, 2 * sense] = psi + best_t * h
        extremes[e, 2 * sense + 1] = sign * best_v


# ----------------------------------------------------------------------------- the integrator
@nb.njit(**dict(ALLOCATING, no_cfunc_wrapper=False))
def integrate_radau(rhs, jac, signals, switches, transition, both, p, x, mode, psi0, stops, ci, cf, atol, harm, integ,
                    ext, sig_tol, sw_kind, sw_tol, quad, extremes, phi, grid, grid_x, grid_mode, grid_sig, info,
                    counters):
    """:func:`semidamp.solvers.integrator.integrate` with the Radau IIA method (same arguments
    and results). The quadratures are error-controlled like the explicit integrator's: a step
    whose quadrature error (:func:`quadrature_error`: SciPy's estimate for them as if they were
    states, the states' own error carried in) is above its share of rtol x scale is taken
    again shorter. The model's
    ``both`` is not used: the quadratures take the signals at the stages only once the
    collocation has converged, not at every iteration's evaluation."""
    _ = both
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
    newton_tol = max(10.0 * 2.220446049250313e-16 / rtol, min(0.03, math.sqrt(rtol)))
    J = np.zeros((n, n))
    lu_r = np.zeros((n, n))
    piv_r = np.zeros(n, dtype=np.int64)
    lu_c = np.zeros((n, n), dtype=np.complex128)
    piv_c = np.zeros(n, dtype=np.int64)
    Z = np.zeros((3, n))
    W = np.zeros((3, n))
    dW = np.zeros((3, n))
    F = np.zeros((3, n))
    Q = np.zeros((n, 3))
    Q_try = np.zeros((n, 3))
    xs = np.zeros(n)
    x_new = np.zeros(n)
    f = np.zeros(n)
    f_new = np.zeros(n)
    fr = np.zeros(n)
    fc = np.zeros(n, dtype=np.complex128)
    fa = np.zeros(n)
    fb = np.zeros(n)
    xg = np.zeros(n)
    scale = np.zeros(n)
    err = np.zeros(n)
    x_start = np.zeros(n)
    rs = np.zeros(N_RS)
    sig = np.zeros(max(n_sig, 1))
    QI = np.zeros((3, max(n_quad, 1)))
    QE0 = np.zeros(max(n_quad, 1))  # the integrands at the step's start, displaced by the states' error
    q_tol = np.zeros(max(n_quad, 1))
    quadrature_tolerances(harm, integ, n_orders, sig_tol, q_tol)
    g_old = np.zeros(max(n_sw, 1))
    g_new = np.zeros(max(n_sw, 1))
    g_a = np.zeros(max(n_sw, 1))
    g_b = np.zeros(max(n_sw, 1))
    shift = np.zeros(n_sw + 1)  # the switches' hysteresis bands (see integrator.NOISE_BAND), the last their count
    mode_before = mode.copy()
    mode_work = mode.copy()
    mats = np.zeros((7, n, n))
    moving = np.zeros(2 * n, dtype=np.int64)  # the monodromy's moving rows (magnus_step)
    n_ext = ext.size
    width = 2 + 4 * n
    store = np.zeros((max(n_ext, 1) * 2 * SLOTS, width))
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
    rhs(psi, c0, s0, x, mode, p, f)
    nfev += 1
    njev += step_jacobian(rhs, jac, has_jac, psi, c0, s0, x, f, cf[CF_H0], mode, p, J, xs, fa, fb, xscale)
    rs[RS_CURRENT_JAC] = 1.0
    signals(psi, c0, s0, x, mode, p, sig)
    for e in range(n_ext):
        v = sig[ext[e]]
        extremes[e, 0], extremes[e, 1], extremes[e, 2], extremes[e, 3] = psi, v, psi, v
        previous[e] = v
    g = _record_grid(signals, psi, c0, s0, x, mode, p, sig, grid, 0, grid_x, grid_mode, grid_sig)
    psi_end = stops[stops.size - 1]
    h = cf[CF_H0]
    next_stop = 0
    steps = 0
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
        status, h_taken, error, attempts, evals = radau_step(
            rhs, jac, has_jac, psi, c0, s0, x, f, h_try, mode, p, atol, rtol, newton_tol, J, lu_r, piv_r, lu_c,
            piv_c, Z, W, dW, F, xs, x_new, f_new, Q, rs, fr, fc, fa, fb, xscale, scale, err, False)
        steps += attempts
        nfev += evals
        counters[COUNT_REJECTED] += attempts - 1
        if status != OK:
            break
        # the quadratures' error: a step above its share is taken again, shorter
        stages_ready = False
        if n_quad > 0:
            while True:
                for i in range(n):
                    xs[i] = x[i] + err[i]
                signals(psi, c0, s0, xs, mode, p, sig)
                quadrature_integrands(sig, c0, s0, harm, integ, n_orders, QE0)
                stage_integrands(signals, psi, c0, s0, x, Z, h_taken, mode, p, sig, harm, integ, n_orders, QI, xs)
                nfev += 4
                q_error = quadrature_error(QE0, QI, h_taken, q_tol, n_quad)
                if q_error <= 1.0:
                    error = max(error, q_error)
                    stages_ready = True
                    break
                counters[COUNT_REJECTED] += 1
                h_short = h_taken * max(MIN_FACTOR, 0.9 * q_error**-0.25)
                rs[RS_HAS_LU] = 0.0
                status, h_taken, error, attempts, evals = radau_step(
                    rhs, jac, has_jac, psi, c0, s0, x, f, h_short, mode, p, atol, rtol, newton_tol, J, lu_r, piv_r,
                    lu_c, piv_c, Z, W, dW, F, xs, x_new, f_new, Q, rs, fr, fc, fa, fb, xscale, scale, err, False)
                steps += attempts
                nfev += evals
                counters[COUNT_REJECTED] += attempts - 1
                if status != OK or steps > ci[CI_MAX_STEPS]:
                    break
            if status != OK:
                break
        if steps > ci[CI_MAX_STEPS]:
            status = TOO_MANY_STEPS
            break
        lands = lands and h_taken == h_try
        h_try = h_taken
        h_full = h_taken  # the step the current dynamics accepted, before any landing shortens it
        counters[COUNT_ACCEPTED] += 1
        dense_polynomial(Z, Q_try)
        # ------------------------------------------------------------------ switches
        event = -1
        partial = False
        theta_best = 1.0
        if n_sw > 0:
            cs, sn = rotate(c0, s0, h_try)
            switch_values(switches, psi + h_try, cs, sn, x_new, mode, p, g_new, shift)
            if may_dip(sw_kind, g_old, g_new):  # (see the explicit integrator's)
                fraction = grazed(switches, psi, c0, s0, x, Q_try, h_try, mode, p, sw_kind, sw_tol, g_old, g_new, xs,
                                  g_b, shift)
                if fraction > 0.0:
                    counters[COUNT_ACCEPTED] -= 1  # (counted above: taken again shorter instead)
                    counters[COUNT_REJECTED] += 1
                    h = fraction * h_try
                    continue
            theta_best = 2.0
            for k in range(n_sw):
                if _crossed(sw_kind[k], g_old[k], g_new[k]):
                    theta = _root(switches, Q_try, x, psi, c0, s0, h_try, mode, p, k, g_old[k], g_new[k], sw_tol[k],
                                  xs, g_a, shift)
                    if theta < theta_best:
                        theta_best, event = theta, k
            if event >= 0:
                # end the step on the crossing: Radau steps of that length, their guess from the
                # step just taken, refined by Illinois until the switch is within its
                # tolerance; their end is of the method's order 5
                landed, h_land, evals = _land(rhs, jac, has_jac, switches, psi, c0, s0, x, f, h_try, theta_best, mode,
                                              p, atol, rtol, newton_tol, J, lu_r, piv_r, lu_c, piv_c, Z, W, dW, F, xs,
                                              x_new, f_new, Q, Q_try, rs, fr, fc, fa, fb, xscale, scale, err, event,
                                              g_old, g_new, sw_tol, counters, shift)
                nfev += evals
                if landed:
                    h_try = h_land
                    dense_polynomial(Z, Q_try)
                    stages_ready = False  # a shorter step: its own stages
                else:
                    # a Newton solve of the shorter step can fail right at a sqrt corner; the
                    # collocation polynomial of the step taken cannot
                    cubic_at(Q_try, x, theta_best, x_new)
                    h_try = theta_best * h_try
                    cs, sn = rotate(c0, s0, h_try)
                    rhs(psi + h_try, cs, sn, x_new, mode, p, f_new)
                    switch_values(switches, psi + h_try, cs, sn, x_new, mode, p, g_new, shift)
                    nfev += 1
                    partial = True
                    stages_ready = False
                lands = False
        # ------------------------------------------------------------------ accept the step
        if partial:
            dense_quadrature(signals, psi, c0, s0, x, Q_try, theta_best, h_try, mode, p, sig, harm, integ, n_orders,
                             QI, quad, xs, n_quad)
            nfev += 3
        else:
            stage_quadrature(signals, psi, c0, s0, x, Z, h_try, mode, p, sig, harm, integ, n_orders, QI, quad, xs,
                             n_quad, stages_ready)
            if not stages_ready:
                nfev += 3
        if variational:
            njev += magnus_step(rhs, jac, has_jac, psi, c0, s0, h_try, x, x_new, f, f_new, mode, p, phi, mats[0],
                                mats[1], mats[2], mats[3], xs, xg, fa, fb, mats[4], mats[5], mats[6], moving, xscale)
        psi_start = psi
        psi = stop if lands else psi + h_try
        for i in range(n):
            x_start[i] = x[i]
            x[i] = x_new[i]
            f[i] = f_new[i]
        c0, s0 = (math.cos(psi), math.sin(psi)) if lands else rotate(c0, s0, h_try)
        if n_ext > 0:
            signals(psi, c0, s0, x, mode, p, sig)
            for e in range(n_ext):
                v = sig[ext[e]]
                if v < extremes[e, 1]:
                    extremes[e, 0], extremes[e, 1] = psi, v
                if v > extremes[e, 3]:
                    extremes[e, 2], extremes[e, 3] = psi, v
                for sense in range(2):
                    sign = 1.0 if sense == 1 else -1.0
                    estimate = max(sign * v, sign * previous[e])
                    j = ext_harm[e]
                    if j >= 0 and n_quad > 0:  # the stage values, order 0 of the quadrature
                        for st in range(3):
                            estimate = max(estimate, sign * QI[st, j * 2 * (n_orders + 1)])
                    row = choose_slot(slot_value, slot_basin, basins, e * 2 + sense, estimate)
                    if row >= 0:
                        _keep(store, store_mode, row, psi_start, h_try, x_start, Q_try, mode)
                previous[e] = v
        # the next step's guess and size
        for i in range(n):
            for j in range(3):
                Q[i, j] = Q_try[i, j]
        rs[RS_HAS_DENSE] = 0.0 if partial else 1.0
        rs[RS_DENSE_H] = h_try
        n_iter, rate, safety = rs[RS_ITER], rs[RS_RATE], rs[RS_SAFETY]
        recompute = n_iter > 2 and rate > 1e-3
        factor = min(MAX_FACTOR, safety * _predict(h_try, rs[RS_H_OLD], error, rs[RS_ERR_OLD]))
        if not recompute and factor < 1.2:
            factor = 1.0
        else:
            rs[RS_HAS_LU] = 0.0
        if recompute:
            njev += step_jacobian(rhs, jac, has_jac, psi, c0, s0, x, f, h_try * factor, mode, p, J, xs, fa, fb,
                                  xscale)
            rs[RS_CURRENT_JAC] = 1.0
        else:
            rs[RS_CURRENT_JAC] = 0.0
        rs[RS_H_OLD] = h_try
        rs[RS_ERR_OLD] = error
        h_next = h_try * factor
        # ------------------------------------------------------------------ the event
        stop_now = False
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
            stop_now = event == stop_switch
            if sw_kind[event] == EVENT:
                # new dynamics: a fresh Jacobian, no extrapolated guess, no error memory, and
                # the step restarts from the one the old dynamics accepted, not from the
                # landing's length (measured: a rate limit entered 2e-15 rad after it was left,
                # on a blade, took the next steps below 1e-14 rad and failed)
                h_next = h_full
                njev += step_jacobian(rhs, jac, has_jac, psi, c0, s0, x, f, h_next, mode, p, J, xs, fa, fb, xscale)
                rs[RS_CURRENT_JAC] = 1.0
                rs[RS_HAS_LU] = 0.0
                rs[RS_HAS_DENSE] = 0.0
                rs[RS_ERR_OLD] = 0.0
            if events > ci[CI_MAX_EVENTS]:
                status = TOO_MANY_EVENTS
                break
        arm(g_new, shift)
        for k in range(n_sw):
            g_old[k] = g_new[k]
        g = _record_grid(signals, psi, c0, s0, x, mode, p, sig, grid, g, grid_x, grid_mode, grid_sig)
        h = h_next
        if stop_now:
            break
    if status == OK and n_ext > 0 and stop_switch < 0:
        x0 = np.zeros(n)
        for e in range(n_ext):
            for sense in range(2):
                base = (e * 2 + sense) * SLOTS
                best = -math.inf
                for r in range(base, base + SLOTS):
                    best = max(best, slot_value[r])
                for r in range(base, base + SLOTS):
                    if slot_value[r] == -math.inf or slot_value[r] < best - 0.01 * abs(best):
                        continue
                    _refine(signals, e, sense, ext[e], r, store, store_mode, p, extremes, xs, x0, Q, sig, counters)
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


def compiled_integrate_radau():
    """:func:`integrate_radau` compiled (or loaded from the cache) for its one signature."""
    from semidamp.models.kernels import compile_for
    from semidamp.solvers.integrator import COMPILE_LOCK, INTEGRATE_SIGNATURE

    if not integrate_radau.signatures:
        with COMPILE_LOCK:
            if not integrate_radau.signatures:
                compile_for(integrate_radau, INTEGRATE_SIGNATURE)
    return integrate_radau
