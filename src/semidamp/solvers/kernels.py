"""Compiled (Numba) kernels of the fast periodic solver for the single-state damper.

One period of Eq. 16 is integrated with the DOP853 tableau of SciPy (the same
coefficients and error norm as ``solve_ivp(method="DOP853")``), with

- every step that would cross dp = 0 shortened by secant iteration so that it ends on
  the crossing, where the sqrt law's slope is infinite (the step control then sees the
  non-smooth point instead of stepping over it);
- steps ending on every kink of the activity;
- cycle integrals (force harmonics, W_PC, the two energy terms) carried as quadrature
  states through the same stages, so they have the method's order without a dense output;
- the log of the monodromy d phi/d x0 as one more quadrature, for Newton shooting;
- the extremes of the force found by shortening a step to end where d dp/d psi = 0.

The model is packed by :mod:`semidamp.solvers.compiled` into flat arrays:

``geo``   [A_P, V01, V02, beta0, Omega, 1/beta0, 1/Omega]
``exc``   kind 0 (Fourier): [mean, n, c_1..c_n, s_1..s_n]; kind 1 (periodic spline):
          [n, psi_0, breaks (n+1), c3 (n), c2 (n), c1 (n), c0 (n)]
``act``   [kind, ratio, lower, upper, ...]: kind 0 constant [level]; 1 piecewise
          [n, knots (n), values (n)]; 2 Fourier [n, c (n), s (n)]
``elem``  one row per restrictor element: [kind, branch, p0, p1, p2, p3, p4, p5]
``terms`` rational-law terms [d, k] and pseudosection tables, addressed from ``elem``
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from scipy.integrate._ivp import dop853_coefficients as _dop

TWO_PI = 2.0 * math.pi

N_STAGES = _dop.N_STAGES
A_TABLE = np.ascontiguousarray(_dop.A[:N_STAGES, :N_STAGES])
B_TABLE = np.ascontiguousarray(_dop.B)
C_TABLE = np.ascontiguousarray(_dop.C[:N_STAGES])
E3_TABLE = np.ascontiguousarray(_dop.E3)
E5_TABLE = np.ascontiguousarray(_dop.E5)

SAFETY = 0.9
MIN_FACTOR = 0.2
MAX_FACTOR = 10.0
ERROR_EXPONENT = -1.0 / 8.0  # DOP853's error estimator is of order 7
PI_BETA = 0.04

# element kinds
QUADRATIC, PSEUDOSECTION, POLYNOMIAL, RATIONAL, RELIEF = 0, 1, 2, 3, 4
# status codes
OK, STEP_TOO_SMALL, TOO_MANY_STEPS, NOT_FINITE = 0, 1, 2, 3

#: Numba-level inlining (inline="always") of the hot helpers would save ~25 % of run
#: time but triples the first compilation; LLVM inlines what it finds cheap anyway.
JIT = {"nogil": True, "cache": True, "fastmath": False, "error_model": "numpy"}


@nb.njit(**JIT)
def _power(base, exponent):
    """base**exponent, without a call to pow for the exponents the packing uses."""
    if exponent == 0.0:
        return 1.0
    if exponent == 1.0:
        return base
    if exponent == -1.0:
        return 1.0 / base
    if exponent == -2.0:
        return 1.0 / (base * base)
    if exponent == -3.0:
        return 1.0 / (base * base * base)
    if exponent == -4.0:
        b2 = base * base
        return 1.0 / (b2 * b2)
    return base**exponent


# ----------------------------------------------------------------------------- inputs
@nb.njit(**JIT)
def excitation(psi, c1, s1, exc_kind, exc):
    """(y_P in m, dy_P/dpsi in m/rad); c1, s1 = cos psi, sin psi."""
    if exc_kind == 0:
        n = int(exc[1])
        y = exc[0]
        rate = 0.0
        ck, sk = 1.0, 0.0
        for k in range(1, n + 1):
            ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
            a = exc[1 + k]
            b = exc[1 + n + k]
            y += a * ck + b * sk
            rate += k * (b * ck - a * sk)
        return y, rate
    n = int(exc[0])
    psi0 = exc[1]
    t = psi0 + ((psi - psi0) % TWO_PI)
    breaks = exc[2 : 3 + n]
    j = np.searchsorted(breaks, t, side="right") - 1
    if j < 0:
        j = 0
    if j > n - 1:
        j = n - 1
    dx = t - breaks[j]
    base = 3 + n
    c3 = exc[base + j]
    c2 = exc[base + n + j]
    c1 = exc[base + 2 * n + j]
    c0 = exc[base + 3 * n + j]
    y = ((c3 * dx + c2) * dx + c1) * dx + c0
    rate = (3.0 * c3 * dx + 2.0 * c2) * dx + c1
    return y, rate


@nb.njit(**JIT)
def activity(psi, c1, s1, act):
    """Scale of the active parameter relative to its reference: ratio * clip(p_bar)."""
    kind = int(act[0])
    if kind == 0:
        value = act[4]
    elif kind == 1:
        n = int(act[4])
        knots = act[5 : 5 + n]
        values = act[5 + n : 5 + 2 * n]
        t = psi % TWO_PI
        j = np.searchsorted(knots, t, side="right") - 1
        if j < 0:
            j = 0
        if j > n - 2:
            j = n - 2
        s = (t - knots[j]) / (knots[j + 1] - knots[j])
        value = 1.0 + values[j] + (values[j + 1] - values[j]) * s * s * (3.0 - 2.0 * s)
    else:
        n = int(act[4])
        value = 1.0
        ck, sk = 1.0, 0.0
        for k in range(1, n + 1):
            ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
            value += act[4 + k] * ck + act[4 + n + k] * sk
    if value < act[2]:
        value = act[2]
    if value > act[3]:
        value = act[3]
    return act[1] * value


# ----------------------------------------------------------------------------- restrictors
@nb.njit(**JIT)
def pchip_value(u, terms, offset, n):
    """Piecewise cubic (PCHIP coefficients, highest power first) at u."""
    breaks = terms[offset : offset + n + 1]
    j = np.searchsorted(breaks, u, side="right") - 1
    if j < 0:
        j = 0
    if j > n - 1:
        j = n - 1
    dx = u - breaks[j]
    base = offset + n + 1
    c3 = terms[base + j]
    c2 = terms[base + n + j]
    c1 = terms[base + 2 * n + j]
    c0 = terms[base + 3 * n + j]
    return ((c3 * dx + c2) * dx + c1) * dx + c0


@nb.njit(**JIT)
def element_drop(elem, e, terms, scale, q):
    """(pressure drop in Pa, d drop/dQ) of an invertible element at flow q >= 0."""
    kind = int(elem[e, 0])
    if kind == QUADRATIC:
        d1 = elem[e, 2] * _power(scale, elem[e, 4])
        d2 = elem[e, 3] * _power(scale, elem[e, 5])
        return d1 * q + d2 * q * q, d1 + 2.0 * d2 * q
    if kind == PSEUDOSECTION:
        section = pchip_value(elem[e, 2] * _power(scale, elem[e, 3]), terms, int(elem[e, 4]), int(elem[e, 5]))
        inv = 1.0 / (section * section)
        return q * q * inv, 2.0 * q * inv
    if kind == POLYNOMIAL:
        qe = elem[e, 2] * _power(scale, elem[e, 4])
        alpha = elem[e, 3]
        if q == 0.0:
            return 0.0, (qe if alpha == 1.0 else (0.0 if alpha > 1.0 else math.inf))
        return qe * q**alpha, qe * alpha * q ** (alpha - 1.0)
    # RATIONAL
    factor = _power(scale, elem[e, 4])
    offset = int(elem[e, 2])
    drop = 0.0
    slope = 0.0
    for j in range(int(elem[e, 3])):
        d = terms[offset + 2 * j] * factor
        k = terms[offset + 2 * j + 1]
        if q == 0.0:
            if k == 1.0:
                slope += d
            elif k < 1.0:
                slope = math.inf
            continue
        drop += d * q**k
        slope += d * k * q ** (k - 1.0)
    return drop, slope


@nb.njit(**JIT)
def element_flow(elem, e, terms, scale, m):
    """Closed-form (flow, dflow/d dp) of one element at pressure drop m >= 0, or (-1, 0)."""
    kind = int(elem[e, 0])
    if kind == QUADRATIC:
        d1 = elem[e, 2] * _power(scale, elem[e, 4])
        d2 = elem[e, 3] * _power(scale, elem[e, 5])
        if d1 == 0.0:
            if m == 0.0:
                return 0.0, math.inf
            q = math.sqrt(m / d2)
        else:
            q = 2.0 * m / (d1 + math.sqrt(d1 * d1 + 4.0 * d2 * m))
        return q, 1.0 / (d1 + 2.0 * d2 * q)
    if kind == PSEUDOSECTION:
        section = pchip_value(elem[e, 2] * _power(scale, elem[e, 3]), terms, int(elem[e, 4]), int(elem[e, 5]))
        if m == 0.0:
            return 0.0, math.inf
        root = math.sqrt(m)
        return section * root, section / (2.0 * root)
    if kind == POLYNOMIAL:
        qe = elem[e, 2] * _power(scale, elem[e, 4])
        inv = 1.0 / elem[e, 3]
        if m == 0.0:
            return 0.0, (1.0 / qe if elem[e, 3] == 1.0 else (math.inf if elem[e, 3] > 1.0 else 0.0))
        q = (m / qe) ** inv
        return q, inv * q / m
    if kind == RELIEF:
        area_max, crack, full, k = elem[e, 2], elem[e, 3], elem[e, 4], elem[e, 5]
        if m <= crack:
            return 0.0, 0.0
        frac = (m - crack) / (full - crack)
        root = math.sqrt(m)
        if frac >= 1.0:
            return k * area_max * root, k * area_max / (2.0 * root)
        return k * area_max * frac * root, k * area_max * (frac / (2.0 * root) + root / (full - crack))
    return -1.0, 0.0


@nb.njit(**JIT)
def branch_flow(elem, first, last, terms, scale, m):
    """Flow through elements first..last-1 in series at total drop m >= 0 (Newton)."""
    if last - first == 1:
        q, dq = element_flow(elem, first, terms, scale, m)
        if q >= 0.0:
            return q, dq
    if m == 0.0:
        slope = 0.0
        for e in range(first, last):
            slope += element_drop(elem, e, terms, scale, 0.0)[1]
        return 0.0, 1.0 / slope
    # Bracket: every element alone passes at least the series flow at the full drop.
    hi = math.inf
    for e in range(first, last):
        q, _ = element_flow(elem, e, terms, scale, m)
        if q >= 0.0 and q < hi:
            hi = q
    if not math.isfinite(hi):
        hi = 1.0
        while True:
            drop = 0.0
            for e in range(first, last):
                drop += element_drop(elem, e, terms, scale, hi)[0]
            if drop >= m:
                break
            hi *= 4.0
    lo = 0.0
    q = hi
    slope = 1.0
    for _ in range(100):
        drop = 0.0
        slope = 0.0
        for e in range(first, last):
            d, s = element_drop(elem, e, terms, scale, q)
            drop += d
            slope += s
        g = drop - m
        if g > 0.0:
            hi = q
        else:
            lo = q
        if abs(g) <= 1e-15 * m:
            break
        step = q - g / slope if slope > 0.0 and math.isfinite(slope) else -1.0
        q = step if lo < step < hi else 0.5 * (lo + hi)
        if hi - lo <= 1e-16 * hi:
            break
    return q, 1.0 / slope


@nb.njit(**JIT)
def valve_flow(dp, scale, elem, branch_start, terms):
    """(Q_V in m^3/s, dQ_V/d dp) of the network: branches in parallel, elements in series."""
    m = abs(dp)
    total = 0.0
    slope = 0.0
    for b in range(branch_start.size - 1):
        first, last = branch_start[b], branch_start[b + 1]
        q, dq = element_flow(elem, first, terms, scale, m) if last - first == 1 else (-1.0, 0.0)
        if q < 0.0:
            q, dq = branch_flow(elem, first, last, terms, scale, m)
        total += q
        slope += dq
    return (total if dp >= 0.0 else -total), slope


@nb.njit(**JIT)
def rotate(c0, s0, psi0, delta):
    """(cos, sin) of psi0 + delta from c0 = cos psi0, s0 = sin psi0.

    The stages of a step share its start's sine and cosine: for |delta| <= 0.5 the
    rotation by delta uses its Taylor series (truncation below 1e-21), which is several
    times cheaper than two calls to the math library at every stage.
    """
    if abs(delta) > 0.5:
        return math.cos(psi0 + delta), math.sin(psi0 + delta)
    d2 = delta * delta
    cd = 1.0 - d2 / 2.0 * (1.0 - d2 / 12.0 * (1.0 - d2 / 30.0 * (1.0 - d2 / 56.0 * (1.0 - d2 / 90.0 * (
        1.0 - d2 / 132.0 * (1.0 - d2 / 182.0 * (1.0 - d2 / 240.0 * (1.0 - d2 / 306.0))))))))
    sd = delta * (1.0 - d2 / 6.0 * (1.0 - d2 / 20.0 * (1.0 - d2 / 42.0 * (1.0 - d2 / 72.0 * (1.0 - d2 / 110.0 * (
        1.0 - d2 / 156.0 * (1.0 - d2 / 210.0 * (1.0 - d2 / 272.0 * (1.0 - d2 / 342.0)))))))))
    return c0 * cd - s0 * sd, s0 * cd + c0 * sd


@nb.njit(**JIT)
def model_terms(psi, c1, s1, dp, floor, geo, exc_kind, exc, act, elem, branch_start, terms):
    """Everything one stage needs: (d dp/dpsi, d f/d dp, y, dy/dpsi, Q_V, cos psi, sin psi);
    c1, s1 are cos psi and sin psi."""
    area, v01, v02, inv_beta, omega, inv_omega = geo[0], geo[1], geo[2], geo[5], geo[4], geo[6]
    y, rate = excitation(psi, c1, s1, exc_kind, exc)
    v1 = v01 - area * y
    v2 = v02 + area * y
    capacity = (v1 + v2) / (v1 * v2) * inv_beta  # B0 (1/V1 + 1/V2)
    scale = activity(psi, c1, s1, act)
    q_valve, dq = valve_flow(dp, scale, elem, branch_start, terms)
    if abs(dp) < floor:
        # The Jacobian of a sqrt law is infinite at dp = 0: evaluate it a hair away
        # (it only steers Newton's step, through the monodromy).
        dq = valve_flow(floor, scale, elem, branch_start, terms)[1]
    f = capacity * (area * omega * rate - q_valve) * inv_omega
    return f, -capacity * dq * inv_omega, y, rate, q_valve, c1, s1


@nb.njit(**JIT)
def stage_integrands(dp, dfdx, y, rate, q_valve, c1, s1, geo, n_harm, out):
    """Integrands per dpsi of: [cos_0..cos_N, sin_0..sin_N, W_PC, dissipated, stored, ln M]."""
    area, v01, v02, beta, omega = geo[0], geo[1], geo[2], geo[3], geo[4]
    force = area * dp
    ck, sk = 1.0, 0.0
    for k in range(n_harm + 1):
        out[k] = force * ck
        out[n_harm + 1 + k] = force * sk
        ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
    base = 2 * n_harm + 2
    out[base] = force * rate
    out[base + 1] = dp * q_valve / omega
    v1 = v01 - area * y
    v2 = v02 + area * y
    # closed int dp Q_beta dt = closed int dp K d dp = -closed int (dp^2/2) dK, K = beta V1 V2/(V1+V2):
    # an independent quadrature, so W_PC - dissipated - stored measures the solution's error.
    out[base + 2] = -0.5 * dp * dp * beta * area * (v1 - v2) / (v1 + v2) * rate
    # d phi/dx0 = exp(closed int J dpsi). J ~ |dp|^-1/2 is integrable but infinite at a
    # crossing; the sample exactly on it (a step's first stage after a restart) is left
    # out, the other stages see the singularity's integrable part.
    out[base + 3] = dfdx if dp != 0.0 else 0.0


@nb.njit(**JIT)
def dop853_step(psi, x, f0, h, floor, geo, exc_kind, exc, act, elem, branch_start, terms, n_harm,
                stage_f, stage_q):
    """One DOP853 step from (psi, x) with f0 = f(psi, x).

    Returns (x_new, model_terms at the end, err5, err3). ``stage_q[0]`` must hold the
    quadrature integrands at the start; rows 1..12 are filled (row 12 at the end, FSAL).
    """
    stage_f[0] = f0
    c0 = math.cos(psi)
    s0 = math.sin(psi)
    for s in range(1, N_STAGES):
        acc = 0.0
        for j in range(s):
            acc += A_TABLE[s, j] * stage_f[j]
        psi_s = psi + C_TABLE[s] * h
        x_s = x + h * acc
        cs, sn = rotate(c0, s0, psi, C_TABLE[s] * h)
        f, dfdx, y, rate, qv, c1, s1 = model_terms(psi_s, cs, sn, x_s, floor, geo, exc_kind, exc, act, elem,
                                                   branch_start, terms)
        stage_f[s] = f
        stage_integrands(x_s, dfdx, y, rate, qv, c1, s1, geo, n_harm, stage_q[s])
    acc = 0.0
    for j in range(N_STAGES):
        acc += B_TABLE[j] * stage_f[j]
    x_new = x + h * acc
    cs, sn = rotate(c0, s0, psi, h)
    end = model_terms(psi + h, cs, sn, x_new, floor, geo, exc_kind, exc, act, elem, branch_start, terms)
    stage_f[N_STAGES] = end[0]
    stage_integrands(x_new, end[1], end[2], end[3], end[4], end[5], end[6], geo, n_harm, stage_q[N_STAGES])
    err5 = 0.0
    err3 = 0.0
    for j in range(N_STAGES + 1):
        err5 += E5_TABLE[j] * stage_f[j]
        err3 += E3_TABLE[j] * stage_f[j]
    return x_new, end, err5, err3


@nb.njit(**JIT)
def _quadrature_error(h, stage_q, n_control, scale):
    """The DOP853 error norm of the first ``n_control`` quadratures (harmonics, energies),
    per unit step: each step may add at most ``scale * h / (2 pi)`` of error, so the cycle
    integrals are as accurate as the tolerance however fine the harmonics are."""
    worst = 0.0
    unit = scale * abs(h) / TWO_PI
    for i in range(n_control):
        e5 = 0.0
        e3 = 0.0
        for j in range(N_STAGES + 1):
            e5 += E5_TABLE[j] * stage_q[j, i]
            e3 += E3_TABLE[j] * stage_q[j, i]
        e5 /= unit
        e3 /= unit
        e5sq = e5 * e5
        if e5sq == 0.0:
            continue
        value = abs(h) * e5sq / math.sqrt(e5sq + 0.01 * e3 * e3)
        if value > worst:
            worst = value
    return worst


@nb.njit(**JIT)
def _error_norm(h, err5, err3, scale):
    """SciPy's DOP853 error norm for one component."""
    e5 = err5 / scale
    e3 = err3 / scale
    e5sq = e5 * e5
    if e5sq == 0.0 and e3 * e3 == 0.0:
        return 0.0
    return abs(h) * e5sq / math.sqrt(e5sq + 0.01 * e3 * e3)


@nb.njit(**JIT)
def _record(psi, force, extremes):
    if force > extremes[1]:
        extremes[0], extremes[1] = psi, force
    if force < extremes[3]:
        extremes[2], extremes[3] = psi, force


@nb.njit(**JIT)
def _land(psi, x, f, h, end_value, slope, atol, floor, geo, exc_kind, exc, act, elem, branch_start, terms,
          n_harm, stage_f, scratch, extremes):
    """Shorten a DOP853 step from (psi, x) so that it ends where dp (``slope`` false) or
    d dp/dpsi (``slope`` true) is zero; ``end_value`` is that quantity at the full step h.

    Illinois secant on the step length, every trial a full step, so the landing point has
    the method's accuracy. For a slope, each trial's force is recorded into ``extremes``.
    Returns (step length, trials).
    """
    start_value = f if slope else x
    a, va, b, vb = 0.0, start_value, h, end_value
    side = 0
    h_c = h
    trials = 0
    for _ in range(60):
        h_c = b - vb * (b - a) / (vb - va)
        if not (a < h_c < b):
            h_c = 0.5 * (a + b)
        x_c, end, _, _ = dop853_step(psi, x, f, h_c, floor, geo, exc_kind, exc, act, elem, branch_start, terms,
                                     n_harm, stage_f, scratch)
        trials += 1
        value = end[0] if slope else x_c
        if slope:
            _record(psi + h_c, geo[0] * x_c, extremes)
        if value != 0.0 and (value > 0.0) == (start_value > 0.0):
            a, va = h_c, value
            if side == -1:
                vb *= 0.5
            side = -1
        else:
            b, vb = h_c, value
            if side == 1:
                va *= 0.5
            side = 1
        if value == 0.0:
            break
        # a crossing must land within 1e-3 atol; an extremum within 1e-7 rad, since a
        # location error d costs only F'' d^2 / 2 in the extreme value
        if (not slope and (abs(x_c) <= 1e-3 * atol or b - a <= 1e-15 * h)) or (slope and b - a <= 1e-7 * (1.0 + h)):
            break
    return h_c, trials


@nb.njit(**JIT)
def integrate(x0, psi_start, h0, rtol, atol, floor, geo, exc_kind, exc, act, elem, branch_start, terms, stops,
              stop_at_crossing, n_harm, max_steps, quad, extremes, grid, grid_x, grid_f, counters):
    """Integrate dp from dp(psi_start) = x0 to the last of ``stops`` (or to the first zero
    crossing of dp when ``stop_at_crossing``).

    ``stops`` (sorted, after psi_start) are azimuths every step lands on: the activity's
    kinks, 2 pi, and the ``grid`` points, where dp and d dp/dpsi go into ``grid_x`` and
    ``grid_f``. ``quad`` receives the integrals of :func:`stage_integrands`, ``extremes``
    [psi_max, F_max, psi_min, F_min]; ``counters`` accumulates [accepted steps, rejected
    steps, crossing trials, extremum trials], the profile of where evaluations go.
    Returns (x_end, psi_end, last step, evaluations, status, dp at psi = 2 pi).
    """
    n_quad = 2 * n_harm + 6
    stage_f = np.zeros(N_STAGES + 1)
    n_control = n_quad - 1  # every quadrature but ln M is error-controlled
    force_scale = geo[0] * atol / rtol  # N: the absolute tolerance of the force integrals
    stage_q = np.zeros((N_STAGES + 1, n_quad))
    trial_q = np.zeros((N_STAGES + 1, n_quad))
    for i in range(n_quad):
        quad[i] = 0.0
    area = geo[0]
    psi_end = stops[stops.size - 1]
    psi = psi_start
    x = x0
    x_at_2pi = math.nan
    f, dfdx, y, rate, qv, c1, s1 = model_terms(psi, math.cos(psi), math.sin(psi), x, floor, geo, exc_kind, exc,
                                               act, elem, branch_start, terms)
    nfev = 1
    extremes[0], extremes[1], extremes[2], extremes[3] = psi, area * x, psi, area * x
    brackets = np.zeros((2, 6))  # [psi, x, f, h, f_end, force] of the max and the min bracket
    brackets[0, 5] = -math.inf
    brackets[1, 5] = math.inf
    g = 0
    while g < grid.size and grid[g] <= psi:
        if grid[g] == psi:
            grid_x[g], grid_f[g] = x, f
        g += 1
    h = h0
    err_old = 1e-4
    next_stop = 0
    steps = 0
    while psi < psi_end:
        while stops[next_stop] <= psi:
            next_stop += 1
        stop = stops[next_stop]
        lands = psi + h >= stop - 1e-12 * (1.0 + stop)
        h_try = stop - psi if lands else h
        stage_integrands(x, dfdx, y, rate, qv, c1, s1, geo, n_harm, stage_q[0])
        for i in range(n_quad):
            trial_q[0, i] = stage_q[0, i]
        while True:
            steps += 1
            if steps > max_steps:
                return x, psi, h, nfev, TOO_MANY_STEPS, x_at_2pi
            x_new, end, err5, err3 = dop853_step(psi, x, f, h_try, floor, geo, exc_kind, exc, act, elem,
                                                 branch_start, terms, n_harm, stage_f, stage_q)
            nfev += N_STAGES
            if math.isfinite(x_new) and math.isfinite(end[0]):
                err = _error_norm(h_try, err5, err3, atol + rtol * max(abs(x), abs(x_new)))
                err = max(err, _quadrature_error(h_try, stage_q, n_control, rtol * force_scale))
            else:
                err = math.inf
            if err <= 1.0:
                break
            counters[1] += 1
            h_try *= max(MIN_FACTOR, SAFETY * err**ERROR_EXPONENT) if math.isfinite(err) else MIN_FACTOR
            lands = False
            if h_try < 1e-14:
                return x, psi, h_try, nfev, STEP_TOO_SMALL, x_at_2pi
        counters[0] += 1
        # PI step control (Hairer's DOP853 with beta = 0.04): remembering the last error
        # damps the accept/reject cycles of a step size at the stability limit.
        if err == 0.0:
            h_next = h_try * MAX_FACTOR
        else:
            factor = SAFETY * err ** (ERROR_EXPONENT + 0.2 * PI_BETA) * err_old**PI_BETA
            h_next = h_try * min(MAX_FACTOR, max(MIN_FACTOR, factor))
        err_old = max(err, 1e-4)
        crossed = x != 0.0 and x_new != 0.0 and (x > 0.0) != (x_new > 0.0)
        if crossed:
            # The step crosses dp = 0: shorten it to end there.
            h_c, trials = _land(psi, x, f, h_try, x_new, False, atol, floor, geo, exc_kind, exc, act, elem,
                                branch_start, terms, n_harm, stage_f, trial_q, extremes)
            nfev += trials * N_STAGES
            counters[2] += trials
            h_try = h_c
            lands = False
            x_new = 0.0
            end = model_terms(psi + h_try, math.cos(psi + h_try), math.sin(psi + h_try), 0.0, floor, geo, exc_kind,
                              exc, act, elem, branch_start, terms)
            for st in range(1, N_STAGES):
                for i in range(n_quad):
                    stage_q[st, i] = trial_q[st, i]
            stage_integrands(0.0, end[1], end[2], end[3], end[4], end[5], end[6], geo, n_harm,
                             stage_q[N_STAGES])
            h_next = max(h_next, h_try)
        for i in range(n_quad):
            acc = 0.0
            for st in range(N_STAGES):
                acc += B_TABLE[st] * stage_q[st, i]
            quad[i] += h_try * acc
        f_new = end[0]
        if (f > 0.0 and f_new < 0.0) or (f < 0.0 and f_new > 0.0):
            # An extremum of F inside the step. Near the velocity reversals the explicit
            # method works at its stability limit and d dp/dpsi flips sign from step to
            # step, so only the brackets next to the largest and the smallest sampled
            # force are kept, and refined once the integration is done.
            top = area * max(x, x_new)
            bottom = area * min(x, x_new)
            if f > 0.0 and top > brackets[0, 5]:
                brackets[0, 0], brackets[0, 1], brackets[0, 2] = psi, x, f
                brackets[0, 3], brackets[0, 4], brackets[0, 5] = h_try, f_new, top
            if f < 0.0 and bottom < brackets[1, 5]:
                brackets[1, 0], brackets[1, 1], brackets[1, 2] = psi, x, f
                brackets[1, 3], brackets[1, 4], brackets[1, 5] = h_try, f_new, bottom
        psi = stop if lands else psi + h_try
        x = x_new
        f, dfdx, y, rate, qv, c1, s1 = end
        _record(psi, area * x, extremes)
        if psi == TWO_PI:
            x_at_2pi = x
        while g < grid.size and grid[g] <= psi:
            if grid[g] == psi:
                grid_x[g], grid_f[g] = x, f
            g += 1
        h = h_next
        if crossed and stop_at_crossing:
            break
    if not math.isfinite(x):
        return x, psi, h, nfev, NOT_FINITE, x_at_2pi
    for j in range(2 if not stop_at_crossing else 0):
        if math.isfinite(brackets[j, 5]):
            _, trials = _land(brackets[j, 0], brackets[j, 1], brackets[j, 2], brackets[j, 3], brackets[j, 4], True,
                              atol, floor, geo, exc_kind, exc, act, elem, branch_start, terms, n_harm, stage_f,
                              trial_q, extremes)
            nfev += trials * N_STAGES
            counters[3] += trials
    return x, psi, h, nfev, OK, x_at_2pi


@nb.njit(**JIT)
def window_stops(kinks, psi_start):
    """Stops for one period starting at psi_start in [0, 2 pi): the kinks shifted into
    (psi_start, psi_start + 2 pi), 2 pi itself, and the window's end."""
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
    return np.sort(out[:n])


@nb.njit(**JIT)
def solve_periodic(x0, rtol, atol, tolerance, scale, geo, exc_kind, exc, act, elem, branch_start, terms,
                   kinks, n_harm, max_iterations, max_steps, quad, extremes, info, counters):
    """The periodic orbit by a run-in and Newton shooting on a one-period window.

    The run-in integrates from the guess x0 at psi = 0 to the first zero crossing of dp
    (or to 2 pi). Passing dp = 0, where d Q_V/d dp is infinite, contracts any transient
    almost completely, so the window [psi_w, psi_w + 2 pi] that starts there usually
    closes on the first try: about 1.25 periods in all instead of two. The window's
    periodicity residual x(psi_w + 2 pi) - x(psi_w) drives Newton's method on x(psi_w),
    with d phi/dx = exp(closed int J dpsi) from the ln M quadrature.

    ``info`` receives [dp at psi = 0 on the orbit, iterations, residual, evaluations,
    status, monodromy, psi_w]; ``quad`` and ``extremes`` belong to the last window.
    """
    floor = 1e-12 * scale
    no_grid = np.empty(0)
    run_in = np.append(kinks, TWO_PI)
    x, psi_w, h, nfev, status, x_2pi = integrate(x0, 0.0, 1e-2, rtol, atol, floor, geo, exc_kind, exc, act, elem,
                                                  branch_start, terms, run_in, True, 0, max_steps, quad, extremes,
                                                  no_grid, no_grid, no_grid, counters)
    if psi_w >= TWO_PI:
        psi_w = 0.0
    stops = window_stops(kinks, psi_w)
    residual = math.inf
    iterations = 0
    monodromy = 0.0
    x_at_zero = x
    x_last = x
    end_last = x
    polish = True
    while status == OK and iterations < max_iterations:
        iterations += 1
        x_end, _, h, evals, status, x_2pi = integrate(x, psi_w, h, rtol, atol, floor, geo, exc_kind, exc, act,
                                                      elem, branch_start, terms, stops, False, n_harm, max_steps,
                                                      quad, extremes, no_grid, no_grid, no_grid, counters)
        nfev += evals
        if status != OK:
            break
        x_at_zero = x_2pi if psi_w > 0.0 else x_end
        monodromy = math.exp(quad[2 * n_harm + 5])
        gap = x_end - x
        residual = abs(gap) / scale
        if iterations > 1 and x != x_last:
            # the secant slope of the map itself: the sampled ln M steers only the first step
            slope = (x_end - end_last) / (x - x_last)
            if 0.0 <= slope < 1.0:
                monodromy = slope
        x_last, end_last = x, x_end
        step = gap / (1.0 - monodromy) if monodromy < 1.0 else gap
        if residual <= tolerance:
            if polish and monodromy > 1e-6 and iterations < max_iterations:
                # A weakly contracting map keeps a defect of about the residual on the
                # whole window; one more window from the Newton update removes it.
                polish = False
                x = x + step
                continue
            break
        if abs(step) > scale:  # far from the orbit Newton may overshoot
            step = scale if step > 0 else -scale
        x = x + step
    info[0] = x_at_zero
    info[1] = iterations
    info[2] = residual
    info[3] = nfev
    info[4] = status
    info[5] = monodromy
    info[6] = psi_w
