"""Physical parameters of the damper and its fluid, as immutable records.

Every field is in SI units (given in its comment). Records validate themselves on
construction; sweeps make changed copies with :func:`dataclasses.replace`.
Default values are the nominal parameters of the paper's Table 2.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semidamp.errors import InputError, require_nonnegative, require_positive


@dataclass(frozen=True)
class DamperGeometry:
    """Cylinder and piston of the damper (paper Eqs. 4 and 13).

    Chamber volumes are ``V1 = V01 - A_P y_P`` and ``V2 = V02 + A_P y_P`` with
    ``V02 = volume_ratio * V01``; ``y_P > 0`` moves the piston into chamber 1.
    """

    piston_area: float = 0.0035  # m^2, A_P
    chamber_volume: float = 3.0e-4  # m^3, V01
    volume_ratio: float = 1.0  # V02 / V01, lambda
    charge_pressure: float = 3.0e6  # Pa absolute, p0 of both chambers at y_P = 0 (two-chamber model)
    leakage: float = 0.0  # m^3/(s Pa), laminar conductance between the chambers

    def __post_init__(self) -> None:
        require_positive("damper.piston_area", self.piston_area, "m^2")
        require_positive("damper.chamber_volume", self.chamber_volume, "m^3")
        require_positive("damper.volume_ratio", self.volume_ratio, "")
        require_positive("damper.charge_pressure", self.charge_pressure, "Pa")
        require_nonnegative("damper.leakage", self.leakage, "m^3/(s Pa)")

    @property
    def chamber_volume_2(self) -> float:
        """Reference volume of chamber 2, V02 = lambda V01, in m^3."""
        return self.volume_ratio * self.chamber_volume

    def volumes(self, displacement: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Chamber volumes (V1, V2) in m^3 at piston displacement ``y_P`` in m (Eq. 4)."""
        swept = self.piston_area * np.asarray(displacement)
        return self.chamber_volume - swept, self.chamber_volume_2 + swept

    def compression_pressure(self, y_min: float, y_max: float, bulk_modulus: float) -> float:
        """The pressure difference (Pa) that the stroke [y_min, y_max] (m) makes with the valve
        shut, A_P (y_max - y_min) / 2 * B0 (1/V01 + 1/V02): no orbit's |dp| exceeds it by much,
        so it bounds a pressure scale estimated from the quasi-static (valve-only) solution,
        which is far too large where the chambers are large or the fluid soft."""
        half_stroke = 0.5 * (y_max - y_min)
        return float(self.piston_area * half_stroke * bulk_modulus
                     * (1.0 / self.chamber_volume + 1.0 / self.chamber_volume_2))

    def check_stroke(self, y_min: float, y_max: float) -> None:
        """Raise if the stroke [y_min, y_max] (m) would empty either chamber."""
        v1_min = self.chamber_volume - self.piston_area * y_max
        v2_min = self.chamber_volume_2 + self.piston_area * y_min
        if v1_min <= 0.0:
            raise InputError(
                f"the piston stroke empties chamber 1: at y_P = {y_max:g} m, "
                f"V1 = damper.chamber_volume - damper.piston_area * y_P = {v1_min:g} m^3; "
                "it must stay > 0 (reduce excitation.amplitude or enlarge the chamber)."
            )
        if v2_min <= 0.0:
            raise InputError(
                f"the piston stroke empties chamber 2: at y_P = {y_min:g} m, "
                f"V2 = volume_ratio * chamber_volume + piston_area * y_P = {v2_min:g} m^3; "
                "it must stay > 0 (reduce excitation.amplitude or enlarge the chamber)."
            )


@dataclass(frozen=True)
class Fluid:
    """Hydraulic fluid.

    ``compressibility`` is the isothermal tangent compressibility beta0 = 1/B0
    (paper Eq. 7); zero selects the incompressible, memoryless model (Eq. 8).
    """

    compressibility: float = 1.39e-9  # 1/Pa, beta0 (of the liquid, 1/E_l)
    density: float = 820.0  # kg/m^3, rho
    viscosity: float = 0.03  # Pa s, eta
    air_fraction: float = 0.0  # gas-to-liquid volume ratio at atmospheric pressure (two-chamber model)
    polytropic_index: float = 1.0  # n of the gas, 1 (isothermal) to 1.4 (adiabatic)
    atmospheric_pressure: float = 101325.0  # Pa
    min_pressure: float = 1.0  # Pa absolute: a chamber below it is an error

    def __post_init__(self) -> None:
        require_nonnegative("fluid.compressibility", self.compressibility, "1/Pa")
        require_positive("fluid.density", self.density, "kg/m^3")
        require_positive("fluid.viscosity", self.viscosity, "Pa s")
        require_nonnegative("fluid.air_fraction", self.air_fraction, "")
        require_positive("fluid.atmospheric_pressure", self.atmospheric_pressure, "Pa")
        require_positive("fluid.min_pressure", self.min_pressure, "Pa")
        n = self.polytropic_index
        if not (isinstance(n, int | float) and 1.0 <= n <= 1.4):
            raise InputError(f"fluid.polytropic_index = {n!r} is not allowed: it must be in [1, 1.4].")

    @property
    def bulk_modulus(self) -> float:
        """B0 = 1/beta0 in Pa (infinite for an incompressible fluid)."""
        return np.inf if self.compressibility == 0.0 else 1.0 / self.compressibility

    @property
    def incompressible(self) -> bool:
        return self.compressibility == 0.0

    def modulus(self, pressure: np.ndarray | float) -> np.ndarray:
        """E(P) in Pa of the liquid with its entrained air at absolute pressure P (Pa).

        E = E_l (1 + r) / (1 + r E_l / (n P)) with r the gas-to-liquid volume ratio at P,
        alpha (p_atm / P)^(1/n) exp((P - p_atm) / E_l): the exact modulus of a mixture of a
        liquid of modulus E_l and a polytropic gas. MODEL.md writes r = alpha (p_atm/P)^(1/n),
        which leaves out the liquid's own compression (a factor of at most 1.03 on r below
        40 MPa, where r is anyway below 1e-4); with it, E and the density rho(P) are exactly
        consistent (d rho / rho = dP / E), so the two-chamber model conserves mass to rounding.
        """
        p = np.asarray(pressure, dtype=float)
        e_l = self.bulk_modulus
        if self.air_fraction == 0.0:
            return np.full(p.shape, e_l) if p.ndim else e_l
        r = self.air_fraction * (self.atmospheric_pressure / p) ** (1.0 / self.polytropic_index) * np.exp(
            (p - self.atmospheric_pressure) / e_l)
        return e_l * (1.0 + r) / (1.0 + r * e_l / (self.polytropic_index * p))
