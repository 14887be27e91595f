"""The default solver: the compiled path for every model that has a compiled form,
Newton shooting with SciPy for one that does not."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from semidamp.models.base import AbstractModel
from semidamp.solution import PeriodicSolution
from semidamp.solvers.base import AbstractPeriodicSolver
from semidamp.solvers.shooting import Shooting


@dataclass(frozen=True)
class AutoSolver(AbstractPeriodicSolver):
    """:class:`~semidamp.solvers.compiled.CompiledShooting` where the model compiles,
    :class:`Shooting` (SciPy) otherwise; the report's ``method`` says which ran."""

    max_iterations: int = 30
    orders: int = 8  # harmonics the compiled path integrates with the orbit (more cost a second pass)
    name: str = "auto"

    def _solve(self, model: AbstractModel, x0: np.ndarray | None = None) -> PeriodicSolution:
        from semidamp.models.packing import NotCompilable

        try:
            model.compiled()
        except NotCompilable:
            return Shooting(integrator=self.integrator, rtol=self.rtol, tolerance=self.tolerance,
                            raise_on_failure=False, max_iterations=self.max_iterations,
                            max_events=self.max_events)._solve(model, x0)
        return self.after_compiled(model, self.compiled_solver()._solve(model, x0), x0)

    def compiled_solver(self):
        """The :class:`~semidamp.solvers.compiled.CompiledShooting` this solver runs first."""
        from semidamp.solvers.compiled import CompiledShooting

        integrator = self.integrator if self.integrator in ("DOP853", "Radau") else "auto"
        return CompiledShooting(rtol=self.rtol, tolerance=self.tolerance, raise_on_failure=False,
                                max_iterations=self.max_iterations, max_events=self.max_events, orders=self.orders,
                                integrator=integrator)

    def after_compiled(self, model: AbstractModel, solution: PeriodicSolution, x0: np.ndarray | None = None
                       ) -> PeriodicSolution:
        """The compiled path's first solution, or a second one where Newton stalled, or where
        Newton did not converge with the DOP853 that "auto" chose (then with Radau)."""
        from semidamp.solvers.integrator import NOT_CONVERGED, STALLED

        first = self.compiled_solver()
        if (solution.outcome.status == NOT_CONVERGED and first.integrator == "auto"
                and not first.stiff(model.compiled())):
            # An overdamped part just below the stiffness threshold keeps DOP853 at its stability
            # limit, where the fast part of the variational equation is not damped as it is in
            # the flow: measured on a 4 g relief poppet at zeta 2 (264 per rad) with a
            # rate-limited actuator, DOP853's Newton went round a cycle of starts for all 30
            # iterations at rtol 1e-6 (residual 0.7) and converged from 1e-7; Radau (L-stable)
            # converged in 3 at 1e-6, within 2e-8 of the orbit
            again = replace(first, integrator="Radau")._solve(model, x0)
            if again.report.converged:
                note = (f" (integrated with Radau: with DOP853, which auto picks for this model's stiffness, "
                        f"Newton did not converge at solver.rtol = {self.rtol:.0e})")
                again.report = replace(again.report, message=again.report.message + note)
                return again
            return solution
        if solution.outcome.status == STALLED and self.rtol > self.tolerance / 10:
            # Newton reached the integrator's noise above the tolerance (many events amplify
            # it): once more with a tolerance-limited rtol, and the report says so
            retry = replace(first, rtol=max(self.tolerance / 10, 1e-13))
            again = retry._solve(model, x0)
            note = (f" (integrated at rtol {retry.rtol:.0e}: at solver.rtol = {self.rtol:.0e} the residual "
                    "stalled at the integrator's noise)")
            again.report = replace(again.report, message=again.report.message + note)
            return again
        return solution
