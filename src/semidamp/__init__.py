"""semidamp: semi-active hydraulic dampers in periodic working environments.

Model, valve activity and periodic steady state of the damper of the source paper
(MODEL.md); see the README for the case-file keys and the command-line tool.
"""

from semidamp.activity import (
    ConstantActivity,
    MultiharmonicActivity,
    PiecewiseCubicActivity,
    SaturatedActivity,
    SingleHarmonicActivity,
)
from semidamp.analysis import Analysis, Harmonics, Summary
from semidamp.api import Result, solve, solve_many
from semidamp.cases import Case, load_case
from semidamp.errors import ConvergenceError, InputError
from semidamp.excitation import HarmonicMotion, MultiharmonicMotion, SampledMotion
from semidamp.models import IncompressibleDamper, SingleStateDamper
from semidamp.params import DamperGeometry, Fluid
from semidamp.restrictors import (
    CircularOrifice,
    LaminarTurbulent,
    Parallel,
    PolynomialLaw,
    Pseudosection,
    RationalPolynomialLaw,
    ReliefValve,
    Series,
    SlotValve,
    parallel,
    series,
)
from semidamp.solution import PeriodicSolution, SolverReport
from semidamp.solvers import Shooting, TimeMarching
from semidamp.valve import ActiveValve

__version__ = "0.1.0"


def sweep(study, out=None, workers=None, progress=False, solver=None, executor=None):
    """A parameter sweep to an xarray Dataset; see :func:`semidamp.studies.sweep`."""
    from semidamp.studies.sweep import sweep as run

    return run(study, out, workers, progress, solver, executor)


def sensitivity(case, parameters, step=1e-4, solver=None):
    """The T-matrix and more; see :func:`semidamp.studies.sensitivity`."""
    from semidamp.studies.sensitivity import sensitivity as run

    return run(case, parameters, step, solver)


def optimize(problem, method=None):
    """An optimal valve schedule; see :func:`semidamp.studies.optimize`."""
    from semidamp.studies.optimize import optimize as run

    return run(problem, method)

__all__ = [
    "ActiveValve", "Analysis", "Case", "CircularOrifice", "ConstantActivity", "ConvergenceError",
    "DamperGeometry", "Fluid", "HarmonicMotion", "Harmonics", "IncompressibleDamper", "InputError",
    "LaminarTurbulent", "MultiharmonicActivity", "MultiharmonicMotion", "Parallel", "PeriodicSolution",
    "PiecewiseCubicActivity", "PolynomialLaw", "Pseudosection", "RationalPolynomialLaw", "ReliefValve",
    "Result", "SampledMotion", "SaturatedActivity", "Series", "Shooting", "SingleHarmonicActivity",
    "SingleStateDamper", "SlotValve", "SolverReport", "Summary", "TimeMarching", "load_case",
    "optimize", "parallel", "sensitivity", "series", "solve", "solve_many", "sweep",
]
