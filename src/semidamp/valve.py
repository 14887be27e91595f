"""The valve of the damper: a restrictor with one parameter following an activity.

``Q_V = q[dp; p_V,S, p_V,A(psi)]`` (paper Eq. 15): the static parameters are the
restrictor's fields, the active one is ``reference * activity(psi)``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semidamp.activity import AbstractActivity, ConstantActivity
from semidamp.errors import InputError
from semidamp.restrictors import (
    AbstractRestrictor,
    CircularOrifice,
    Pseudosection,
    ReynoldsOrifice,
    SlotValve,
    _Combination,
)

#: The parameter a valve activity modulates unless told otherwise.
DEFAULT_ACTIVE_PARAMETER = {SlotValve: "opening", CircularOrifice: "diameter", Pseudosection: "control"}


def default_active_parameter(restrictor: AbstractRestrictor) -> str:
    if isinstance(restrictor, _Combination):
        return default_active_parameter(restrictor.first)
    name = DEFAULT_ACTIVE_PARAMETER.get(type(restrictor))
    if isinstance(restrictor, ReynoldsOrifice):  # a slot's opening or an orifice's diameter
        name = "opening" if restrictor.width else "diameter"
    if name is None:
        if not restrictor.parameters:
            raise InputError(f"{type(restrictor).__name__} has no parameter an activity could modulate.")
        name = restrictor.parameters[0]
    return name


def _find(restrictor: AbstractRestrictor, name: str) -> AbstractRestrictor:
    if isinstance(restrictor, _Combination):
        for part in (restrictor.first, restrictor.second):
            if name in part.parameters:
                return _find(part, name)
    return restrictor


@dataclass(frozen=True)
class ActiveValve:
    """A restrictor whose parameter ``parameter`` is ``reference * activity.value(psi)``.

    On construction the parameter is checked over the whole period: it must stay > 0
    (and, for a pseudosection, within [u_min, u_max]); the error names the azimuth.
    """

    restrictor: AbstractRestrictor
    activity: AbstractActivity = field(default_factory=ConstantActivity)
    parameter: str = ""

    def __post_init__(self) -> None:
        if not self.parameter:
            object.__setattr__(self, "parameter", default_active_parameter(self.restrictor))
        try:
            self.restrictor.parameter(self.parameter)
        except InputError as exc:  # the same message, with the case key that chose the name
            raise InputError(f"activity.parameter: {exc}") from None
        self._check_range()

    @property
    def reference(self) -> float:
        """Reference value p_V,A,0 of the active parameter (its physical unit)."""
        if self.activity.reference is not None:
            return float(self.activity.reference)
        return float(self.restrictor.parameter(self.parameter))

    def _check_range(self) -> None:
        (psi_lo, p_lo), (psi_hi, p_hi) = self.activity.extremes()
        ref = self.reference
        name = f"valve.{self.parameter}"
        if not self.activity.is_constant and not ref > 0.0:
            raise InputError(
                f"{name} = {ref:g} is the reference an activity scales (p = {name} * p_bar(psi)): it must be > 0."
            )
        values = sorted([(ref * p_lo, psi_lo), (ref * p_hi, psi_hi)])
        (low, psi_low), (high, psi_high) = values
        if not np.isfinite(low) or low <= 0.0:
            raise InputError(
                f"the activity makes {name} non-positive: {low:.6g} at psi = {np.degrees(psi_low):.2f} deg "
                f"(normalized {p_lo if ref > 0 else p_hi:.4g}); it must stay > 0. Reduce the activity or set "
                "activity.saturate = true with activity.minimum > 0."
            )
        leaf = _find(self.restrictor, self.parameter)
        if isinstance(leaf, Pseudosection) and self.parameter == "control":
            for value, psi in ((low, psi_low), (high, psi_high)):
                if value < leaf.u_min or value > leaf.u_max:
                    raise InputError(
                        f"the activity drives valve.control to {value:.6g} at psi = {np.degrees(psi):.2f} deg, "
                        f"outside [u_min, u_max] = [{leaf.u_min:g}, {leaf.u_max:g}]."
                    )

    def parameter_value(self, psi: np.ndarray | float) -> np.ndarray:
        """Physical value of the active parameter at azimuth psi (rad)."""
        return self.reference * self.activity.value(psi)

    def at(self, psi: np.ndarray | float) -> AbstractRestrictor:
        """The restrictor with its active parameter at its value for azimuth psi."""
        if self.activity.is_constant and self.activity.reference is None:
            return self.restrictor
        return self.restrictor.with_parameter(self.parameter, self.parameter_value(psi))

    def flow(self, dp, psi) -> np.ndarray:
        """Q_V(dp, psi) in m^3/s (Eq. 15)."""
        return self.at(psi).flow(dp)

    def flow_derivative(self, dp, psi) -> np.ndarray:
        return self.at(psi).flow_derivative(dp)

    def pressure_drop(self, q, psi) -> np.ndarray:
        return self.at(psi).pressure_drop(q)
