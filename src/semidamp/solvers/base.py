"""Shared machinery of the periodic solvers."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, replace

import numpy as np
from scipy.integrate import solve_ivp

from semidamp.errors import ConvergenceError, InputError
from semidamp.models.base import AbstractDamperModel
from semidamp.solution import PeriodicSolution, SolverReport, Trajectory

TWO_PI = 2.0 * np.pi

#: Integrators of scipy.integrate.solve_ivp a periodic solver may march with.
INTEGRATORS = ("DOP853", "RK45", "Radau", "BDF", "LSODA")

#: Above this Jacobian magnitude (per rad) "auto" switches to the implicit Radau method.
#: It is high because near a sqrt-law zero crossing even Radau needs tiny steps (for
#: accuracy, not stability), and DOP853's dense output is far more accurate.
STIFF_THRESHOLD = 1e4


#: Largest h |lambda| an explicit step may take, so that its dense output stays accurate.
MAX_STEP_STIFFNESS = 1.0

#: A period with more zero crossings than this is treated as chattering.
MAX_CROSSINGS = 64


@dataclass
class PeriodResult:
    """One integrated period: dense output pieces, end state and counters."""

    breakpoints: np.ndarray
    pieces: list
    z_end: np.ndarray
    nfev: int
    njev: int
    crossings: int


@dataclass(frozen=True)
class AbstractPeriodicSolver(ABC):
    """Finds the periodic orbit x(psi + 2 pi) = x(psi) of a model.

    ``rtol`` is the integrator's relative tolerance (its absolute tolerance is ``rtol``
    times the model's state scale); ``tolerance`` the periodicity residual to reach,
    relative to the state scale. ``integrator="auto"`` picks DOP853 (an accurate
    8th-order dense output) unless the model is stiff, then Radau.
    """

    rtol: float = 1e-10
    tolerance: float = 1e-10
    integrator: str = "auto"
    raise_on_failure: bool = True

    def __post_init__(self) -> None:
        for name in ("rtol", "tolerance"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 1e-14 <= value < 1):
                raise InputError(f"solver.{name} = {value!r} must be a number in [1e-14, 1).")
        if self.integrator != "auto" and self.integrator not in INTEGRATORS:
            raise InputError(
                f"solver.integrator = '{self.integrator}' is unknown; allowed: auto, {', '.join(INTEGRATORS)}."
            )

    name: str = "abstract"

    def solve(self, model: AbstractDamperModel) -> PeriodicSolution:
        """The periodic solution; raises ConvergenceError unless ``raise_on_failure=False``."""
        if model.n_states == 0:
            report = SolverReport("memoryless", True, 0, 0.0, self.tolerance, 0, 0,
                                  "memoryless model: the force follows the input directly", rtol=self.rtol)
            return PeriodicSolution(model, None, report)
        solution = self._solve(model)
        solution.report = replace(solution.report, rtol=float(self.rtol))
        if not solution.report.converged and self.raise_on_failure:
            raise ConvergenceError(solution.report.message, solution.report)
        return solution

    @abstractmethod
    def _solve(self, model: AbstractDamperModel) -> PeriodicSolution:
        """The numerics; returns a solution whose report says whether it converged."""

    def choose_integrator(self, model: AbstractDamperModel) -> str:
        if self.integrator != "auto":
            return self.integrator
        return "Radau" if model.stiffness() > STIFF_THRESHOLD else "DOP853"

    def integrate_period(self, model, fun, x0, atol, method, jac=None) -> PeriodResult:
        """One period [0, 2 pi] with solve_ivp, restarted at every zero crossing of the
        model's ``crossing_states`` and at every one of its ``kinks``.

        Where dp crosses zero the sqrt law makes the solution C^1 but not C^2; a step
        that straddles the crossing can pass the error test while its dense output is
        far off. Stopping exactly at the crossing and restarting there keeps the
        non-smooth point on a step boundary, where the step control sees it.
        """
        kwargs = {"jac": jac} if jac is not None and method in ("Radau", "BDF", "LSODA") else {}
        stiffness = model.stiffness()
        if method in ("DOP853", "RK45") and stiffness > 0:
            # An explicit step near its stability limit (h |lambda| ~ 4) still ends
            # accurately, but its dense output does not: keep h |lambda| <= 1.
            kwargs["max_step"] = MAX_STEP_STIFFNESS / stiffness
        watched = tuple(model.crossing_states)
        kinks = np.asarray(model.kinks(), dtype=float)
        stops = list(np.unique(kinks[(kinks > 0.0) & (kinks < TWO_PI)])) + [TWO_PI]
        t0, z = 0.0, np.array(x0, dtype=float)
        directions = {i: self._direction_after(fun, t0, z, i) for i in watched}
        breakpoints: list[np.ndarray] = []
        pieces: list = []
        nfev = njev = crossings = 0
        while True:
            events = [self._crossing_event(i, directions[i]) for i in watched]
            while stops[0] <= t0:
                stops.pop(0)
            result = solve_ivp(fun, (t0, stops[0]), z, method=method, rtol=self.rtol, atol=atol,
                               dense_output=True, events=events or None, **kwargs)
            nfev += result.nfev
            njev += result.njev
            if result.status == -1 or not np.all(np.isfinite(result.y[:, -1])):
                raise ConvergenceError(
                    f"the {method} integrator failed over one period: {result.message}. "
                    "Try a looser solver.rtol or another solver.integrator."
                )
            ts = np.asarray(result.sol.ts)
            breakpoints.append(ts if not breakpoints else ts[1:])
            pieces.extend(result.sol.interpolants)
            if result.status != 1:
                if stops[0] >= TWO_PI:
                    break
                t0, z = stops[0], np.array(result.y[:, -1], dtype=float)
                directions = {i: directions[i] if z[i] == 0.0 else 0.0 for i in watched}
                continue
            k = next(j for j, te in enumerate(result.t_events) if len(te))
            index = watched[k]
            t0 = float(result.t_events[k][0])
            z = np.array(result.y_events[k][0], dtype=float)
            sign_before = np.sign(result.y[index, 0]) or -directions[index]
            z[index] = 0.0
            directions = {i: self._direction_after(fun, t0, z, i) for i in watched}
            directions[index] = float(sign_before)  # the next crossing goes back
            crossings += 1
            if crossings > MAX_CROSSINGS:
                raise ConvergenceError(
                    f"more than {MAX_CROSSINGS} zero crossings of a state in one period: the "
                    "solution chatters. Check the valve law or loosen solver.rtol."
                )
        return PeriodResult(np.concatenate(breakpoints), pieces, z_end=result.y[:, -1], nfev=nfev,
                            njev=njev, crossings=crossings)

    @staticmethod
    def _direction_after(fun, t0, z, index) -> float:
        """Direction of the next zero crossing of state ``index`` (0: either)."""
        if z[index] != 0.0:
            return 0.0
        slope = float(np.asarray(fun(t0, z))[index])
        return -float(np.sign(slope))

    @staticmethod
    def _crossing_event(index: int, direction: float):
        def event(t, z):
            return z[index]

        event.terminal = True
        event.direction = direction
        return event

    @staticmethod
    def trajectory(period: PeriodResult, n_states: int) -> Trajectory:
        return Trajectory(period.breakpoints, period.pieces, n_states)

