"""The single-state compressible damper model (paper Eqs. 7, 12, 16).

    d(dp)/dt = B0 (1/V1 + 1/V2) [A_P dy_P/dt - Q_V(dp; p_V,S, p_V,A(psi))]
    F_D      = A_P dp

with V1 = V01 - A_P y_P and V2 = lambda V01 + A_P y_P (Eq. 4, 13). The flow balance
Q_P = Q_beta + Q_V with Q_beta = K(y_P) d(dp)/dt, K = beta0 V1 V2 / (V1 + V2), is
reported as derived outputs (Sec. V.B).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from semidamp.errors import InputError
from semidamp.excitation import AbstractExcitation
from semidamp.models.base import AbstractDamperModel
from semidamp.models.damper import SCALE_AZIMUTHS, SLOPE_AZIMUTHS, quasi_static_drop
from semidamp.models.packing import relief_of
from semidamp.params import DamperGeometry, Fluid
from semidamp.restrictors import require_integrable_at_zero
from semidamp.valve import ActiveValve

#: Where d Q_V / d dp is infinite (dp = 0 for a sqrt law) the Jacobian is evaluated at
#: this fraction of the pressure scale instead; it steers Newton steps only.
_SINGULAR_FLOOR = 1e-8


@dataclass(frozen=True)
class SingleStateDamper(AbstractDamperModel):
    """Compressible single-state damper, state x = [dp] in Pa (Eq. 16)."""

    geometry: DamperGeometry
    fluid: Fluid
    valve: ActiveValve
    excitation: AbstractExcitation
    pressure_scale: float | None = None  # Pa; None: the quasi-static peak
    state_names = ("pressure_difference",)
    crossing_states = (0,)

    def __post_init__(self) -> None:
        if self.fluid.incompressible:
            raise InputError(
                "SingleStateDamper needs fluid.compressibility > 0; use IncompressibleDamper for 0."
            )
        if self.fluid.air_fraction > 0.0:
            raise InputError("fluid.air_fraction needs absolute chamber pressures: set damper.model = 'two-chamber'.")
        require_integrable_at_zero(self.valve.restrictor)
        self.geometry.check_stroke(*self.excitation.stroke())
        scale = self.pressure_scale
        start = None  # the quasi-static drop at psi = 0, where the sample starts
        if scale is None:
            psi = SCALE_AZIMUTHS
            if self.valve.restrictor.has_pressure_drop:
                drop = quasi_static_drop(self.valve, self.geometry, self.excitation, psi)
                scale, start = float(np.abs(drop).max()), float(drop[0])
                scale = min(scale, self.geometry.compression_pressure(*self.excitation.stroke(),
                                                                      self.fluid.bulk_modulus))
            else:
                scale = 0.0
        object.__setattr__(self, "_scale", scale if scale > 0 else 1e6)
        object.__setattr__(self, "_start_drop", start)

    def capacity_rate(self, psi) -> np.ndarray:
        """B0 (1/V1 + 1/V2) in Pa/m^3 at azimuth psi."""
        v1, v2 = self.geometry.volumes(self.excitation.displacement(psi))
        return (1.0 / v1 + 1.0 / v2) / self.fluid.compressibility

    def rhs(self, psi, x):
        dp = x[0]
        q_piston = self.geometry.piston_area * self.excitation.velocity(psi)
        q_valve = self.valve.flow(dp, psi)
        rate = self.capacity_rate(psi) * (q_piston - q_valve) / self.angular_frequency
        return np.asarray(rate)[np.newaxis] if np.ndim(x) == 1 else np.asarray(rate)[np.newaxis, :]

    def jacobian(self, psi, x):
        dp = float(x[0])
        floor = _SINGULAR_FLOOR * self._scale
        dp_eval = dp if abs(dp) >= floor else (floor if dp >= 0 else -floor)
        slope = float(self.valve.flow_derivative(dp_eval, psi))
        return np.array([[-float(self.capacity_rate(psi)) * slope / self.angular_frequency]])

    def compiled(self):
        """The same damper on the compiled kernels (:mod:`semidamp.models.damper_kernel`)."""
        from semidamp.models.damper import HydraulicDamper

        if not hasattr(self, "_compiled"):
            kernel = HydraulicDamper(self.geometry, self.fluid, self.valve, self.excitation,
                                     pressure_scale=self._scale, start_drop=self._start_drop)
            object.__setattr__(self, "_kernel", kernel)
            object.__setattr__(self, "_compiled", kernel.compiled())
        return self._compiled

    def relaxation(self) -> float:
        """The compiled damper's :meth:`~semidamp.models.damper.HydraulicDamper.relaxation`."""
        self.compiled()
        return self._kernel.relaxation()

    def scale_reference(self) -> tuple[float, float, float]:
        return self._scale, 0.0, self.geometry.piston_area

    def with_pressure_scale(self, scale: float):
        return replace(self, pressure_scale=float(scale))

    def outputs(self, psi, x, dxdpsi=None, modes=None):
        psi = np.asarray(psi, dtype=float)
        dp = np.asarray(x)[0]
        y = self.excitation.displacement(psi)
        v = self.excitation.velocity(psi)
        v1, v2 = self.geometry.volumes(y)
        q_piston = self.geometry.piston_area * v
        q_valve = self.valve.flow(dp, psi)
        if dxdpsi is None:
            dxdpsi = self.rhs(psi, np.asarray(x))
        dp_dt = np.asarray(dxdpsi)[0] * self.angular_frequency
        capacity = self.fluid.compressibility * v1 * v2 / (v1 + v2)  # K(y_P)
        relief = relief_of(self.valve.restrictor)
        extra = {}
        if relief is not None:
            extra["relief_open"] = (np.abs(dp) > relief.crack_pressure).astype(float)
        return extra | {
            "azimuth": psi,
            "displacement": y,
            "velocity": v,
            "valve_parameter": self.valve.parameter_value(psi),
            "pressure_difference": dp,
            "force": self.geometry.piston_area * dp,
            "flow_piston": q_piston,
            "flow_valve": q_valve,
            "flow_compressibility": capacity * dp_dt,
        }

    def energy_terms(self, outputs):
        dp = outputs["pressure_difference"]
        return {
            "dissipated": dp * outputs["flow_valve"],
            "stored": dp * outputs["flow_compressibility"],
        }

    def kinks(self):
        return np.unique(np.concatenate([self.valve.activity.kinks(), self.excitation.kinks()]))

    def initial_state(self):
        if not self.valve.restrictor.has_pressure_drop:
            return np.zeros(1)
        guess = quasi_static_drop(self.valve, self.geometry, self.excitation, 0.0)
        # bounded by the scale: where compression limits the pressure the quasi-static one is far off
        return np.atleast_1d(np.clip(guess, -self._scale, self._scale)).astype(float)

    def state_scale(self):
        return np.array([self._scale])

    def stiffness(self):
        psi = SLOPE_AZIMUTHS
        dp = 0.5 * self._scale
        slope = np.abs(self.valve.flow_derivative(np.full(psi.shape, dp), psi))
        return float(np.max(self.capacity_rate(psi) * slope) / self.angular_frequency)
