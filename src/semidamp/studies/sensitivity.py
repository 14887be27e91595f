"""Sensitivities of the force harmonics, W_PC and the peak force to the valve activity.

The Jacobian of [F_C,0..N, F_S,0..N, W_PC, peak force] with respect to chosen activity
parameters is the T-matrix of higher-harmonic control. It is computed by Richardson-
extrapolated central differences (fourth order in the step) of periodic solutions at
rtol 1e-12, whose error, about 1e-13 of the peak force, bounds the derivative's error
near 1e-10 relative; tests check it against plain central differences.
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from semidamp.cases import Case, load_case
from semidamp.errors import InputError

#: Parameters a sensitivity may be taken with respect to, by activity kind.
PARAMETERS = {
    "harmonic": ("amplitude", "phase_deg"),
    "multiharmonic": ("cos[k]", "sin[k]"),
    "piecewise": ("perturbation[j]",),
}
_NAME = re.compile(r"^(?:activity\.)?(?P<key>[a-z_]+)(?:\[(?P<index>\d+)\])?$")


@dataclass(frozen=True)
class Sensitivity:
    """d(outputs)/d(parameters) at one case: ``matrix[i, j]`` = d outputs[i] / d parameters[j]."""

    parameters: tuple[str, ...]
    outputs: tuple[str, ...]
    values: np.ndarray  # the outputs at the case
    matrix: np.ndarray
    orders: int

    @property
    def t_matrix(self) -> np.ndarray:
        """The HHC T-matrix: rows [F_C,1, F_S,1, ..., F_C,N, F_S,N], one column per parameter."""
        n = self.orders
        rows = [i for k in range(1, n + 1) for i in (k, n + 1 + k)]
        return self.matrix[rows]

    def to_dict(self) -> dict:
        return {"parameters": list(self.parameters), "outputs": list(self.outputs),
                "values": self.values.tolist(), "jacobian": self.matrix.tolist()}


def output_names(orders: int) -> tuple[str, ...]:
    return tuple([f"force_cos[{k}]" for k in range(orders + 1)] + [f"force_sin[{k}]" for k in range(orders + 1)]
                 + ["work_per_cycle", "peak_force"])


def outputs_of(case: Case, solver=None) -> np.ndarray:
    """[F_C,0..N, F_S,0..N, W_PC, peak] of one case (SI units)."""
    from semidamp.solvers.auto import AutoSolver

    solver = solver or AutoSolver(rtol=1e-12, tolerance=1e-12)
    s = solver.solve(case.model()).summary(case.harmonics)
    return np.concatenate([s.harmonics.cos, s.harmonics.sin, [s.work_per_cycle, s.peak_force]])


def _setter(mapping: Mapping, name: str):
    """(value, function mapping -> changed mapping) for a parameter name like 'cos[2]'."""
    match = _NAME.match(name)
    activity = dict(mapping.get("activity", {}))
    kind = activity.get("kind", "constant")
    allowed = PARAMETERS.get(kind)
    if allowed is None:
        raise InputError(f"activity.kind = '{kind}' has no parameters to differentiate; use one of "
                         f"{', '.join(PARAMETERS)}.")
    key, index = (match["key"], match["index"]) if match else (None, None)
    base_names = {a.split("[")[0] for a in allowed}
    if key not in base_names or (index is None) != all("[" not in a for a in allowed if a.startswith(key)):
        raise InputError(f"'{name}' is not a parameter of activity.kind = '{kind}'; allowed: {', '.join(allowed)}.")
    if index is None:
        value = float(activity.get(key, 0.0))

        def change(v):
            out = dict(mapping)
            out["activity"] = dict(activity, **{key: v})
            return out

        return value, change
    index = int(index)
    values = list(activity.get(key, []))
    if key in ("cos", "sin"):
        if index < 1:
            raise InputError(f"'{name}': harmonic orders start at 1.")
        index -= 1  # cos[k] is the coefficient of cos(k psi), the list's entry k - 1
    if key == "perturbation" and not 0 < index < len(values) - 1:
        raise InputError(f"'{name}': only interior control points 1..{len(values) - 2} may vary "
                         "(the first and last are tied by periodicity).")
    values += [0.0] * (index + 1 - len(values))
    value = float(values[index])

    def change(v):
        new = list(values)
        new[index] = v
        out = dict(mapping)
        out["activity"] = dict(activity, **{key: new})
        return out

    return value, change


def sensitivity(case: Case | Mapping | str | None, parameters: Sequence[str], step: float = 1e-4,
                solver=None) -> Sensitivity:
    """The Jacobian of the force harmonics, W_PC and peak force w.r.t. activity parameters.

    ``parameters`` are names of the case's activity: ``"amplitude"``, ``"phase_deg"`` (Eq. 30),
    ``"cos[k]"``, ``"sin[k]"`` (normalized multiharmonic, k from 1), ``"perturbation[j]"``
    (a piecewise control point). ``step`` is the difference step (dimensionless; for a phase
    in degrees it is ``step`` radians). The peak force is differentiable only where one
    extremum is the largest: keep the step small where two are close.
    """
    case = case if isinstance(case, Case) else load_case(case)
    if not parameters:
        raise InputError("sensitivity() needs at least one parameter.")
    values = outputs_of(case, solver)
    columns = []
    for name in parameters:
        value, change = _setter(case.mapping, name)
        h = step * (180.0 / np.pi if name.endswith("phase_deg") else 1.0)

        def at(v, change=change, name=name):
            try:
                return outputs_of(load_case(change(v)), solver)
            except InputError as exc:
                raise InputError(f"the difference step of '{name}' leaves the valid range: {exc}") from None

        d1 = (at(value + h) - at(value - h)) / (2.0 * h)
        d2 = (at(value + 2.0 * h) - at(value - 2.0 * h)) / (4.0 * h)
        columns.append((4.0 * d1 - d2) / 3.0)  # Richardson: the h^2 error term cancels
    return Sensitivity(tuple(parameters), output_names(case.harmonics), values, np.column_stack(columns),
                       case.harmonics)
