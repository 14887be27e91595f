"""Periodic steady-state solvers, by name (the ``solver.method`` key of a case file).

``compiled`` (Numba) is imported on first use, so ``import semidamp`` stays light.
"""

from semidamp.solvers.auto import AutoSolver
from semidamp.solvers.base import INTEGRATORS, AbstractPeriodicSolver
from semidamp.solvers.marching import TimeMarching
from semidamp.solvers.shooting import Shooting


def _compiled(**kwargs):
    from semidamp.solvers.compiled import CompiledShooting

    return CompiledShooting(**kwargs)


SOLVERS = {
    "auto": AutoSolver,
    "compiled": _compiled,
    "shooting": Shooting,
    "marching": TimeMarching,
}

__all__ = ["INTEGRATORS", "SOLVERS", "AbstractPeriodicSolver", "AutoSolver", "Shooting", "TimeMarching"]
