"""Flow restrictors: static characteristics Q = q(dp) and their inverses dp = q^-1(Q).

Every law is directional, ``Q = sign(dp) q(|dp|)`` (paper Sec. III.B). A restrictor
knows ``flow(dp)`` and ``flow_derivative(dp)``; where the inverse exists it also knows
``pressure_drop(Q)`` (``has_pressure_drop`` tells). Series and parallel combinations
are restrictors too, so networks nest (``series(a, b, c)`` folds the binary
:class:`Series`).

All quantities are SI: dp in Pa, Q in m^3/s. Fields may be NumPy arrays after
:meth:`AbstractRestrictor.with_parameter`; every method broadcasts over them, which is
how a periodic valve activity evaluates many azimuths at once.
"""

from __future__ import annotations

import copy
import functools
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from semidamp.errors import InputError, require_nonnegative, require_positive, suggest

ArrayLike = np.ndarray | float


class AbstractRestrictor(ABC):
    """A flow-restricting element between the two chambers."""

    #: Names of the fields a valve activity may modulate.
    parameters: tuple[str, ...] = ()

    @abstractmethod
    def flow(self, dp: ArrayLike) -> np.ndarray:
        """Volumetric flow Q in m^3/s through the element for a pressure drop dp in Pa."""

    @abstractmethod
    def flow_derivative(self, dp: ArrayLike) -> np.ndarray:
        """dQ/d(dp) in m^3/(s Pa); ``inf`` where the law has an infinite slope."""

    @property
    def has_pressure_drop(self) -> bool:
        """True when the inverse law dp = q^-1(Q) exists for every Q."""
        return True

    def pressure_drop(self, q: ArrayLike) -> np.ndarray:
        """Pressure drop dp in Pa that drives the flow Q in m^3/s (inverse of :meth:`flow`)."""
        raise InputError(f"{type(self).__name__} has no inverse law dp = q^-1(Q).")

    def pressure_drop_derivative(self, q: ArrayLike) -> np.ndarray:
        """d(dp)/dQ in Pa s/m^3."""
        raise InputError(f"{type(self).__name__} has no inverse law dp = q^-1(Q).")

    def with_parameter(self, name: str, value: ArrayLike) -> AbstractRestrictor:
        """A copy with field ``name`` set to ``value`` (which may be an array).

        The copy skips validation: the caller (a valve activity) checks its own range,
        and it is called inside the right-hand side where speed matters.
        """
        if name not in self.parameters:
            raise InputError(
                f"'{name}' is not a parameter of {type(self).__name__}{suggest(name, self.parameters)}; "
                f"allowed: {', '.join(self.parameters) or 'none'}."
            )
        changed = copy.copy(self)
        object.__setattr__(changed, name, value)
        changed.__dict__.pop("_cache", None)
        changed.__dict__.pop("_packed", None)  # what packing kept for the original (models.packing.memo)
        return changed

    def parameter(self, name: str) -> float:
        """Reference value of a modulable field."""
        if name not in self.parameters:
            raise InputError(
                f"'{name}' is not a parameter of {type(self).__name__}{suggest(name, self.parameters)}; "
                f"allowed: {', '.join(self.parameters) or 'none'}."
            )
        return getattr(self, name)


def _signed(dp: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    dp = np.asarray(dp, dtype=float)
    return np.sign(dp), np.abs(dp)


# --------------------------------------------------------------------------- quadratic loss
class QuadraticLossLaw(AbstractRestrictor):
    """Laminar + turbulent losses in series, ``dp = D1 Q + D2 Q|Q|`` (paper Eq. 9).

    With ``D1 = 0`` it is the turbulent orifice of Eqs. 10-11,
    ``Q = sign(dp) sqrt(|dp| / D2)``, ``D2 = rho / (2 (C_D A_V)^2)``.
    """

    @property
    @abstractmethod
    def d1(self) -> ArrayLike:
        """Linear (laminar) coefficient D1 in Pa s/m^3."""

    @property
    @abstractmethod
    def d2(self) -> ArrayLike:
        """Quadratic (turbulent) coefficient D2 in Pa s^2/m^6."""

    def flow(self, dp: ArrayLike) -> np.ndarray:
        sign, mag = _signed(dp)
        d1, d2 = self.d1, self.d2
        if np.all(np.asarray(d1) == 0.0):
            return sign * np.sqrt(mag / d2)
        # 2|dp| / (D1 + sqrt(D1^2 + 4 D2 |dp|)) equals Eq. 9's root without its
        # cancellation when D1^2 >> 4 D2 |dp| (MODEL.md section 3).
        return sign * 2.0 * mag / (d1 + np.sqrt(d1 * d1 + 4.0 * d2 * mag))

    def flow_derivative(self, dp: ArrayLike) -> np.ndarray:
        q = np.abs(self.flow(dp))
        with np.errstate(divide="ignore"):
            return 1.0 / (self.d1 + 2.0 * self.d2 * q)

    def pressure_drop(self, q: ArrayLike) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        d1 = self.d1
        turbulent = self.d2 * q * np.abs(q)
        if type(d1) is float and d1 == 0.0:  # a turbulent orifice: no laminar term to add
            return turbulent
        return d1 * q + turbulent

    def pressure_drop_derivative(self, q: ArrayLike) -> np.ndarray:
        return self.d1 + 2.0 * self.d2 * np.abs(np.asarray(q, dtype=float))


@dataclass(frozen=True)
class LaminarTurbulent(QuadraticLossLaw):
    """Eq. 9 given directly by its coefficients D1 (Pa s/m^3) and D2 (Pa s^2/m^6)."""

    linear: float
    quadratic: float
    parameters = ("linear", "quadratic")

    def __post_init__(self) -> None:
        require_nonnegative("linear", self.linear, "Pa s/m^3")
        require_positive("quadratic", self.quadratic, "Pa s^2/m^6")

    @property
    def d1(self) -> ArrayLike:
        return self.linear

    @property
    def d2(self) -> ArrayLike:
        return self.quadratic


@dataclass(frozen=True)
class SlotValve(QuadraticLossLaw):
    """Slot valve, area ``A_V = b_V x_V`` (paper Eq. 28).

    With ``laminar=True`` the laminar term of Eq. 9 is added with this project's
    choice ``D1 = 12 eta l_O / (b_V x_V^3)`` (parallel-plate slot, MODEL.md section 3).
    """

    width: float = 0.005  # m, b_V
    opening: float = 0.0019  # m, x_V
    discharge_coefficient: float = 0.65  # C_D
    density: float = 820.0  # kg/m^3
    viscosity: float = 0.03  # Pa s
    length: float = 0.001  # m, l_O
    laminar: bool = False
    parameters = ("width", "opening", "discharge_coefficient", "length")

    def __post_init__(self) -> None:
        require_positive("valve.width", self.width, "m")
        require_positive("valve.opening", self.opening, "m")
        require_positive("valve.discharge_coefficient", self.discharge_coefficient, "")
        require_positive("valve.density", self.density, "kg/m^3")
        require_positive("valve.viscosity", self.viscosity, "Pa s")
        require_positive("valve.length", self.length, "m")

    @property
    def area(self) -> ArrayLike:
        """Opening area A_V in m^2."""
        return self.width * self.opening

    @property
    def d1(self) -> ArrayLike:
        if not self.laminar:
            return 0.0
        return 12.0 * self.viscosity * self.length / (self.width * self.opening**3)

    @property
    def d2(self) -> ArrayLike:
        return self.density / (2.0 * (self.discharge_coefficient * self.area) ** 2)


@dataclass(frozen=True)
class CircularOrifice(QuadraticLossLaw):
    """Circular orifice, area ``A_V = pi d_o^2 / 4`` (paper Sec. V.A).

    With ``laminar=True`` the laminar term uses this project's choice
    ``D1 = 128 eta l_O / (pi d_o^4)`` (Hagen-Poiseuille, MODEL.md section 3).
    """

    diameter: float = 0.0035  # m, d_o
    discharge_coefficient: float = 0.65
    density: float = 820.0  # kg/m^3
    viscosity: float = 0.03  # Pa s
    length: float = 0.001  # m, l_O
    laminar: bool = False
    parameters = ("diameter", "discharge_coefficient", "length")

    def __post_init__(self) -> None:
        require_positive("valve.diameter", self.diameter, "m")
        require_positive("valve.discharge_coefficient", self.discharge_coefficient, "")
        require_positive("valve.density", self.density, "kg/m^3")
        require_positive("valve.viscosity", self.viscosity, "Pa s")
        require_positive("valve.length", self.length, "m")

    @property
    def area(self) -> ArrayLike:
        return np.pi * self.diameter**2 / 4.0

    @property
    def d1(self) -> ArrayLike:
        if not self.laminar:
            return 0.0
        return 128.0 * self.viscosity * self.length / (np.pi * self.diameter**4)

    @property
    def d2(self) -> ArrayLike:
        return self.density / (2.0 * (self.discharge_coefficient * self.area) ** 2)


# --------------------------------------------------------------------------- smooth transition
@dataclass(frozen=True)
class ReynoldsOrifice(AbstractRestrictor):
    """A slot or circular orifice whose discharge coefficient follows the flow number, a
    smooth laminar-turbulent transition (Wu, Burton, Schoenau's form):

    ``Q = C_D,inf tanh(2 lambda / lambda_crit) A sqrt(2 |dp| / rho)``, ``lambda = (D_h/nu) sqrt(2 |dp| / rho)``,

    nu = eta / rho. It is laminar (Q ~ dp) below lambda_crit and the turbulent orifice of
    Eqs. 10-11 above, with no corner at dp = 0. ``width`` > 0 makes it a slot of opening
    ``length`` (A = b x, D_h = 2 b x / (b + x)); ``width = 0`` a circular orifice of
    diameter ``length`` (A = pi d^2 / 4, D_h = d).
    """

    length: float  # m: slot opening x_V or orifice diameter d_o
    width: float = 0.0  # m: slot width b_V, 0 for a circular orifice
    discharge_coefficient: float = 0.65
    density: float = 820.0
    viscosity: float = 0.03
    critical_reynolds: float = 1000.0  # flow number lambda_crit
    parameters = ("opening", "diameter", "discharge_coefficient", "width")

    def __post_init__(self) -> None:
        require_positive("valve.opening" if self.width else "valve.diameter", self.length, "m")
        require_nonnegative("valve.width", self.width, "m")
        require_positive("valve.discharge_coefficient", self.discharge_coefficient, "")
        require_positive("valve.critical_reynolds", self.critical_reynolds, "")

    def parameter(self, name: str) -> float:
        if name in ("opening", "diameter"):
            if (name == "opening") != (self.width > 0):
                raise InputError(f"'{name}' is not a parameter of this {'slot' if self.width else 'orifice'}.")
            return self.length
        return super().parameter(name)

    def with_parameter(self, name: str, value: ArrayLike) -> AbstractRestrictor:
        if name in ("opening", "diameter"):
            self.parameter(name)
            name = "length"
        changed = copy.copy(self)
        object.__setattr__(changed, name, value)
        return changed

    @property
    def area(self) -> ArrayLike:
        return self.width * self.length if self.width else np.pi * self.length**2 / 4.0

    @property
    def hydraulic_diameter(self) -> ArrayLike:
        return 2.0 * self.width * self.length / (self.width + self.length) if self.width else self.length

    @property
    def flow_constant(self) -> float:
        """C_D sqrt(2/rho) in m^1.5/kg^0.5 (times A sqrt|dp| is the turbulent flow)."""
        return self.discharge_coefficient * np.sqrt(2.0 / self.density)

    @property
    def transition_constant(self) -> float:
        """2 sqrt(2/rho) / (nu lambda_crit): times D_h sqrt|dp| it is 2 lambda / lambda_crit."""
        nu = self.viscosity / self.density
        return 2.0 * np.sqrt(2.0 / self.density) / (nu * self.critical_reynolds)

    def _parts(self, dp):
        sign, mag = _signed(dp)
        root = np.sqrt(mag)
        k = self.flow_constant * self.area
        g = self.transition_constant * self.hydraulic_diameter
        return sign, mag, root, k, g

    def flow(self, dp: ArrayLike) -> np.ndarray:
        sign, _, root, k, g = self._parts(dp)
        return sign * k * np.tanh(g * root) * root

    def flow_derivative(self, dp: ArrayLike) -> np.ndarray:
        _, mag, root, k, g = self._parts(dp)
        th = np.tanh(g * root)
        with np.errstate(divide="ignore", invalid="ignore"):
            first = np.where(mag > 0.0, th / (2.0 * np.where(mag > 0.0, root, 1.0)), 0.5 * g)
        return k * (first + 0.5 * g * (1.0 - th * th))

    def pressure_drop(self, q: ArrayLike) -> np.ndarray:
        sign, mag = _signed(q)
        # the flow at drop m is at least k g m (laminar, tanh x <= x) and at least k sqrt(m) tanh(.): a bracket
        k = self.flow_constant * self.area
        g = self.transition_constant * self.hydraulic_diameter
        upper = np.maximum(mag / (k * g), (mag / (k * np.tanh(1.0))) ** 2 + 1.0 / g**2)
        return sign * _invert_monotone(lambda m: np.abs(self.flow(m)), mag, upper)

    def pressure_drop_derivative(self, q: ArrayLike) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return 1.0 / self.flow_derivative(self.pressure_drop(q))


# --------------------------------------------------------------------------- pseudosection
@dataclass(frozen=True)
class Pseudosection(AbstractRestrictor):
    """Tabulated pseudosection, ``Q = sign(dp) A_PV(u) sqrt(|dp|)`` (paper Eq. 10, Fig. 3).

    ``A_PV`` (m^3/(s sqrt(Pa))) is given at scaled controls ``u`` and interpolated
    monotonically (PCHIP, C^1). The control must stay within ``[u_min, u_max]``,
    which default to the table's range.
    """

    control_table: Sequence[float]
    pseudosection_table: Sequence[float]
    control: float = 1.0
    u_min: float | None = None
    u_max: float | None = None
    parameters = ("control",)
    _interpolant: object = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        u = np.asarray(self.control_table, dtype=float)
        a = np.asarray(self.pseudosection_table, dtype=float)
        if u.ndim != 1 or u.size < 2 or u.shape != a.shape:
            raise InputError(
                "valve.control_table and valve.pseudosection_table must be lists of the same "
                f"length >= 2, got {u.size} and {a.size} values."
            )
        if np.any(np.diff(u) <= 0):
            raise InputError("valve.control_table must be strictly increasing.")
        if np.any(a < 0) or not np.all(np.isfinite(a)):
            raise InputError("valve.pseudosection_table values (m^3/(s Pa^0.5)) must be >= 0.")
        lo = u[0] if self.u_min is None else float(self.u_min)
        hi = u[-1] if self.u_max is None else float(self.u_max)
        if not (u[0] <= lo < hi <= u[-1]):
            raise InputError(
                f"valve.u_min = {lo:g} and valve.u_max = {hi:g} must satisfy "
                f"{u[0]:g} <= u_min < u_max <= {u[-1]:g} (the table's range)."
            )
        from scipy.interpolate import PchipInterpolator

        object.__setattr__(self, "u_min", float(lo))
        object.__setattr__(self, "u_max", float(hi))
        object.__setattr__(self, "_interpolant", PchipInterpolator(u, a, extrapolate=False))
        self.check_control(self.control)

    def check_control(self, control: ArrayLike) -> None:
        c = np.asarray(control, dtype=float)
        bad = (c < self.u_min) | (c > self.u_max) | ~np.isfinite(c)
        if np.any(bad):
            value = c.flat[int(np.argmax(bad))]
            raise InputError(
                f"valve.control = {value:g} is outside [u_min, u_max] = "
                f"[{self.u_min:g}, {self.u_max:g}]."
            )

    def section(self, control: ArrayLike | None = None) -> np.ndarray:
        """A_PV(u) in m^3/(s Pa^0.5)."""
        return self._interpolant(self.control if control is None else control)

    def flow(self, dp: ArrayLike) -> np.ndarray:
        sign, mag = _signed(dp)
        return sign * self.section() * np.sqrt(mag)

    def flow_derivative(self, dp: ArrayLike) -> np.ndarray:
        mag = np.abs(np.asarray(dp, dtype=float))
        with np.errstate(divide="ignore"):
            return self.section() / (2.0 * np.sqrt(mag))

    def pressure_drop(self, q: ArrayLike) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        return q * np.abs(q) / self.section() ** 2

    def pressure_drop_derivative(self, q: ArrayLike) -> np.ndarray:
        return 2.0 * np.abs(np.asarray(q, dtype=float)) / self.section() ** 2


# --------------------------------------------------------------------------- polynomial laws
@dataclass(frozen=True)
class PolynomialLaw(AbstractRestrictor):
    """Polynomial inverse law ``dp = sign(Q) q_E |Q|^alpha`` (paper Eq. 8).

    alpha = 0, 1, 2 give friction, linear viscous and quadratic dampers. The friction
    law (alpha = 0) has no flow function: it can only be used in the incompressible
    limit, where the model needs the pressure drop alone.
    """

    coefficient: float  # q_E in Pa (s/m^3)^alpha
    exponent: float = 2.0  # alpha
    parameters = ("coefficient",)

    def __post_init__(self) -> None:
        require_positive("valve.coefficient", self.coefficient, "Pa (s/m^3)^alpha")
        require_nonnegative("valve.exponent", self.exponent, "")

    def _require_flow(self) -> None:
        if self.exponent == 0.0:
            raise InputError(
                "a friction law (valve.exponent = 0) has no flow function Q = q(dp); "
                "use it with fluid.compressibility = 0 (the incompressible model)."
            )

    def flow(self, dp: ArrayLike) -> np.ndarray:
        self._require_flow()
        sign, mag = _signed(dp)
        return sign * (mag / self.coefficient) ** (1.0 / self.exponent)

    def flow_derivative(self, dp: ArrayLike) -> np.ndarray:
        self._require_flow()
        mag = np.abs(np.asarray(dp, dtype=float))
        inv = 1.0 / self.exponent
        with np.errstate(divide="ignore"):
            return inv / self.coefficient * (mag / self.coefficient) ** (inv - 1.0)

    def pressure_drop(self, q: ArrayLike) -> np.ndarray:
        sign, mag = _signed(q)
        return sign * self.coefficient * mag**self.exponent

    def pressure_drop_derivative(self, q: ArrayLike) -> np.ndarray:
        mag = np.abs(np.asarray(q, dtype=float))
        if self.exponent == 0.0:
            return np.zeros_like(mag)
        with np.errstate(divide="ignore"):
            return self.coefficient * self.exponent * mag ** (self.exponent - 1.0)


def _invert_monotone(function, target: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Solve ``function(x) = target`` for x in [0, upper] elementwise (function increasing).

    Illinois regula falsi on whole arrays. SciPy's ``elementwise.find_root`` would be the
    library choice, but it calls ``function`` on the unconverged subset only, which breaks
    restrictors whose own parameters are arrays along the same axis (a valve activity
    evaluated at many azimuths).
    """
    target = np.asarray(target, dtype=float)
    # Widen the bracket a little: at its end the residual may be zero up to rounding.
    hi = np.broadcast_to(np.asarray(upper, dtype=float) * (1.0 + 1e-6) + 1e-300, target.shape).copy()
    lo = np.zeros_like(hi)
    f_lo = function(lo) - target
    f_hi = function(hi) - target
    if np.any(f_lo > 0) or np.any(f_hi < 0):
        raise InputError("could not invert a restrictor law: it is not increasing in the range.")
    x = hi
    side = np.zeros(target.shape)
    for _ in range(200):
        width = hi - lo
        if np.all(width <= 4.0 * np.finfo(float).eps * np.maximum(np.abs(hi), 1e-300)):
            break
        denom = f_hi - f_lo
        with np.errstate(invalid="ignore", divide="ignore"):
            x = np.where(denom > 0, hi - f_hi * width / denom, 0.5 * (lo + hi))
        x = np.where((x > lo) & (x < hi), x, 0.5 * (lo + hi))
        f_x = function(x) - target
        if np.all(f_x == 0.0):
            break
        right = f_x > 0
        # Illinois: halve the kept end's residual when the same end survives twice.
        f_lo = np.where(right & (side == -1), 0.5 * f_lo, f_lo)
        f_hi = np.where(~right & (side == 1), 0.5 * f_hi, f_hi)
        hi, f_hi = np.where(right, x, hi), np.where(right, f_x, f_hi)
        lo, f_lo = np.where(right, lo, x), np.where(right, f_lo, f_x)
        side = np.where(right, -1.0, 1.0)
    return np.where(target == 0.0, 0.0, x)


@dataclass(frozen=True)
class RationalPolynomialLaw(AbstractRestrictor):
    """Rational polynomial law ``dp = sign(Q) sum_j d_j |Q|^k_j`` (after paper Eq. 8).

    The flow is found numerically (bracketed root finding; the law is increasing
    because every d_j >= 0 and k_j > 0).
    """

    coefficients: tuple[float, ...]  # d_j in Pa (s/m^3)^k_j
    exponents: tuple[float, ...]  # k_j
    scale: float = 1.0  # multiplies every d_j: the parameter an activity may modulate
    parameters = ("scale",)

    def __post_init__(self) -> None:
        d = np.asarray(self.coefficients, dtype=float)
        k = np.asarray(self.exponents, dtype=float)
        if d.ndim != 1 or d.size == 0 or d.shape != k.shape:
            raise InputError(
                "valve.coefficients and valve.exponents must be non-empty lists of equal length."
            )
        if not np.all(np.isfinite(d)) or np.any(d < 0) or not np.any(d > 0):
            raise InputError("valve.coefficients must be finite, >= 0 with at least one > 0.")
        if not np.all(np.isfinite(k)) or np.any(k <= 0):
            raise InputError("valve.exponents must all be finite and > 0 (k_j = 0 is a friction law).")
        object.__setattr__(self, "coefficients", tuple(float(x) for x in d))
        object.__setattr__(self, "exponents", tuple(float(x) for x in k))
        require_positive("valve.scale", self.scale, "")

    def pressure_drop(self, q: ArrayLike) -> np.ndarray:
        sign, mag = _signed(q)
        total = sum(d * mag**k for d, k in zip(self.coefficients, self.exponents, strict=True))
        return sign * self.scale * total

    def pressure_drop_derivative(self, q: ArrayLike) -> np.ndarray:
        mag = np.abs(np.asarray(q, dtype=float))
        with np.errstate(divide="ignore"):
            return self.scale * sum(
                d * k * mag ** (k - 1.0)
                for d, k in zip(self.coefficients, self.exponents, strict=True)
                if d > 0
            )

    def flow(self, dp: ArrayLike) -> np.ndarray:
        sign, mag = _signed(dp)
        # Every term alone reaches |dp| at a larger Q than the sum does: a bracket.
        upper = np.min(
            [(mag / (self.scale * d)) ** (1.0 / k)
             for d, k in zip(self.coefficients, self.exponents, strict=True) if d > 0],
            axis=0,
        )
        return sign * _invert_monotone(self.pressure_drop, mag, upper)

    def flow_derivative(self, dp: ArrayLike) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return 1.0 / self.pressure_drop_derivative(self.flow(dp))


# --------------------------------------------------------------------------- relief valve
@dataclass(frozen=True)
class ReliefValve(AbstractRestrictor):
    """Pressure relief (bypass) valve, to be put in parallel with the main restrictor.

    Opening area ``A_R = A_max clip((|dp| - p_crack) / (p_full - p_crack), 0, 1)``,
    flow ``Q_R = sign(dp) C_D A_R sqrt(2 |dp| / rho)`` (MODEL.md section 3; the paper's
    Sec. II describes the device, Fig. 1 its effect, but does not model it).
    """

    max_area: float  # m^2
    crack_pressure: float  # Pa
    full_open_pressure: float  # Pa
    discharge_coefficient: float = 0.65
    density: float = 820.0  # kg/m^3
    parameters = ("max_area", "crack_pressure", "full_open_pressure")

    def __post_init__(self) -> None:
        require_positive("relief.max_area", self.max_area, "m^2")
        require_positive("relief.crack_pressure", self.crack_pressure, "Pa")
        require_positive("relief.full_open_pressure", self.full_open_pressure, "Pa")
        require_positive("relief.discharge_coefficient", self.discharge_coefficient, "")
        require_positive("relief.density", self.density, "kg/m^3")
        if self.full_open_pressure <= self.crack_pressure:
            raise InputError(
                f"relief.full_open_pressure = {self.full_open_pressure:g} Pa must be greater than "
                f"relief.crack_pressure = {self.crack_pressure:g} Pa."
            )

    @property
    def has_pressure_drop(self) -> bool:
        return False  # closed below the cracking pressure: no unique dp at Q = 0

    def opening_fraction(self, dp: ArrayLike) -> np.ndarray:
        mag = np.abs(np.asarray(dp, dtype=float))
        span = self.full_open_pressure - self.crack_pressure
        return np.clip((mag - self.crack_pressure) / span, 0.0, 1.0)

    def flow(self, dp: ArrayLike) -> np.ndarray:
        sign, mag = _signed(dp)
        area = self.max_area * self.opening_fraction(mag)
        return sign * self.discharge_coefficient * area * np.sqrt(2.0 * mag / self.density)

    def flow_derivative(self, dp: ArrayLike) -> np.ndarray:
        mag = np.abs(np.asarray(dp, dtype=float))
        span = self.full_open_pressure - self.crack_pressure
        frac = self.opening_fraction(mag)
        opening = (mag > self.crack_pressure) & (mag < self.full_open_pressure)
        k = self.discharge_coefficient * self.max_area * np.sqrt(2.0 / self.density)
        root = np.sqrt(mag)
        with np.errstate(divide="ignore", invalid="ignore"):
            d = k * (frac / (2.0 * root) + np.where(opening, root / span, 0.0))
        return np.where(frac > 0.0, d, 0.0)


# --------------------------------------------------------------------------- combinations
class _Combination(AbstractRestrictor):
    first: AbstractRestrictor
    second: AbstractRestrictor

    @property
    def parameters(self) -> tuple[str, ...]:  # type: ignore[override]
        return tuple(dict.fromkeys(self.first.parameters + self.second.parameters))

    def with_parameter(self, name: str, value: ArrayLike) -> AbstractRestrictor:
        if name not in self.parameters:
            raise InputError(
                f"'{name}' is not a parameter of this restrictor network{suggest(name, self.parameters)}; "
                f"allowed: {', '.join(self.parameters)}."
            )
        parts = [
            part.with_parameter(name, value) if name in part.parameters else part
            for part in (self.first, self.second)
        ]
        return type(self)(*parts)

    def parameter(self, name: str) -> float:
        for part in (self.first, self.second):
            if name in part.parameters:
                return part.parameter(name)
        return super().parameter(name)


@dataclass(frozen=True)
class Series(_Combination):
    """Two restrictors in series: ``dp = dp_1(Q) + dp_2(Q)``; the flow is solved numerically."""

    first: AbstractRestrictor
    second: AbstractRestrictor

    def __post_init__(self) -> None:
        for part in (self.first, self.second):
            if not part.has_pressure_drop:
                raise InputError(
                    f"{type(part).__name__} cannot be put in series: it has no pressure drop law."
                )

    def pressure_drop(self, q: ArrayLike) -> np.ndarray:
        return self.first.pressure_drop(q) + self.second.pressure_drop(q)

    def pressure_drop_derivative(self, q: ArrayLike) -> np.ndarray:
        return self.first.pressure_drop_derivative(q) + self.second.pressure_drop_derivative(q)

    def flow(self, dp: ArrayLike) -> np.ndarray:
        sign, mag = _signed(dp)
        # Each element alone would pass more flow at the full drop: a bracket.
        upper = np.minimum(self.first.flow(mag), self.second.flow(mag))
        return sign * _invert_monotone(self.pressure_drop, mag, upper)

    def flow_derivative(self, dp: ArrayLike) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return 1.0 / self.pressure_drop_derivative(self.flow(dp))


@dataclass(frozen=True)
class Parallel(_Combination):
    """Two restrictors in parallel: ``Q = Q_1(dp) + Q_2(dp)``."""

    first: AbstractRestrictor
    second: AbstractRestrictor

    @property
    def has_pressure_drop(self) -> bool:
        return self.first.has_pressure_drop or self.second.has_pressure_drop

    def flow(self, dp: ArrayLike) -> np.ndarray:
        return self.first.flow(dp) + self.second.flow(dp)

    def flow_derivative(self, dp: ArrayLike) -> np.ndarray:
        return self.first.flow_derivative(dp) + self.second.flow_derivative(dp)

    def pressure_drop(self, q: ArrayLike) -> np.ndarray:
        if not self.has_pressure_drop:
            return super().pressure_drop(q)
        sign, mag = _signed(q)
        # The whole flow through any one invertible branch needs at least the true drop.
        upper = np.min(
            [p.pressure_drop(mag) for p in (self.first, self.second) if p.has_pressure_drop], axis=0
        )
        return sign * _invert_monotone(self.flow, mag, upper)

    def pressure_drop_derivative(self, q: ArrayLike) -> np.ndarray:
        with np.errstate(divide="ignore"):
            return 1.0 / self.flow_derivative(self.pressure_drop(q))


def series(*restrictors: AbstractRestrictor) -> AbstractRestrictor:
    """Restrictors in series, as a left fold of :class:`Series`."""
    if not restrictors:
        raise InputError("series() needs at least one restrictor.")
    return functools.reduce(Series, restrictors)


def parallel(*restrictors: AbstractRestrictor) -> AbstractRestrictor:
    """Restrictors in parallel, as a left fold of :class:`Parallel`."""
    if not restrictors:
        raise InputError("parallel() needs at least one restrictor.")
    return functools.reduce(Parallel, restrictors)


#: The steepest law a compressible model integrates: dp ~ |Q|^alpha near Q = 0 with
#: alpha <= 2 (the turbulent orifice). Beyond it the flow's slope dQ/d dp grows faster than
#: 1/sqrt|dp| at dp = 0, the stiffness there is not integrable, and the step size must fall
#: to zero to cross it.
MAX_EXPONENT_AT_ZERO = 2.0


def require_integrable_at_zero(restrictor: AbstractRestrictor) -> None:
    """Raise InputError when a law in ``restrictor`` is steeper at dp = 0 than a compressible
    model can integrate through (see MAX_EXPONENT_AT_ZERO)."""
    if isinstance(restrictor, _Combination):
        require_integrable_at_zero(restrictor.first)
        require_integrable_at_zero(restrictor.second)
        return
    if isinstance(restrictor, PolynomialLaw):
        key, exponent = "valve.exponent", restrictor.exponent
    elif isinstance(restrictor, RationalPolynomialLaw):
        key, exponent = "valve.exponents", min(restrictor.exponents)
    else:
        return
    if exponent > MAX_EXPONENT_AT_ZERO:
        raise InputError(
            f"{key} = {exponent:g}: with a compressible fluid the law must be at most quadratic near Q = 0 "
            f"(exponent <= {MAX_EXPONENT_AT_ZERO:g}); steeper, its slope dQ/d dp at dp = 0 makes the state "
            "equation infinitely stiff there. Use an exponent <= 2 (a rational law may add higher terms to a "
            "low one), or fluid.compressibility = 0 (the incompressible model takes any exponent > 0)."
        )
