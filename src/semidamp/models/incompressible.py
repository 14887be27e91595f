"""The incompressible limit beta0 -> 0: a memoryless damper (paper Eq. 8).

With no compressibility the valve passes the piston flow, Q_V = A_P dy_P/dt, and
``F_D = A_P q^-1(A_P dy_P/dt; psi)``. For the quadratic orifice this is
``F_D = c_D v|v|`` with ``c_D = rho A_P^3 / (2 (C_D A_V)^2)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semidamp.errors import InputError
from semidamp.excitation import AbstractExcitation
from semidamp.models.base import AbstractDamperModel
from semidamp.params import DamperGeometry, Fluid
from semidamp.valve import ActiveValve


@dataclass(frozen=True)
class IncompressibleDamper(AbstractDamperModel):
    """Memoryless damper: no states, the force follows the piston velocity."""

    geometry: DamperGeometry
    fluid: Fluid
    valve: ActiveValve
    excitation: AbstractExcitation
    state_names = ()

    def __post_init__(self) -> None:
        if not self.valve.restrictor.has_pressure_drop:
            raise InputError(
                f"the incompressible model needs dp = q^-1(Q), which "
                f"{type(self.valve.restrictor).__name__} does not have."
            )
        self.geometry.check_stroke(*self.excitation.stroke())

    def rhs(self, psi, x):
        return np.zeros((0,) + np.shape(psi))

    def jacobian(self, psi, x):
        return np.zeros((0, 0))

    def outputs(self, psi, x=None, dxdpsi=None, modes=None):
        psi = np.asarray(psi, dtype=float)
        y = self.excitation.displacement(psi)
        v = self.excitation.velocity(psi)
        q = self.geometry.piston_area * v
        dp = np.asarray(self.valve.pressure_drop(q, psi), dtype=float)
        return {
            "azimuth": psi,
            "displacement": y,
            "velocity": v,
            "valve_parameter": self.valve.parameter_value(psi),
            "pressure_difference": dp,
            "force": self.geometry.piston_area * dp,
            "flow_piston": q,
            "flow_valve": q,
            "flow_compressibility": np.zeros_like(q),
        }

    def energy_terms(self, outputs):
        return {"dissipated": outputs["pressure_difference"] * outputs["flow_valve"]}

    def initial_state(self):
        return np.zeros(0)

    def state_scale(self):
        return np.zeros(0)

    def kinks(self):
        """Velocity reversals (v|v| and friction laws are not smooth there) and activity kinks."""
        from scipy.optimize import brentq

        n = 4096
        psi = np.linspace(0.0, 2.0 * np.pi, n + 1)
        v = self.excitation.rate(psi)
        roots = []
        for a, b, va, vb in zip(psi[:-1], psi[1:], v[:-1], v[1:], strict=True):
            if va == 0.0:
                roots.append(a)
            elif va * vb < 0.0:
                roots.append(brentq(lambda p: float(self.excitation.rate(p)), a, b, xtol=1e-15))
        return np.unique(np.concatenate([np.mod(np.asarray(roots), 2.0 * np.pi), self.valve.activity.kinks(),
                                         self.excitation.kinks()]))
