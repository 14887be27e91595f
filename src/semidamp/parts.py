"""The parts of a real lag damper that the paper's single-state model reduces away
(MODEL.md section 8): a valve actuator of finite bandwidth, dynamic relief poppets,
anti-cavitation check valves and seal friction. Immutable records in SI units, checked on
construction; the models of :mod:`semidamp.models.damper` put them together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from semidamp.errors import InputError, require_finite, require_nonnegative, require_positive

ACTUATOR_KINDS = ("first-order", "second-order")


@dataclass(frozen=True)
class Actuator:
    """The valve's actuator: the activity is its command, the valve sees its output.

    ``kind = "first-order"``: du/dt = omega_b (u_cmd - u), omega_b = 2 pi ``bandwidth``;
    ``"second-order"``: u'' + 2 zeta omega_n u' + omega_n^2 u = omega_n^2 u_cmd,
    omega_n = 2 pi ``natural_frequency``. Optional ``rate_limit`` |du/dt| (normalized
    opening per second) and position stops ``minimum``/``maximum`` on the normalized
    opening (no windup: at a stop the output rests until the command pulls it away).
    """

    kind: str = "first-order"
    bandwidth: float = math.inf  # Hz (first order)
    natural_frequency: float = math.inf  # Hz (second order)
    damping_ratio: float = 0.7  # second order
    rate_limit: float = math.inf  # 1/s
    minimum: float = -math.inf  # normalized opening
    maximum: float = math.inf  # normalized opening

    def __post_init__(self) -> None:
        if self.kind not in ACTUATOR_KINDS:
            raise InputError(f"actuator.kind = {self.kind!r} is unknown; allowed: {', '.join(ACTUATOR_KINDS)}.")
        if self.kind == "first-order":
            _positive_frequency("actuator.bandwidth", self.bandwidth)
        else:
            _positive_frequency("actuator.natural_frequency", self.natural_frequency)
            require_positive("actuator.damping_ratio", self.damping_ratio, "")
        if not (self.rate_limit > 0.0):
            raise InputError(f"actuator.rate_limit = {self.rate_limit:g} 1/s is not allowed: it must be > 0.")
        for name in ("minimum", "maximum"):
            value = getattr(self, name)
            if math.isnan(value):
                raise InputError(f"actuator.{name} must be a number.")
        if not self.minimum < self.maximum:
            raise InputError(f"actuator.minimum = {self.minimum:g} must be below actuator.maximum = {self.maximum:g}.")
        if self.maximum <= 0.0:
            raise InputError(f"actuator.maximum = {self.maximum:g} would keep the valve shut: it must be > 0.")

    @property
    def omega(self) -> float:
        """omega_b or omega_n in rad/s."""
        return 2.0 * math.pi * (self.bandwidth if self.kind == "first-order" else self.natural_frequency)

    @property
    def n_states(self) -> int:
        return 1 if self.kind == "first-order" else 2


def _positive_frequency(name: str, value: float) -> None:
    if not (isinstance(value, int | float) and value > 0.0 and math.isfinite(value)):
        raise InputError(f"{name} = {value!r} Hz is not allowed: it must be a finite number > 0.")


@dataclass(frozen=True)
class DynamicRelief:
    """A pair of relief poppets, one per flow direction (poppet a opens for p1 > p2).

    m x'' + c x' + k x = A_s dp - F_pre with 0 <= x <= x_max and inelastic stops; the
    flow area is ``max_area`` x / x_max. k and F_pre follow from the static valve's
    pressures so that the zero-mass limit is exactly :class:`semidamp.ReliefValve`:
    F_pre = A_s p_crack, k x_max = A_s (p_full - p_crack), A_s = pi d_s^2 / 4 the seat
    area, and x_max = max_area / (pi d_s), the lift whose curtain area is the maximum.
    c = 2 zeta sqrt(k m).
    """

    max_area: float  # m^2
    crack_pressure: float  # Pa
    full_open_pressure: float  # Pa
    mass: float  # kg
    seat_diameter: float  # m
    damping_ratio: float = 0.5
    discharge_coefficient: float = 0.65
    density: float = 820.0  # kg/m^3

    def __post_init__(self) -> None:
        require_positive("relief.max_area", self.max_area, "m^2")
        require_positive("relief.crack_pressure", self.crack_pressure, "Pa")
        require_positive("relief.full_open_pressure", self.full_open_pressure, "Pa")
        require_positive("relief.mass", self.mass, "kg")
        require_positive("relief.seat_diameter", self.seat_diameter, "m")
        require_nonnegative("relief.damping_ratio", self.damping_ratio, "")
        require_positive("relief.discharge_coefficient", self.discharge_coefficient, "")
        if self.full_open_pressure <= self.crack_pressure:
            raise InputError(
                f"relief.full_open_pressure = {self.full_open_pressure:g} Pa must be greater than "
                f"relief.crack_pressure = {self.crack_pressure:g} Pa."
            )

    @property
    def seat_area(self) -> float:
        return math.pi * self.seat_diameter**2 / 4.0

    @property
    def max_lift(self) -> float:
        return self.max_area / (math.pi * self.seat_diameter)

    @property
    def preload(self) -> float:
        return self.seat_area * self.crack_pressure

    @property
    def stiffness(self) -> float:
        return self.seat_area * (self.full_open_pressure - self.crack_pressure) / self.max_lift

    @property
    def damping(self) -> float:
        return 2.0 * self.damping_ratio * math.sqrt(self.stiffness * self.mass)

    @property
    def natural_frequency(self) -> float:
        """sqrt(k/m) / (2 pi) in Hz."""
        return math.sqrt(self.stiffness / self.mass) / (2.0 * math.pi)

    @property
    def flow_constant(self) -> float:
        """C_D sqrt(2/rho): Q = flow_constant A sqrt(|dp|)."""
        return self.discharge_coefficient * math.sqrt(2.0 / self.density)


@dataclass(frozen=True)
class Replenishment:
    """Anti-cavitation check valves from a compensator at ``pressure`` (Pa absolute).

    A chamber at p draws Q = C_D A(d) sqrt(2 d / rho), d = p_c - p, with the area opening
    linearly from 0 at d = crack_pressure to ``area`` over ``opening_span`` beyond it (the
    poppet's spring; default: the larger of the cracking pressure and 2 % of p_c), so the
    flow starts smoothly rather than with the corner of a square root.
    """

    pressure: float  # Pa
    crack_pressure: float = 0.0  # Pa
    area: float = 1e-5  # m^2
    discharge_coefficient: float = 0.65
    density: float = 820.0

    def __post_init__(self) -> None:
        require_positive("replenishment.pressure", self.pressure, "Pa")
        require_nonnegative("replenishment.crack_pressure", self.crack_pressure, "Pa")
        require_positive("replenishment.area", self.area, "m^2")
        if self.crack_pressure >= self.pressure:
            raise InputError(
                f"replenishment.crack_pressure = {self.crack_pressure:g} Pa must be below replenishment.pressure "
                f"= {self.pressure:g} Pa: the check valves could never open."
            )

    @property
    def flow_constant(self) -> float:
        return self.discharge_coefficient * self.area * math.sqrt(2.0 / self.density)

    @property
    def opening_span(self) -> float:
        """Pa beyond the cracking pressure over which the area opens fully."""
        return max(self.crack_pressure, 0.02 * self.pressure)


@dataclass(frozen=True)
class Friction:
    """Seal friction F = coulomb tanh(v / smoothing_velocity) + viscous v (N), added to F_D."""

    coulomb: float = 0.0  # N
    viscous: float = 0.0  # N s/m
    smoothing_velocity: float = 1e-3  # m/s

    def __post_init__(self) -> None:
        require_nonnegative("friction.coulomb", self.coulomb, "N")
        require_nonnegative("friction.viscous", self.viscous, "N s/m")
        require_positive("friction.smoothing_velocity", self.smoothing_velocity, "m/s")
        require_finite("friction.coulomb", self.coulomb, "N")
