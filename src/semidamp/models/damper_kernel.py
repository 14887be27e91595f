"""The compiled damper: single-state (Eq. 16) or two chambers with mass conservation,
with an ideal or dynamic valve actuator, static or dynamic relief valves, check valves,
leakage and seal friction, written once for every combination.

States, in order (the header of ``p`` says which are present):

- chambers: [dp] (single-state, Pa) or [p1, p2] (two-chamber, absolute Pa);
- actuator: [u] (first order) or [u, du/dt] (second order), u the normalized opening;
- relief poppets: [x_a, v_a, x_b, v_b] (m, m/s), poppet a opens for p1 > p2, b for p2 > p1.

Modes: [poppet a, poppet b, actuator]; a poppet is SEATED, FREE or AT_STOP, an actuator
FREE, AT_MIN, AT_MAX, RATE_UP or RATE_DOWN.

The chamber law of the two-chamber model carries mass: a restrictor's volumetric flow Q
(computed as in the single-state model, with ``fluid.density``) moves the mass
rho(P_upstream) Q, and chamber i obeys dp_i/dt = E(p_i)/V_i (mdot_i / rho(p_i) - dV_i/dt),
with rho and E of the oil-air mixture (:func:`semidamp.models.components.bulk_modulus`).

The functions taking the piston motion (y, dy/dpsi) as arguments are the damper's core,
shared with models that move the piston themselves (the blade of a rotor).
"""

from __future__ import annotations

import math

import numba as nb

from semidamp.models import components as cp
from semidamp.models.kernels import EVENT, FAIL, INNER, LAND, jacobian_kernel, rhs_kernel, transition_kernel

# ----------------------------------------------------------------------------- header of p
(H_MODEL, H_AREA, H_V01, H_V02, H_OMEGA, H_INV_OMEGA, H_BETA, H_EL, H_ALPHA, H_N, H_PATM, H_PMIN, H_P0, H_RHO,
 H_LEAK, H_CV_P, H_CV_CRACK, H_CV_K, H_FR_COUL, H_FR_VISC, H_FR_VS, H_ACT_KIND, H_ACT_W, H_ACT_Z, H_ACT_RATE,
 H_ACT_MIN, H_ACT_MAX, H_REL_KIND, H_REL_CRACK, H_REL_FULL, H_REL_K, H_REL_MAXA, H_POP_MASS, H_POP_C, H_POP_KS,
 H_POP_AS, H_POP_XMAX, H_POP_FPRE, H_OFF_EXC, H_OFF_ACT, H_OFF_NET, H_I_ACT, H_I_POP, H_N_STATES, H_SCALE,
 H_MASS0, H_V_UP, H_REF, H_CV_SPAN) = range(49)
HEADER = 52

SINGLE_STATE, TWO_CHAMBER = 0, 1
NO_RELIEF, STATIC_RELIEF, DYNAMIC_RELIEF = 0, 1, 2
IDEAL, FIRST_ORDER, SECOND_ORDER = 0, 1, 2
SEATED, FREE, AT_STOP = 0, 1, 2
ACT_FREE, AT_MIN, AT_MAX, RATE_UP, RATE_DOWN = 0, 1, 2, 3, 4
MODE_A, MODE_B, MODE_ACT = 0, 1, 2
N_MODES = 3

# ----------------------------------------------------------------------------- switches
SW_CROSS = 0  # dp = p1 - p2 = 0: the sqrt law's corner
SW_RELIEF = 1  # 4: dp - crack, -dp - crack, dp - full, -dp - full (static relief corners)
SW_FLOOR = 5  # 2: p_i - min_pressure (FAIL)
SW_CHECK = 7  # 2: p_c - crack - p_i (check valves open)
SW_POPPET = 9  # 4: two per poppet (mode dependent)
SW_ACT = 13  # 4: actuator (rate limits, stops; mode dependent)
N_SWITCHES = 17
SWITCH_NAMES = ("pressure difference crosses zero", "relief cracks (dp > 0)", "relief cracks (dp < 0)",
                "relief fully open (dp > 0)", "relief fully open (dp < 0)", "chamber 1 pressure at the floor",
                "chamber 2 pressure at the floor", "check valve 1 opens", "check valve 2 opens",
                "poppet a", "poppet a", "poppet b", "poppet b", "actuator", "actuator", "actuator", "actuator")
#: A free poppet seats when x < -SEAT_MARGIN x_max: the margin keeps a poppet that has just
#: lifted off (x = 0) from counting as seated again.
SEAT_MARGIN = 1e-12
#: A free actuator enters a rate limit or a stop only past it by ACT_MARGIN (of the limit, in
#: normalized opening): one that has just left it sits exactly on it (its rate held at the
#: limit, its opening at the stop), and without the margin the switch read 0 there and put
#: it back at once, again and again (measured: more than 10,000 mode changes a period).
ACT_MARGIN = 1e-12

# ----------------------------------------------------------------------------- signals
(S_FORCE, S_DISPLACEMENT, S_VELOCITY, S_VALVE, S_DP, S_P1, S_P2, S_Q_PISTON, S_Q_VALVE, S_Q_RELIEF, S_Q_LEAK,
 S_Q_COMP, S_Q_CHECK, S_LIFT_A, S_LIFT_B, S_COMMAND, S_OPENING, S_RELIEF_OPEN, S_SATURATED, S_MASS, S_W_WORK,
 S_W_VALVE, S_W_RELIEF, S_W_LEAK, S_W_CHECK, S_W_FRICTION, S_W_STORED, S_FRICTION) = range(28)
SIGNAL_NAMES = ("force", "displacement", "velocity", "valve_parameter", "pressure_difference", "pressure_1",
                "pressure_2", "flow_piston", "flow_valve", "flow_relief", "flow_leakage", "flow_compressibility",
                "flow_check", "lift_a", "lift_b", "opening_command", "opening", "relief_open", "actuator_saturated",
                "mass", "power_work", "power_valve", "power_relief", "power_leakage", "power_check",
                "power_friction", "power_stored", "friction_force")
N_SIGNALS = len(SIGNAL_NAMES)
#: Powers (per dpsi) whose cycle integrals add up to the work per cycle.
ENERGY_SIGNALS = (S_W_VALVE, S_W_RELIEF, S_W_LEAK, S_W_CHECK, S_W_FRICTION, S_W_STORED)


@nb.njit(**INNER)
def opening(psi, c, s, x, p):
    """(normalized command u_cmd, normalized opening the valve sees) at psi."""
    command = cp.activity(psi, c, s, p, int(p[H_OFF_ACT]))
    if int(p[H_ACT_KIND]) == IDEAL:
        return command, command
    return command, x[int(p[H_I_ACT])]


@nb.njit(**INNER)
def _poppet_flow(dp, lift, p):
    """Flow through a relief poppet lifted by ``lift`` (m) at pressure difference dp.

    The area is max_area x lift / x_max without clipping: a seated poppet is at 0 and one at
    its stop at x_max exactly, and a free one lies between, so clipping changes no valid
    state. It would put a corner at the seat inside the free mode, and every trial step
    that overshoots the seat before the landing finds it would see that corner as a huge
    error (measured on the buzzing poppets of benchmarks/bench_models.py: half the step
    attempts rejected, in cascades that halve the step towards each seating)."""
    area = p[H_REL_MAXA] * lift / p[H_POP_XMAX]
    q = p[H_REL_K] * area * math.sqrt(abs(dp))
    return q if dp >= 0.0 else -q


@nb.njit(**INNER)
def flows(dp, scale, x, p):
    """Volumetric flows from chamber 1 to 2 at dp: (network without a dynamic relief,
    its static relief part, leakage, poppets, d(total)/d dp)."""
    dynamic = int(p[H_REL_KIND]) == DYNAMIC_RELIEF
    q_net, slope, q_static = cp.network_flow(dp, scale, p, int(p[H_OFF_NET]), dynamic)
    q_leak = p[H_LEAK] * dp
    slope += p[H_LEAK]
    q_pop = 0.0
    if dynamic:
        i = int(p[H_I_POP])
        q_pop = _poppet_flow(dp, x[i], p) + _poppet_flow(dp, x[i + 2], p)
    return q_net - q_static, q_static, q_leak, q_pop, slope


@nb.njit(**INNER)
def _check_flow(pressure, p):
    """Inflow (m^3/s, at the compensator's density) through a check valve into a chamber at
    ``pressure``: C_D A(d) sqrt(2 (p_c - p)/rho), d = p_c - p, with the poppet's area opening
    from 0 at the cracking pressure to ``area`` over the span H_CV_SPAN beyond it (a spring
    poppet: the flow starts without the corner of a square root)."""
    if p[H_CV_P] < 0.0:
        return 0.0
    drop = p[H_CV_P] - pressure
    lift = (drop - p[H_CV_CRACK]) / p[H_CV_SPAN]
    if lift <= 0.0:
        return 0.0
    return p[H_CV_K] * min(lift, 1.0) * math.sqrt(drop)


@nb.njit(**INNER)
def _check_flow_slope(pressure, p):
    """d/d pressure of :func:`_check_flow`."""
    if p[H_CV_P] < 0.0:
        return 0.0
    drop = p[H_CV_P] - pressure
    lift = (drop - p[H_CV_CRACK]) / p[H_CV_SPAN]
    if lift <= 0.0:
        return 0.0
    root = math.sqrt(drop)
    if lift >= 1.0:
        return -p[H_CV_K] / (2.0 * root)
    return -p[H_CV_K] * (root / p[H_CV_SPAN] + lift / (2.0 * root))


@nb.njit(**INNER)
def _actuator_rhs(psi, c, s, x, mode, p, command, f):
    """d/dpsi of the actuator states (the normalized opening follows the command)."""
    kind = int(p[H_ACT_KIND])
    if kind == IDEAL:
        return
    i = int(p[H_I_ACT])
    w = p[H_ACT_W]
    inv_omega = p[H_INV_OMEGA]
    m = mode[MODE_ACT]
    if kind == FIRST_ORDER:
        if m == AT_MIN or m == AT_MAX:
            f[i] = 0.0
            return
        rate = w * (command - x[i])
        limit = p[H_ACT_RATE]
        rate = max(-limit, min(limit, rate))
        f[i] = rate * inv_omega
        return
    if m == AT_MIN or m == AT_MAX:
        f[i] = 0.0
        f[i + 1] = 0.0
        return
    if m == RATE_UP or m == RATE_DOWN:
        f[i] = x[i + 1] * inv_omega
        f[i + 1] = 0.0
        return
    f[i] = x[i + 1] * inv_omega
    f[i + 1] = (w * w * (command - x[i]) - 2.0 * p[H_ACT_Z] * w * x[i + 1]) * inv_omega


@nb.njit(**INNER)
def _poppet_rhs(dp, x, mode, p, f):
    if int(p[H_REL_KIND]) != DYNAMIC_RELIEF:
        return
    i = int(p[H_I_POP])
    inv_omega = p[H_INV_OMEGA]
    for k in range(2):
        j = i + 2 * k
        if mode[k] != FREE:
            f[j] = 0.0
            f[j + 1] = 0.0
            continue
        push = p[H_POP_AS] * (dp if k == 0 else -dp) - p[H_POP_FPRE]
        accel = (push - p[H_POP_KS] * x[j] - p[H_POP_C] * x[j + 1]) / p[H_POP_MASS]
        f[j] = x[j + 1] * inv_omega
        f[j + 1] = accel * inv_omega


@nb.njit(**INNER)
def operating_point(psi, c, s, x, p):
    """What the derivatives and the signals share at one point: (command, opening the
    valve sees, dp, flows of the network without a dynamic relief, of its static relief,
    of the leakage, of the poppets)."""
    command, actual = opening(psi, c, s, x, p)
    scale = p[int(p[H_OFF_ACT]) + 1] * actual  # the active parameter over its own reference
    dp = x[0] - x[1] if int(p[H_MODEL]) == TWO_CHAMBER else x[0]
    q_main, q_static, q_leak, q_pop, _ = flows(dp, scale, x, p)
    return command, actual, dp, q_main, q_static, q_leak, q_pop


@nb.njit(**INNER)
def core_rhs(psi, c, s, x, mode, p, y, rate, f):
    """dx/dpsi of the damper's states for the piston motion y (m), dy/dpsi (m/rad)."""
    command, _, dp, q_main, q_static, q_leak, q_pop = operating_point(psi, c, s, x, p)
    derivatives(psi, c, s, x, mode, p, y, rate, command, dp, q_main + q_static + q_leak + q_pop, f)


@nb.njit(**INNER)
def derivatives(psi, c, s, x, mode, p, y, rate, command, dp, q_total, f):
    """dx/dpsi from the operating point (:func:`operating_point`)."""
    area = p[H_AREA]
    v1 = p[H_V01] - area * y
    v2 = p[H_V02] + area * y
    inv_omega = p[H_INV_OMEGA]
    if int(p[H_MODEL]) == SINGLE_STATE:
        capacity = (v1 + v2) / (v1 * v2) / p[H_BETA]  # B0 (1/V1 + 1/V2), Eq. 16
        f[0] = capacity * (area * rate - q_total * inv_omega)
    else:
        p1, p2 = x[0], x[1]
        e_l, alpha, n, p_atm = p[H_EL], p[H_ALPHA], p[H_N], p[H_PATM]
        liquid_a, gas_a = cp.fluid_terms(p1, e_l, alpha, n, p_atm)
        liquid_b, gas_b = cp.fluid_terms(p2, e_l, alpha, n, p_atm)
        va = cp.volume_of(liquid_a, gas_a, alpha)
        vb = cp.volume_of(liquid_b, gas_b, alpha)
        v_up = va if dp >= 0.0 else vb
        # mdot_i / rho(p_i) = Q rho(P_up) / rho(p_i) = Q v(p_i) / v(P_up)
        in1 = -q_total * va / v_up
        in2 = q_total * vb / v_up
        if p[H_CV_P] >= 0.0:
            vc = p[H_V_UP]
            in1 += _check_flow(p1, p) * va / vc
            in2 += _check_flow(p2, p) * vb / vc
        f[0] = cp.modulus_of(p1, liquid_a, gas_a, e_l, n) / v1 * (in1 * inv_omega + area * rate)
        f[1] = cp.modulus_of(p2, liquid_b, gas_b, e_l, n) / v2 * (in2 * inv_omega - area * rate)
    _actuator_rhs(psi, c, s, x, mode, p, command, f)
    _poppet_rhs(dp, x, mode, p, f)


@nb.njit(**INNER)
def _total_flow(dp, scale, x, p):
    q_main, q_static, q_leak, q_pop, _ = flows(dp, scale, x, p)
    return q_main + q_static + q_leak + q_pop


@nb.njit(**INNER)
def _flow_derivatives(dp, scale, x, p):
    """(Q, dQ/d dp, dQ/d scale, dQ/d lift_a, dQ/d lift_b) of every restrictor between the
    chambers. At the sqrt law's corner (|dp| below 1e-7 of the pressure scale) dQ/d dp is
    the secant over +-1e-7 of the scale: finite, as central differences would give it."""
    q_main, q_static, q_leak, q_pop, slope = flows(dp, scale, x, p)
    q = q_main + q_static + q_leak + q_pop
    dq_a, dq_b = 0.0, 0.0
    if int(p[H_REL_KIND]) == DYNAMIC_RELIEF:
        i = int(p[H_I_POP])
        root = math.sqrt(abs(dp))
        sign = 1.0 if dp >= 0.0 else -1.0
        for k in range(2):
            lift = x[i + 2 * k]
            if lift < p[H_POP_XMAX]:
                dq = p[H_REL_K] * p[H_REL_MAXA] / p[H_POP_XMAX] * root * sign
                if k == 0:
                    dq_a = dq
                else:
                    dq_b = dq
            if root > 0.0:
                slope += p[H_REL_K] * p[H_REL_MAXA] * lift / p[H_POP_XMAX] / (2.0 * root)
    delta = 1e-7 * p[H_SCALE]
    if abs(dp) < delta or not math.isfinite(slope):
        slope = (_total_flow(dp + delta, scale, x, p) - _total_flow(dp - delta, scale, x, p)) / (2.0 * delta)
    dq_scale = 0.0
    if int(p[H_ACT_KIND]) != IDEAL and scale != 0.0:
        ds = 1e-7 * abs(scale)
        dynamic = int(p[H_REL_KIND]) == DYNAMIC_RELIEF
        up = cp.network_flow(dp, scale + ds, p, int(p[H_OFF_NET]), dynamic)[0]
        down = cp.network_flow(dp, scale - ds, p, int(p[H_OFF_NET]), dynamic)[0]
        dq_scale = (up - down) / (2.0 * ds)
    return q, slope, dq_scale, dq_a, dq_b


@nb.njit(**INNER)
def core_jacobian(psi, c, s, x, mode, p, y, rate, J):
    """d(dx/dpsi)/dx of :func:`core_rhs` into J (zeroed first), for the piston motion y,
    dy/dpsi. The chambers' rows carry the flows' derivatives, the mixture's dE/dP and
    dv/dP = -v/E; the actuator's and poppets' rows are linear in their states."""
    n = J.shape[0]
    for i in range(n):
        for j in range(n):
            J[i, j] = 0.0
    area = p[H_AREA]
    v1 = p[H_V01] - area * y
    v2 = p[H_V02] + area * y
    command, actual = opening(psi, c, s, x, p)
    ratio = p[int(p[H_OFF_ACT]) + 1]
    scale = ratio * actual
    inv_omega = p[H_INV_OMEGA]
    i_act = int(p[H_I_ACT])
    i_pop = int(p[H_I_POP])
    two = int(p[H_MODEL]) == TWO_CHAMBER
    dp = x[0] - x[1] if two else x[0]
    q, q_dp, q_scale, q_a, q_b = _flow_derivatives(dp, scale, x, p)
    # the columns through which the flow depends on the other states
    cols = (i_act, i_pop, i_pop + 2)
    dq = (q_scale * ratio if i_act >= 0 else 0.0, q_a, q_b)
    if not two:
        capacity = (v1 + v2) / (v1 * v2) / p[H_BETA]
        J[0, 0] = -capacity * q_dp * inv_omega
        for k in range(3):
            if cols[k] >= 0 and (k == 0 or i_pop >= 0):
                J[0, cols[k]] -= capacity * dq[k] * inv_omega
    else:
        p1, p2 = x[0], x[1]
        e_l, alpha, n_pol, p_atm = p[H_EL], p[H_ALPHA], p[H_N], p[H_PATM]
        liquid_a, gas_a = cp.fluid_terms(p1, e_l, alpha, n_pol, p_atm)
        liquid_b, gas_b = cp.fluid_terms(p2, e_l, alpha, n_pol, p_atm)
        va = cp.volume_of(liquid_a, gas_a, alpha)
        vb = cp.volume_of(liquid_b, gas_b, alpha)
        e1 = cp.modulus_of(p1, liquid_a, gas_a, e_l, n_pol)
        e2 = cp.modulus_of(p2, liquid_b, gas_b, e_l, n_pol)
        de1 = cp.modulus_slope_of(p1, liquid_a, gas_a, e_l, n_pol)
        de2 = cp.modulus_slope_of(p2, liquid_b, gas_b, e_l, n_pol)
        dva, dvb = -va / e1, -vb / e2  # dv/dP = -v/E, the definition of E
        upstream_1 = dp >= 0.0
        v_up = va if upstream_1 else vb
        r1, r2 = va / v_up, vb / v_up
        in1, in2 = -q * r1, q * r2
        dcheck1, dcheck2, check1, check2, vc = 0.0, 0.0, 0.0, 0.0, 1.0
        if p[H_CV_P] >= 0.0:
            vc = p[H_V_UP]
            check1, dcheck1 = _check_flow(p1, p), _check_flow_slope(p1, p)
            check2, dcheck2 = _check_flow(p2, p), _check_flow_slope(p2, p)
            in1 += check1 * va / vc
            in2 += check2 * vb / vc
        # d/dp1 and d/dp2 (k = 0, 1) of the inflows per chamber
        for k in range(2):
            d_q = q_dp if k == 0 else -q_dp
            d_va = dva if k == 0 else 0.0
            d_vb = dvb if k == 1 else 0.0
            d_up = (d_va if upstream_1 else d_vb)
            d_r1 = (d_va * v_up - va * d_up) / (v_up * v_up)
            d_r2 = (d_vb * v_up - vb * d_up) / (v_up * v_up)
            d_in1 = -d_q * r1 - q * d_r1
            d_in2 = d_q * r2 + q * d_r2
            if p[H_CV_P] >= 0.0:
                d_in1 += ((dcheck1 if k == 0 else 0.0) * va + check1 * d_va) / vc
                d_in2 += ((dcheck2 if k == 1 else 0.0) * vb + check2 * d_vb) / vc
            J[0, k] = e1 / v1 * d_in1 * inv_omega
            J[1, k] = e2 / v2 * d_in2 * inv_omega
        J[0, 0] += de1 / v1 * (in1 * inv_omega + area * rate)
        J[1, 1] += de2 / v2 * (in2 * inv_omega - area * rate)
        for k in range(3):
            if cols[k] >= 0 and (k == 0 or i_pop >= 0):
                J[0, cols[k]] -= e1 / v1 * dq[k] * r1 * inv_omega
                J[1, cols[k]] += e2 / v2 * dq[k] * r2 * inv_omega
    # the actuator
    kind = int(p[H_ACT_KIND])
    m = mode[MODE_ACT] if kind != IDEAL else ACT_FREE
    if kind == FIRST_ORDER and m != AT_MIN and m != AT_MAX:
        if abs(p[H_ACT_W] * (command - x[i_act])) < p[H_ACT_RATE]:
            J[i_act, i_act] = -p[H_ACT_W] * inv_omega
    elif kind == SECOND_ORDER and m != AT_MIN and m != AT_MAX:
        J[i_act, i_act + 1] = inv_omega
        if m == ACT_FREE:
            w = p[H_ACT_W]
            J[i_act + 1, i_act] = -w * w * inv_omega
            J[i_act + 1, i_act + 1] = -2.0 * p[H_ACT_Z] * w * inv_omega
    # the poppets
    if int(p[H_REL_KIND]) == DYNAMIC_RELIEF:
        mass = p[H_POP_MASS]
        for k in range(2):
            if mode[k] != FREE:
                continue
            j = i_pop + 2 * k
            J[j, j + 1] = inv_omega
            J[j + 1, j] = -p[H_POP_KS] / mass * inv_omega
            J[j + 1, j + 1] = -p[H_POP_C] / mass * inv_omega
            push = p[H_POP_AS] / mass * inv_omega * (1.0 if k == 0 else -1.0)
            J[j + 1, 0] = push
            if two:
                J[j + 1, 1] = -push


@nb.njit(**INNER)
def motion_columns(x, p, y, f, J, column, gain):
    """J[r, column] = gain d f_r/dy and J[r, column + 1] = gain d f_r/d(dy/dpsi), for the
    chamber states r, from their rates ``f`` (:func:`core_rhs`) at the piston motion y, dy/dpsi:
    the columns of a model that moves the piston itself (the blade: y = d_a zeta, gain d_a).
    The flows do not depend on the motion, the volumes do: single-state
    f = C(y) (A_P dy/dpsi - Q/Omega) with C = B0 (1/V1 + 1/V2); two-chamber
    f_i = E(p_i)/V_i (inflow_i/Omega -+ A_P dy/dpsi). The actuator and the poppets do not
    depend on the motion."""
    area = p[H_AREA]
    v1 = p[H_V01] - area * y
    v2 = p[H_V02] + area * y
    if int(p[H_MODEL]) == SINGLE_STATE:
        capacity = (v1 + v2) / (v1 * v2) / p[H_BETA]
        slope = area * (1.0 / (v1 * v1) - 1.0 / (v2 * v2)) / p[H_BETA]  # dC/dy
        J[0, column] = gain * slope * f[0] / capacity
        J[0, column + 1] = gain * capacity * area
        return
    e_l, alpha, n, p_atm = p[H_EL], p[H_ALPHA], p[H_N], p[H_PATM]
    liquid_a, gas_a = cp.fluid_terms(x[0], e_l, alpha, n, p_atm)
    liquid_b, gas_b = cp.fluid_terms(x[1], e_l, alpha, n, p_atm)
    J[0, column] = gain * f[0] * area / v1
    J[1, column] = -gain * f[1] * area / v2
    J[0, column + 1] = gain * cp.modulus_of(x[0], liquid_a, gas_a, e_l, n) / v1 * area
    J[1, column + 1] = -gain * cp.modulus_of(x[1], liquid_b, gas_b, e_l, n) / v2 * area


@nb.njit(**INNER)
def core_signals(psi, c, s, x, mode, p, y, rate, out):
    """The named signals (SIGNAL_NAMES) for the piston motion y, dy/dpsi."""
    command, actual, dp, q_main, q_static, q_leak, q_pop = operating_point(psi, c, s, x, p)
    signal_values(x, mode, p, y, rate, command, actual, dp, q_main, q_static, q_leak, q_pop, out)


@nb.njit(**INNER)
def signal_values(x, mode, p, y, rate, command, actual, dp, q_main, q_static, q_leak, q_pop, out):
    """The signals from the operating point (:func:`operating_point`)."""
    area = p[H_AREA]
    omega = p[H_OMEGA]
    inv_omega = p[H_INV_OMEGA]
    v1 = p[H_V01] - area * y
    v2 = p[H_V02] + area * y
    two = int(p[H_MODEL]) == TWO_CHAMBER
    if two:
        p1, p2 = x[0], x[1]
    else:
        p1, p2 = math.nan, math.nan
    q_relief = q_static + q_pop
    q_total = q_main + q_relief + q_leak
    velocity = rate * omega
    fr = cp.friction(velocity, p[H_FR_COUL], p[H_FR_VISC], p[H_FR_VS])
    force = area * dp + fr
    out[S_FORCE] = force
    out[S_DISPLACEMENT] = y
    out[S_VELOCITY] = velocity
    out[S_VALVE] = p[H_REF] * actual
    out[S_DP] = dp
    out[S_P1] = p1
    out[S_P2] = p2
    out[S_Q_PISTON] = area * velocity
    out[S_Q_VALVE] = q_total  # every restrictor between the chambers: the balance is Q_P = Q_beta + Q_V
    out[S_Q_RELIEF] = q_relief
    out[S_Q_LEAK] = q_leak
    q_check = 0.0
    if two:
        q_check = _check_flow(p1, p) + _check_flow(p2, p)
    out[S_Q_CHECK] = q_check
    out[S_Q_COMP] = area * velocity - q_total  # Q_beta: what compresses the fluid (and fills it, Q_check)
    lift_a, lift_b = 0.0, 0.0
    if int(p[H_REL_KIND]) == DYNAMIC_RELIEF:
        lift_a, lift_b = x[int(p[H_I_POP])], x[int(p[H_I_POP]) + 2]
    out[S_LIFT_A] = lift_a
    out[S_LIFT_B] = lift_b
    out[S_COMMAND] = command
    out[S_OPENING] = actual
    relief_open = 0.0
    kind = int(p[H_REL_KIND])
    if kind == STATIC_RELIEF and abs(dp) > p[H_REL_CRACK]:
        relief_open = 1.0
    if kind == DYNAMIC_RELIEF and (mode[MODE_A] != SEATED or mode[MODE_B] != SEATED):
        relief_open = 1.0
    out[S_RELIEF_OPEN] = relief_open
    out[S_SATURATED] = _saturated(command, x, mode, p)
    out[S_W_WORK] = force * rate
    out[S_W_FRICTION] = fr * rate
    if two:
        e_l, alpha, n, p_atm = p[H_EL], p[H_ALPHA], p[H_N], p[H_PATM]
        liquid_a, gas_a = cp.fluid_terms(p1, e_l, alpha, n, p_atm)
        liquid_b, gas_b = cp.fluid_terms(p2, e_l, alpha, n, p_atm)
        va = cp.volume_of(liquid_a, gas_a, alpha)
        vb = cp.volume_of(liquid_b, gas_b, alpha)
        v_up = va if dp >= 0.0 else vb
        drop = cp.potential_difference(p1, p2, liquid_a, liquid_b, e_l, alpha, n, p_atm)
        # a restrictor dissipates mdot (H(p1) - H(p2)) / rho_atm = Q / v(P_up) (H(p1) - H(p2))
        k = drop / v_up * inv_omega
        out[S_W_VALVE] = q_main * k
        out[S_W_RELIEF] = q_relief * k
        out[S_W_LEAK] = q_leak * k
        check = 0.0
        if p[H_CV_P] >= 0.0:
            pc = p[H_CV_P]
            liquid_c = math.exp(-(pc - p_atm) / e_l)
            vc = p[H_V_UP]
            check = (_check_flow(p1, p) * cp.potential_difference(pc, p1, liquid_c, liquid_a, e_l, alpha, n, p_atm)
                     + _check_flow(p2, p) * cp.potential_difference(pc, p2, liquid_c, liquid_b, e_l, alpha, n,
                                                                     p_atm)) / vc
        out[S_W_CHECK] = check * inv_omega
        out[S_W_STORED] = 0.0
        out[S_MASS] = p[H_RHO] * (v1 / va + v2 / vb)
    else:
        out[S_W_VALVE] = dp * q_main * inv_omega
        out[S_W_RELIEF] = dp * q_relief * inv_omega
        out[S_W_LEAK] = dp * q_leak * inv_omega
        out[S_W_CHECK] = 0.0
        # closed int dp Q_beta dt = closed int dp K d dp = -closed int (dp^2/2) dK,
        # K = beta V1 V2/(V1+V2): an independent quadrature, so W_PC - sum of the terms
        # measures the solution's error
        out[S_W_STORED] = -0.5 * dp * dp * p[H_BETA] * area * (v1 - v2) / (v1 + v2) * rate
        out[S_MASS] = 0.0
    out[S_FRICTION] = fr


@nb.njit(**INNER)
def _saturated(command, x, mode, p):
    kind = int(p[H_ACT_KIND])
    if kind == IDEAL:
        return 0.0
    if mode[MODE_ACT] != ACT_FREE:
        return 1.0
    if kind == FIRST_ORDER:
        i = int(p[H_I_ACT])
        if abs(p[H_ACT_W] * (command - x[i])) > p[H_ACT_RATE]:
            return 1.0
    return 0.0


@nb.njit(**INNER)
def core_switches(psi, c, s, x, mode, p, g):
    """The switching functions (see the SW_* layout); unused ones are constant."""
    for k in range(N_SWITCHES):
        g[k] = 1.0
    two = int(p[H_MODEL]) == TWO_CHAMBER
    dp = x[0] - x[1] if two else x[0]
    g[SW_CROSS] = dp
    if int(p[H_REL_KIND]) == STATIC_RELIEF:
        g[SW_RELIEF] = dp - p[H_REL_CRACK]
        g[SW_RELIEF + 1] = -dp - p[H_REL_CRACK]
        g[SW_RELIEF + 2] = dp - p[H_REL_FULL]
        g[SW_RELIEF + 3] = -dp - p[H_REL_FULL]
    if two:
        g[SW_FLOOR] = x[0] - p[H_PMIN]
        g[SW_FLOOR + 1] = x[1] - p[H_PMIN]
        if p[H_CV_P] >= 0.0:  # where each check valve starts to open (LAND: its law has a corner)
            g[SW_CHECK] = p[H_CV_P] - p[H_CV_CRACK] - x[0]
            g[SW_CHECK + 1] = p[H_CV_P] - p[H_CV_CRACK] - x[1]
    if int(p[H_REL_KIND]) == DYNAMIC_RELIEF:
        # in lifts of x_max: the spring force at full lift, k x_max, is the unit of force
        i = int(p[H_I_POP])
        full = p[H_POP_KS] * p[H_POP_XMAX]
        for k in range(2):
            j = i + 2 * k
            push = (p[H_POP_AS] * (dp if k == 0 else -dp) - p[H_POP_FPRE]) / full
            if mode[k] == SEATED:
                g[SW_POPPET + 2 * k] = -push
            elif mode[k] == FREE:
                g[SW_POPPET + 2 * k] = x[j] / p[H_POP_XMAX] + SEAT_MARGIN
                g[SW_POPPET + 2 * k + 1] = 1.0 + SEAT_MARGIN - x[j] / p[H_POP_XMAX]
            else:
                g[SW_POPPET + 2 * k] = push - 1.0
    kind = int(p[H_ACT_KIND])
    if kind != IDEAL:
        # in normalized opening (rates over the limit, accelerations over omega^2)
        i = int(p[H_I_ACT])
        command = cp.activity(psi, c, s, p, int(p[H_OFF_ACT]))
        w = p[H_ACT_W]
        m = mode[MODE_ACT]
        lo, hi, limit = p[H_ACT_MIN], p[H_ACT_MAX], p[H_ACT_RATE]
        if kind == FIRST_ORDER:
            if m == ACT_FREE:
                if math.isfinite(limit):
                    g[SW_ACT] = 1.0 - w * (command - x[i]) / limit
                    g[SW_ACT + 1] = 1.0 + w * (command - x[i]) / limit
                g[SW_ACT + 2] = x[i] - lo + ACT_MARGIN
                g[SW_ACT + 3] = hi - x[i] + ACT_MARGIN
            elif m == AT_MIN:
                g[SW_ACT + 2] = lo - command
            else:
                g[SW_ACT + 3] = command - hi
        else:
            accel = (command - x[i]) - 2.0 * p[H_ACT_Z] * x[i + 1] / w
            if m == ACT_FREE:
                if math.isfinite(limit):
                    g[SW_ACT] = 1.0 + ACT_MARGIN - x[i + 1] / limit
                    g[SW_ACT + 1] = 1.0 + ACT_MARGIN + x[i + 1] / limit
                g[SW_ACT + 2] = x[i] - lo + ACT_MARGIN
                g[SW_ACT + 3] = hi - x[i] + ACT_MARGIN
            elif m == RATE_UP:
                g[SW_ACT] = accel
                g[SW_ACT + 3] = hi - x[i]
            elif m == RATE_DOWN:
                g[SW_ACT + 1] = -accel
                g[SW_ACT + 2] = x[i] - lo
            elif m == AT_MIN:
                g[SW_ACT + 2] = lo - command
            else:
                g[SW_ACT + 3] = command - hi


@nb.njit(**INNER)
def core_transition(k, psi, c, s, x, mode, p):
    """Mode changes of the poppets and the actuator at EVENT switch k."""
    if SW_POPPET <= k < SW_POPPET + 4:
        which = (k - SW_POPPET) // 2
        slot = (k - SW_POPPET) % 2
        j = int(p[H_I_POP]) + 2 * which
        if mode[which] == SEATED:
            mode[which] = FREE
            x[j], x[j + 1] = 0.0, 0.0
        elif mode[which] == FREE:
            if slot == 0:  # seats, inelastic
                mode[which] = SEATED
                x[j], x[j + 1] = 0.0, 0.0
            else:  # reaches its stop, inelastic
                mode[which] = AT_STOP
                x[j], x[j + 1] = p[H_POP_XMAX], 0.0
        else:
            mode[which] = FREE
            x[j + 1] = 0.0
        return
    if SW_ACT <= k < SW_ACT + 4:
        i = int(p[H_I_ACT])
        slot = k - SW_ACT
        second = int(p[H_ACT_KIND]) == SECOND_ORDER
        m = mode[MODE_ACT]
        if m == ACT_FREE:
            if slot == 0:
                mode[MODE_ACT] = RATE_UP
                x[i + 1] = p[H_ACT_RATE]
            elif slot == 1:
                mode[MODE_ACT] = RATE_DOWN
                x[i + 1] = -p[H_ACT_RATE]
            elif slot == 2:
                mode[MODE_ACT] = AT_MIN
                x[i] = p[H_ACT_MIN]
                if second:
                    x[i + 1] = 0.0
            else:
                mode[MODE_ACT] = AT_MAX
                x[i] = p[H_ACT_MAX]
                if second:
                    x[i + 1] = 0.0
        elif (m == RATE_UP and slot == 3) or (m == RATE_DOWN and slot == 2):
            mode[MODE_ACT] = AT_MAX if slot == 3 else AT_MIN
            x[i] = p[H_ACT_MAX] if slot == 3 else p[H_ACT_MIN]
            x[i + 1] = 0.0
        else:
            mode[MODE_ACT] = ACT_FREE


@nb.njit(**INNER)
def core_invariants(psi, c, s, x, mode, p, y, out):
    """The two-chamber model conserves the mass of both chambers: its value minus the
    mass filled at the charge pressure (kg)."""
    area = p[H_AREA]
    v1 = p[H_V01] - area * y
    v2 = p[H_V02] + area * y
    e_l, alpha, n, p_atm = p[H_EL], p[H_ALPHA], p[H_N], p[H_PATM]
    mass = p[H_RHO] * (v1 / cp.specific_volume(x[0], e_l, alpha, n, p_atm)
                       + v2 / cp.specific_volume(x[1], e_l, alpha, n, p_atm))
    out[0] = mass - p[H_MASS0]


# ----------------------------------------------------------------------------- the kernels
@rhs_kernel
def rhs(psi, c, s, x, mode, p, f):
    y, rate = cp.excitation(psi, c, s, p, int(p[H_OFF_EXC]))
    core_rhs(psi, c, s, x, mode, p, y, rate, f)


@jacobian_kernel
def jacobian(psi, c, s, x, mode, p, J):
    y, rate = cp.excitation(psi, c, s, p, int(p[H_OFF_EXC]))
    core_jacobian(psi, c, s, x, mode, p, y, rate, J)


@rhs_kernel
def signals(psi, c, s, x, mode, p, out):
    y, rate = cp.excitation(psi, c, s, p, int(p[H_OFF_EXC]))
    core_signals(psi, c, s, x, mode, p, y, rate, out)


@rhs_kernel
def rhs_signals(psi, c, s, x, mode, p, out):
    """dx/dpsi into out[:n] and the signals into out[n:], sharing one operating point: the
    integrator's stages need both, and each costs about as much as the other alone."""
    y, rate = cp.excitation(psi, c, s, p, int(p[H_OFF_EXC]))
    n = int(p[H_N_STATES])
    command, actual, dp, q_main, q_static, q_leak, q_pop = operating_point(psi, c, s, x, p)
    derivatives(psi, c, s, x, mode, p, y, rate, command, dp, q_main + q_static + q_leak + q_pop, out[:n])
    signal_values(x, mode, p, y, rate, command, actual, dp, q_main, q_static, q_leak, q_pop, out[n:])


@rhs_kernel
def switches(psi, c, s, x, mode, p, g):
    core_switches(psi, c, s, x, mode, p, g)


@transition_kernel
def transition(k, psi, c, s, x, mode, p):
    core_transition(k, psi, c, s, x, mode, p)


@rhs_kernel
def invariants(psi, c, s, x, mode, p, out):
    y, _ = cp.excitation(psi, c, s, p, int(p[H_OFF_EXC]))
    core_invariants(psi, c, s, x, mode, p, y, out)


#: The kinds of the switches (fixed layout; an unused switch is a constant).
SWITCH_KINDS = (LAND, LAND, LAND, LAND, LAND, FAIL, FAIL, LAND, LAND, EVENT, EVENT, EVENT, EVENT, EVENT, EVENT,
                EVENT, EVENT)
