"""The compiled periodic solver: a run-in and Newton shooting on one window, for one
model or a batch of them in one GIL-free parallel loop.

The solvers take the model's kernels (and the integrator) as first-class functions, so they
are compiled once for every model and cached on disk; a new model only brings its own
kernels (see :mod:`semidamp.models.kernels`). The entry points receive those functions as
their addresses in one int64 array (``fns``: integrator, rhs, Jacobian, signals, switches,
transition, invariants, two addresses each), which costs nothing to pass from Python.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from numba import types

from semidamp.models.kernels import (
    ALLOCATING,
    FAIL,
    INNER,
    JIT,
    compile_for,
    jacobian_from_addresses,
    rhs_from_addresses,
    transition_from_addresses,
)
from semidamp.solvers.integrator import (
    CF_DECAY,
    CF_H0,
    CF_RTOL,
    CI_BOTH,
    CI_HAS_JAC,
    CI_MAX_EVENTS,
    CI_MAX_STEPS,
    CI_ORDERS,
    CI_STOP_SWITCH,
    CI_VARIATIONAL,
    COMPILE_LOCK,
    FAILED_SWITCH,
    INFO_EVENTS,
    INFO_FAIL_PSI,
    INFO_H,
    INFO_NFEV,
    INFO_NJEV,
    INFO_PSI,
    INFO_STATUS,
    INFO_SWITCH,
    N_CF,
    N_CI,
    N_INFO,
    NOT_CONVERGED,
    OK,
    STALLED,
    TWO_PI,
    compiled_integrate,
    integrate_from_addresses,
    jacobian_at,
    start_background_compile,
)

# integer settings of the periodic solver (``pi``)
PI_ORDERS, PI_HAS_JAC, PI_RUN_IN, PI_MAX_STEPS, PI_MAX_EVENTS, PI_MAX_ITERATIONS, PI_BOTH, PI_RUN_IN_DECAY = range(8)
N_PI = 8
# float settings (``pf``)
PF_RTOL, PF_TOLERANCE = range(2)
N_PF = 2
# results (``out``)
OUT_ITERATIONS, OUT_RESIDUAL, OUT_NFEV, OUT_STATUS, OUT_PSI_W, OUT_SWITCH, OUT_FAIL_PSI, OUT_EVENTS, OUT_NJEV = range(9)
N_OUT = 9

V = types.float64[::1]
I64 = types.int64[::1]
M2 = types.float64[:, ::1]
M3 = types.float64[:, :, ::1]


@nb.njit(**ALLOCATING)
def identity(n):
    """The n x n identity (np.eye would bring its error-formatting code into the build)."""
    out = np.zeros((n, n))
    for i in range(n):
        out[i, i] = 1.0
    return out


@nb.njit(**ALLOCATING)
def window_stops(kinks, psi_start):
    """Stops of one period from psi_start in [0, 2 pi): the kinks shifted into the window,
    2 pi itself (where the state at psi = 0 is read) and the window's end, sorted."""
    out = np.empty(2 * kinks.size + 2)
    n = 0
    for shift in (0.0, TWO_PI):
        for k in kinks:
            value = k + shift
            if psi_start < value < psi_start + TWO_PI:
                out[n] = value
                n += 1
    if psi_start > 0.0:
        out[n] = TWO_PI
        n += 1
    out[n] = psi_start + TWO_PI
    n += 1
    for i in range(1, n):  # insertion sort: a handful of values
        value = out[i]
        j = i - 1
        while j >= 0 and out[j] > value:
            out[j + 1] = out[j]
            j -= 1
        out[j + 1] = value
    return out[:n]


@nb.njit(**ALLOCATING)
def lstsq_small(a, b):
    """The least-squares solution of a x = b (m >= n rows) by Householder QR, with columns
    whose pivot vanishes (a direction the equations do not see) set to zero: the
    minimum-change step. ``a`` and ``b`` are overwritten. A loop for small systems: LAPACK
    would take seconds to compile here."""
    m, n = a.shape
    scale = 0.0
    for i in range(m):
        for j in range(n):
            scale = max(scale, abs(a[i, j]))
    for k in range(n):
        norm = 0.0
        for i in range(k, m):
            norm += a[i, k] * a[i, k]
        norm = math.sqrt(norm)
        if norm == 0.0:
            continue
        alpha = -norm if a[k, k] > 0.0 else norm
        v0 = a[k, k] - alpha
        # v = (v0, a[k+1:, k]); H = I - 2 v v' / (v' v)
        vv = v0 * v0
        for i in range(k + 1, m):
            vv += a[i, k] * a[i, k]
        if vv == 0.0:
            continue
        for j in range(k + 1, n):
            dot = v0 * a[k, j]
            for i in range(k + 1, m):
                dot += a[i, k] * a[i, j]
            f = 2.0 * dot / vv
            a[k, j] -= f * v0
            for i in range(k + 1, m):
                a[i, j] -= f * a[i, k]
        dot = v0 * b[k]
        for i in range(k + 1, m):
            dot += a[i, k] * b[i]
        f = 2.0 * dot / vv
        b[k] -= f * v0
        for i in range(k + 1, m):
            b[i] -= f * a[i, k]
        a[k, k] = alpha
    x = np.zeros(n)
    for k in range(n - 1, -1, -1):
        if abs(a[k, k]) <= 1e-13 * scale:
            x[k] = 0.0
            continue
        acc = b[k]
        for j in range(k + 1, n):
            acc -= a[k, j] * x[j]
        x[k] = acc / a[k, k]
    return x


@nb.njit(**INNER)
def held_state(monodromy, xscale, i, tol):
    """Is state i held over the window: its row of the monodromy matrix e_i (within ``tol``,
    scaled), so that no start state changes where it ends? A mode can hold a state (a seated
    or stopped poppet's lift, a saturated actuator). The state may still act on the others (a
    lift on the relief's flow area), and Newton would then move it as a free parameter of the
    orbit: measured, Radau found an orbit of a poppet held open on its seat (peak force 1126 N
    against 9405 N). The window map cannot set such a state, so its Newton step is zero."""
    for j in range(xscale.size):
        if abs(monodromy[i, j] - (1.0 if i == j else 0.0)) * xscale[j] / xscale[i] > tol:
            return False
    return True


@nb.njit(**INNER)
def held_by_mode(rhs, jac, has_jac, psi, x, mode, p, xscale, held, f, J, xs, f0, f1):
    """Which states the mode holds at (psi, x) (``held`` set to 1): a derivative of zero that
    no state changes, such as a seated or stopped poppet's lift and rate, an actuator's opening
    at a stop or its rate at the rate limit. Such a state is no unknown of the window's start,
    even where the mode changes inside the window and so its row of the monodromy matrix is not
    e_i (a poppet seated at the start that lifts off later: Newton moved its lift as a free
    parameter of the orbit, and found one whose seated poppet leaked through a negative area)."""
    c, s = math.cos(psi), math.sin(psi)
    rhs(psi, c, s, x, mode, p, f)
    jacobian_at(rhs, jac, has_jac, psi, c, s, x, mode, p, J, xs, f0, f1, xscale)
    for i in range(x.size):
        held[i] = 1 if f[i] == 0.0 else 0
        for j in range(x.size):
            if J[i, j] != 0.0:
                held[i] = 0
                break


@nb.njit(**ALLOCATING)
def newton_step(monodromy, gap, inv_residual, inv_grad, xscale, inv_scale, held):
    """The Newton step dx of the window map: (M - I) dx = -G with the invariants'
    linearisation C dx = -r appended, in scaled variables, by least squares (M - I is
    singular along a conserved quantity; the invariant rows fix that direction). States
    ``held`` (nonzero) by their mode over the whole window are not unknowns: their step is 0."""
    n = gap.size
    m = inv_residual.size
    system = np.zeros((n + m, n))
    rhs = np.zeros(n + m)
    for i in range(n):
        for j in range(n):
            if held[j] == 0:
                system[i, j] = (monodromy[i, j] - (1.0 if i == j else 0.0)) * xscale[j] / xscale[i]
        rhs[i] = -gap[i] / xscale[i]
    for i in range(m):
        for j in range(n):
            if held[j] == 0:
                system[n + i, j] = inv_grad[i, j] * xscale[j] / inv_scale[i]
        rhs[n + i] = -inv_residual[i] / inv_scale[i]
    solution = lstsq_small(system, rhs)
    step = np.zeros(n)
    for j in range(n):
        if held[j] == 0:
            step[j] = solution[j] * xscale[j]
    return step


@nb.njit(**INNER)
def _invariants_at(invariants, psi, x, mode, p, xscale, r, grad, work, r2):
    c, s = math.cos(psi), math.sin(psi)
    invariants(psi, c, s, x, mode, p, r)
    n = x.size
    for j in range(n):
        for i in range(n):
            work[i] = x[i]
        h = 1e-7 * max(abs(x[j]), xscale[j])
        work[j] = x[j] + h
        invariants(psi, c, s, work, mode, p, r2)
        for i in range(r.size):
            grad[i, j] = r2[i]
        work[j] = x[j] - h
        invariants(psi, c, s, work, mode, p, r2)
        for i in range(r.size):
            grad[i, j] = (grad[i, j] - r2[i]) / (2.0 * h)


@nb.njit(**ALLOCATING)
def _scaled_gradient(grad, xscale, inv_scale):
    """The invariants' gradient in scaled variables: d(r_a / inv_scale_a) / d(x_j / xscale_j)."""
    out = np.zeros(grad.shape)
    for a in range(grad.shape[0]):
        for j in range(grad.shape[1]):
            out[a, j] = grad[a, j] * xscale[j] / inv_scale[a]
    return out


@nb.njit(**ALLOCATING)
def _gram(c):
    """c c' of the few invariants' rows."""
    m, n = c.shape
    out = np.zeros((m, m))
    for a in range(m):
        for b in range(m):
            acc = 0.0
            for k in range(n):
                acc += c[a, k] * c[b, k]
            out[a, b] = acc
    return out


@nb.njit(**ALLOCATING)
def conserve_invariants(monodromy, grad_start, grad_end, xscale, inv_scale):
    """Make the monodromy matrix M keep the model's invariants exactly: C1 M = C0, with C0
    and C1 their gradients at the window's start and end, by the least change of M in scaled
    variables, M += C1' (C1 C1')^-1 (C0 - C1 M). The flow keeps each invariant, so the exact
    M does; the integrated one misses it by its error, which the multiplier of the direction
    along the family of orbits (exactly 1: a two-chamber damper's orbit for each total mass)
    shows first. Measured on the two-chamber damper on the rotor: that multiplier came out
    0.91 at rtol 1e-4 and 0.98 at 1e-6, and Newton converged linearly there (five to six
    windows), against the invariant rows appended to its step."""
    n = xscale.size
    m = inv_scale.size
    c0 = _scaled_gradient(grad_start, xscale, inv_scale)
    c1 = _scaled_gradient(grad_end, xscale, inv_scale)
    scaled = np.zeros((n, n))
    for i in range(n):
        for j in range(n):
            scaled[i, j] = monodromy[i, j] * xscale[j] / xscale[i]
    gram = _gram(c1)
    work = np.zeros((m, m))
    column = np.zeros(m)
    for j in range(n):
        for a in range(m):
            acc = c0[a, j]
            for k in range(n):
                acc -= c1[a, k] * scaled[k, j]
            column[a] = acc
        for a in range(m):
            for b in range(m):
                work[a, b] = gram[a, b]
        z = lstsq_small(work, column)
        for i in range(n):
            acc = 0.0
            for a in range(m):
                acc += c1[a, i] * z[a]
            monodromy[i, j] += acc * xscale[i] / xscale[j]


@nb.njit(**ALLOCATING)
def remove_drift(gap, end_values, start_values, grad_end, xscale, inv_scale):
    """The periodicity gap without the integrator's drift off the invariants over the window:
    the window's end moved back, by the least change in scaled variables, to the invariants'
    values at its start (the flow keeps them; a drift no Newton step can remove, since the
    invariants' gradient is a left null vector of M - I). See
    :func:`semidamp.solvers.shooting.project_onto_invariants`."""
    n = xscale.size
    m = inv_scale.size
    c = _scaled_gradient(grad_end, xscale, inv_scale)
    gram = _gram(c)
    drift = np.zeros(m)
    for a in range(m):
        drift[a] = (end_values[a] - start_values[a]) / inv_scale[a]
    z = lstsq_small(gram, drift)
    for j in range(n):
        acc = 0.0
        for a in range(m):
            acc += c[a, j] * z[a]
        gap[j] -= acc * xscale[j]


#: Halvings of a Newton step that would leave the model's domain before the window is
#: given up (a step of one state scale halved 30 times is a billionth of it).
MAX_HALVINGS = 30


@nb.njit(**INNER)
def outside(switches, psi, x, mode, p, sw_kind, g):
    """The first FAIL switch at or below zero at (psi, x, mode), or -1.

    A FAIL switch marks the edge of the model's domain (a chamber pressure at its floor, a
    stroke that empties a chamber); the integrators catch a crossing of it inside a window,
    but not a window that starts beyond it. Measured: on a blade with a nearly closed valve
    Newton's steps of one state scale (72 MPa there) took both chambers of the two-chamber
    damper below zero absolute, where the air-laden modulus vanishes and the pressures stand
    still, and it converged on that spurious orbit (-190 Pa all round the cycle)."""
    if sw_kind.size == 0:
        return -1
    switches(psi, math.cos(psi), math.sin(psi), x, mode, p, g)
    for k in range(sw_kind.size):
        if sw_kind[k] == FAIL and not g[k] > 0.0:  # (a NaN is outside too)
            return k
    return -1


@nb.njit(**INNER)
def step_inside(switches, psi, x, step, mode, p, sw_kind, g):
    """x += step, the step halved until x stays inside the model's domain (see
    :func:`outside`). Returns the FAIL switch still at or below zero after MAX_HALVINGS, or -1."""
    for i in range(x.size):
        x[i] += step[i]
    k = outside(switches, psi, x, mode, p, sw_kind, g)
    halvings = 0
    while k >= 0 and halvings < MAX_HALVINGS:
        for i in range(x.size):
            step[i] *= 0.5
            x[i] -= step[i]
        halvings += 1
        k = outside(switches, psi, x, mode, p, sw_kind, g)
    return k


@nb.njit(**ALLOCATING)
def solve_one(integrate, rhs, jac, signals, switches, transition, invariants, both, p, x0, mode0, kinks, pi, pf,
              xscale, harm, integ, ext, sig_scale, sw_kind, sw_scale, inv_scale, x_out, mode_out, monodromy, quad,
              extremes, out, counters):
    """The periodic orbit of one model by a run-in and Newton shooting on one window.

    The run-in integrates from the guess (x0, mode0) at psi = 0 to the first crossing of
    switch ``pi[PI_RUN_IN]`` (a sqrt-law crossing, which wipes out a transient; -1: none).
    The window [psi_w, psi_w + 2 pi] that starts there is integrated with the variational
    equation; Newton's method on its periodicity residual (with the model's invariants)
    converges in one or two windows on a damper. ``x_out``/``mode_out`` receive the orbit
    at psi = 0, ``monodromy`` the window's monodromy matrix (its eigenvalues are the
    Floquet multipliers), ``quad`` and ``extremes`` the last window's quadratures and
    extremes, ``out`` the OUT_* numbers.
    """
    n = x0.size
    rtol = pf[PF_RTOL]
    tolerance = pf[PF_TOLERANCE]
    atol = rtol * xscale
    sig_tol = rtol * sig_scale
    sw_tol = 1e-3 * rtol * sw_scale
    ci = np.zeros(N_CI, dtype=np.int64)
    ci[CI_ORDERS] = pi[PI_ORDERS]
    ci[CI_HAS_JAC] = pi[PI_HAS_JAC]
    ci[CI_MAX_STEPS] = pi[PI_MAX_STEPS]
    ci[CI_MAX_EVENTS] = pi[PI_MAX_EVENTS]
    ci[CI_BOTH] = pi[PI_BOTH]
    cf = np.zeros(N_CF)
    cf[CF_RTOL] = rtol
    cf[CF_H0] = 1e-2
    info = np.zeros(N_INFO)
    empty_i = np.zeros(0, dtype=np.int64)
    no_grid = np.zeros(0)
    no_grid_x = np.zeros((0, n))
    no_grid_m = np.zeros((0, mode0.size), dtype=np.int64)
    no_grid_s = np.zeros((0, sig_scale.size))
    dummy_quad = np.zeros(1)
    dummy_ext = np.zeros((1, 4))
    phi = identity(n)
    x = x0.copy()
    mode = mode0.copy()
    nfev = 0
    njev = 0
    events = 0
    g_domain = np.zeros(max(sw_kind.size, 1))
    beyond = outside(switches, 0.0, x, mode, p, sw_kind, g_domain)
    if beyond >= 0:  # a guess outside the model's domain
        out[OUT_STATUS] = FAILED_SWITCH
        out[OUT_SWITCH] = beyond
        out[OUT_FAIL_PSI] = 0.0
        out[OUT_RESIDUAL] = math.inf
        return
    # ---------------------------------------------------------------------- run-in
    psi_w = 0.0
    run_in = pi[PI_RUN_IN]
    if run_in >= 0:
        ci[CI_STOP_SWITCH] = run_in
        ci[CI_VARIATIONAL] = 0
        if pi[PI_RUN_IN_DECAY] != 0:
            # the run-in may end before the crossing once the fastest dynamics have damped the
            # guess's transient to a hundredth of the tolerance: the approach to a crossing is
            # the costliest part of a period (the steps at DOP853's stability limit)
            cf[CF_DECAY] = math.log(100.0 / tolerance)
            # and a start there is not landed on Δp = 0, so the run-in's own error shows in the
            # first window's periodicity residual: at rtol it was 1.1-1.8 x the tolerance on 3
            # of the 32 paper cases (a second window each); at 0.3 rtol none, for 1-2 % more
            # evaluations at rtol 1e-6 to 1e-10 and 7 % fewer at 1e-4 (DOP853 only: Radau does
            # not read CF_DECAY and keeps the crossing)
            cf[CF_RTOL] = 0.3 * rtol
        run_atol = cf[CF_RTOL] * xscale
        stops = np.empty(kinks.size + 1)
        for i in range(kinks.size):  # a loop: a slice assignment brings shape-checking code
            stops[i] = kinks[i]
        stops[kinks.size] = TWO_PI
        integrate(rhs, jac, signals, switches, transition, both, p, x, mode, 0.0, stops, ci, cf, run_atol, empty_i,
                  empty_i, empty_i, sig_tol, sw_kind, sw_tol, dummy_quad, dummy_ext, phi, no_grid, no_grid_x,
                  no_grid_m, no_grid_s, info, counters)
        nfev += int(info[INFO_NFEV])
        events += int(info[INFO_EVENTS])
        cf[CF_H0] = info[INFO_H]
        cf[CF_RTOL] = rtol
        if info[INFO_STATUS] != OK:
            out[OUT_STATUS] = info[INFO_STATUS]
            out[OUT_SWITCH] = info[INFO_SWITCH]
            out[OUT_FAIL_PSI] = info[INFO_FAIL_PSI]
            out[OUT_NFEV] = nfev
            out[OUT_RESIDUAL] = math.inf
            return
        psi_w = info[INFO_PSI]
        if psi_w >= TWO_PI:
            psi_w = 0.0
        cf[CF_DECAY] = 0.0
    # ---------------------------------------------------------------------- Newton on the window
    stops = window_stops(kinks, psi_w)
    grid = np.array([TWO_PI])
    grid_x = np.zeros((1, n))
    grid_m = np.zeros((1, mode0.size), dtype=np.int64)
    grid_s = np.zeros((1, sig_scale.size))
    ci[CI_STOP_SWITCH] = -1
    ci[CI_VARIATIONAL] = 1
    n_inv = inv_scale.size
    inv_r = np.zeros(n_inv)
    inv_r2 = np.zeros(n_inv)
    inv_grad = np.zeros((n_inv, n))
    inv_r_end = np.zeros(n_inv)
    inv_grad_end = np.zeros((n_inv, n))
    work = np.zeros(n)
    xw = np.zeros(n)
    work_gap = np.zeros(n)
    held = np.zeros(n, dtype=np.int64)
    held_at_start = np.zeros(n, dtype=np.int64)
    f_start = np.zeros(n)
    jac_start = np.zeros((n, n))
    f_plus = np.zeros(n)
    f_minus = np.zeros(n)
    mw = mode.copy()
    residual = math.inf
    iterations = 0
    status = OK
    polish = True
    best = math.inf
    stalls = 0
    max_iterations = pi[PI_MAX_ITERATIONS]
    while iterations < max_iterations:
        beyond = outside(switches, psi_w, x, mode, p, sw_kind, g_domain)
        if beyond >= 0:  # Newton could not keep the window's start inside the domain
            status = FAILED_SWITCH
            out[OUT_SWITCH] = beyond
            out[OUT_FAIL_PSI] = psi_w
            break
        iterations += 1
        held_by_mode(rhs, jac, pi[PI_HAS_JAC] != 0, psi_w, x, mode, p, xscale, held_at_start, f_start, jac_start,
                     work, f_plus, f_minus)
        for i in range(n):
            xw[i] = x[i]
            for j in range(n):
                phi[i, j] = 1.0 if i == j else 0.0
        for i in range(mode.size):
            mw[i] = mode[i]
        integrate(rhs, jac, signals, switches, transition, both, p, xw, mw, psi_w, stops, ci, cf, atol, harm, integ,
                  ext, sig_tol, sw_kind, sw_tol, quad, extremes, phi, grid, grid_x, grid_m, grid_s, info, counters)
        nfev += int(info[INFO_NFEV])
        njev += int(info[INFO_NJEV])
        events = int(info[INFO_EVENTS])  # of the last period: its mode changes and landings
        status = int(info[INFO_STATUS])
        if status != OK:
            out[OUT_SWITCH] = info[INFO_SWITCH]
            out[OUT_FAIL_PSI] = info[INFO_FAIL_PSI]
            break
        for i in range(n):
            for j in range(n):
                monodromy[i, j] = phi[i, j]
        if n_inv > 0:
            _invariants_at(invariants, psi_w + TWO_PI, xw, mw, p, xscale, inv_r_end, inv_grad_end, work, inv_r2)
            _invariants_at(invariants, psi_w, x, mode, p, xscale, inv_r, inv_grad, work, inv_r2)
            conserve_invariants(monodromy, inv_grad, inv_grad_end, xscale, inv_scale)
        gap = work_gap
        for i in range(n):
            gap[i] = xw[i] - x[i]
        if n_inv > 0:
            remove_drift(gap, inv_r_end, inv_r, inv_grad_end, xscale, inv_scale)
        residual = 0.0
        for i in range(n):
            residual = max(residual, abs(gap[i]) / xscale[i])
        if n_inv > 0:
            for i in range(n_inv):
                residual = max(residual, abs(inv_r[i]) / inv_scale[i])
        for i in range(n):
            held[i] = 1 if held_at_start[i] != 0 or held_state(monodromy, xscale, i, 1e-12) else 0
        step = newton_step(monodromy, gap, inv_r, inv_grad, xscale, inv_scale, held)
        distance = 0.0  # Newton's estimate of the distance to the orbit
        for i in range(n):
            distance = max(distance, abs(step[i]) / xscale[i])
        if residual <= tolerance:
            if polish and distance > tolerance and iterations < max_iterations:
                # A weakly contracting map (a multiplier near 1) is farther from its orbit
                # than its residual says, residual / (1 - mu): one more window from the
                # Newton update removes that defect.
                polish = False
                step_inside(switches, psi_w, x, step, mode, p, sw_kind, g_domain)
                continue
            break
        # Newton converges quadratically down to the integrator's noise (the period's map
        # is smooth only to about rtol): a residual that stops falling has reached it
        if residual < 0.5 * best or residual > 1e3 * tolerance:
            best = min(best, residual)
            stalls = 0
        else:
            stalls += 1
            if stalls >= 3:
                status = STALLED
                break
        limit = 0.0
        for i in range(n):
            limit = max(limit, abs(step[i]) / xscale[i])
        if limit > 1.0:  # far from the orbit Newton may overshoot: at most one scale a step
            for i in range(n):
                step[i] /= limit
        for i in range(mode.size):
            mode[i] = mw[i]
        step_inside(switches, psi_w, x, step, mode, p, sw_kind, g_domain)
        # the start takes the window end's mode, and so what that mode holds takes the end's
        # value (the one its mode gave it: a poppet seated at the end is on its seat), not the
        # Newton update of a state that was free where the last window started
        held_by_mode(rhs, jac, pi[PI_HAS_JAC] != 0, psi_w, x, mode, p, xscale, held_at_start, f_start, jac_start,
                     work, f_plus, f_minus)
        for i in range(n):
            if held_at_start[i] != 0:
                x[i] = xw[i]
        cf[CF_H0] = info[INFO_H]
    if status == OK and residual > tolerance:
        status = NOT_CONVERGED
    for i in range(n):
        x_out[i] = grid_x[0, i] if psi_w > 0.0 else xw[i]
    for i in range(mode.size):
        mode_out[i] = grid_m[0, i] if psi_w > 0.0 else mw[i]
    out[OUT_ITERATIONS] = iterations
    out[OUT_RESIDUAL] = residual
    out[OUT_NFEV] = nfev
    out[OUT_STATUS] = status
    out[OUT_PSI_W] = psi_w
    out[OUT_EVENTS] = events
    out[OUT_NJEV] = njev


_ONE = types.void(I64, V, V, I64, V, I64, V, V, I64, I64, I64, V, I64, V, V, V, I64, M2, V, M2, V, I64)


@nb.njit(**JIT)
def _solve_one_at(fns, p, x0, mode0, kinks, pi, pf, xscale, harm, integ, ext, sig_scale, sw_kind, sw_scale,
                  inv_scale, x_out, mode_out, monodromy, quad, extremes, out, counters):
    """:func:`solve_one` with its functions given by their addresses ``fns``."""
    solve_one(integrate_from_addresses(fns[0], fns[1]), rhs_from_addresses(fns[2], fns[3]),
              jacobian_from_addresses(fns[4], fns[5]), rhs_from_addresses(fns[6], fns[7]),
              rhs_from_addresses(fns[8], fns[9]), transition_from_addresses(fns[10], fns[11]),
              rhs_from_addresses(fns[12], fns[13]), rhs_from_addresses(fns[14], fns[15]), p, x0, mode0, kinks, pi, pf,
              xscale, harm, integ, ext, sig_scale, sw_kind, sw_scale, inv_scale, x_out, mode_out, monodromy, quad,
              extremes, out, counters)


I2 = types.int64[:, ::1]
_BATCH = types.void(I64, M2, M2, I2, M2, I64, I64, V, M2, I64, I64, I64, M2, I64, M2, M2, M2, I2, M3, M2, M3, M2, I2,
                    types.int64)


@nb.njit(parallel=True, **JIT)
def _solve_batch(fns, P, X0, MODE0, KINKS, n_kinks, pi, pf, XSCALE, harm, integ, ext, SIG_SCALE, sw_kind, SW_SCALE,
                 INV_SCALE, X_OUT, MODE_OUT, MONODROMY, QUAD, EXTREMES, OUT, COUNTERS, chunk):
    """:func:`solve_one` for every row of P (one case a row), in parallel over all cores
    without the GIL. Rows are independent: results do not depend on their order or on the
    number of threads. ``chunk`` rows go to a thread at a time."""
    integrate = integrate_from_addresses(fns[0], fns[1])
    rhs = rhs_from_addresses(fns[2], fns[3])
    jac = jacobian_from_addresses(fns[4], fns[5])
    signals = rhs_from_addresses(fns[6], fns[7])
    switches = rhs_from_addresses(fns[8], fns[9])
    transition = transition_from_addresses(fns[10], fns[11])
    invariants = rhs_from_addresses(fns[12], fns[13])
    both = rhs_from_addresses(fns[14], fns[15])
    n_cases = P.shape[0]
    n_chunks = (n_cases + chunk - 1) // chunk
    for c in nb.prange(n_chunks):
        for row in range(c * chunk, min((c + 1) * chunk, n_cases)):
            kinks = KINKS[row, : n_kinks[row]].copy()
            solve_one(integrate, rhs, jac, signals, switches, transition, invariants, both, P[row], X0[row], MODE0[row],
                      kinks, pi, pf, XSCALE[row], harm, integ, ext, SIG_SCALE[row], sw_kind, SW_SCALE[row],
                      INV_SCALE[row],
                      X_OUT[row], MODE_OUT[row], MONODROMY[row], QUAD[row], EXTREMES[row], OUT[row], COUNTERS[row])


_SAMPLE = types.void(I64, V, V, I64, V, V, I64, V, V, I64, I64, I64, V, I64, V, M2, types.int64[:, ::1], M2, V, I64)


@nb.njit(**JIT)
def _sample(fns, p, x0, mode0, kinks, grid, pi, pf, xscale, harm, integ, ext, sig_scale, sw_kind, sw_scale, grid_x,
            grid_mode, grid_sig, info, counters):
    """States, modes and signals of the orbit through (x0, mode0) at psi = 0, at sorted
    azimuths ``grid`` in [0, 2 pi] (the stops are the kinks, the grid and 2 pi)."""
    integrate = integrate_from_addresses(fns[0], fns[1])
    rhs = rhs_from_addresses(fns[2], fns[3])
    jac = jacobian_from_addresses(fns[4], fns[5])
    signals = rhs_from_addresses(fns[6], fns[7])
    switches = rhs_from_addresses(fns[8], fns[9])
    transition = transition_from_addresses(fns[10], fns[11])
    both = rhs_from_addresses(fns[14], fns[15])
    n = x0.size
    rtol = pf[PF_RTOL]
    ci = np.zeros(N_CI, dtype=np.int64)
    ci[CI_ORDERS] = 0
    ci[CI_HAS_JAC] = pi[PI_HAS_JAC]
    ci[CI_STOP_SWITCH] = -1
    ci[CI_MAX_EVENTS] = pi[PI_MAX_EVENTS]
    cf = np.zeros(N_CF)
    cf[CF_RTOL] = rtol
    cf[CF_H0] = 1e-2
    inner = grid[(grid > 0.0) & (grid < TWO_PI)]
    stops = np.unique(np.concatenate((kinks, inner, np.array([TWO_PI]))))
    # every stop ends a step: the period's step budget, and one step more for each stop (a grid
    # of 2e5 azimuths on a period of 2e4 steps ran out of steps 2 degrees short of its end)
    ci[CI_MAX_STEPS] = pi[PI_MAX_STEPS] + stops.size
    x = x0.copy()
    mode = mode0.copy()
    empty = np.zeros(0, dtype=np.int64)
    phi = identity(n)
    integrate(rhs, jac, signals, switches, transition, both, p, x, mode, 0.0, stops, ci, cf, rtol * xscale, empty,
              empty, empty, rtol * sig_scale, sw_kind, 1e-3 * rtol * sw_scale, np.zeros(1), np.zeros((1, 4)), phi, grid,
              grid_x, grid_mode, grid_sig, info, counters)
    _ = harm, integ, ext


class _Lazy:
    """A compiled entry point with one explicit signature, compiled (or loaded from the
    cache) on first use rather than at import: ``semidamp solve`` never pays for the batch
    solver, and ``import semidamp`` stays light. The signature's first-class function
    types let every model's kernels share the one compiled solver."""

    def __init__(self, dispatcher, signature) -> None:
        self.dispatcher = dispatcher
        self.signature = signature
        self.ready = False

    def __call__(self, kernels, *args, stiff: bool = False):
        """Run the entry point on the model's ``kernels`` (a
        :class:`~semidamp.models.kernels.Kernels`) with the explicit integrator, or with
        Radau when ``stiff``."""
        if not self.ready:
            start_background_compile()
            kernels.addresses()
            with COMPILE_LOCK:
                if not self.ready:
                    compile_for(self.dispatcher, self.signature)
                    self.ready = True
        return self.dispatcher(function_addresses(kernels, stiff), *args)


_INTEGRATORS: dict[bool, tuple[int, int]] = {}


def function_addresses(kernels, stiff: bool) -> np.ndarray:
    """The ``fns`` array of the entry points: the integrator's addresses, then the kernels'."""
    own = kernels.addresses()  # first: on a cold cache they compile while the child compiles the integrator
    if stiff not in _INTEGRATORS:
        from semidamp.models.kernels import function_addresses as addresses
        from semidamp.solvers.integrator import INTEGRATE_SIGNATURE

        if stiff:
            from semidamp.solvers.radau import compiled_integrate_radau

            _INTEGRATORS[stiff] = addresses(compiled_integrate_radau(), INTEGRATE_SIGNATURE)
        else:
            _INTEGRATORS[stiff] = addresses(compiled_integrate(), INTEGRATE_SIGNATURE)
    return np.concatenate((np.array(_INTEGRATORS[stiff], dtype=np.int64), own))


#: The periodic orbit of one model by a run-in and Newton shooting on one window (see
#: :func:`solve_one`).
solve_periodic = _Lazy(_solve_one_at, _ONE)
solve_batch = _Lazy(_solve_batch, _BATCH)
sample = _Lazy(_sample, _SAMPLE)

__all__ = ["N_OUT", "N_PF", "N_PI", "OUT_EVENTS", "OUT_FAIL_PSI", "OUT_ITERATIONS", "OUT_NFEV", "OUT_NJEV",
           "OUT_PSI_W", "OUT_RESIDUAL", "OUT_STATUS", "OUT_SWITCH", "PF_RTOL", "PF_TOLERANCE", "PI_HAS_JAC",
           "PI_MAX_EVENTS", "PI_MAX_ITERATIONS", "PI_MAX_STEPS", "PI_ORDERS", "PI_RUN_IN", "INFO_PSI", "INFO_STATUS",
           "sample", "solve_batch", "solve_periodic", "window_stops"]
