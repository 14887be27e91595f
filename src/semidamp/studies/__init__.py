"""Studies built on many periodic solutions: parameter sweeps to labelled data, sensitivities."""

from semidamp.studies.sensitivity import Sensitivity, sensitivity
from semidamp.studies.sweep import Axis, Study, load_study, sweep, to_long_table

__all__ = ["Axis", "Sensitivity", "Study", "load_study", "sensitivity", "sweep", "to_long_table"]
