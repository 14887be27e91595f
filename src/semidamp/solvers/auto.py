"""The default solver: the compiled fast path where it applies, Newton shooting elsewhere."""

from __future__ import annotations

from dataclasses import dataclass

from semidamp.models.base import AbstractDamperModel
from semidamp.solution import PeriodicSolution
from semidamp.solvers.base import AbstractPeriodicSolver
from semidamp.solvers.shooting import Shooting


@dataclass(frozen=True)
class AutoSolver(AbstractPeriodicSolver):
    """:class:`~semidamp.solvers.compiled.CompiledShooting` for the single-state damper it
    can pack, :class:`Shooting` (SciPy) otherwise; the report's ``method`` says which ran."""

    max_iterations: int = 30
    name: str = "auto"

    def _solve(self, model: AbstractDamperModel) -> PeriodicSolution:
        from semidamp.solvers.compiled import CompiledShooting, NotCompilable, pack

        common = {"rtol": self.rtol, "tolerance": self.tolerance, "raise_on_failure": False,
                  "max_iterations": self.max_iterations}
        try:
            packed = pack(model)
        except NotCompilable:
            return Shooting(integrator=self.integrator, **common)._solve(model)
        return CompiledShooting(**common).solve_packed(model, packed)
