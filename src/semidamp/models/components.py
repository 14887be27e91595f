"""Compiled building blocks of the damper kernels: inputs, restrictor networks, the fluid
with entrained air, relief poppets, valve actuators and seal friction.

Each block reads its numbers from the model's flat parameter array ``p`` at an offset;
:mod:`semidamp.models.packing` writes them there from the Python objects. The NumPy
classes of :mod:`semidamp.restrictors`, :mod:`semidamp.activity` and
:mod:`semidamp.excitation` remain the reference the tests compare these against.

Layouts (all float64):

``excitation``  kind 0 (Fourier): [0, mean, n, c_1..c_n, s_1..s_n];
                kind 1 (periodic spline): [1, n, psi_0, breaks (n+1), c3 (n), c2 (n), c1 (n), c0 (n)]
``activity``    [kind, ratio, lower, upper, ...]: kind 0 constant [level]; 1 piecewise
                [n, knots (n), values (n)]; 2 Fourier [n, c (n), s (n)]
``network``     [n_branches, n_elements, n_terms, branch_start (n_b + 1), elements (8 each), terms]
                an element: [kind, branch, q0, q1, q2, q3, q4, q5]
"""

from __future__ import annotations

import math

import numba as nb

from semidamp.models.kernels import INNER

TWO_PI = 2.0 * math.pi

# element kinds of a restrictor network
QUADRATIC, PSEUDOSECTION, POLYNOMIAL, RATIONAL, RELIEF, REYNOLDS = 0, 1, 2, 3, 4, 5
ELEMENT_WIDTH = 8


@nb.njit(**INNER)
def power(base, exponent):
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


@nb.njit(**INNER)
def wrapped(angle):
    """angle % TWO_PI, bit for bit, without the library call for the angles a period's
    integration passes (0 to 4 pi): there the remainder is angle or angle - TWO_PI, both exact
    (Sterbenz), while Numba's float % calls fmod and fixes its sign (measured: 5.6 % of a
    single-state solve with the piecewise Table 1 activity)."""
    if 0.0 <= angle < TWO_PI:
        return angle
    if TWO_PI <= angle < 2.0 * TWO_PI:
        return angle - TWO_PI
    return angle % TWO_PI


# ----------------------------------------------------------------------------- inputs
@nb.njit(**INNER)
def excitation(psi, c1, s1, p, o):
    """(y_P in m, dy_P/dpsi in m/rad) of the packed motion at offset o; c1, s1 = cos, sin psi."""
    if p[o] == 0.0:
        n = int(p[o + 2])
        y = p[o + 1]
        rate = 0.0
        ck, sk = 1.0, 0.0
        for k in range(1, n + 1):
            ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
            a = p[o + 2 + k]
            b = p[o + 2 + n + k]
            y += a * ck + b * sk
            rate += k * (b * ck - a * sk)
        return y, rate
    n = int(p[o + 1])
    psi0 = p[o + 2]
    t = psi0 + wrapped(psi - psi0)
    first = o + 3
    lo, hi = 0, n - 1
    while lo < hi:  # the last break <= t
        mid = (lo + hi + 1) // 2
        if p[first + mid] <= t:
            lo = mid
        else:
            hi = mid - 1
    j = lo
    dx = t - p[first + j]
    base = first + n + 1
    c3 = p[base + j]
    c2 = p[base + n + j]
    c1_ = p[base + 2 * n + j]
    c0 = p[base + 3 * n + j]
    return ((c3 * dx + c2) * dx + c1_) * dx + c0, (3.0 * c3 * dx + 2.0 * c2) * dx + c1_


@nb.njit(**INNER)
def activity(psi, c1, s1, p, o):
    """The normalized activity p_bar(psi), clipped to [lower, upper] (no ratio applied)."""
    kind = int(p[o])
    if kind == 0:
        value = p[o + 4]
    elif kind == 1:
        n = int(p[o + 4])
        knots = o + 5
        values = o + 5 + n
        t = wrapped(psi)
        j = 0
        while j < n - 2 and p[knots + j + 1] <= t:
            j += 1
        s = (t - p[knots + j]) / (p[knots + j + 1] - p[knots + j])
        value = 1.0 + p[values + j] + (p[values + j + 1] - p[values + j]) * s * s * (3.0 - 2.0 * s)
    else:
        n = int(p[o + 4])
        value = 1.0
        ck, sk = 1.0, 0.0
        for k in range(1, n + 1):
            ck, sk = ck * c1 - sk * s1, sk * c1 + ck * s1
            value += p[o + 4 + k] * ck + p[o + 4 + n + k] * sk
    if value < p[o + 2]:
        value = p[o + 2]
    if value > p[o + 3]:
        value = p[o + 3]
    return value


# ----------------------------------------------------------------------------- restrictor networks
@nb.njit(**INNER)
def pchip_value(u, p, o, n):
    """Piecewise cubic (PCHIP coefficients, highest power first) at u; breaks at p[o..o+n]."""
    lo, hi = 0, n - 1
    while lo < hi:
        mid = (lo + hi + 1) // 2
        if p[o + mid] <= u:
            lo = mid
        else:
            hi = mid - 1
    j = lo
    dx = u - p[o + j]
    base = o + n + 1
    return ((p[base + j] * dx + p[base + n + j]) * dx + p[base + 2 * n + j]) * dx + p[base + 3 * n + j]


@nb.njit(**INNER)
def _element(p, o, e, j):
    n_b = int(p[o])
    return p[o + 3 + n_b + 1 + e * ELEMENT_WIDTH + j]


@nb.njit(**INNER)
def _terms_offset(p, o):
    n_b = int(p[o])
    n_e = int(p[o + 1])
    return o + 3 + n_b + 1 + n_e * ELEMENT_WIDTH


@nb.njit(**INNER)
def element_drop(p, o, e, scale, q):
    """(pressure drop in Pa, d drop/dQ) of an invertible element at flow q >= 0."""
    kind = int(_element(p, o, e, 0))
    if kind == QUADRATIC:
        d1 = _element(p, o, e, 2) * power(scale, _element(p, o, e, 4))
        d2 = _element(p, o, e, 3) * power(scale, _element(p, o, e, 5))
        return d1 * q + d2 * q * q, d1 + 2.0 * d2 * q
    if kind == PSEUDOSECTION:
        t = _terms_offset(p, o)
        section = pchip_value(_element(p, o, e, 2) * power(scale, _element(p, o, e, 3)), p,
                              t + int(_element(p, o, e, 4)), int(_element(p, o, e, 5)))
        inv = 1.0 / (section * section)
        return q * q * inv, 2.0 * q * inv
    if kind == POLYNOMIAL:
        qe = _element(p, o, e, 2) * power(scale, _element(p, o, e, 4))
        alpha = _element(p, o, e, 3)
        if q == 0.0:
            return 0.0, (qe if alpha == 1.0 else (0.0 if alpha > 1.0 else math.inf))
        return qe * q**alpha, qe * alpha * q ** (alpha - 1.0)
    if kind == REYNOLDS:
        # invert q = reynolds_flow(m) by Newton on m (monotone, smooth), from the turbulent guess
        k, g = reynolds_constants(p, o, e, scale)
        if q == 0.0:
            return 0.0, 1.0 / (k * g)
        m = (q / k) ** 2 + q / (k * g)  # above both the laminar and the turbulent drop
        for _ in range(60):
            qm, dq = reynolds_flow(p, o, e, scale, m)
            step = (qm - q) / dq
            m_new = m - step
            if m_new <= 0.0:
                m_new = 0.5 * m
            if abs(m_new - m) <= 1e-15 * max(m, 1e-300):
                m = m_new
                break
            m = m_new
        qm, dq = reynolds_flow(p, o, e, scale, m)
        return m, 1.0 / dq
    # RATIONAL
    factor = power(scale, _element(p, o, e, 4))
    t = _terms_offset(p, o) + int(_element(p, o, e, 2))
    drop = 0.0
    slope = 0.0
    for j in range(int(_element(p, o, e, 3))):
        d = p[t + 2 * j] * factor
        k = p[t + 2 * j + 1]
        if q == 0.0:
            if k == 1.0:
                slope += d
            elif k < 1.0:
                slope = math.inf
            continue
        drop += d * q**k
        slope += d * k * q ** (k - 1.0)
    return drop, slope


@nb.njit(**INNER)
def reynolds_constants(p, o, e, scale):
    """(k, g) of a REYNOLDS element: Q = k tanh(g sqrt m) sqrt m. Element: [kind, branch,
    C_D sqrt(2/rho), 2 sqrt(2/rho)/(nu lambda_crit), width (0: circular), length, active
    (0 none, 1 length, 2 discharge coefficient, 3 width), -]."""
    active = int(_element(p, o, e, 6))
    length = _element(p, o, e, 5) * (scale if active == 1 else 1.0)
    width = _element(p, o, e, 4) * (scale if active == 3 else 1.0)
    if width > 0.0:
        area = width * length
        diameter = 2.0 * width * length / (width + length)
    else:
        area = math.pi * length * length / 4.0
        diameter = length
    return _element(p, o, e, 2) * area * (scale if active == 2 else 1.0), _element(p, o, e, 3) * diameter


@nb.njit(**INNER)
def reynolds_flow(p, o, e, scale, m):
    """(flow, dflow/d dp) of the smooth laminar-turbulent orifice at drop m >= 0:
    Q = C_D tanh(g sqrt m) A sqrt(2 m / rho), g sqrt m = 2 lambda / lambda_crit, which is
    laminar (Q ~ m) near m = 0 and turbulent (Q ~ sqrt m) far above lambda_crit."""
    k, g = reynolds_constants(p, o, e, scale)
    if m == 0.0:
        return 0.0, k * g
    root = math.sqrt(m)
    th = math.tanh(g * root)
    return k * th * root, k * (th / (2.0 * root) + 0.5 * g * (1.0 - th * th))


@nb.njit(**INNER)
def element_flow(p, o, e, scale, m):
    """Closed-form (flow, dflow/d dp) of one element at pressure drop m >= 0, or (-1, 0)."""
    kind = int(_element(p, o, e, 0))
    if kind == QUADRATIC:
        d1 = _element(p, o, e, 2) * power(scale, _element(p, o, e, 4))
        d2 = _element(p, o, e, 3) * power(scale, _element(p, o, e, 5))
        if d1 == 0.0:
            if m == 0.0:
                return 0.0, math.inf
            q = math.sqrt(m / d2)
        else:
            q = 2.0 * m / (d1 + math.sqrt(d1 * d1 + 4.0 * d2 * m))
        return q, 1.0 / (d1 + 2.0 * d2 * q)
    if kind == PSEUDOSECTION:
        t = _terms_offset(p, o)
        section = pchip_value(_element(p, o, e, 2) * power(scale, _element(p, o, e, 3)), p,
                              t + int(_element(p, o, e, 4)), int(_element(p, o, e, 5)))
        if m == 0.0:
            return 0.0, math.inf
        root = math.sqrt(m)
        return section * root, section / (2.0 * root)
    if kind == POLYNOMIAL:
        qe = _element(p, o, e, 2) * power(scale, _element(p, o, e, 4))
        alpha = _element(p, o, e, 3)
        inv = 1.0 / alpha
        if m == 0.0:
            return 0.0, (1.0 / qe if alpha == 1.0 else (math.inf if alpha > 1.0 else 0.0))
        q = (m / qe) ** inv
        return q, inv * q / m
    if kind == RELIEF:
        area_max, crack, full, k = _element(p, o, e, 2), _element(p, o, e, 3), _element(p, o, e, 4), _element(
            p, o, e, 5)
        if m <= crack:
            return 0.0, 0.0
        frac = (m - crack) / (full - crack)
        root = math.sqrt(m)
        if frac >= 1.0:
            return k * area_max * root, k * area_max / (2.0 * root)
        return k * area_max * frac * root, k * area_max * (frac / (2.0 * root) + root / (full - crack))
    if kind == REYNOLDS:
        return reynolds_flow(p, o, e, scale, m)
    return -1.0, 0.0


@nb.njit(**INNER)
def branch_flow(p, o, first, last, scale, m):
    """Flow through elements first..last-1 in series at total drop m >= 0 (Newton)."""
    if last - first == 1:
        q, dq = element_flow(p, o, first, scale, m)
        if q >= 0.0:
            return q, dq
    if m == 0.0:
        slope = 0.0
        for e in range(first, last):
            slope += element_drop(p, o, e, scale, 0.0)[1]
        return 0.0, 1.0 / slope
    # Bracket: every element alone passes at least the series flow at the full drop.
    hi = math.inf
    for e in range(first, last):
        q, _ = element_flow(p, o, e, scale, m)
        if 0.0 <= q < hi:
            hi = q
    if not math.isfinite(hi):
        hi = 1.0
        for _ in range(200):
            drop = 0.0
            for e in range(first, last):
                drop += element_drop(p, o, e, scale, hi)[0]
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
            d, s = element_drop(p, o, e, scale, q)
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


@nb.njit(**INNER)
def network_flow(dp, scale, p, o, skip_relief):
    """(Q in m^3/s, dQ/d dp, relief part of Q) of the network at offset o: branches in
    parallel, elements in series; ``scale`` multiplies every active parameter. With
    ``skip_relief`` a RELIEF branch is left out (a dynamic relief valve replaces it)."""
    m = abs(dp)
    total = 0.0
    slope = 0.0
    relief = 0.0
    n_b = int(p[o])
    starts = o + 3
    for b in range(n_b):
        first, last = int(p[starts + b]), int(p[starts + b + 1])
        is_relief = last - first == 1 and int(_element(p, o, first, 0)) == RELIEF
        if is_relief and skip_relief:
            continue
        q, dq = element_flow(p, o, first, scale, m) if last - first == 1 else (-1.0, 0.0)
        if q < 0.0:
            q, dq = branch_flow(p, o, first, last, scale, m)
        total += q
        slope += dq
        if is_relief:
            relief += q
    sign = 1.0 if dp >= 0.0 else -1.0
    return sign * total, slope, sign * relief


# ----------------------------------------------------------------------------- the fluid with air
@nb.njit(**INNER)
def gas_volume(P, alpha, n, p_atm):
    """alpha (p_atm/P)^(1/n): the gas's volume at P per the liquid's at p_atm (a division
    only, without a call to pow, for the isothermal n = 1, the default)."""
    if alpha == 0.0:
        return 0.0
    ratio = p_atm / P
    return alpha * (ratio if n == 1.0 else ratio ** (1.0 / n))


@nb.njit(**INNER)
def fluid_terms(P, e_l, alpha, n, p_atm):
    """(liquid, gas): exp(-(P - p_atm)/E_l) and :func:`gas_volume`, the volumes at P of the
    liquid and the gas per the liquid's at p_atm. The specific volume, the modulus and the
    potential all follow from them (:func:`volume_of`, :func:`modulus_of`,
    :func:`potential_difference`): one exp and at most one pow a chamber, where each of
    those functions alone took its own (the two-chamber right-hand side and signals took
    twelve calls of exp and pow, and half their time)."""
    return math.exp(-(P - p_atm) / e_l), gas_volume(P, alpha, n, p_atm)


@nb.njit(**INNER)
def volume_of(liquid, gas, alpha):
    """The specific volume (:func:`specific_volume`) from :func:`fluid_terms`."""
    return (liquid + gas) / (1.0 + alpha)


@nb.njit(**INNER)
def modulus_of(P, liquid, gas, e_l, n):
    """The modulus (:func:`bulk_modulus`) from :func:`fluid_terms`: r = gas / liquid."""
    if gas == 0.0:
        return e_l
    r = gas / liquid
    return e_l * (1.0 + r) / (1.0 + r * e_l / (n * P))


@nb.njit(**INNER)
def potential_difference(Pa, Pb, liquid_a, liquid_b, e_l, alpha, n, p_atm):
    """H(Pa) - H(Pb) of :func:`flow_potential` (whose reference cancels), from the liquid
    terms of :func:`fluid_terms` at Pa and Pb."""
    h = e_l * (liquid_b - liquid_a)
    if alpha > 0.0:
        a = 1.0 - 1.0 / n
        if a == 0.0:
            h += alpha * p_atm * math.log(Pa / Pb)
        else:
            # alpha p_atm^(1/n) (Pa^a - Pb^a) / a, written without cancellation for a -> 0
            h += alpha * p_atm ** (1.0 / n) * Pb**a * math.expm1(a * math.log(Pa / Pb)) / a
    return h / (1.0 + alpha)


@nb.njit(**INNER)
def specific_volume(P, e_l, alpha, n, p_atm):
    """v(P) = [exp(-(P - p_atm)/E_l) + alpha (p_atm/P)^(1/n)] / (1 + alpha), the volume of
    the oil-air mixture per its volume at p_atm (liquid of modulus E_l, gas polytropic)."""
    liquid, gas = fluid_terms(P, e_l, alpha, n, p_atm)
    return volume_of(liquid, gas, alpha)


@nb.njit(**INNER)
def bulk_modulus(P, e_l, alpha, n, p_atm):
    """E(P) = -v dP/dv of the mixture = E_l (1 + r)/(1 + r E_l/(n P)), r the gas-to-liquid
    volume ratio at P: alpha (p_atm/P)^(1/n) exp((P - p_atm)/E_l)."""
    if alpha == 0.0:
        return e_l
    liquid, gas = fluid_terms(P, e_l, alpha, n, p_atm)
    return modulus_of(P, liquid, gas, e_l, n)


@nb.njit(**INNER)
def modulus_slope_of(P, liquid, gas, e_l, n):
    """dE/dP of :func:`bulk_modulus` (0 without air) from :func:`fluid_terms`."""
    if gas == 0.0:
        return 0.0
    r = gas / liquid
    dr = r * (1.0 / e_l - 1.0 / (n * P))
    num = e_l * (1.0 + r)
    den = 1.0 + r * e_l / (n * P)
    d_den = e_l / n * (dr / P - r / (P * P))
    return (e_l * dr * den - num * d_den) / (den * den)


@nb.njit(**INNER)
def flow_potential(P, P_ref, e_l, alpha, n, p_atm):
    """H(P) = int_{P_ref}^{P} v dP' (Pa, per unit volume at p_atm): the potential whose
    difference across a restrictor, times the mass flow over the density at p_atm, is the
    power it dissipates (for a liquid of constant modulus, H(p1) - H(p2) ~ p1 - p2)."""
    return potential_difference(P, P_ref, math.exp(-(P - p_atm) / e_l), math.exp(-(P_ref - p_atm) / e_l), e_l,
                                alpha, n, p_atm)


# ----------------------------------------------------------------------------- friction
@nb.njit(**INNER)
def friction(v, coulomb, viscous, v_s):
    """Seal friction F = coulomb tanh(v / v_s) + viscous v (N) at piston velocity v (m/s)."""
    f = viscous * v
    if coulomb != 0.0:
        f += coulomb * math.tanh(v / v_s)
    return f


@nb.njit(**INNER)
def friction_slope(v, coulomb, viscous, v_s):
    """dF/dv of :func:`friction` (N s/m)."""
    slope = viscous
    if coulomb != 0.0:
        th = math.tanh(v / v_s)
        slope += coulomb * (1.0 - th * th) / v_s
    return slope
