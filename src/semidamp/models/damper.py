"""The hydraulic damper as one compiled model: single-state (paper Eq. 16) or two chambers
at a charge pressure with entrained air (MODEL.md section 8), with any of a valve
actuator, static or dynamic relief valves, check valves, leakage and seal friction.

:class:`HydraulicDamper` packs the Python objects into the parameter array of
:mod:`semidamp.models.damper_kernel` and is a :class:`~semidamp.models.base.KernelModel`:
the compiled solvers run its kernels, the SciPy solvers call the same kernels point by
point. :class:`~semidamp.models.single_state.SingleStateDamper` stays the independent
NumPy implementation of Eq. 16 that the tests compare with.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from semidamp.analysis import ENERGY_SIGNALS
from semidamp.errors import InputError
from semidamp.excitation import AbstractExcitation
from semidamp.models import damper_kernel as dk
from semidamp.models import packing
from semidamp.models.base import AbstractDamperModel, KernelModel
from semidamp.models.kernels import LAND, CompiledSystem, Kernels
from semidamp.params import DamperGeometry, Fluid
from semidamp.parts import Actuator, DynamicRelief, Friction, Replenishment
from semidamp.restrictors import require_integrable_at_zero
from semidamp.valve import ActiveValve

CHAMBER_MODELS = ("single-state", "two-chamber")
KERNELS = Kernels(dk.rhs, dk.signals, dk.jacobian, dk.switches, dk.transition, dk.invariants, dk.rhs_signals)
#: Azimuths (rad) of the quasi-static pressure scale and of the valve's relaxation rate;
#: built once: a sweep packs thousands of dampers, and each linspace costs microseconds.
SCALE_AZIMUTHS = np.linspace(0.0, 2.0 * np.pi, 721)
SLOPE_AZIMUTHS = np.linspace(0.0, 2.0 * np.pi, 73)
#: Signals that share a scale (index arrays, built once: a list index costs a conversion each time).
_FORCES = np.array([dk.S_FORCE, dk.S_FRICTION])
_PRESSURES = np.array([dk.S_DP, dk.S_P1, dk.S_P2])
_FLOWS = np.array([dk.S_Q_PISTON, dk.S_Q_VALVE, dk.S_Q_RELIEF, dk.S_Q_LEAK, dk.S_Q_COMP, dk.S_Q_CHECK])
_LIFTS = np.array([dk.S_LIFT_A, dk.S_LIFT_B])
_INDICATORS = np.array([dk.S_RELIEF_OPEN, dk.S_SATURATED])
_POWERS = np.array([dk.S_W_WORK, dk.S_W_VALVE, dk.S_W_RELIEF, dk.S_W_LEAK, dk.S_W_CHECK, dk.S_W_FRICTION,
                    dk.S_W_STORED])
SCALE_AZIMUTHS.flags.writeable = False
SLOPE_AZIMUTHS.flags.writeable = False

NO_INVARIANTS = Kernels(dk.rhs, dk.signals, dk.jacobian, dk.switches, dk.transition, None, dk.rhs_signals)
#: The friction of a damper without [friction]: none.
NO_FRICTION = Friction()


def overdamping(zeta: float) -> float:
    """The fastest eigenvalue of m x'' + c x' + k x = 0 per its natural frequency: 1 up to
    critical damping, zeta + sqrt(zeta^2 - 1) beyond (7.9 at zeta = 4: an overdamped poppet is
    stiffer than its natural frequency says)."""
    return zeta + math.sqrt(zeta * zeta - 1.0) if zeta > 1.0 else 1.0


def motion_numbers(excitation) -> tuple[float, float, np.ndarray]:
    """(max |dy_P/dpsi| in m/rad, max |y_P| in m, kinks) of a motion: kept on it, so cases
    that share it (a sweep over the valve) compute them once."""

    def compute():
        rate = float(np.max(np.abs(excitation.rate(SCALE_AZIMUTHS))))
        return rate, max(abs(v) for v in excitation.stroke()), np.asarray(excitation.kinks(), dtype=float)

    return packing.memo(excitation, "motion", compute)


def quasi_static_drop(valve: ActiveValve, geometry: DamperGeometry, excitation, psi) -> np.ndarray:
    """The incompressible pressure difference q^-1(A_P dy_P/dt) (Eq. 8), in Pa, or zeros
    when the restrictor has no inverse law."""
    if not valve.restrictor.has_pressure_drop:
        return np.zeros(np.shape(psi))
    if psi is SCALE_AZIMUTHS:  # the velocities there kept on the motion: a sweep's cases share it
        velocity = packing.memo(excitation, "scale_velocity", lambda: excitation.velocity(SCALE_AZIMUTHS))
    else:
        velocity = excitation.velocity(psi)
    return np.asarray(valve.pressure_drop(geometry.piston_area * velocity, psi), dtype=float)


def replenished_charge(charge_pressure: float, replenishment: Replenishment,
                       shut: Callable[[float], KernelModel]) -> float:
    """The charge pressure whose mass the periodic orbit with check valves has.

    Check valves only add fluid, and a chamber they do not reach keeps its mass: every
    orbit on which they stay shut is periodic, so the orbit alone does not fix the mass.
    The one a damper reaches from its charge p0 has p0's mass when its lowest chamber
    pressure stays at or above where the valves crack (p_c - p_crack); otherwise the
    valves fill it until that lowest pressure is exactly there and they pass nothing
    more. That charge is found by Brent's method on orbits without the valves (the
    lowest pressure rises with the charge), each solved by the compiled shooting.
    ``shut(charge)`` is the model with the valves shut, charged at ``charge``: the damper
    alone on its prescribed motion, or the damper on its blade, whose motion the charge
    changes (the damper's own orbit on the blade's guessed motion misses the cracking
    point there: measured 336 Pa below it, and no orbit then kept that mass).
    """
    from scipy.optimize import brentq

    from semidamp.solvers.auto import AutoSolver

    target = replenishment.pressure - replenishment.crack_pressure
    # auto: where Newton stalls at the integrator's noise it solves once more at rtol / 10
    # (measured: plain two-chamber cases with check valves stalled at 1.7-4 x 1e-10 and
    # could not be built)
    solver = AutoSolver(rtol=1e-10, tolerance=1e-10, raise_on_failure=False)

    def margin(charge: float) -> float:
        """Lowest chamber pressure over the orbit charged at ``charge``, minus target
        (-target where that orbit falls below the floor: then the valves are needed)."""
        solution = solver.solve(shut(charge))
        if solution.report.status == "invalid-input":
            return -target
        if not solution.report.converged:
            raise InputError(f"the orbit with the check valves shut at a charge of {charge:g} Pa does not "
                             f"converge ({solution.report.message}); the replenished mass cannot be found.")
        return solution.summary(0).chamber_pressure_min - target

    p0 = charge_pressure
    below = margin(p0)
    if below >= 0.0:
        return p0
    # the lowest pressure rises about one for one with the charge: step up until above
    high = p0 + max(-below, target)
    for _ in range(40):
        if margin(high) >= 0.0:
            break
        high += 2.0 * (high - p0)
    return brentq(margin, p0, high, xtol=1e-10 * high, rtol=1e-12)


class HydraulicDamper(KernelModel, AbstractDamperModel):
    """A damper of the real device's parts, solved on the compiled path.

    ``chambers`` is ``"single-state"`` (state dp, Eq. 16, constant compressibility) or
    ``"two-chamber"`` (states p1, p2 absolute; mass conserved; the fluid's air fraction
    makes the modulus depend on pressure). The valve's activity is the actuator's command
    when there is an ``actuator``; ``relief`` is a dynamic relief pair (a static relief
    valve is part of the valve's restrictor network); ``replenishment`` check valves need
    two chambers. ``pressure_scale`` (Pa) replaces the quasi-static peak as the states'
    scale, and ``start_drop`` (Pa) is the quasi-static drop at psi = 0 when the caller has
    sampled it already. ``orbit_charge`` (Pa) is the charge whose mass the orbit with
    ``replenishment`` has (:func:`replenished_charge`) when the caller found it: the damper
    on a blade finds it from the blade's orbits; otherwise it is found on ``excitation``.
    """

    def __init__(self, geometry: DamperGeometry, fluid: Fluid, valve: ActiveValve, excitation: AbstractExcitation,
                 chambers: str = "single-state", actuator: Actuator | None = None,
                 relief: DynamicRelief | None = None, replenishment: Replenishment | None = None,
                 friction: Friction | None = None, pressure_scale: float | None = None,
                 start_drop: float | None = None, orbit_charge: float | None = None) -> None:
        if chambers not in CHAMBER_MODELS:
            raise InputError(f"damper.model = {chambers!r} is unknown; allowed: {', '.join(CHAMBER_MODELS)}.")
        if fluid.incompressible:
            raise InputError("the hydraulic damper needs fluid.compressibility > 0 (0 is the incompressible model).")
        two = chambers == "two-chamber"
        if not two and fluid.air_fraction > 0.0:
            raise InputError("fluid.air_fraction needs absolute chamber pressures: set damper.model = 'two-chamber'.")
        if not two and replenishment is not None:
            raise InputError("[replenishment] check valves need damper.model = 'two-chamber'.")
        require_integrable_at_zero(valve.restrictor)
        static_relief = packing.relief_of(valve.restrictor)
        if relief is not None and static_relief is not None:
            raise InputError("a dynamic relief valve replaces the static one: give one of them, not both.")
        geometry.check_stroke(*excitation.stroke())
        self.geometry, self.fluid, self.valve, self.excitation = geometry, fluid, valve, excitation
        self.chambers, self.actuator, self.relief = chambers, actuator, relief
        self.replenishment, self.friction = replenishment, friction
        self.pressure_scale = pressure_scale
        self._start_drop = start_drop  # the quasi-static drop at psi = 0 when the caller has it
        self.orbit_charge = orbit_charge
        if two and not geometry.charge_pressure > fluid.min_pressure:
            raise InputError(
                f"damper.charge_pressure = {geometry.charge_pressure:g} Pa must be above fluid.min_pressure = "
                f"{fluid.min_pressure:g} Pa (both absolute)."
            )
        if actuator is not None:
            self._check_actuator_range(actuator)
        super().__init__(self._system(static_relief), excitation.frequency)

    # ------------------------------------------------------------------ checks
    def _check_actuator_range(self, actuator: Actuator) -> None:
        (psi_lo, lo), (psi_hi, hi) = self.valve.activity.extremes()
        saturates = getattr(self.valve.activity, "lower", None) is not None
        for value, psi, bound, name in ((lo, psi_lo, actuator.minimum, "minimum"),
                                        (hi, psi_hi, actuator.maximum, "maximum")):
            outside = value < bound if name == "minimum" else value > bound
            if outside and not saturates:
                raise InputError(
                    f"the activity commands a normalized opening of {value:.4g} at psi = {math.degrees(psi):.2f} deg, "
                    f"beyond actuator.{name} = {bound:g}; set activity.saturate = true (with activity.minimum) to let "
                    "the actuator saturate, or widen its stops."
                )

    # ------------------------------------------------------------------ packing
    def _system(self, static_relief) -> CompiledSystem:
        g, fl, valve = self.geometry, self.fluid, self.valve
        two = self.chambers == "two-chamber"
        omega = self.excitation.angular_frequency
        psi = SCALE_AZIMUTHS
        max_rate, max_stroke, motion_kinks = motion_numbers(self.excitation)
        if self.pressure_scale is not None:
            dp_scale = float(self.pressure_scale)
            drop_0 = self._start_drop
            if drop_0 is None:  # (a scalar through the vectorized law costs 12 us a case)
                drop_0 = float(quasi_static_drop(valve, g, self.excitation, 0.0))
        else:
            drop = quasi_static_drop(valve, g, self.excitation, psi)
            dp_scale = float(np.max(np.abs(drop))) if np.any(drop) else 1e6
            modulus = float(fl.modulus(g.charge_pressure)) if two else fl.bulk_modulus
            dp_scale = min(dp_scale, g.compression_pressure(*self.excitation.stroke(), modulus))
            drop_0 = float(drop[0])
        p0 = g.charge_pressure
        pscale = max(dp_scale, p0) if two else dp_scale
        header = np.zeros(dk.HEADER)
        header[dk.H_MODEL] = dk.TWO_CHAMBER if two else dk.SINGLE_STATE
        header[dk.H_AREA] = g.piston_area
        header[dk.H_V01] = g.chamber_volume
        header[dk.H_V02] = g.chamber_volume_2
        header[dk.H_OMEGA] = omega
        header[dk.H_INV_OMEGA] = 1.0 / omega
        header[dk.H_BETA] = fl.compressibility
        header[dk.H_EL] = fl.bulk_modulus
        header[dk.H_ALPHA] = fl.air_fraction
        header[dk.H_N] = fl.polytropic_index
        header[dk.H_PATM] = fl.atmospheric_pressure
        header[dk.H_PMIN] = fl.min_pressure
        header[dk.H_P0] = p0
        # the mixture's density at p_atm: masses are rho_atm V / v(P), v the specific volume
        header[dk.H_RHO] = fl.density / (1.0 + fl.air_fraction)
        header[dk.H_LEAK] = g.leakage
        header[dk.H_CV_P] = -1.0
        if self.replenishment is not None:
            header[dk.H_CV_P] = self.replenishment.pressure
            header[dk.H_CV_CRACK] = self.replenishment.crack_pressure
            header[dk.H_CV_K] = self.replenishment.flow_constant
            header[dk.H_CV_SPAN] = self.replenishment.opening_span
            header[dk.H_V_UP] = self._specific_volume(self.replenishment.pressure)
        fr = self.friction or NO_FRICTION
        header[dk.H_FR_COUL], header[dk.H_FR_VISC], header[dk.H_FR_VS] = fr.coulomb, fr.viscous, fr.smoothing_velocity
        n_chamber = 2 if two else 1
        names = ["pressure_1", "pressure_2"] if two else ["pressure_difference"]
        scales = [pscale] * n_chamber
        command0 = float(valve.activity.value(0.0))
        initial = []
        header[dk.H_I_ACT] = -1
        if self.actuator is not None:
            a = self.actuator
            header[dk.H_ACT_KIND] = dk.FIRST_ORDER if a.kind == "first-order" else dk.SECOND_ORDER
            header[dk.H_ACT_W] = a.omega
            header[dk.H_ACT_Z] = a.damping_ratio
            header[dk.H_ACT_RATE] = a.rate_limit
            header[dk.H_ACT_MIN], header[dk.H_ACT_MAX] = a.minimum, a.maximum
            header[dk.H_I_ACT] = len(names)
            names.append("actuator_opening")
            scales.append(1.0)
            initial.append(min(max(command0, a.minimum), a.maximum))
            if a.kind == "second-order":
                names.append("actuator_rate")
                scales.append(min(a.omega, a.rate_limit))
                initial.append(0.0)
        header[dk.H_I_POP] = -1
        if static_relief is not None:
            header[dk.H_REL_KIND] = dk.STATIC_RELIEF
            header[dk.H_REL_CRACK] = static_relief.crack_pressure
            header[dk.H_REL_FULL] = static_relief.full_open_pressure
        if self.relief is not None:
            r = self.relief
            header[dk.H_REL_KIND] = dk.DYNAMIC_RELIEF
            header[dk.H_REL_CRACK], header[dk.H_REL_FULL] = r.crack_pressure, r.full_open_pressure
            header[dk.H_REL_K], header[dk.H_REL_MAXA] = r.flow_constant, r.max_area
            header[dk.H_POP_MASS], header[dk.H_POP_C], header[dk.H_POP_KS] = r.mass, r.damping, r.stiffness
            header[dk.H_POP_AS], header[dk.H_POP_XMAX], header[dk.H_POP_FPRE] = r.seat_area, r.max_lift, r.preload
            header[dk.H_I_POP] = len(names)
            lift_rate = r.max_lift * 2.0 * math.pi * r.natural_frequency
            names += ["lift_a", "lift_rate_a", "lift_b", "lift_rate_b"]
            scales += [r.max_lift, lift_rate, r.max_lift, lift_rate]
        header[dk.H_N_STATES] = len(names)
        header[dk.H_SCALE] = pscale
        header[dk.H_REF] = valve.reference
        if two:
            orbit_charge = p0
            if self.replenishment is not None:
                if self.orbit_charge is None:
                    self.orbit_charge = replenished_charge(p0, self.replenishment, self._shut)
                orbit_charge = self.orbit_charge
            header[dk.H_MASS0] = (header[dk.H_RHO] * (g.chamber_volume + g.chamber_volume_2)
                                  / self._specific_volume(orbit_charge))
        exc = packing.excitation(self.excitation)
        act = packing.activity(valve)
        net = packing.network(valve.restrictor, valve.parameter)
        header[dk.H_OFF_EXC] = dk.HEADER
        header[dk.H_OFF_ACT] = dk.HEADER + exc.size
        header[dk.H_OFF_NET] = dk.HEADER + exc.size + act.size
        params = np.concatenate([header, exc, act, net])
        # initial state: the quasi-static pressure difference around the charge pressure
        dp0 = min(max(drop_0, -dp_scale), dp_scale)  # bounded where compression limits the pressure
        if two:
            half = 0.5 * dp0
            low = fl.min_pressure + 0.05 * (p0 - fl.min_pressure)
            for _ in range(60):
                chambers = self._with_charge_mass(max(p0 + half, low), max(p0 - half, low), header[dk.H_MASS0], low)
                if min(chambers) > low:
                    break
                # the charge's mass does not fit this spread with both chambers above the floor's
                # margin: a narrower one (the quasi-static drop can be far above what a relief
                # valve lets the orbit reach). Measured: a start with the mass 0.3 % high made
                # the marching solver find the orbit 2.2 MPa above the charge's
                half *= 0.8
        else:
            chambers = [dp0]
        x0 = np.array(chambers + initial + ([0.0] * 4 if self.relief is not None else []), dtype=float)
        kinks = np.concatenate([valve.activity.kinks(), motion_kinks])
        if kinks.size:  # (most activities and motions are smooth: np.unique costs microseconds)
            kinks = np.unique(kinks)
            kinks = kinks[(kinks > 0.0) & (kinks < 2.0 * np.pi)]
        force = g.piston_area * pscale
        stroke = max_stroke or 1.0
        rate = max_rate or 1.0
        signal_scale = np.ones(dk.N_SIGNALS)
        signal_scale[_FORCES] = force
        signal_scale[dk.S_DISPLACEMENT] = stroke
        signal_scale[dk.S_VELOCITY] = rate * omega
        signal_scale[dk.S_VALVE] = abs(valve.reference)
        signal_scale[_PRESSURES] = pscale
        flow = g.piston_area * rate * omega
        signal_scale[_FLOWS] = flow
        if self.relief is not None:
            signal_scale[_LIFTS] = self.relief.max_lift
        signal_scale[dk.S_MASS] = header[dk.H_MASS0] or 1.0
        # the indicators jump where their switches are: their integrals are exact by the
        # landing on those switches, and an error estimate across a jump would stall the step
        signal_scale[_INDICATORS] = np.inf
        # the powers per dpsi: about force x dy/dpsi
        power = force * rate
        signal_scale[_POWERS] = power
        kinds = list(dk.SWITCH_KINDS)
        if self.actuator is not None and self.actuator.kind == "first-order":
            kinds[dk.SW_ACT], kinds[dk.SW_ACT + 1] = LAND, LAND  # the rate limit clips a continuous law
        switch_scale = np.ones(dk.N_SWITCHES)
        switch_scale[: dk.SW_CHECK + 2] = pscale
        integrals = (dk.S_W_WORK, *dk.ENERGY_SIGNALS, dk.S_RELIEF_OPEN, dk.S_SATURATED)
        extremes = (dk.S_FORCE, dk.S_P1, dk.S_P2) if two else (dk.S_FORCE,)
        n_inv = 1 if two else 0
        mass_scale = np.array([header[dk.H_MASS0]]) if n_inv else np.empty(0)
        self._dp_scale = dp_scale
        self._pscale = pscale
        fast = 0.0
        if self.relief is not None:
            fast = max(fast, 2.0 * math.pi * self.relief.natural_frequency / omega
                       * overdamping(self.relief.damping_ratio))
        if self.actuator is not None:
            zeta = self.actuator.damping_ratio if self.actuator.kind == "second-order" else 0.0
            fast = max(fast, self.actuator.omega / omega * overdamping(zeta))
        # A chamber held by an open check valve relaxes at E / V dQ/dp, usually very fast; but
        # the periodic orbit passes nothing through them (its lowest pressure is at their
        # cracking point or above: replenished_charge), so that rate is not the orbit's and the
        # compiled periodic solvers do not count it (measured with check valves whose rate is
        # 1021 to 18,641 per rad: DOP853 meets 1e-6 of the peak in 1.0-1.2 ms, Radau in 3.7-3.9).
        # A marching solver fills the chambers through them from the charge: stiffness() has it.
        self._check_valve_rate = 0.0
        if self.replenishment is not None:
            r = self.replenishment
            slope = r.flow_constant / (2.0 * math.sqrt(r.crack_pressure + r.opening_span))
            self._check_valve_rate = fl.bulk_modulus / min(g.chamber_volume, g.chamber_volume_2) * slope / omega
        return CompiledSystem(
            kernels=KERNELS if n_inv else NO_INVARIANTS, params=params, state_names=tuple(names),
            state_scale=np.array(scales, dtype=float), initial_state=x0, signal_names=dk.SIGNAL_NAMES,
            signal_scale=signal_scale, harmonic_signals=(dk.S_FORCE,), integral_signals=integrals,
            extreme_signals=extremes, switch_kinds=tuple(kinds), switch_scale=switch_scale,
            switch_names=dk.SWITCH_NAMES, n_invariants=n_inv, invariant_scale=mass_scale,
            initial_mode=np.zeros(dk.N_MODES, dtype=np.int64), stops=kinks, run_in_switch=dk.SW_CROSS,
            run_in_decay=self.relief is None and self.actuator is None, has_jacobian=True, stiffness=fast,
        )

    def relaxation(self) -> float:
        """How fast (per rad) the chambers settle through the valve, E/V dQ/d dp (1/tau of
        the single-state model): fast for a wide-open valve on small chambers. Only a failed
        solve's message needs it, so it is not computed with every packing."""
        g, fl = self.geometry, self.fluid
        samples = SLOPE_AZIMUTHS
        slope = float(np.max(np.abs(self.valve.flow_derivative(np.full(samples.shape, 0.5 * self._dp_scale),
                                                               samples))))
        modulus = float(fl.modulus(g.charge_pressure)) if self.chambers == "two-chamber" else fl.bulk_modulus
        return modulus * (1.0 / g.chamber_volume + 1.0 / g.chamber_volume_2) * slope / self.excitation.angular_frequency

    def _with_charge_mass(self, p1: float, p2: float, mass0: float, low: float) -> list[float]:
        """(p1 + s, p2 + s) with the common shift s that gives the chambers at psi = 0 the
        charge's mass (Newton on s), so that even a marching solver starts on the orbit's mass."""
        g = self.geometry
        y = float(self.excitation.displacement(0.0))
        v1, v2 = g.chamber_volume - g.piston_area * y, g.chamber_volume_2 + g.piston_area * y
        rho = self.fluid.density / (1.0 + self.fluid.air_fraction)
        shift = 0.0
        for _ in range(60):
            a, b = p1 + shift, p2 + shift
            mass = rho * (v1 / self._specific_volume(a) + v2 / self._specific_volume(b))
            slope = rho * (v1 / self._specific_volume(a) / self.fluid.modulus(a)
                           + v2 / self._specific_volume(b) / self.fluid.modulus(b))
            step = (mass0 - mass) / slope
            shift += step
            if min(p1, p2) + shift < low:
                shift = low - min(p1, p2)
            if abs(step) <= 1e-14 * (abs(p1) + abs(p2)):
                break
        return [p1 + shift, p2 + shift]

    def _specific_volume(self, pressure: float) -> float:
        fl = self.fluid
        v = math.exp(-(pressure - fl.atmospheric_pressure) / fl.bulk_modulus)
        if fl.air_fraction > 0.0:
            v += fl.air_fraction * (fl.atmospheric_pressure / pressure) ** (1.0 / fl.polytropic_index)
        return v / (1.0 + fl.air_fraction)

    # ------------------------------------------------------------------ model interface
    def stiffness(self) -> float:
        """The compiled system's stiffness, or an open check valve's relaxation where faster:
        what the SciPy solvers choose their integrator by (a march from the charge fills the
        chambers through the check valves)."""
        return max(float(self.system.stiffness), self._check_valve_rate)

    @property
    def two_chamber(self) -> bool:
        return self.chambers == "two-chamber"

    def energy_terms(self, outputs):
        """Powers (W) of every dissipating element (and the single-state model's stored term)."""
        omega = self.angular_frequency
        return {key: outputs[name] * omega for key, name in ENERGY_SIGNALS.items()}

    def scale_reference(self) -> tuple[float, float, float]:
        return self._dp_scale, (self.friction.coulomb if self.friction else 0.0), self.geometry.piston_area

    def with_pressure_scale(self, scale: float):
        return HydraulicDamper(self.geometry, self.fluid, self.valve, self.excitation, self.chambers, self.actuator,
                               self.relief, self.replenishment, self.friction, pressure_scale=float(scale),
                               orbit_charge=self.orbit_charge)

    def _shut(self, charge: float) -> HydraulicDamper:
        """This damper with its check valves shut, charged at ``charge`` (Pa)."""
        return HydraulicDamper(replace(self.geometry, charge_pressure=charge), self.fluid, self.valve, self.excitation,
                               self.chambers, self.actuator, self.relief, None, self.friction, self.pressure_scale)

    def switch_message(self, k, psi):
        if k in (dk.SW_FLOOR, dk.SW_FLOOR + 1):
            chamber = 1 + k - dk.SW_FLOOR
            why = ("a liquid without air (fluid.air_fraction = 0) would cavitate here" if not self.fluid.air_fraction
                   else f"the air in the oil (fluid.air_fraction = {self.fluid.air_fraction:g}) does not hold it up")
            return (f"the pressure of chamber {chamber} falls below fluid.min_pressure = {self.fluid.min_pressure:g} "
                    f"Pa (absolute) at psi = {math.degrees(psi):.2f} deg: {why}. Raise damper.charge_pressure, add "
                    "fluid.air_fraction or [replenishment] check valves, or reduce the stroke.")
        return super().switch_message(k, psi)

    def describe(self) -> str:
        parts = [self.chambers]
        if self.fluid.air_fraction:
            parts.append(f"air {self.fluid.air_fraction:g}")
        if self.actuator is not None:
            parts.append(f"{self.actuator.kind} actuator")
        if self.relief is not None:
            parts.append("dynamic relief")
        return ", ".join(parts)
