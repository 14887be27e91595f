"""Analysis of a periodic solution: extremes, work per cycle, harmonics, balances.

Cycle integrals use Gauss-Legendre quadrature on the solution's own segments (the
integrator's steps, split at kinks and kept narrower than 2 pi/64), so they carry the
solver's accuracy instead of a sampling error. NumPy and SciPy only.

Conventions (MODEL.md section 1):
``F_D(psi) = F_0 + sum_k [F_C,k cos k psi + F_S,k sin k psi]``, amplitude sqrt(C^2+S^2),
phase atan2(S, C); ``W_PC = closed integral of F_D dy_P``.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
from scipy.optimize import minimize_scalar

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


@dataclass
class Summary:
    """The numbers a damper engineer asks of a periodic solution (SI units)."""

    peak_force: float
    max_force: float
    min_force: float
    azimuth_max_deg: float
    azimuth_min_deg: float
    work_per_cycle: float
    energy: dict[str, float]
    flow_balance_residual: float
    harmonics: Harmonics
    solver: Any

    @property
    def zero_level(self) -> float:
        """Below this amplitude (N) a harmonic is zero to the solver's accuracy: ZERO_FACTOR
        times the integrator's tolerance times the peak force (1e-9 of it when the tolerance is
        not known). Tables and plots show such a harmonic as 0, with no phase."""
        rtol = getattr(self.solver, "rtol", float("nan"))
        factor = ZERO_FACTOR * rtol if np.isfinite(rtol) else 1e-9
        return float(factor * self.peak_force)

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
            "harmonics": self.harmonics.to_list(),
            "solver": self.solver.to_dict(),
        }


class Analysis:
    """Lazily computed analysis of one periodic solution."""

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
        """W_PC = closed integral of F_D dy_P = integral of F_D (dy_P/dpsi) dpsi, J."""
        out = self.quadrature.outputs
        rate = out["velocity"] / self.solution.model.angular_frequency
        return self.quadrature.integral(out["force"] * rate)

    @cached_property
    def energy(self) -> dict[str, float]:
        """The energy identity W_PC = closed int dp Q_V dt + closed int dp Q_beta dt, J.

        Q_beta comes from the derivative of the computed orbit, so the residual measures
        how well the solution satisfies the state equation, not an algebraic identity.
        """
        terms = self.solution.model.energy_terms(self.quadrature.outputs)
        omega = self.solution.model.angular_frequency
        energy = {name: self.quadrature.integral(power) / omega for name, power in terms.items()}
        total = sum(energy.values())
        scale = max(abs(self.work_per_cycle), 1e-300)
        energy["work_per_cycle"] = self.work_per_cycle
        energy["relative_residual"] = abs(self.work_per_cycle - total) / scale
        return energy

    @cached_property
    def flow_balance_residual(self) -> float:
        """RMS of Q_P - Q_beta - Q_V over the cycle divided by the RMS of Q_P.

        An RMS, not a maximum: where dp crosses zero the sqrt law turns a pressure error
        of 1e-10 of the scale into a visible flow error at a single point, although the
        force there, and every cycle integral, is exact to tolerance.
        """
        out = self.quadrature.outputs
        gap = out["flow_piston"] - out["flow_compressibility"] - out["flow_valve"]
        rms_gap = self.quadrature.integral(gap**2)
        rms_piston = self.quadrature.integral(out["flow_piston"] ** 2)
        return float(np.sqrt(rms_gap / max(rms_piston, 1e-300)))

    def summary(self) -> Summary:
        (psi_max, f_max), (psi_min, f_min) = self.max, self.min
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
        )


def loop_area(x: np.ndarray, y: np.ndarray) -> float:
    """Signed area enclosed by a closed curve (x, y) sampled in order (shoelace formula)."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
