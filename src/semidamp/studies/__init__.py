"""Studies built on many periodic solutions: parameter sweeps to labelled data."""

from semidamp.studies.sweep import Axis, Study, load_study, sweep, to_long_table

__all__ = ["Axis", "Study", "load_study", "sweep", "to_long_table"]
