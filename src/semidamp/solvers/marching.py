"""Time marching, cycle after cycle, until the cycle-to-cycle change is below tolerance.

This is the paper's method (Sec. V.B: "fewer than 10 cycles were sufficient") made
into a reference: a tight-tolerance integrator and an explicit periodicity check.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semidamp.errors import ConvergenceError, InputError
from semidamp.models.base import AbstractDamperModel
from semidamp.solution import PeriodicSolution, SolverReport
from semidamp.solvers.base import AbstractPeriodicSolver


@dataclass(frozen=True)
class TimeMarching(AbstractPeriodicSolver):
    """March periods from ``start`` ("quasi-static" guess or "zero" state) until
    max|x(2 pi k) - x(2 pi (k-1))| <= tolerance * scale."""

    max_periods: int = 200
    start: str = "quasi-static"
    name: str = "marching"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.start not in ("quasi-static", "zero"):
            raise InputError(f"solver.start = '{self.start}' is unknown; allowed: quasi-static, zero.")
        if not (isinstance(self.max_periods, int) and self.max_periods >= 1):
            raise InputError(f"solver.max_periods = {self.max_periods!r} must be an integer >= 1.")

    def _solve(self, model: AbstractDamperModel) -> PeriodicSolution:
        x = model.initial_state() if self.start == "quasi-static" else np.zeros(model.n_states)
        return self.solve_from(model, x)

    def solve_from(self, model: AbstractDamperModel, x0: np.ndarray) -> PeriodicSolution:
        """March from the state x0 at psi = 0 (e.g. a periodic state found elsewhere)."""
        method = self.choose_integrator(model)
        scale = model.state_scale()
        atol = self.rtol * scale
        x = np.array(x0, dtype=float)
        nfev = njev = 0
        change = np.inf
        result = None
        period = 0
        try:
            while period < self.max_periods:
                period += 1
                result = self.integrate_period(model, model.rhs, x, atol, method, jac=model.jacobian)
                nfev += result.nfev
                njev += result.njev
                x_end = result.z_end
                change = float(np.max(np.abs(x_end - x) / scale))
                x = x_end
                if change <= self.tolerance:
                    break
        except ConvergenceError as exc:
            report = SolverReport(self.name, False, 0, np.inf, self.tolerance, nfev, 0, str(exc),
                                  njev, method)
            return PeriodicSolution(model, None, report)
        converged = change <= self.tolerance
        message = (
            f"periodic after {period} periods: cycle-to-cycle change {change:.2e} of the state scale"
            if converged
            else f"not periodic after {period} periods: cycle-to-cycle change {change:.2e} > "
            f"tolerance {self.tolerance:.1e}. Try increasing `max_periods`."
        )
        report = SolverReport(self.name, converged, period, change, self.tolerance, nfev, period,
                              message, njev, method)
        return PeriodicSolution(model, self.trajectory(result, model.n_states), report)
