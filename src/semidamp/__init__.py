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

__all__ = [
    "ActiveValve", "Analysis", "Case", "CircularOrifice", "ConstantActivity", "ConvergenceError",
    "DamperGeometry", "Fluid", "HarmonicMotion", "Harmonics", "IncompressibleDamper", "InputError",
    "LaminarTurbulent", "MultiharmonicActivity", "MultiharmonicMotion", "Parallel", "PeriodicSolution",
    "PiecewiseCubicActivity", "PolynomialLaw", "Pseudosection", "RationalPolynomialLaw", "ReliefValve",
    "Result", "SampledMotion", "SaturatedActivity", "Series", "Shooting", "SingleHarmonicActivity",
    "SingleStateDamper", "SlotValve", "SolverReport", "Summary", "TimeMarching", "load_case",
    "parallel", "series", "solve", "solve_many",
]
