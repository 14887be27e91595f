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

    def __post_init__(self) -> None:
        require_positive("damper.piston_area", self.piston_area, "m^2")
        require_positive("damper.chamber_volume", self.chamber_volume, "m^3")
        require_positive("damper.volume_ratio", self.volume_ratio, "")

    @property
    def chamber_volume_2(self) -> float:
        """Reference volume of chamber 2, V02 = lambda V01, in m^3."""
        return self.volume_ratio * self.chamber_volume

    def volumes(self, displacement: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Chamber volumes (V1, V2) in m^3 at piston displacement ``y_P`` in m (Eq. 4)."""
        swept = self.piston_area * np.asarray(displacement)
        return self.chamber_volume - swept, self.chamber_volume_2 + swept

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

    compressibility: float = 1.39e-9  # 1/Pa, beta0
    density: float = 820.0  # kg/m^3, rho
    viscosity: float = 0.03  # Pa s, eta

    def __post_init__(self) -> None:
        require_nonnegative("fluid.compressibility", self.compressibility, "1/Pa")
        require_positive("fluid.density", self.density, "kg/m^3")
        require_positive("fluid.viscosity", self.viscosity, "Pa s")

    @property
    def bulk_modulus(self) -> float:
        """B0 = 1/beta0 in Pa (infinite for an incompressible fluid)."""
        return np.inf if self.compressibility == 0.0 else 1.0 / self.compressibility

    @property
    def incompressible(self) -> bool:
        return self.compressibility == 0.0
