"""The compiled blade-and-damper system: an articulated blade's lag motion driving any damper
of :mod:`semidamp.models.damper_kernel` (MODEL.md section 9).

The blade adds two states after the damper's, the lag angle zeta (rad, positive opposite to
rotation) and its azimuth rate zeta' = d zeta / d psi (rad/rad). With psi = Omega t::

    I_b Omega^2 zeta'' + C_s Omega zeta' + (e S_b Omega^2 + K_zeta) zeta + d_a F_D = M(psi) + M_cor(psi)

M is the prescribed aerodynamic lag moment, M_cor = -2 I_b Omega^2 beta beta' the Coriolis
moment of a prescribed flap beta(psi); the damper's piston follows y_P = d_a zeta. The damper's
own functions (:func:`~semidamp.models.damper_kernel.core_rhs` and the rest) take that motion
as an argument, so the damper is not written again here, and the integrator sees one more
vector field.

The rotor block of ``p`` starts at ``p[H_OFF_ROTOR]`` (in the damper's header).
"""

from __future__ import annotations

import numba as nb

from semidamp.models import components as cp
from semidamp.models import damper_kernel as dk
from semidamp.models.kernels import INNER, jacobian_kernel, rhs_kernel, transition_kernel

#: Where the damper's header keeps the offset of the rotor block.
H_OFF_ROTOR = 49

# the rotor block: scalars, then the harmonic series of the lag moment (N m), the flap angle (rad)
# and the in-plane aerodynamic root force (N), each packed as a multiharmonic motion is
# (components.excitation evaluates them, with their azimuth derivative)
(R_INERTIA, R_DAMPING, R_STIFFNESS, R_ARM, R_OMEGA, R_FIRST_MOMENT, R_MASS, R_OFFSET, R_N_MOMENT, R_N_FLAP,
 R_N_FORCE, R_OFF_MOMENT, R_OFF_FLAP, R_OFF_FORCE) = range(14)
R_HEADER = 14

# signals after the damper's: lag angle (rad), rate (rad/s) and acceleration (rad/s^2), the
# moments (N m), the rotating-frame root shears (N, lag direction and radial), and the powers
# per dpsi whose cycle integrals make the blade's energy balance (J)
(S_ZETA, S_ZETA_RATE, S_ZETA_ACCELERATION, S_LAG_MOMENT, S_CORIOLIS_MOMENT, S_SHEAR_LAG, S_SHEAR_RADIAL,
 S_W_AERO, S_W_CORIOLIS, S_W_STRUCTURAL) = range(dk.N_SIGNALS, dk.N_SIGNALS + 10)
SIGNAL_NAMES = dk.SIGNAL_NAMES + ("lag_angle", "lag_rate", "lag_acceleration", "lag_moment", "coriolis_moment",
                                  "shear_lag", "shear_radial", "power_aero", "power_coriolis", "power_structural")
N_SIGNALS = len(SIGNAL_NAMES)


@nb.njit(**INNER)
def _motion(x, p):
    """(index of zeta in x, y_P in m, dy_P/dpsi in m/rad)."""
    i = int(p[dk.H_N_STATES])
    arm = p[int(p[H_OFF_ROTOR]) + R_ARM]
    return i, arm * x[i], arm * x[i + 1]


@nb.njit(**INNER)
def damper_force(x, p, rate):
    """F_D in N: A_P (p1 - p2) plus the seal friction at the piston velocity."""
    dp = x[0] - x[1] if int(p[dk.H_MODEL]) == dk.TWO_CHAMBER else x[0]
    velocity = rate * p[dk.H_OMEGA]
    return p[dk.H_AREA] * dp + cp.friction(velocity, p[dk.H_FR_COUL], p[dk.H_FR_VISC], p[dk.H_FR_VS])


@nb.njit(**INNER)
def _moments(psi, c, s, p):
    """(aerodynamic lag moment, Coriolis moment) in N m at psi."""
    o = int(p[H_OFF_ROTOR])
    moment, _ = cp.excitation(psi, c, s, p, o + int(p[o + R_OFF_MOMENT]))
    coriolis = 0.0
    if int(p[o + R_N_FLAP]) >= 0:
        beta, beta_rate = cp.excitation(psi, c, s, p, o + int(p[o + R_OFF_FLAP]))
        coriolis = -2.0 * p[o + R_INERTIA] * p[o + R_OMEGA] ** 2 * beta * beta_rate
    return moment, coriolis


@nb.njit(**INNER)
def _acceleration(psi, c, s, x, p, force):
    """zeta'' (rad/rad^2) of the blade's lag equation."""
    o = int(p[H_OFF_ROTOR])
    i = int(p[dk.H_N_STATES])
    omega = p[o + R_OMEGA]
    moment, coriolis = _moments(psi, c, s, p)
    load = (moment + coriolis - p[o + R_DAMPING] * omega * x[i + 1] - p[o + R_STIFFNESS] * x[i]
            - p[o + R_ARM] * force)
    return load / (p[o + R_INERTIA] * omega * omega)


@rhs_kernel
def rhs(psi, c, s, x, mode, p, f):
    i, y, rate = _motion(x, p)
    dk.core_rhs(psi, c, s, x, mode, p, y, rate, f)
    f[i] = x[i + 1]
    f[i + 1] = _acceleration(psi, c, s, x, p, damper_force(x, p, rate))


@jacobian_kernel
def jacobian(psi, c, s, x, mode, p, J):
    """The damper's block from its analytic Jacobian, its columns through the piston's motion
    from :func:`~semidamp.models.damper_kernel.motion_columns` (they were central differences
    of its right-hand side, four calls of it: with two chambers 1155 ns a Jacobian against 380
    now), the blade's rows by hand."""
    i, y, rate = _motion(x, p)
    o = int(p[H_OFF_ROTOR])
    arm = p[o + R_ARM]
    dk.core_jacobian(psi, c, s, x, mode, p, y, rate, J)
    # the blade's first row (still zero) holds the damper's rates meanwhile: a kernel
    # allocates nothing
    rates = J[i]
    dk.core_rhs(psi, c, s, x, mode, p, y, rate, rates)
    dk.motion_columns(x, p, y, rates, J, i, arm)
    for r in range(i + 2):
        rates[r] = 0.0
    omega = p[o + R_OMEGA]
    inertia = p[o + R_INERTIA] * omega * omega
    J[i, i + 1] = 1.0
    area = p[dk.H_AREA]
    J[i + 1, 0] = -arm * area / inertia
    if int(p[dk.H_MODEL]) == dk.TWO_CHAMBER:
        J[i + 1, 1] = arm * area / inertia
    J[i + 1, i] = -p[o + R_STIFFNESS] / inertia
    # friction: dF/d zeta' = dF/dv * d_a Omega
    slope = cp.friction_slope(rate * p[dk.H_OMEGA], p[dk.H_FR_COUL], p[dk.H_FR_VISC], p[dk.H_FR_VS])
    J[i + 1, i + 1] = -(p[o + R_DAMPING] * omega + arm * slope * arm * p[dk.H_OMEGA]) / inertia


@rhs_kernel
def signals(psi, c, s, x, mode, p, out):
    i, y, rate = _motion(x, p)
    dk.core_signals(psi, c, s, x, mode, p, y, rate, out)
    _blade_signals(psi, c, s, x, p, i, _acceleration(psi, c, s, x, p, out[dk.S_FORCE]), out)


@rhs_kernel
def rhs_signals(psi, c, s, x, mode, p, out):
    """rhs into out[:n] and signals into out[n:] from one operating point of the damper."""
    i, y, rate = _motion(x, p)
    n = i + 2
    f = out[:n]
    sig = out[n:]
    command, actual, dp, q_main, q_static, q_leak, q_pop = dk.operating_point(psi, c, s, x, p)
    dk.derivatives(psi, c, s, x, mode, p, y, rate, command, dp, q_main + q_static + q_leak + q_pop, f)
    dk.signal_values(x, mode, p, y, rate, command, actual, dp, q_main, q_static, q_leak, q_pop, sig)
    acceleration = _acceleration(psi, c, s, x, p, sig[dk.S_FORCE])
    f[i] = x[i + 1]
    f[i + 1] = acceleration
    _blade_signals(psi, c, s, x, p, i, acceleration, sig)


@nb.njit(**INNER)
def _blade_signals(psi, c, s, x, p, i, acceleration, out):
    """The blade's signals (after the damper's) for its lag acceleration (rad/rad^2)."""
    o = int(p[H_OFF_ROTOR])
    omega = p[o + R_OMEGA]
    moment, coriolis = _moments(psi, c, s, p)
    zeta, zeta_rate = x[i], x[i + 1]
    lag_force = 0.0
    if int(p[o + R_N_FORCE]) >= 0:
        lag_force, _ = cp.excitation(psi, c, s, p, o + int(p[o + R_OFF_FORCE]))
    first = p[o + R_FIRST_MOMENT]
    out[S_ZETA] = zeta
    out[S_ZETA_RATE] = zeta_rate * omega
    out[S_ZETA_ACCELERATION] = acceleration * omega * omega
    out[S_LAG_MOMENT] = moment
    out[S_CORIOLIS_MOMENT] = coriolis
    # root shears into the hub (rotating frame): S_x = X + S_b (Omega^2 zeta - zeta_tt),
    # S_r = Omega^2 (e M_b + S_b) - 2 Omega S_b zeta_t
    out[S_SHEAR_LAG] = lag_force + first * omega * omega * (zeta - acceleration)
    out[S_SHEAR_RADIAL] = omega * omega * (p[o + R_OFFSET] * p[o + R_MASS] + first) - 2.0 * omega * first * (
        zeta_rate * omega)
    # powers per dpsi: closed int M dzeta, closed int M_cor dzeta, closed int C_s zeta_t^2 dt
    out[S_W_AERO] = moment * zeta_rate
    out[S_W_CORIOLIS] = coriolis * zeta_rate
    out[S_W_STRUCTURAL] = p[o + R_DAMPING] * omega * zeta_rate * zeta_rate


@rhs_kernel
def switches(psi, c, s, x, mode, p, g):
    dk.core_switches(psi, c, s, x, mode, p, g)
    # the chambers' volumes, which the blade (unlike a prescribed motion) may drive to zero
    i, y, _ = _motion(x, p)
    area = p[dk.H_AREA]
    g[dk.N_SWITCHES] = (p[dk.H_V01] - area * y) / p[dk.H_V01]
    g[dk.N_SWITCHES + 1] = (p[dk.H_V02] + area * y) / p[dk.H_V02]


@transition_kernel
def transition(k, psi, c, s, x, mode, p):
    dk.core_transition(k, psi, c, s, x, mode, p)


@rhs_kernel
def invariants(psi, c, s, x, mode, p, out):
    _, y, _ = _motion(x, p)
    dk.core_invariants(psi, c, s, x, mode, p, y, out)


#: the damper's switches and the two chamber-volume floors (a failure: the stroke is too long)
N_SWITCHES = dk.N_SWITCHES + 2
SWITCH_NAMES = dk.SWITCH_NAMES + ("chamber 1 emptied by the blade's stroke", "chamber 2 emptied by the blade's stroke")
