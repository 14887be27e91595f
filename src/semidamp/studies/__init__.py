"""Studies built on many periodic solutions: sweeps to labelled data, sensitivities, optimal schedules."""

from semidamp.studies.optimize import Optimum, Problem, load_problem, optimize
from semidamp.studies.sensitivity import Sensitivity, sensitivity
from semidamp.studies.sweep import Axis, Study, load_study, sweep, to_long_table

__all__ = ["Axis", "Optimum", "Problem", "Sensitivity", "Study", "load_problem", "load_study", "optimize",
           "sensitivity", "sweep", "to_long_table"]
