"""Optimal valve schedules: constrained minimisation of force harmonics, W_PC or peak force.

Two methods on the same problem:

- ``slsqp``: SciPy's SLSQP fed by the sensitivities of :mod:`semidamp.studies.sensitivity`,
  from several starts (the passive schedule and seeded random ones within the bounds);
- ``hhc``: the classic higher-harmonic-control iteration: with the T-matrix T of the
  objective harmonics z, minimise |z|^2 + w |u|^2 of the linearised model
  z(u) = z_k + T (u - u_k) (Q = I, R = w I: u_{k+1} = -(T'T + R)^-1 T'(z_k - T u_k), the
  minimum-norm solution where T'T is singular), relinearised every step, the design
  clipped to its bound and the step shortened to keep the valve open; the other
  constraints are only checked.

A problem file holds ``[case]`` (or ``case = "path.toml"``), ``[design]``, ``[objective]``
and ``[constraints]``; see the README.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.optimize import minimize

from semidamp.cases import load_case, read_source, read_toml
from semidamp.errors import InputError, suggest
from semidamp.studies.sensitivity import output_names, outputs_of, sensitivity

OBJECTIVES = ("amplitude", "work_per_cycle", "peak_force")
DESIGN_KINDS = ("multiharmonic", "piecewise")
CONSTRAINT_KEYS = ("peak_force_max", "work_per_cycle_min", "opening_min", "opening_max")
#: The opening constraint of a multiharmonic design is enforced on this many azimuths
#: (linear in the design, so exact gradients) and then checked on the exact extremes.
OPENING_SAMPLES = 2048
#: Relative margin inside the force and work constraints (see _slsqp).
MARGIN = 1e-6
#: Margin inside the opening bounds: between samples 2 pi/2048 apart a trigonometric
#: polynomial of order k and amplitude A dips at most about 1.2e-6 k^2 A below them.
OPENING_MARGIN = 1e-4


@dataclass
class Problem:
    case: dict
    kind: str
    orders: tuple[int, ...]
    azimuth_deg: tuple[float, ...]
    bound: float
    objective: str
    sense: float  # +1 minimise, -1 maximise
    objective_orders: tuple[int, ...]
    constraints: dict[str, float]
    method: str = "slsqp"
    starts: int = 4
    weight: float = 0.0  # control weighting R = weight * I of the HHC cost

    @property
    def names(self) -> list[str]:
        if self.kind == "multiharmonic":
            return [f"{part}[{k}]" for k in self.orders for part in ("cos", "sin")]
        return [f"perturbation[{j}]" for j in range(1, len(self.azimuth_deg) - 1)]

    def mapping(self, u: np.ndarray) -> dict:
        case = {t: dict(v) for t, v in self.case.items()}
        if self.kind == "multiharmonic":
            n = max(self.orders)
            cos, sin = [0.0] * n, [0.0] * n
            for i, k in enumerate(self.orders):
                cos[k - 1], sin[k - 1] = float(u[2 * i]), float(u[2 * i + 1])
            case["activity"] = {"kind": "multiharmonic", "cos": cos, "sin": sin}
        else:
            values = [0.0] + [float(v) for v in u] + [0.0]
            case["activity"] = {"kind": "piecewise", "azimuth_deg": list(self.azimuth_deg), "perturbation": values}
        return case

    def opening(self, u: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """The normalized opening p_bar(psi) of design u."""
        if self.kind == "piecewise":
            return 1.0 + np.concatenate([[0.0], u, [0.0]])
        value = np.ones_like(psi)
        for i, k in enumerate(self.orders):
            value += u[2 * i] * np.cos(k * psi) + u[2 * i + 1] * np.sin(k * psi)
        return value


def load_problem(source: str | Path | Mapping[str, Any]) -> Problem:
    """A problem from a TOML path or a mapping with [case], [design], [objective], [constraints]."""
    data, base_dir = read_source(source, "problem file")
    tables = ("case", "design", "objective", "constraints", "method")
    for table in data:
        if table not in tables:
            raise InputError(f"unknown table [{table}]{suggest(table, tables)}; allowed: {', '.join(tables)}.")
    case = data.get("case", {})
    if isinstance(case, str):
        path = Path(case) if Path(case).is_absolute() or base_dir is None else base_dir / case
        case = read_toml(path, "case file")
    if "activity" in case:
        raise InputError("[case] must not hold an activity: the design replaces it.")
    load_case(case)
    design = dict(data.get("design", {}))
    kind = design.get("kind", "multiharmonic")
    if kind not in DESIGN_KINDS:
        raise InputError(f"design.kind = '{kind}' is unknown; allowed: {', '.join(DESIGN_KINDS)}.")
    bound = float(design.get("bound", 0.5))
    if not 0 < bound < 1:
        raise InputError(f"design.bound = {bound:g} must be in (0, 1): a coefficient of 1 closes the valve.")
    orders = tuple(int(k) for k in design.get("orders", [1, 2, 3, 4]))
    azimuth = tuple(float(a) for a in design.get("azimuth_deg", [0, 45, 90, 135, 180, 225, 270, 315, 360]))
    if kind == "multiharmonic" and (not orders or min(orders) < 1 or len(set(orders)) != len(orders)):
        raise InputError(f"design.orders = {list(orders)} must be distinct integers >= 1.")
    if kind == "piecewise" and (len(azimuth) < 3 or azimuth[0] != 0 or azimuth[-1] != 360):
        raise InputError("design.azimuth_deg must run from 0 to 360 deg with at least one interior point.")
    objective = dict(data.get("objective", {}))
    if ("minimize" in objective) == ("maximize" in objective):
        raise InputError("[objective] needs exactly one of objective.minimize, objective.maximize.")
    sense = 1.0 if "minimize" in objective else -1.0
    name = objective.get("minimize", objective.get("maximize"))
    if name not in OBJECTIVES:
        raise InputError(f"objective '{name}' is unknown{suggest(str(name), OBJECTIVES)}; allowed: "
                         f"{', '.join(OBJECTIVES)}.")
    objective_orders = tuple(int(k) for k in objective.get("orders", [1]))
    constraints = dict(data.get("constraints", {}))
    for key in constraints:
        if key not in CONSTRAINT_KEYS:
            raise InputError(f"unknown constraint '{key}'{suggest(key, CONSTRAINT_KEYS)}; allowed: "
                             f"{', '.join(CONSTRAINT_KEYS)}.")
    constraints = {k: float(v) for k, v in constraints.items()}
    if constraints.get("opening_min", 0.0) <= 0.0 and "opening_min" in constraints:
        raise InputError("constraints.opening_min must be > 0: the valve must stay open.")
    method = data.get("method", {})
    return Problem(case, kind, orders, azimuth, bound, name, sense, objective_orders, constraints,
                   method.get("name", "slsqp"), int(method.get("starts", 4)), float(method.get("weight", 0.0)))


@dataclass
class Optimum:
    """An optimisation outcome, with everything needed to re-check it."""

    design: np.ndarray
    activity: dict
    objective: float
    peak_force: float
    work_per_cycle: float
    harmonics: list[dict]
    converged: bool
    feasible: bool
    violation: float
    message: str
    method: str
    history: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"activity": self.activity, "objective": self.objective, "peak_force": self.peak_force,
                "work_per_cycle": self.work_per_cycle, "harmonics": self.harmonics, "converged": self.converged,
                "feasible": self.feasible, "violation": self.violation, "message": self.message,
                "method": self.method, "design": self.design.tolist(), "history": self.history}


class _Evaluator:
    """Outputs and Jacobians of designs, cached by design (SLSQP asks for both at one x)."""

    def __init__(self, problem: Problem) -> None:
        self.problem = problem
        self.cache: dict[bytes, tuple[np.ndarray, np.ndarray]] = {}
        self.orders = load_case(problem.case).harmonics
        self.names = output_names(self.orders)
        from semidamp.solvers.auto import AutoSolver

        # rtol 1e-10 keeps the difference noise near 1e-7 of the derivatives: ample for the
        # optimiser; the optimum itself is re-solved at 1e-12 before it is reported.
        self.solver = AutoSolver(rtol=1e-10, tolerance=1e-10)

    def __call__(self, u: np.ndarray, jacobian: bool = True):
        key = np.asarray(u, float).tobytes()
        if key not in self.cache or (jacobian and self.cache[key][1] is None):
            mapping = self.problem.mapping(u)
            if jacobian:
                s = sensitivity(mapping, self.problem.names, solver=self.solver)
                self.cache[key] = (s.values, s.matrix)
            else:
                self.cache[key] = (outputs_of(load_case(mapping), self.solver), None)
        return self.cache[key]

    def objective(self, values: np.ndarray, matrix: np.ndarray | None):
        p = self.problem
        n = self.orders
        if p.objective == "amplitude":
            idx_c = [k for k in p.objective_orders]
            idx_s = [n + 1 + k for k in p.objective_orders]
            value = float(np.sum(values[idx_c] ** 2 + values[idx_s] ** 2))
            grad = None if matrix is None else 2 * (values[idx_c] @ matrix[idx_c] + values[idx_s] @ matrix[idx_s])
        else:
            row = -2 if p.objective == "work_per_cycle" else -1
            value = float(values[row])
            grad = None if matrix is None else matrix[row]
        return value, grad


def _violation(problem: Problem, values: np.ndarray, u: np.ndarray) -> float:
    """The largest relative violation of the constraints (0 when feasible)."""
    c = problem.constraints
    worst = 0.0
    if "peak_force_max" in c:
        worst = max(worst, (values[-1] - c["peak_force_max"]) / c["peak_force_max"])
    if "work_per_cycle_min" in c:
        worst = max(worst, (c["work_per_cycle_min"] - values[-2]) / c["work_per_cycle_min"])
    activity = load_case(problem.mapping(u)).valve.activity
    (_, lo), (_, hi) = activity.extremes()
    if "opening_min" in c:
        worst = max(worst, c["opening_min"] - lo)
    if "opening_max" in c:
        worst = max(worst, hi - c["opening_max"])
    return float(max(worst, 0.0))


def _finish(problem: Problem, ev: _Evaluator, u: np.ndarray, converged: bool, message: str, method: str,
            history: list[dict]) -> Optimum:
    mapping = problem.mapping(u)
    case = load_case(mapping)
    from semidamp.solvers.auto import AutoSolver

    s = AutoSolver(rtol=1e-12, tolerance=1e-12).solve(case.model()).summary(case.harmonics)
    values = np.concatenate([s.harmonics.cos, s.harmonics.sin, [s.work_per_cycle, s.peak_force]])
    objective, _ = ev.objective(values, None)
    violation = _violation(problem, values, u)
    feasible = violation == 0.0
    return Optimum(np.asarray(u, float), mapping["activity"], objective, s.peak_force, s.work_per_cycle,
                   s.harmonics.to_list(), converged, feasible, violation,
                   message if feasible else f"infeasible: least violation found {violation:.3g}",
                   method, history)


def _slsqp(problem: Problem, ev: _Evaluator, seed: int = 0) -> Optimum:
    n = len(problem.names)
    c = problem.constraints
    psi = np.linspace(0.0, 2 * np.pi, OPENING_SAMPLES, endpoint=False)
    constraints = []
    # SLSQP meets its constraints to its own tolerance: aim a hair inside them, so that the
    # re-solved optimum satisfies the limits as stated, not merely to 1e-9.
    margin = MARGIN
    if "peak_force_max" in c:
        constraints.append({"type": "ineq", "fun": lambda u: 1 - margin - ev(u)[0][-1] / c["peak_force_max"],
                            "jac": lambda u: -ev(u)[1][-1] / c["peak_force_max"]})
    if "work_per_cycle_min" in c:
        constraints.append({"type": "ineq", "fun": lambda u: ev(u)[0][-2] / c["work_per_cycle_min"] - 1 - margin,
                            "jac": lambda u: ev(u)[1][-2] / c["work_per_cycle_min"]})
    if problem.kind == "multiharmonic":
        basis = np.column_stack([f(k * psi) for k in problem.orders for f in (np.cos, np.sin)])
        lo = c.get("opening_min", 0.05) + OPENING_MARGIN  # the valve must stay open in any case
        constraints.append({"type": "ineq", "fun": lambda u: problem.opening(u, psi) - lo, "jac": lambda u: basis})
        if "opening_max" in c:
            constraints.append({"type": "ineq",
                                "fun": lambda u: c["opening_max"] - OPENING_MARGIN - problem.opening(u, psi),
                                "jac": lambda u: -basis})
        bounds = [(-problem.bound, problem.bound)] * n
    else:
        lo = max(-problem.bound, c.get("opening_min", 0.05) - 1 + margin)
        hi = min(problem.bound, c.get("opening_max", np.inf) - 1 - margin)
        bounds = [(lo, hi)] * n
    rng = np.random.default_rng(seed)
    starts = [np.zeros(n)] + [rng.uniform(-0.5, 0.5, n) * problem.bound for _ in range(max(problem.starts - 1, 0))]
    best, best_key = None, None
    scale = max(abs(ev.objective(*ev(np.zeros(n)))[0]), 1e-300)

    def fun(u):
        value, grad = ev.objective(*ev(u))
        return problem.sense * value / scale, problem.sense * grad / scale

    for start in starts:
        history: list[dict] = []

        def record(u, history=history):
            value, _ = ev.objective(*ev(u))
            history.append({"design": [float(v) for v in u], "objective": value})

        try:
            res = minimize(fun, start, jac=True, method="SLSQP", bounds=bounds, constraints=constraints,
                           callback=record, options={"maxiter": 60, "ftol": 1e-9})
        except InputError as exc:  # a start may drive the valve shut: skip it, say so
            history.append({"error": str(exc)})
            continue
        outcome = _finish(problem, ev, res.x, bool(res.success), str(res.message), "slsqp", history)
        key = (not outcome.feasible, outcome.violation if not outcome.feasible else problem.sense * outcome.objective)
        if best is None or key < best_key:
            best, best_key = outcome, key
    if best is None:
        raise InputError("every start of the optimisation left the valid range of the activity.")
    return best


def _hhc(problem: Problem, ev: _Evaluator, iterations: int = 20) -> Optimum:
    if problem.objective != "amplitude" or problem.sense < 0:
        raise InputError("the HHC iteration minimises harmonic amplitudes: use minimize = \"amplitude\".")
    n = ev.orders
    rows = [i for k in problem.objective_orders for i in (k, n + 1 + k)]
    u = np.zeros(len(problem.names))
    psi = np.linspace(0.0, 2 * np.pi, OPENING_SAMPLES, endpoint=False)
    lowest = problem.constraints.get("opening_min", 0.05)
    history: list[dict] = []
    converged = False
    for _ in range(iterations):
        values, matrix = ev(u)
        z, t = values[rows], matrix[rows]
        history.append({"design": u.tolist(), "objective": float(z @ z)})
        # min |z + T d|^2 + w |u + d|^2 over the step d: least squares, minimum norm when
        # the design has more freedom than the harmonics it acts on (T'T singular)
        root = np.sqrt(problem.weight)
        system = np.vstack([t, root * np.eye(u.size)])
        rhs = np.concatenate([-z, -root * u])
        target = np.clip(u + np.linalg.lstsq(system, rhs, rcond=None)[0], -problem.bound, problem.bound)
        step = target - u
        if np.max(np.abs(step)) < 1e-9:
            converged = True
            break
        # The linearised model may ask for a schedule that shuts the valve: shorten the
        # step until the opening stays above its minimum everywhere.
        lam = 1.0
        while np.min(problem.opening(u + lam * step, psi)) < lowest and lam > 1e-3:
            lam /= 2.0
        u = u + lam * step
    return _finish(problem, ev, u, converged, "HHC iteration " + ("converged" if converged else "stopped"), "hhc",
                   history)


def optimize(problem: Problem | Mapping | str | Path, method: str | None = None) -> Optimum:
    """Solve an optimisation problem (see :func:`load_problem`) with ``slsqp`` or ``hhc``."""
    problem = problem if isinstance(problem, Problem) else load_problem(problem)
    method = method or problem.method
    ev = _Evaluator(problem)
    if method == "slsqp":
        return _slsqp(problem, ev)
    if method == "hhc":
        return _hhc(problem, ev)
    raise InputError(f"method '{method}' is unknown; allowed: slsqp, hhc.")
