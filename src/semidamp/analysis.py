"""Analysis of a periodic solution: extremes, work per cycle, harmonics, balances.

Cycle integrals use Gauss-Legendre quadrature on the solution's own segments (the
integrator's steps, split at kinks and kept narrower than 2 pi/64), so they carry the
solver's accuracy instead of a sampling error. NumPy and SciPy only.

Conventions (MODEL.md section 1):
``F_D(psi) = F_0 + sum_k [F_C,k cos k psi + F_S,k sin k psi]``, amplitude sqrt(C^2+S^2),
phase atan2(S, C); ``W_PC = closed integral of F_D dy_P``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from semidamp.solution import PeriodicSolution

TWO_PI = 2.0 * np.pi
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(12)
#: A harmonic is numerically zero below ZERO_FACTOR x rtol x peak force (see Summary.zero_level):
#: cycle integrals of the solvers are accurate to about rtol of the peak force, so a
#: hundred times that is safely above their noise and far below anything physical.
ZERO_FACTOR = 100.0


@dataclass(frozen=True)
class Harmonics:
    """Fourier coefficients of a periodic signal, orders 0..N (order 0: cos = mean, sin = 0)."""

    order: np.ndarray
    cos: np.ndarray
    sin: np.ndarray

    @property
    def amplitude(self) -> np.ndarray:
        return np.hypot(self.cos, self.sin)

    @property
    def phase_deg(self) -> np.ndarray:
        return np.degrees(np.arctan2(self.sin, self.cos))

    def synthesize(self, psi: np.ndarray) -> np.ndarray:
        """The truncated series at azimuths psi (rad)."""
        psi = np.asarray(psi, dtype=float)
        k = self.order.reshape((-1,) + (1,) * psi.ndim)
        c = self.cos.reshape(k.shape)
        s = self.sin.reshape(k.shape)
        return np.sum(c * np.cos(k * psi) + s * np.sin(k * psi), axis=0)

    def to_list(self) -> list[dict[str, float]]:
        return [
            {"order": int(k), "cos": float(c), "sin": float(s), "amplitude": float(a), "phase_deg": float(p)}
            for k, c, s, a, p in zip(self.order, self.cos, self.sin, self.amplitude, self.phase_deg, strict=True)
        ]


class CycleQuadrature:
    """Quadrature nodes and weights over one period of a solution, and the outputs there."""

    def __init__(self, solution: PeriodicSolution) -> None:
        edges = solution.breakpoints()
        a, b = edges[:-1, None], edges[1:, None]
        self.psi = (0.5 * (b - a) * _NODES + 0.5 * (a + b)).ravel()
        self.weights = (0.5 * (b - a) * _WEIGHTS).ravel()
        self.outputs = solution.outputs(self.psi)

    def integral(self, values: np.ndarray) -> float:
        """The integral over psi in [0, 2 pi] of values sampled at the nodes."""
        return float(np.dot(self.weights, values))


def harmonics_of(quadrature: CycleQuadrature, name: str = "force", orders: int = 8) -> Harmonics:
    """Fourier coefficients of output ``name`` up to order ``orders``."""
    f = quadrature.outputs[name]
    k = np.arange(orders + 1)
    phase = np.outer(k, quadrature.psi)
    cos = (np.cos(phase) * f) @ quadrature.weights / np.pi
    sin = (np.sin(phase) * f) @ quadrature.weights / np.pi
    cos[0] /= 2.0
    sin[0] = 0.0
    return Harmonics(k, cos, sin)


def extreme(solution: PeriodicSolution, quadrature: CycleQuadrature, name: str, sign: float) -> tuple[float, float]:
    """(psi, value) of the maximum (sign=+1) or minimum (sign=-1) of output ``name``."""
    from scipy.optimize import minimize_scalar  # imported here: scipy.optimize takes a third of a second

    values = quadrature.outputs[name]
    i = int(np.argmax(sign * values))
    psi = quadrature.psi
    lo = psi[i - 1] if i > 0 else psi[-1] - TWO_PI
    hi = psi[i + 1] if i + 1 < psi.size else psi[0] + TWO_PI

    def objective(p: float) -> float:
        return -sign * float(solution.outputs(np.array([p]))[name][0])

    res = minimize_scalar(objective, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10})
    best = -sign * float(res.fun)
    if sign * best < sign * values[i]:
        return float(psi[i]), float(values[i])
    return float(res.x % TWO_PI), best


#: Energy-identity terms of the damper models, in the order they are reported.
ENERGY_TERMS = ("valve", "relief", "leakage", "check_valves", "friction", "stored")


@dataclass
class Summary:
    """The numbers a damper engineer asks of a periodic solution (SI units).

    ``energy`` holds the cycle integrals of every term of the energy identity (J):
    ``dissipated`` (the valve's and every other dissipating element's, also given one by
    one) and ``stored`` (compressibility, single-state model), ``work_per_cycle`` and the
    identity's ``relative_residual``. The two-chamber model adds the extremes of the
    chamber pressures (Pa absolute); a relief valve the fraction of the cycle it is open;
    an actuator the fraction it spends rate- or position-saturated (None where the part is
    absent).
    """

    peak_force: float
    max_force: float
    min_force: float
    azimuth_max_deg: float
    azimuth_min_deg: float
    work_per_cycle: float
    energy: dict[str, float]
    flow_balance_residual: float | None
    harmonics: Harmonics
    solver: Any
    chamber_pressure_min: float | None = None
    chamber_pressure_max: float | None = None
    relief_open_fraction: float | None = None
    actuator_saturated_fraction: float | None = None

    @property
    def zero_level(self) -> float:
        """Below this amplitude (N) a harmonic is zero to the solver's accuracy: ZERO_FACTOR
        times the integrator's tolerance times the peak force (1e-9 of it when the tolerance is
        not known). Tables and plots show such a harmonic as 0, with no phase."""
        rtol = getattr(self.solver, "rtol", float("nan"))
        factor = ZERO_FACTOR * rtol if np.isfinite(rtol) else 1e-9
        return float(factor * self.peak_force)

    def values(self) -> np.ndarray:
        """The finite-checkable numbers of the summary, for the solvers' own checks."""
        return np.concatenate([[self.peak_force, self.max_force, self.min_force, self.work_per_cycle],
                               self.harmonics.cos, self.harmonics.sin,
                               [v for v in self.energy.values() if v is not None]])

    def finite(self) -> bool:
        """Whether every number of :meth:`values` is finite (without building the array)."""
        scalars = [self.peak_force, self.max_force, self.min_force, self.work_per_cycle,
                   *(v for v in self.energy.values() if v is not None)]
        return (all(math.isfinite(v) for v in scalars) and bool(np.isfinite(self.harmonics.cos).all())
                and bool(np.isfinite(self.harmonics.sin).all()))

    def to_dict(self) -> dict[str, Any]:
        return {
            "peak_force": self.peak_force,
            "max_force": self.max_force,
            "min_force": self.min_force,
            "azimuth_max_deg": self.azimuth_max_deg,
            "azimuth_min_deg": self.azimuth_min_deg,
            "work_per_cycle": self.work_per_cycle,
            "energy": dict(self.energy),
            "flow_balance_residual": self.flow_balance_residual,
            "chamber_pressure_min": self.chamber_pressure_min,
            "chamber_pressure_max": self.chamber_pressure_max,
            "relief_open_fraction": self.relief_open_fraction,
            "actuator_saturated_fraction": self.actuator_saturated_fraction,
            "harmonics": self.harmonics.to_list(),
            "solver": self.solver.to_dict(),
        }


@dataclass
class SignalSummary:
    """What the compiled solver integrates for any model: the harmonics of some signals,
    the cycle integrals (int over psi of the signal dpsi) of others and the extremes
    (psi_min, min, psi_max, max; psi in rad) of others."""

    harmonics: dict[str, Harmonics]
    integrals: dict[str, float]
    extremes: dict[str, tuple[float, float, float, float]]
    solver: Any

    @classmethod
    def from_quadratures(cls, system, quad: np.ndarray, extremes: np.ndarray, integrated: int, orders: int,
                         solver) -> SignalSummary:
        names = system.signal_names
        width = 2 * (integrated + 1)
        harmonics = {}
        for j, index in enumerate(system.harmonic_signals):
            block = quad[j * width:(j + 1) * width]
            cos = block[: integrated + 1] / np.pi
            sin = block[integrated + 1:] / np.pi
            cos[0] /= 2.0
            sin[0] = 0.0
            harmonics[names[index]] = Harmonics(np.arange(orders + 1), cos[: orders + 1], sin[: orders + 1])
        base = len(system.harmonic_signals) * width
        integrated = quad[base: base + len(system.integral_signals)].tolist()  # floats, without a call each
        integrals = {names[index]: value for index, value in zip(system.integral_signals, integrated, strict=True)}
        ext = {names[index]: tuple(row) for index, row in zip(system.extreme_signals, extremes.tolist(), strict=True)}
        return cls(harmonics, integrals, ext, solver)

    def to_dict(self) -> dict[str, Any]:
        return {"harmonics": {k: h.to_list() for k, h in self.harmonics.items()}, "integrals": dict(self.integrals),
                "extremes": {k: dict(zip(("psi_min", "min", "psi_max", "max"), v, strict=True))
                             for k, v in self.extremes.items()},
                "solver": self.solver.to_dict()}


def energy_balance(work: float, terms: dict[str, float]) -> dict[str, float]:
    """The energy identity: W_PC against the sum of its terms, with the relative residual
    (only the work per cycle for a model without energy terms)."""
    if not terms:
        return {"work_per_cycle": work}
    energy = {"dissipated": sum(v for k, v in terms.items() if k != "stored"), "stored": terms.get("stored", 0.0)}
    energy.update({k: v for k, v in terms.items() if k != "stored"})
    total = sum(terms.values())
    energy["work_per_cycle"] = work
    energy["relative_residual"] = abs(work - total) / max(abs(work), 1e-300)
    return energy


#: The energy identity's terms (keys of Summary.energy) and the compiled signals whose cycle
#: integrals they are, in the order they are summed.
ENERGY_SIGNALS = {"valve": "power_valve", "relief": "power_relief", "leakage": "power_leakage",
                  "check_valves": "power_check", "friction": "power_friction", "stored": "power_stored"}


@dataclass
class DamperSummaries:
    """What :func:`damper_summary` gives for many compiled solutions of one structure at once,
    one row each, with the same arithmetic (the numbers are equal bit for bit), for a batch
    that keeps summaries only. ``finite`` says whether all of a row's
    :meth:`Summary.values` up to harmonic ``orders`` are finite; ``dissipated`` and
    ``relative_residual`` are the energy identity's (NaN for a model without energy terms);
    ``cos`` and ``sin`` have every harmonic integrated."""

    peak_force: np.ndarray
    max_force: np.ndarray
    min_force: np.ndarray
    work_per_cycle: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    dissipated: np.ndarray
    relative_residual: np.ndarray
    finite: np.ndarray

    @classmethod
    def from_quadratures(cls, system, quad: np.ndarray, extremes: np.ndarray, integrated: int, orders: int
                         ) -> DamperSummaries:
        """Rows of ``quad`` and ``extremes`` as :meth:`SignalSummary.from_quadratures` reads one
        (``integrated`` harmonics in ``quad``; ``orders`` those of the summary checked)."""
        names = system.signal_names
        width = 2 * (integrated + 1)
        j = system.harmonic_signals.index(names.index("force"))
        cos = quad[:, j * width: j * width + integrated + 1] / np.pi
        sin = quad[:, j * width + integrated + 1: (j + 1) * width] / np.pi
        cos[:, 0] /= 2.0
        sin[:, 0] = 0.0
        base = len(system.harmonic_signals) * width
        integral = {names[index]: quad[:, base + k] for k, index in enumerate(system.integral_signals)}
        force = extremes[:, system.extreme_signals.index(names.index("force"))]
        f_min, f_max = force[:, 1], force[:, 3]
        work = integral["power_work"]
        terms = [integral[name] for name in ENERGY_SIGNALS.values() if name in integral]
        finite = np.isfinite(f_min) & np.isfinite(f_max) & np.isfinite(work)
        finite &= np.isfinite(cos[:, : orders + 1]).all(axis=1) & np.isfinite(sin[:, : orders + 1]).all(axis=1)
        nan = np.full(work.shape, np.nan)
        dissipated, residual = nan, nan.copy()
        if terms:  # as energy_balance sums them, term by term from 0
            dissipated = np.zeros(work.shape)
            total = np.zeros(work.shape)
            for name in ENERGY_SIGNALS.values():
                if name in integral:
                    total = total + integral[name]
                    if name != "power_stored":
                        dissipated = dissipated + integral[name]
            residual = np.abs(work - total) / np.maximum(np.abs(work), 1e-300)
            for values in (dissipated, residual, *terms):
                finite &= np.isfinite(values)
        return cls(np.maximum(np.abs(f_max), np.abs(f_min)), f_max, f_min, work, cos, sin, dissipated, residual,
                   finite)


def damper_summary(signals: SignalSummary, model) -> Summary:
    """The damper :class:`Summary` of a compiled solution's :class:`SignalSummary`."""
    psi_min, f_min, psi_max, f_max = signals.extremes["force"]
    integrals = signals.integrals
    terms = {key: integrals[name] for key, name in ENERGY_SIGNALS.items() if name in integrals}
    work = integrals["power_work"]
    two = getattr(model, "two_chamber", False)
    p_min = p_max = None
    if two:
        p_min = min(signals.extremes["pressure_1"][1], signals.extremes["pressure_2"][1])
        p_max = max(signals.extremes["pressure_1"][3], signals.extremes["pressure_2"][3])
    has_relief = getattr(model, "relief", None) is not None or _has_static_relief(model)
    has_actuator = getattr(model, "actuator", None) is not None
    return Summary(
        peak_force=float(max(abs(f_max), abs(f_min))),
        max_force=float(f_max),
        min_force=float(f_min),
        azimuth_max_deg=float(np.degrees(psi_max)),
        azimuth_min_deg=float(np.degrees(psi_min)),
        work_per_cycle=float(work),
        energy=energy_balance(work, terms),
        flow_balance_residual=None,
        harmonics=signals.harmonics["force"],
        solver=signals.solver,
        chamber_pressure_min=p_min,
        chamber_pressure_max=p_max,
        relief_open_fraction=integrals["relief_open"] / TWO_PI if has_relief else None,
        actuator_saturated_fraction=integrals["actuator_saturated"] / TWO_PI if has_actuator else None,
    )


def _has_static_relief(model) -> bool:
    from semidamp.models.packing import memo, relief_of

    valve = getattr(model, "valve", None)
    if valve is None:
        return False
    return memo(valve.restrictor, "has_relief", lambda: (relief_of(valve.restrictor) is not None,))[0]


class Analysis:
    """Lazily computed analysis of one periodic solution (from its trajectory)."""

    def __init__(self, solution: PeriodicSolution, orders: int = 8) -> None:
        self.solution = solution
        self.orders = orders

    @cached_property
    def quadrature(self) -> CycleQuadrature:
        return CycleQuadrature(self.solution)

    @cached_property
    def harmonics(self) -> Harmonics:
        return harmonics_of(self.quadrature, "force", self.orders)

    @cached_property
    def max(self) -> tuple[float, float]:
        return extreme(self.solution, self.quadrature, "force", +1.0)

    @cached_property
    def min(self) -> tuple[float, float]:
        return extreme(self.solution, self.quadrature, "force", -1.0)

    @property
    def peak_force(self) -> float:
        """max |F_D| over the cycle, N."""
        return max(abs(self.max[1]), abs(self.min[1]))

    @cached_property
    def work_per_cycle(self) -> float:
        return work_per_cycle_of(self.quadrature, self.solution.model.angular_frequency)

    @cached_property
    def energy(self) -> dict[str, float]:
        return energy_of(self.quadrature, self.solution.model, self.work_per_cycle)

    @cached_property
    def flow_balance_residual(self) -> float:
        return flow_balance_of(self.quadrature)

    def summary(self) -> Summary:
        (psi_max, f_max), (psi_min, f_min) = self.max, self.min
        model = self.solution.model
        out = self.quadrature.outputs
        p_min = p_max = None
        if getattr(model, "two_chamber", False):
            chamber = [extreme(self.solution, self.quadrature, name, sign)[1]
                       for name in ("pressure_1", "pressure_2") for sign in (-1.0, 1.0)]
            p_min, p_max = min(chamber[0], chamber[2]), max(chamber[1], chamber[3])
        relief = fraction_of(self.quadrature, "relief_open") if "relief_open" in out else None
        saturated = fraction_of(self.quadrature, "actuator_saturated") if "actuator_saturated" in out else None
        return Summary(
            peak_force=self.peak_force,
            max_force=f_max,
            min_force=f_min,
            azimuth_max_deg=float(np.degrees(psi_max)),
            azimuth_min_deg=float(np.degrees(psi_min)),
            work_per_cycle=self.work_per_cycle,
            energy=self.energy,
            flow_balance_residual=self.flow_balance_residual,
            harmonics=self.harmonics,
            solver=self.solution.report,
            chamber_pressure_min=p_min,
            chamber_pressure_max=p_max,
            relief_open_fraction=relief if (getattr(model, "relief", None) or _has_static_relief(model)) else None,
            actuator_saturated_fraction=saturated if getattr(model, "actuator", None) is not None else None,
        )


def work_per_cycle_of(quadrature: CycleQuadrature, omega: float) -> float:
    """W_PC = closed integral of F_D dy_P = integral of F_D (dy_P/dpsi) dpsi, J."""
    out = quadrature.outputs
    return quadrature.integral(out["force"] * out["velocity"] / omega)


def energy_of(quadrature: CycleQuadrature, model, work: float) -> dict[str, float]:
    """The energy identity W_PC = sum of the cycle integrals of the model's energy terms
    (e.g. closed int dp Q_V dt + closed int dp Q_beta dt, the paper's Sec. V.B).

    The terms come from the computed orbit (Q_beta from its derivative for the single-state
    model), so the residual measures how well the solution satisfies the state equation,
    not an algebraic identity.
    """
    terms = model.energy_terms(quadrature.outputs)
    omega = model.angular_frequency
    integrals = {name: quadrature.integral(power) / omega for name, power in terms.items()}
    if integrals and set(integrals) <= {"dissipated", "stored"}:  # the NumPy models' two terms
        integrals = {"valve": integrals.get("dissipated", 0.0), "stored": integrals.get("stored", 0.0)}
    return energy_balance(work, integrals)


def flow_balance_of(quadrature: CycleQuadrature) -> float | None:
    """RMS of Q_P - Q_beta - Q_V over the cycle divided by the RMS of Q_P (None for a
    model without these flows).

    An RMS, not a maximum: where dp crosses zero the sqrt law turns a pressure error
    of 1e-10 of the scale into a visible flow error at a single point, although the
    force there, and every cycle integral, is exact to tolerance.
    """
    out = quadrature.outputs
    if not {"flow_piston", "flow_compressibility", "flow_valve"} <= set(out):
        return None
    gap = out["flow_piston"] - out["flow_compressibility"] - out["flow_valve"]
    rms_gap = quadrature.integral(gap**2)
    rms_piston = quadrature.integral(out["flow_piston"] ** 2)
    return float(np.sqrt(rms_gap / max(rms_piston, 1e-300)))


def fraction_of(quadrature: CycleQuadrature, name: str) -> float:
    """The fraction of the cycle where an indicator output (0 or 1) is 1."""
    return quadrature.integral(quadrature.outputs[name]) / TWO_PI


def loop_area(x: np.ndarray, y: np.ndarray) -> float:
    """Signed area enclosed by a closed curve (x, y) sampled in order (shoelace formula)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
