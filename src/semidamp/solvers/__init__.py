"""Periodic steady-state solvers, by name (the ``solver.method`` key of a case file)."""

from semidamp.solvers.base import INTEGRATORS, AbstractPeriodicSolver
from semidamp.solvers.marching import TimeMarching
from semidamp.solvers.shooting import Shooting

SOLVERS: dict[str, type[AbstractPeriodicSolver]] = {
    "shooting": Shooting,
    "marching": TimeMarching,
}

__all__ = ["INTEGRATORS", "SOLVERS", "AbstractPeriodicSolver", "Shooting", "TimeMarching"]
