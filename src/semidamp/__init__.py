"""semidamp: semi-active hydraulic dampers in periodic working environments.

Model, valve activity and periodic steady state of the damper of the source paper
(MODEL.md), the real damper's parts (two chambers, air, relief poppets, actuator,
friction); see the README for the case-file keys and the command-line tool.

The public names are imported on first use (PEP 562), so ``import semidamp`` is quick
and a command loads only what it needs.
"""

from __future__ import annotations

import importlib

__version__ = "0.2.0"

#: Public name -> the module that defines it.
_PUBLIC = {
    "ConstantActivity": "semidamp.activity",
    "MultiharmonicActivity": "semidamp.activity",
    "PiecewiseCubicActivity": "semidamp.activity",
    "SaturatedActivity": "semidamp.activity",
    "SingleHarmonicActivity": "semidamp.activity",
    "Analysis": "semidamp.analysis",
    "Harmonics": "semidamp.analysis",
    "SignalSummary": "semidamp.analysis",
    "Summary": "semidamp.analysis",
    "Result": "semidamp.api",
    "solve": "semidamp.api",
    "solve_many": "semidamp.api",
    "Case": "semidamp.cases",
    "CaseFamily": "semidamp.cases",
    "load_case": "semidamp.cases",
    "ConvergenceError": "semidamp.errors",
    "InputError": "semidamp.errors",
    "HarmonicMotion": "semidamp.excitation",
    "MultiharmonicMotion": "semidamp.excitation",
    "SampledMotion": "semidamp.excitation",
    "AbstractModel": "semidamp.models",
    "HydraulicDamper": "semidamp.models",
    "IncompressibleDamper": "semidamp.models",
    "KernelModel": "semidamp.models",
    "SingleStateDamper": "semidamp.models",
    "CompiledSystem": "semidamp.models.kernels",
    "Kernels": "semidamp.models.kernels",
    "DamperGeometry": "semidamp.params",
    "Fluid": "semidamp.params",
    "Actuator": "semidamp.parts",
    "DynamicRelief": "semidamp.parts",
    "Friction": "semidamp.parts",
    "Replenishment": "semidamp.parts",
    "CircularOrifice": "semidamp.restrictors",
    "LaminarTurbulent": "semidamp.restrictors",
    "Parallel": "semidamp.restrictors",
    "PolynomialLaw": "semidamp.restrictors",
    "Pseudosection": "semidamp.restrictors",
    "RationalPolynomialLaw": "semidamp.restrictors",
    "ReliefValve": "semidamp.restrictors",
    "Rotor": "semidamp.models.rotor",
    "RotorModel": "semidamp.models.rotor",
    "RotorResult": "semidamp.rotor",
    "solve_rotor": "semidamp.rotor",
    "ReynoldsOrifice": "semidamp.restrictors",
    "Series": "semidamp.restrictors",
    "SlotValve": "semidamp.restrictors",
    "parallel": "semidamp.restrictors",
    "series": "semidamp.restrictors",
    "PeriodicSolution": "semidamp.solution",
    "SolverReport": "semidamp.solution",
    "CompiledShooting": "semidamp.solvers.compiled",
    "Shooting": "semidamp.solvers",
    "TimeMarching": "semidamp.solvers",
    "ActiveValve": "semidamp.valve",
    "Record": "semidamp.rig",
    "read_record": "semidamp.rig",
    "FitResult": "semidamp.studies.fit",
    "fit": "semidamp.studies.fit",
    "load_fit": "semidamp.studies.fit",
}


def __getattr__(name: str):
    module = _PUBLIC.get(name)
    if module is None:
        raise AttributeError(f"module 'semidamp' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(list(globals()) + list(_PUBLIC))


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


__all__ = sorted([*_PUBLIC, "optimize", "sensitivity", "sweep"])
