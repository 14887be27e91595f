"""The damper in its rotor: an articulated blade's lag dynamics coupled to any damper model
(MODEL.md section 9), on the compiled path.

:class:`Rotor` holds the blade and the flight condition (SI units, azimuth in rad inside);
:class:`RotorModel` puts a :class:`~semidamp.models.damper.HydraulicDamper` on the blade
(its kernels from :mod:`semidamp.models.rotor_kernel`), so every damper the case files
describe (single-state or two chambers, actuator, relief valves, friction) can be the lag
damper. The functions below turn a periodic solution into what a rotor engineer reads: the
hub's fixed-frame in-plane forces of N_b identical blades and the lag mode's damping from
the Floquet multipliers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from semidamp.analysis import Harmonics
from semidamp.errors import InputError, require_finite, require_nonnegative, require_positive
from semidamp.excitation import MultiharmonicMotion
from semidamp.models import damper_kernel as dk
from semidamp.models import rotor_kernel as rk
from semidamp.models.base import AbstractDamperModel, KernelModel
from semidamp.models.damper import HydraulicDamper, quasi_static_drop, replenished_charge
from semidamp.models.kernels import FAIL, CompiledSystem, Kernels

TWO_PI = 2.0 * math.pi
ROTOR_KERNELS = Kernels(rk.rhs, rk.signals, rk.jacobian, rk.switches, rk.transition, rk.invariants, rk.rhs_signals)
ROTOR_KERNELS_NO_INVARIANTS = Kernels(rk.rhs, rk.signals, rk.jacobian, rk.switches, rk.transition, None,
                                      rk.rhs_signals)


@dataclass(frozen=True)
class HarmonicSeries:
    """``mean + sum_n [cos_n cos(n psi) + sin_n sin(n psi)]``, orders n = 1.. (psi in rad)."""

    mean: float = 0.0
    cos: tuple[float, ...] = ()
    sin: tuple[float, ...] = ()
    name: str = ""
    unit: str = ""

    def __post_init__(self) -> None:
        require_finite(f"{self.name}.mean", self.mean, self.unit)
        c = [require_finite(f"{self.name}.cos[{i}]", v, self.unit) for i, v in enumerate(self.cos)]
        s = [require_finite(f"{self.name}.sin[{i}]", v, self.unit) for i, v in enumerate(self.sin)]
        n = max(len(c), len(s))
        object.__setattr__(self, "cos", tuple(c + [0.0] * (n - len(c))))
        object.__setattr__(self, "sin", tuple(s + [0.0] * (n - len(s))))

    @property
    def orders(self) -> int:
        return len(self.cos)

    def value(self, psi):
        psi = np.asarray(psi, dtype=float)
        out = np.full(psi.shape, float(self.mean))
        for k, (a, b) in enumerate(zip(self.cos, self.sin, strict=True), start=1):
            out = out + a * np.cos(k * psi) + b * np.sin(k * psi)
        return out

    def packed(self) -> np.ndarray:
        """The series in the layout of a packed multiharmonic motion, [0, mean, n, cos_1..n,
        sin_1..n], which :func:`semidamp.models.components.excitation` evaluates."""
        return np.array([0.0, self.mean, self.orders, *self.cos, *self.sin], dtype=float)

    def complex_amplitudes(self) -> np.ndarray:
        """m_n with value = Re sum_n m_n e^{i n psi}: m_0 = mean, m_n = cos_n - i sin_n."""
        return np.concatenate([[self.mean], np.asarray(self.cos) - 1j * np.asarray(self.sin)])


@dataclass(frozen=True)
class Rotor:
    """An articulated rotor of identical blades with lag dampers, and its flight condition.

    ``frequency`` is Omega / 2 pi (Hz); ``hinge_offset`` e (m); ``blade_mass`` M_b (kg);
    ``blade_inertia`` I_b about the lag hinge (kg m^2); ``blade_first_moment`` S_b (kg m);
    ``lag_stiffness`` K_zeta (N m/rad); ``structural_damping`` C_s (N m s/rad);
    ``damper_arm`` d_a (m): y_P = d_a zeta. ``lag_moment`` (N m), ``flap`` (rad) and
    ``lag_force`` (N, the in-plane aerodynamic root force) are harmonic series in the azimuth;
    ``flap`` and ``lag_force`` may be None.
    """

    blades: int = 4
    frequency: float = 3.0
    radius: float = 11.0
    hinge_offset: float = 0.45
    blade_mass: float = 150.0
    blade_inertia: float = 5565.0
    blade_first_moment: float = 791.0
    lag_stiffness: float = 0.0
    structural_damping: float = 0.0
    damper_arm: float = 0.25
    lag_moment: HarmonicSeries = field(default_factory=lambda: DEFAULT_LAG_MOMENT)
    flap: HarmonicSeries | None = None
    lag_force: HarmonicSeries | None = None

    def __post_init__(self) -> None:
        if isinstance(self.blades, bool) or not isinstance(self.blades, int | np.integer) or self.blades < 2:
            raise InputError(f"rotor.blades must be an integer >= 2, got {self.blades!r}.")
        require_positive("rotor.frequency", self.frequency, "Hz")
        require_positive("rotor.radius", self.radius, "m")
        require_nonnegative("rotor.hinge_offset", self.hinge_offset, "m")
        require_positive("rotor.blade_mass", self.blade_mass, "kg")
        require_positive("rotor.blade_inertia", self.blade_inertia, "kg m^2")
        require_positive("rotor.blade_first_moment", self.blade_first_moment, "kg m")
        require_nonnegative("rotor.lag_stiffness", self.lag_stiffness, "N m/rad")
        require_nonnegative("rotor.structural_damping", self.structural_damping, "N m s/rad")
        require_positive("rotor.damper_arm", self.damper_arm, "m")
        if self.hinge_offset >= self.radius:
            raise InputError(f"rotor.hinge_offset = {self.hinge_offset:g} m must be below rotor.radius = "
                             f"{self.radius:g} m.")
        if self.blade_first_moment ** 2 > self.blade_mass * self.blade_inertia * (1.0 + 1e-12):
            raise InputError(
                f"rotor.blade_first_moment = {self.blade_first_moment:g} kg m is not possible with rotor.blade_mass = "
                f"{self.blade_mass:g} kg and rotor.blade_inertia = {self.blade_inertia:g} kg m^2: S_b^2 <= M_b I_b "
                "(a blade's centre of mass has a non-negative radius of gyration about it)."
            )
        if self.centrifugal_stiffness + self.lag_stiffness <= 0.0:
            raise InputError("the lag mode has no stiffness: give rotor.hinge_offset > 0 or rotor.lag_stiffness > 0.")

    @property
    def omega(self) -> float:
        """Omega in rad/s."""
        return TWO_PI * self.frequency

    @property
    def centrifugal_stiffness(self) -> float:
        """e S_b Omega^2 in N m/rad."""
        return self.hinge_offset * self.blade_first_moment * self.omega ** 2

    @property
    def total_stiffness(self) -> float:
        """e S_b Omega^2 + K_zeta in N m/rad."""
        return self.centrifugal_stiffness + self.lag_stiffness

    @property
    def lag_frequency(self) -> float:
        """nu_zeta = sqrt((e S_b Omega^2 + K_zeta) / (I_b Omega^2)), per rev (no damper)."""
        return math.sqrt(self.total_stiffness / (self.blade_inertia * self.omega ** 2))

    def packed(self) -> np.ndarray:
        """The rotor block of the kernel's parameter array (see rotor_kernel's R_* layout)."""
        moment = self.lag_moment.packed()
        flap = self.flap.packed() if self.flap is not None else np.zeros(1)
        force = self.lag_force.packed() if self.lag_force is not None else np.zeros(1)
        head = np.zeros(rk.R_HEADER)
        head[rk.R_INERTIA] = self.blade_inertia
        head[rk.R_DAMPING] = self.structural_damping
        head[rk.R_STIFFNESS] = self.total_stiffness
        head[rk.R_ARM] = self.damper_arm
        head[rk.R_OMEGA] = self.omega
        head[rk.R_FIRST_MOMENT] = self.blade_first_moment
        head[rk.R_MASS] = self.blade_mass
        head[rk.R_OFFSET] = self.hinge_offset
        head[rk.R_N_MOMENT] = self.lag_moment.orders
        head[rk.R_N_FLAP] = self.flap.orders if self.flap is not None else -1
        head[rk.R_N_FORCE] = self.lag_force.orders if self.lag_force is not None else -1
        head[rk.R_OFF_MOMENT] = rk.R_HEADER
        head[rk.R_OFF_FLAP] = rk.R_HEADER + moment.size
        head[rk.R_OFF_FORCE] = rk.R_HEADER + moment.size + flap.size
        return np.concatenate([head, moment, flap, force])

    def linear_lag_response(self, damper_impedance, orders: int) -> np.ndarray:
        """Complex lag harmonics zeta_n (rad, zeta = Re sum zeta_n e^{i n psi}), n = 0..orders, of
        the blade with a linear damper whose force is F_n = Z(n) y_n (``damper_impedance(n)``,
        N/m, complex): zeta_n = M_n / (I_b Omega^2 (nu^2 - n^2) + i n Omega C_s + d_a^2 Z(n))."""
        m = self.lag_moment.complex_amplitudes()
        out = np.zeros(orders + 1, dtype=complex)
        for n in range(min(orders, m.size - 1) + 1):
            denominator = (self.blade_inertia * self.omega ** 2 * (self.lag_frequency ** 2 - n ** 2)
                           + 1j * n * self.omega * self.structural_damping
                           + self.damper_arm ** 2 * damper_impedance(n))
            out[n] = m[n] / denominator
        return out


#: The default forward-flight lag moment (N m) at 3 Hz: its 1R part strokes the Table 2
#: damper by about +-9 mm on the default rotor (measured by ``semidamp rotor``), with a
#: small mean (the blade's drag moment) and 2R, 3R parts.
DEFAULT_LAG_MOMENT = HarmonicSeries(1500.0, (65000.0, 4000.0, 1500.0), (20000.0, -3000.0, 800.0), "rotor.lag_moment",
                                    "N m")


class RotorModel(KernelModel, AbstractDamperModel):
    """A damper (any :class:`HydraulicDamper`) on the lag hinge of a blade of ``rotor``.

    States: the damper's, then zeta (rad) and zeta' = d zeta / d psi. The damper's signals
    keep their names (``force`` is F_D, ``displacement`` y_P = d_a zeta), so the damper's own
    summary is read from the same solution; the rotor's signals follow (rotor_kernel).
    """

    def __init__(self, damper_parts: dict, rotor: Rotor, pressure_scale: float | None = None,
                 orbit_charge: float | None = None) -> None:
        self.rotor = rotor
        self.damper_parts = dict(damper_parts)
        guess = self._linear_guess(damper_parts, rotor)
        self.guess = guess
        replenishment = damper_parts.get("replenishment")
        if replenishment is not None and orbit_charge is None and damper_parts.get("chambers") == "two-chamber":
            # the mass the orbit keeps is found from the blade's orbits with the valves shut,
            # not the damper's on the guessed motion (the charge changes the blade's motion);
            # without two chambers the damper below refuses the check valves by name
            geometry = damper_parts["geometry"]
            orbit_charge = replenished_charge(geometry.charge_pressure, replenishment, lambda charge: RotorModel(
                {**damper_parts, "geometry": replace(geometry, charge_pressure=charge), "replenishment": None},
                rotor, pressure_scale))
        self.orbit_charge = orbit_charge
        try:
            damper = HydraulicDamper(excitation=guess, pressure_scale=pressure_scale, orbit_charge=orbit_charge,
                                     **damper_parts)
        except InputError as exc:
            if "stroke empties" in str(exc):
                geometry = damper_parts["geometry"]
                limit = min(geometry.chamber_volume, geometry.chamber_volume_2) / geometry.piston_area
                raise InputError(
                    f"the lag moment strokes the damper past a chamber: the blade's linear estimate moves the piston "
                    f"by y_P = rotor.damper_arm * zeta = {max(abs(v) for v in guess.stroke()):.4g} m, and a chamber "
                    f"empties at {limit:.4g} m. Reduce rotor.lag_moment or rotor.damper_arm, or enlarge "
                    "damper.chamber_volume.") from None
            raise
        self.damper = damper
        self.geometry, self.fluid, self.valve = damper.geometry, damper.fluid, damper.valve
        self.excitation = guess
        self.chambers, self.actuator, self.relief = damper.chambers, damper.actuator, damper.relief
        self.replenishment, self.friction = damper.replenishment, damper.friction
        super().__init__(self._system(damper.compiled(), guess, rotor), rotor.frequency, damper.kinks())

    @staticmethod
    def _linear_guess(parts: dict, rotor: Rotor) -> MultiharmonicMotion:
        """The piston motion y_P = d_a zeta of the blade with the damper replaced by the
        viscous one that dissipates as much over the cycle (its quasi-static force on the
        motion, iterated): a start for Newton and the damper's scales."""
        geometry, valve = parts["geometry"], parts["valve"]
        orders = max(rotor.lag_moment.orders, 1)
        psi = np.linspace(0.0, TWO_PI, 721)[:-1]
        coefficient = 1e4  # N s/m, a first guess of the equivalent viscous coefficient
        zeta = rotor.linear_lag_response(lambda n: 1j * n * rotor.omega * coefficient, orders)
        for _ in range(30):
            motion = _motion(zeta, rotor)
            v = motion.velocity(psi)
            drop = quasi_static_drop(valve, geometry, motion, psi) if valve.restrictor.has_pressure_drop else None
            if drop is None or not np.any(v):
                break
            force = geometry.piston_area * drop
            updated = max(float(np.dot(force, v) / np.dot(v, v)), 1.0)
            zeta = rotor.linear_lag_response(lambda n, c=updated: 1j * n * rotor.omega * c, orders)
            if abs(updated - coefficient) <= 1e-6 * coefficient:
                break
            coefficient = updated
        return _motion(zeta, rotor)

    def _system(self, base: CompiledSystem, guess: MultiharmonicMotion, rotor: Rotor) -> CompiledSystem:
        params = base.params.copy()
        params[rk.H_OFF_ROTOR] = params.size
        params = np.concatenate([params, rotor.packed()])
        stroke = max(abs(v) for v in guess.stroke()) or 1e-3
        zeta_scale = stroke / rotor.damper_arm
        rate_scale = max(float(np.max(np.abs(guess.rate(np.linspace(0, TWO_PI, 361))))) / rotor.damper_arm,
                         zeta_scale)
        x0 = np.concatenate([base.initial_state,
                             [float(guess.displacement(0.0)) / rotor.damper_arm,
                              float(guess.rate(0.0)) / rotor.damper_arm]])
        scales = np.concatenate([base.state_scale, [zeta_scale, rate_scale]])
        signal_scale = np.concatenate([base.signal_scale, np.ones(rk.N_SIGNALS - dk.N_SIGNALS)])
        moment_scale = max(abs(rotor.lag_moment.mean), *map(abs, rotor.lag_moment.cos),
                           *map(abs, rotor.lag_moment.sin), 1.0)
        shear = rotor.blade_first_moment * rotor.omega ** 2 * zeta_scale
        radial = rotor.omega ** 2 * (rotor.hinge_offset * rotor.blade_mass + rotor.blade_first_moment)
        signal_scale[rk.S_ZETA] = zeta_scale
        signal_scale[rk.S_ZETA_RATE] = rate_scale * rotor.omega
        signal_scale[rk.S_ZETA_ACCELERATION] = rate_scale * rotor.omega ** 2
        signal_scale[[rk.S_LAG_MOMENT, rk.S_CORIOLIS_MOMENT]] = moment_scale
        signal_scale[rk.S_SHEAR_LAG] = max(shear, 1.0)
        signal_scale[rk.S_SHEAR_RADIAL] = radial
        power = moment_scale * rate_scale
        signal_scale[[rk.S_W_AERO, rk.S_W_CORIOLIS, rk.S_W_STRUCTURAL]] = power
        kinds = tuple(base.switch_kinds) + (FAIL, FAIL)
        switch_scale = np.concatenate([base.switch_scale, [1.0, 1.0]])
        return CompiledSystem(
            kernels=ROTOR_KERNELS if base.n_invariants else ROTOR_KERNELS_NO_INVARIANTS, params=params,
            state_names=tuple(base.state_names) + ("lag_angle", "lag_rate"), state_scale=scales, initial_state=x0,
            signal_names=rk.SIGNAL_NAMES, signal_scale=signal_scale,
            harmonic_signals=(dk.S_FORCE, rk.S_ZETA, rk.S_SHEAR_LAG, rk.S_SHEAR_RADIAL),
            integral_signals=tuple(base.integral_signals) + (rk.S_W_AERO, rk.S_W_CORIOLIS, rk.S_W_STRUCTURAL),
            extreme_signals=tuple(base.extreme_signals) + (dk.S_DISPLACEMENT,),
            switch_kinds=kinds, switch_scale=switch_scale, switch_names=rk.SWITCH_NAMES,
            n_invariants=base.n_invariants, invariant_scale=base.invariant_scale, initial_mode=base.initial_mode,
            stops=base.stops, run_in_switch=base.run_in_switch, has_jacobian=True, stiffness=base.stiffness,
            relaxation=base.relaxation,
        )

    # ------------------------------------------------------------------ model interface
    @property
    def two_chamber(self) -> bool:
        return self.damper.two_chamber

    @property
    def lag_index(self) -> int:
        """Index of zeta in the state vector (zeta' follows)."""
        return self.n_states - 2

    def energy_terms(self, outputs):
        return self.damper.energy_terms(outputs)

    def scale_reference(self) -> tuple[float, float, float]:
        return self.damper.scale_reference()

    def with_pressure_scale(self, scale: float):
        return RotorModel(self.damper_parts, self.rotor, pressure_scale=float(scale), orbit_charge=self.orbit_charge)

    def switch_message(self, k, psi):
        if k >= dk.N_SWITCHES:
            chamber = 1 + k - dk.N_SWITCHES
            return (f"the blade strokes the damper until chamber {chamber} is empty at psi = {math.degrees(psi):.2f} "
                    "deg: reduce rotor.lag_moment, raise rotor.damper_arm's damper (damper.chamber_volume) or "
                    "shorten rotor.damper_arm.")
        return self.damper.switch_message(k, psi)

    def describe(self) -> str:
        return f"rotor ({self.rotor.blades} blades, nu = {self.rotor.lag_frequency:.3f}/rev), {self.damper.describe()}"


def _motion(zeta: np.ndarray, rotor: Rotor) -> MultiharmonicMotion:
    """y_P = d_a zeta(psi) from complex lag harmonics."""
    y = rotor.damper_arm * zeta
    cos = tuple(float(v.real) for v in y[1:])
    sin = tuple(float(-v.imag) for v in y[1:])
    if not any(cos + sin):
        sin = (1e-6,)  # a motion must move: a rotor without lag moment still needs scales
    return MultiharmonicMotion(rotor.frequency, cos, sin, float(y[0].real))


# --------------------------------------------------------------------------- hub loads
def times_cos_sin(h: Harmonics) -> tuple[Harmonics, Harmonics]:
    """(f cos psi, f sin psi) of the series f, exactly (orders up to N + 1)."""
    n = int(h.order[-1]) + 1
    cc, cs = np.zeros(n + 1), np.zeros(n + 1)  # f cos psi
    sc, ss = np.zeros(n + 1), np.zeros(n + 1)  # f sin psi

    def add(cos_out, sin_out, order, a, b):
        """add a cos(order psi) + b sin(order psi), order possibly -1."""
        if order < 0:
            order, b = -order, -b
        cos_out[order] += a
        if order > 0:
            sin_out[order] += b

    for k, a, b in zip(h.order, h.cos, h.sin, strict=True):
        k = int(k)
        # a cos k psi cos psi = a/2 [cos (k+1) + cos (k-1)], b sin k cos = b/2 [sin (k+1) + sin (k-1)]
        add(cc, cs, k + 1, 0.5 * a, 0.5 * b)
        add(cc, cs, k - 1, 0.5 * a, 0.5 * b)
        # a cos k sin = a/2 [sin (k+1) - sin (k-1)], b sin k sin = b/2 [cos (k-1) - cos (k+1)]
        add(sc, ss, k + 1, -0.5 * b, 0.5 * a)
        add(sc, ss, k - 1, 0.5 * b, -0.5 * a)
    orders = np.arange(n + 1)
    return Harmonics(orders, cc, cs), Harmonics(orders, sc, ss)


def hub_forces(shear_lag: Harmonics, shear_radial: Harmonics, blades: int, complete_only: bool = True) -> list[dict]:
    """Fixed-frame in-plane hub forces of ``blades`` identical blades (N), orders 0, N_b, 2 N_b, ...

    With blade m at psi_m = psi + 2 pi (m - 1) / N_b, H = sum_m (S_x,m sin psi_m + S_r,m cos psi_m)
    and Y = sum_m (S_r,m sin psi_m - S_x,m cos psi_m): the sum over the blades keeps N_b times the
    single blade's harmonics of orders p N_b and cancels every other order, so the rotating
    harmonics p N_b +- 1 of the shears are what reaches the fixed frame at p N_b. Orders are
    given up to the highest one both neighbours of which the shears carry (``complete_only``),
    or every order of the product of the truncated series.
    """
    x_cos, x_sin = times_cos_sin(shear_lag)
    r_cos, r_sin = times_cos_sin(shear_radial)
    size = max(x_cos.order.size, r_cos.order.size)

    def pad(values):
        return np.pad(values, (0, size - values.size))

    h_cos = blades * (pad(x_sin.cos) + pad(r_cos.cos))
    h_sin = blades * (pad(x_sin.sin) + pad(r_cos.sin))
    y_cos = blades * (pad(r_sin.cos) - pad(x_cos.cos))
    y_sin = blades * (pad(r_sin.sin) - pad(x_cos.sin))
    # an order k is complete where both shears' orders k +- 1 were integrated; above, the
    # (complete_only=False) orders are those of the truncated series, exactly
    top = min(int(shear_lag.order[-1]), int(shear_radial.order[-1])) + (-1 if complete_only else 1)
    out = []
    for k in range(0, top + 1, blades):
        out.append({"order": k, "H_cos": float(h_cos[k]), "H_sin": float(h_sin[k]), "Y_cos": float(y_cos[k]),
                    "Y_sin": float(y_sin[k]),
                    "amplitude": float(math.hypot(math.hypot(h_cos[k], h_sin[k]), math.hypot(y_cos[k], y_sin[k])))})
    return out


def hub_forces_of_blades(shears: list[tuple[Harmonics, Harmonics]]) -> list[dict]:
    """Fixed-frame in-plane hub forces (N) of blades that may differ, every order.

    ``shears[m]`` is (S_x, S_r) of blade m + 1 as harmonics of its own azimuth psi_m =
    psi + 2 pi m / N_b (each blade solved on its own, its schedule and damper its own). The
    sum keeps every order a difference between the blades leaves: one dissimilar blade makes
    1R appear. For identical blades it equals :func:`hub_forces` at orders p N_b and is zero
    elsewhere.
    """
    blades = len(shears)
    if blades < 2:
        raise InputError("a hub needs at least 2 blades.")
    top = min(min(int(x.order[-1]), int(r.order[-1])) for x, r in shears) - 1
    total = np.zeros((4, top + 1))  # H cos, H sin, Y cos, Y sin
    for m, (x, r) in enumerate(shears):
        x_cos, x_sin = times_cos_sin(x)
        r_cos, r_sin = times_cos_sin(r)
        delta = TWO_PI * m / blades
        for k in range(top + 1):
            # a cos k psi_m + b sin k psi_m with psi_m = psi + delta, in terms of psi
            ck, sk = math.cos(k * delta), math.sin(k * delta)
            for row, (first, second, sign) in enumerate(((x_sin, r_cos, 1.0), (r_sin, x_cos, -1.0))):
                a = first.cos[k] + sign * second.cos[k]
                b = first.sin[k] + sign * second.sin[k]
                total[2 * row, k] += a * ck + b * sk
                total[2 * row + 1, k] += b * ck - a * sk
    return [{"order": k, "H_cos": float(total[0, k]), "H_sin": float(total[1, k]), "Y_cos": float(total[2, k]),
             "Y_sin": float(total[3, k]),
             "amplitude": float(math.hypot(math.hypot(total[0, k], total[1, k]), math.hypot(total[2, k], total[3, k])))}
            for k in range(top + 1)]


# --------------------------------------------------------------------------- lag-mode damping
@dataclass(frozen=True)
class LagMode:
    """The lag mode's Floquet multiplier and what it means: s = ln(lambda) / T on the branch
    nearest nu_zeta Omega, damping ratio -Re(s)/|s|, frequency Im(s)/Omega per rev."""

    multiplier: complex
    exponent: complex  # 1/s
    damping_ratio: float
    frequency_per_rev: float
    stable: bool


def lag_mode(monodromy: np.ndarray, lag_index: int, state_scale: np.ndarray, rotor: Rotor) -> LagMode:
    """The lag mode of the monodromy matrix: the eigenvalue whose eigenvector (in the states'
    scales) lies most in zeta, zeta'; its exponent on the branch nearest the blade's nu_zeta."""
    scale = np.asarray(state_scale, dtype=float)
    scaled = monodromy * scale[None, :] / scale[:, None]  # D^-1 M D: the map of the scaled states
    values, vectors = np.linalg.eig(scaled)
    weights = np.abs(vectors[lag_index]) ** 2 + np.abs(vectors[lag_index + 1]) ** 2
    weights = weights / np.sum(np.abs(vectors) ** 2, axis=0)
    j = int(np.argmax(weights))
    lam = complex(values[j])
    period = TWO_PI / rotor.omega
    target = rotor.lag_frequency * rotor.omega
    magnitude = abs(lam)
    if magnitude == 0.0:
        return LagMode(lam, complex(-np.inf, 0.0), 1.0, 0.0, True)
    angle = math.atan2(lam.imag, lam.real)
    best = None
    for k in range(-int(rotor.lag_frequency) - 3, int(rotor.lag_frequency) + 4):
        imag = (abs(angle) + TWO_PI * k) / period
        if best is None or abs(abs(imag) - target) < abs(abs(best) - target):
            best = imag
    s = complex(math.log(magnitude) / period, abs(best))
    return LagMode(lam, s, float(-s.real / abs(s)) if abs(s) > 0 else 1.0, float(s.imag / rotor.omega),
                   magnitude < 1.0)


class MemorylessRotorModel(AbstractDamperModel):
    """The incompressible limit on the blade: the memoryless damper F_D = A_P q^-1(A_P d_a zeta_t)
    (paper Eq. 8), so the states are zeta and zeta' only. The damper's force has no compiled
    inverse law, so this model runs on the SciPy solvers (a stiff-free 2-state system); it is
    also the closed form's model for a linear restrictor (F_D = A_P^2 R y_P,t)."""

    state_names = ("lag_angle", "lag_rate")

    def __init__(self, damper_parts: dict, rotor: Rotor) -> None:
        self.rotor = rotor
        self.geometry, self.fluid, self.valve = damper_parts["geometry"], damper_parts["fluid"], damper_parts["valve"]
        if not self.valve.restrictor.has_pressure_drop:
            raise InputError(f"the incompressible damper on the blade needs dp = q^-1(Q), which "
                             f"{type(self.valve.restrictor).__name__} does not have.")
        for name in ("actuator", "relief", "replenishment", "friction"):
            if damper_parts.get(name) is not None:
                raise InputError(f"fluid.compressibility = 0 (the memoryless damper) cannot carry the {name} "
                                 "on the blade: give the fluid a compressibility.")
        if damper_parts.get("chambers", "single-state") != "single-state":
            raise InputError("fluid.compressibility = 0 (the memoryless damper) has no chambers: remove "
                             "damper.model = 'two-chamber'.")
        self.excitation = RotorModel._linear_guess(damper_parts, rotor)
        self.chambers, self.actuator, self.relief, self.replenishment, self.friction = (
            "single-state", None, None, None, None)
        self.two_chamber = False
        self._guess = self.excitation

    @property
    def angular_frequency(self) -> float:
        return self.rotor.omega

    @property
    def lag_index(self) -> int:
        return 0

    def _force(self, psi, rate):
        """F_D (N) at the damper's azimuth rate dy_P/dpsi = d_a zeta'."""
        q = self.geometry.piston_area * rate * self.rotor.omega
        return self.geometry.piston_area * np.asarray(self.valve.pressure_drop(q, psi), dtype=float)

    def _moments(self, psi):
        r = self.rotor
        moment = r.lag_moment.value(psi)
        coriolis = np.zeros_like(np.asarray(psi, dtype=float))
        if r.flap is not None:
            beta = r.flap.value(psi)
            h = 1e-6
            beta_rate = (r.flap.value(psi + h) - r.flap.value(psi - h)) / (2 * h)
            coriolis = -2.0 * r.blade_inertia * r.omega ** 2 * beta * beta_rate
        return moment, coriolis

    def _acceleration(self, psi, zeta, zeta_rate):
        r = self.rotor
        moment, coriolis = self._moments(psi)
        force = self._force(psi, r.damper_arm * zeta_rate)
        load = moment + coriolis - r.structural_damping * r.omega * zeta_rate - r.total_stiffness * zeta \
            - r.damper_arm * force
        return load / (r.blade_inertia * r.omega ** 2)

    def rhs(self, psi, x):
        x = np.asarray(x, dtype=float)
        return np.stack([x[1], self._acceleration(psi, x[0], x[1])])

    def jacobian(self, psi, x):
        r = self.rotor
        h = 1e-7 * max(abs(float(x[1])), 1e-6)
        slope = (self._force(psi, r.damper_arm * (x[1] + h)) - self._force(psi, r.damper_arm * (x[1] - h))) / (2 * h)
        inertia = r.blade_inertia * r.omega ** 2
        return np.array([[0.0, 1.0], [-r.total_stiffness / inertia,
                                      -(r.structural_damping * r.omega + r.damper_arm * float(slope)) / inertia]])

    def outputs(self, psi, x, dxdpsi=None, modes=None):
        r = self.rotor
        psi = np.asarray(psi, dtype=float)
        zeta, zeta_rate = np.asarray(x)[0], np.asarray(x)[1]
        rate = r.damper_arm * zeta_rate
        force = self._force(psi, rate)
        q = self.geometry.piston_area * rate * r.omega
        acceleration = self._acceleration(psi, zeta, zeta_rate)
        moment, coriolis = self._moments(psi)
        lag_force = r.lag_force.value(psi) if r.lag_force is not None else np.zeros_like(psi)
        s = r.blade_first_moment
        return {
            "azimuth": psi, "displacement": r.damper_arm * zeta, "velocity": rate * r.omega,
            "valve_parameter": self.valve.parameter_value(psi),
            "pressure_difference": force / self.geometry.piston_area,
            "force": force, "flow_piston": q, "flow_valve": q, "flow_compressibility": np.zeros_like(q),
            "lag_angle": zeta, "lag_rate": zeta_rate * r.omega, "lag_acceleration": acceleration * r.omega ** 2,
            "lag_moment": moment, "coriolis_moment": coriolis,
            "shear_lag": lag_force + s * r.omega ** 2 * (zeta - acceleration),
            "shear_radial": (r.omega ** 2 * (r.hinge_offset * r.blade_mass + s)
                             - 2.0 * r.omega * s * zeta_rate * r.omega),
            "power_work": force * rate, "power_aero": moment * zeta_rate, "power_coriolis": coriolis * zeta_rate,
            "power_structural": r.structural_damping * r.omega * zeta_rate ** 2,
        }

    def energy_terms(self, outputs):
        return {"dissipated": outputs["pressure_difference"] * outputs["flow_valve"]}

    def initial_state(self):
        g = self._guess
        return np.array([float(g.displacement(0.0)), float(g.rate(0.0))]) / self.rotor.damper_arm

    def state_scale(self):
        stroke = max(abs(v) for v in self._guess.stroke()) or 1e-3
        return np.array([stroke, stroke]) / self.rotor.damper_arm

    def kinks(self):
        return np.asarray(self.valve.activity.kinks(), dtype=float)

    def describe(self) -> str:
        return f"rotor ({self.rotor.blades} blades, nu = {self.rotor.lag_frequency:.3f}/rev), memoryless damper"
