"""Time marching, cycle after cycle, until the cycle-to-cycle change is below tolerance.

This is the paper's method (Sec. V.B: "fewer than 10 cycles were sufficient") made
into a reference: a tight-tolerance integrator and an explicit periodicity check. Its
report's monodromy matrix is taken by differences of one more period of the map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semidamp.errors import ConvergenceError, InputError
from semidamp.models.base import AbstractModel
from semidamp.solution import PeriodicSolution, SolverReport, floquet_multipliers
from semidamp.solvers.base import AbstractPeriodicSolver
from semidamp.text import counted


@dataclass(frozen=True)
class TimeMarching(AbstractPeriodicSolver):
    """March periods from ``start`` ("quasi-static" guess or "zero" state) until
    max|x(2 pi k) - x(2 pi (k-1))| <= tolerance * scale."""

    max_periods: int = 200
    start: str = "quasi-static"
    monodromy: bool = True  # take the monodromy matrix by differences at the end
    name: str = "marching"
    newton = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.start not in ("quasi-static", "zero"):
            raise InputError(f"solver.start = '{self.start}' is unknown; allowed: quasi-static, zero.")
        if isinstance(self.max_periods, bool) or not (isinstance(self.max_periods, int) and self.max_periods >= 1):
            raise InputError(f"solver.max_periods = {self.max_periods!r} must be an integer >= 1.")

    def _solve(self, model: AbstractModel, x0: np.ndarray | None = None) -> PeriodicSolution:
        if x0 is None:
            x0 = model.initial_state() if self.start == "quasi-static" else np.zeros(model.n_states)
        return self.solve_from(model, x0)

    def solve_from(self, model: AbstractModel, x0: np.ndarray, mode0: np.ndarray | None = None) -> PeriodicSolution:
        """March from the state x0 at psi = 0 (e.g. a periodic state found elsewhere)."""
        method = self.choose_integrator(model)
        scale = model.state_scale()
        atol = self.rtol * scale
        x = np.array(x0, dtype=float)
        mode = model.initial_mode() if mode0 is None else np.array(mode0, dtype=np.int64)
        nfev = njev = 0
        change = np.inf
        result = None
        period = 0
        monodromy = None
        try:
            while period < self.max_periods:
                period += 1
                start_mode = mode.copy()
                result = self.integrate_period(model, model.rhs_in_mode, x, atol, method,
                                               jac=model.jacobian_in_mode, mode0=mode.copy())
                nfev += result.nfev
                njev += result.njev
                x_end = result.z_end
                change = float(np.max(np.abs(x_end - x) / scale))
                x_start, x = x, x_end
                if result.mode_end is not None:
                    mode = result.mode_end.copy()
                if change <= self.tolerance:
                    break
            if self.monodromy and change <= self.tolerance:
                monodromy = np.empty((x.size, x.size))
                for j in range(x.size):
                    h = 1e-6 * max(abs(x_start[j]), scale[j])
                    shifted = x_start.copy()
                    shifted[j] += h
                    end = self.integrate_period(model, model.rhs_in_mode, shifted, atol, method,
                                                jac=model.jacobian_in_mode, mode0=start_mode.copy())
                    monodromy[:, j] = (end.z_end - x) / h
                    nfev += end.nfev
        except ConvergenceError as exc:
            report = SolverReport(self.name, False, 0, np.inf, self.tolerance, nfev, 0, str(exc),
                                  njev, method, status="not-converged")
            return PeriodicSolution(model, None, report)
        converged = change <= self.tolerance
        message = (
            f"periodic after {counted(period, 'period')}: cycle-to-cycle change {change:.2e} of the state scale"
            if converged
            else f"not periodic after {counted(period, 'period')}: cycle-to-cycle change {change:.2e} > "
            f"solver.tolerance = {self.tolerance:.1e}. Raise solver.max_periods."
        )
        report = SolverReport(self.name, converged, period, change, self.tolerance, nfev, period,
                              message, njev, method, status="ok" if converged else "not-converged",
                              monodromy=None if monodromy is None else tuple(map(tuple, monodromy)),
                              floquet_multipliers=floquet_multipliers(monodromy), events=result.crossings)
        return PeriodicSolution(model, self.trajectory(result, model.n_states), report)
