"""Semi-active higher-harmonic control in the rotor: optimal valve schedules for the damper on
its blade, and the closed-loop controller as it would fly.

A rotor problem (TOML or mapping) holds ``[case]`` (a case with a ``[rotor]`` table and no
activity), ``[design]``, ``[objective]``, ``[constraints]`` and, for the controller,
``[controller]`` and ``[[flight]]``:

- design ``kind = "constant"``: one variable, the aperture ratio a (the valve's active
  parameter times a, a passive valve); ``kind = "multiharmonic"``: cos/sin of the normalized
  schedule at ``orders`` (Eq. 27), with ``mean = true`` adding the aperture ratio;
- objectives ``damper_peak_force``, ``damper_amplitude`` (sum of squared amplitudes of the
  damper force at ``orders``), ``hub_force`` (squared amplitude of the N_b/rev hub force);
- constraints ``lag_damping_min``, ``stroke_max`` (m), ``damper_peak_force_max`` (N),
  ``opening_min`` / ``opening_max`` (normalized opening, a times p_bar).

:func:`optimize_rotor` minimises with SciPy's SLSQP (gradients by central differences of
periodic solutions) from several starts; :func:`control` runs the HHC loop: every ``wait``
revolutions it measures the objective harmonics on the last one (marched, transients and all,
with optional measurement noise), updates the schedule u <- u + alpha (u* - u) with
u* = argmin |z + T (u - u_k)|^2 + w |u|^2, estimates T (``fixed`` from the model at the start,
or recursively from the measurements by ``rls`` or a ``kalman`` filter), keeps the opening
within its bounds and the lag damping above its floor, and follows a change of flight
condition (the lag moment) mid-run. The history is an xarray Dataset.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semidamp.cases import load_case, read_source, read_toml
from semidamp.errors import ConvergenceError, InputError, suggest

OBJECTIVES = ("damper_peak_force", "damper_amplitude", "hub_force")
DESIGN_KINDS = ("constant", "multiharmonic")
CONSTRAINT_KEYS = ("lag_damping_min", "stroke_max", "damper_peak_force_max", "opening_min", "opening_max")
ESTIMATORS = ("fixed", "model", "rls", "kalman")
OPENING_SAMPLES = 720
#: Relative step of the central differences of the design (the periodic solutions at rtol
#: 1e-10 leave about 1e-9 of noise, so the derivatives keep 5 digits).
DIFFERENCE_STEP = 1e-4
#: Margin inside the constraints: SLSQP meets them to its tolerance, the reported optimum exactly.
MARGIN = 1e-4


@dataclass
class RotorProblem:
    case: dict
    kind: str
    orders: tuple[int, ...]
    mean: bool
    bound: float
    objective: str
    objective_orders: tuple[int, ...]
    constraints: dict[str, float]
    starts: int = 3
    controller: dict = field(default_factory=dict)
    flight: list[dict] = field(default_factory=list)
    parameter: str = ""
    reference: float = 1.0

    @property
    def names(self) -> list[str]:
        names = ["aperture"] if self.kind == "constant" or self.mean else []
        if self.kind == "multiharmonic":
            names += [f"{part}[{k}]" for k in self.orders for part in ("cos", "sin")]
        return names

    def start(self) -> np.ndarray:
        """The passive schedule: aperture 1, no harmonics."""
        u = np.zeros(len(self.names))
        if self.names and self.names[0] == "aperture":
            u[0] = 1.0
        return u

    def split(self, u: np.ndarray) -> tuple[float, np.ndarray]:
        """(aperture ratio, harmonic coefficients) of design u."""
        if self.names and self.names[0] == "aperture":
            return float(u[0]), np.asarray(u[1:], dtype=float)
        return 1.0, np.asarray(u, dtype=float)

    def mapping(self, u: np.ndarray, case: dict | None = None) -> dict:
        case = copy.deepcopy(self.case if case is None else case)
        aperture, harmonics = self.split(u)
        if aperture != 1.0:
            case.setdefault("valve", {})[self.parameter] = aperture * self.reference
        if self.kind == "multiharmonic":
            n = max(self.orders)
            cos, sin = [0.0] * n, [0.0] * n
            for i, k in enumerate(self.orders):
                cos[k - 1], sin[k - 1] = float(harmonics[2 * i]), float(harmonics[2 * i + 1])
            case["activity"] = {"kind": "multiharmonic", "cos": cos, "sin": sin}
        return case

    def opening(self, u: np.ndarray, psi: np.ndarray) -> np.ndarray:
        """The opening over its passive reference, a p_bar(psi), of design u."""
        aperture, harmonics = self.split(u)
        value = np.ones_like(psi)
        if self.kind == "multiharmonic":
            for i, k in enumerate(self.orders):
                value = value + harmonics[2 * i] * np.cos(k * psi) + harmonics[2 * i + 1] * np.sin(k * psi)
        return aperture * value


def load_rotor_problem(source: str | Path | Mapping[str, Any]) -> RotorProblem:
    """A rotor problem from a TOML path or a mapping (see the module docstring)."""
    data, base_dir = read_source(source, "problem file")
    tables = ("case", "design", "objective", "constraints", "method", "controller", "flight")
    for table in data:
        if table not in tables:
            raise InputError(f"unknown table [{table}]{suggest(table, tables)}; allowed: {', '.join(tables)}.")
    case = data.get("case", {})
    if isinstance(case, str):
        path = Path(case) if Path(case).is_absolute() or base_dir is None else base_dir / case
        case = read_toml(path, "case file")
    case = dict(case)
    if "rotor" not in case:
        case["rotor"] = {}
    if "activity" in case:
        raise InputError("[case] must not hold an activity: the design replaces it.")
    loaded = load_case(case)
    design = dict(data.get("design", {}))
    allowed_design = ("kind", "orders", "mean", "bound")
    for key in design:
        if key not in allowed_design:
            raise InputError(f"unknown key design.{key}{suggest(key, allowed_design)}; allowed: "
                             f"{', '.join(allowed_design)}.")
    kind = design.get("kind", "multiharmonic")
    if kind not in DESIGN_KINDS:
        raise InputError(f"design.kind = '{kind}' is unknown{suggest(str(kind), DESIGN_KINDS)}; allowed: "
                         f"{', '.join(DESIGN_KINDS)}.")
    orders = tuple(int(k) for k in design.get("orders", [1, 2]))
    if kind == "multiharmonic" and (not orders or min(orders) < 1 or len(set(orders)) != len(orders)):
        raise InputError(f"design.orders = {list(orders)} must be distinct integers >= 1.")
    bound = float(design.get("bound", 0.6))
    if not 0 < bound < 1:
        raise InputError(f"design.bound = {bound:g} must be in (0, 1): a coefficient of 1 can shut the valve.")
    objective = dict(data.get("objective", {}))
    name = objective.get("minimize")
    if name not in OBJECTIVES:
        raise InputError(f"objective.minimize = {name!r} is unknown{suggest(str(name), OBJECTIVES)}; allowed: "
                         f"{', '.join(OBJECTIVES)}.")
    objective_orders = tuple(int(k) for k in objective.get("orders", [1]))
    constraints = dict(data.get("constraints", {}))
    for key in constraints:
        if key not in CONSTRAINT_KEYS:
            raise InputError(f"unknown constraint '{key}'{suggest(key, CONSTRAINT_KEYS)}; allowed: "
                             f"{', '.join(CONSTRAINT_KEYS)}.")
    constraints = {k: float(v) for k, v in constraints.items()}
    if "opening_min" in constraints and constraints["opening_min"] <= 0.0:
        raise InputError("constraints.opening_min must be > 0: the valve must stay open.")
    from semidamp.valve import default_active_parameter

    parameter = loaded.valve.parameter or default_active_parameter(loaded.valve.restrictor)
    reference = float(loaded.valve.restrictor.parameter(parameter))
    controller = dict(data.get("controller", {}))
    flight = [dict(f) for f in data.get("flight", [])]
    method = dict(data.get("method", {}))
    return RotorProblem(case, kind, orders, bool(design.get("mean", False)), bound, name, objective_orders,
                        constraints, int(method.get("starts", 3)), controller, flight, parameter, reference)


# --------------------------------------------------------------------------- evaluation
def rotor_outputs(result, problem: RotorProblem) -> dict[str, Any]:
    """What the objective and constraints read from one rotor solution."""
    damper = result.damper
    h = damper.harmonics
    hub = next(f for f in result.hub_forces if f["order"] == result.rotor.blades)
    return {
        "damper_peak_force": damper.peak_force,
        "damper_harmonics": np.array([v for k in problem.objective_orders for v in (h.cos[k], h.sin[k])]),
        "hub": np.array([hub["H_cos"], hub["H_sin"], hub["Y_cos"], hub["Y_sin"]]),
        "lag_damping_ratio": result.lag_mode.damping_ratio,
        "stroke_max": result.stroke_max,
        "work_per_cycle": damper.work_per_cycle,
    }


def objective_vector(outputs: Mapping[str, Any], problem: RotorProblem) -> np.ndarray:
    """The quantities whose sum of squares (or, for the peak, whose value) is minimised."""
    if problem.objective == "hub_force":
        return np.asarray(outputs["hub"], dtype=float)
    if problem.objective == "damper_amplitude":
        return np.asarray(outputs["damper_harmonics"], dtype=float)
    return np.array([outputs["damper_peak_force"]])


def objective_value(outputs: Mapping[str, Any], problem: RotorProblem) -> float:
    z = objective_vector(outputs, problem)
    return float(z[0]) if problem.objective == "damper_peak_force" else float(z @ z)


class _Evaluator:
    """Rotor solutions of designs, cached, and their central-difference Jacobians."""

    def __init__(self, problem: RotorProblem, rtol: float = 1e-10) -> None:
        from semidamp.solvers.auto import AutoSolver

        self.problem = problem
        self.solver = AutoSolver(rtol=rtol, tolerance=rtol)
        self.cache: dict[bytes, dict] = {}

    def outputs(self, u: np.ndarray, case: dict | None = None) -> dict:
        from semidamp.rotor import solve_rotor

        key = np.asarray(u, float).tobytes() + repr(case).encode()
        if key not in self.cache:
            self.cache[key] = rotor_outputs(solve_rotor(self.problem.mapping(u, case), solver=self.solver),
                                            self.problem)
        return self.cache[key]

    def vector(self, u: np.ndarray, case: dict | None = None) -> np.ndarray:
        """[objective quantities..., peak, damping ratio, stroke] at u."""
        out = self.outputs(u, case)
        return np.concatenate([objective_vector(out, self.problem),
                               [out["damper_peak_force"], out["lag_damping_ratio"], out["stroke_max"]]])

    def jacobian(self, u: np.ndarray, case: dict | None = None) -> np.ndarray:
        u = np.asarray(u, dtype=float)
        columns = []
        for j in range(u.size):
            h = DIFFERENCE_STEP * max(1.0, abs(u[j]))
            up, down = u.copy(), u.copy()
            up[j] += h
            down[j] -= h
            columns.append((self.vector(up, case) - self.vector(down, case)) / (2 * h))
        return np.column_stack(columns)


# --------------------------------------------------------------------------- optimisation
@dataclass
class RotorOptimum:
    """A rotor optimisation outcome, re-solved at rtol 1e-12 before it is reported."""

    design: dict[str, float]
    case: dict
    objective: float
    passive_objective: float
    damper_peak_force: float
    hub_force: float
    lag_damping_ratio: float
    stroke_max: float
    feasible: bool
    violation: float
    converged: bool
    message: str
    history: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"design": self.design, "activity": self.case.get("activity"), "valve": self.case.get("valve"),
                "objective": self.objective, "passive_objective": self.passive_objective,
                "damper_peak_force": self.damper_peak_force, "hub_force": self.hub_force,
                "lag_damping_ratio": self.lag_damping_ratio, "stroke_max": self.stroke_max,
                "feasible": self.feasible, "violation": self.violation, "converged": self.converged,
                "message": self.message, "method": "slsqp", "history": self.history}


def violation_of(problem: RotorProblem, outputs: Mapping[str, Any], u: np.ndarray) -> float:
    """The largest relative violation of the constraints (0 when feasible)."""
    c = problem.constraints
    worst = 0.0
    if "lag_damping_min" in c:
        worst = max(worst, (c["lag_damping_min"] - outputs["lag_damping_ratio"]) / c["lag_damping_min"])
    if "stroke_max" in c:
        worst = max(worst, (outputs["stroke_max"] - c["stroke_max"]) / c["stroke_max"])
    if "damper_peak_force_max" in c:
        worst = max(worst, (outputs["damper_peak_force"] - c["damper_peak_force_max"]) / c["damper_peak_force_max"])
    case = load_case(problem.mapping(u))
    activity = case.valve.activity
    aperture, _ = problem.split(u)
    (_, lo), (_, hi) = activity.extremes()
    if "opening_min" in c:
        worst = max(worst, c["opening_min"] - aperture * lo)
    if "opening_max" in c:
        worst = max(worst, aperture * hi - c["opening_max"])
    return float(max(worst, 0.0))


def _constraints(problem: RotorProblem, ev: _Evaluator) -> list[dict]:
    c = problem.constraints
    n_z = objective_vector(ev.outputs(problem.start()), problem).size
    out = []
    rows = {"damper_peak_force_max": n_z, "lag_damping_min": n_z + 1, "stroke_max": n_z + 2}
    for key, row in rows.items():
        if key not in c:
            continue
        limit = c[key]
        sign = 1.0 if key == "lag_damping_min" else -1.0  # lower bound on damping, upper on the others

        def fun(u, row=row, limit=limit, sign=sign):
            return sign * (ev.vector(u)[row] / limit - 1.0) - MARGIN

        def jac(u, row=row, limit=limit, sign=sign):
            return sign * ev.jacobian(u)[row] / limit

        out.append({"type": "ineq", "fun": fun, "jac": jac})
    if problem.kind == "constant":  # the opening is the aperture: its bounds are the design's bounds
        return out
    psi = np.linspace(0.0, 2 * np.pi, OPENING_SAMPLES, endpoint=False)
    lowest = c.get("opening_min", 0.05)

    def opening_jacobian(u):
        aperture, harmonics = problem.split(u)
        basis = np.column_stack([f(k * psi) for k in problem.orders for f in (np.cos, np.sin)])
        if problem.names[0] == "aperture":
            return np.column_stack([problem.opening(u, psi) / aperture, aperture * basis])
        return basis

    out.append({"type": "ineq", "fun": lambda u: problem.opening(u, psi) - lowest - MARGIN, "jac": opening_jacobian})
    if "opening_max" in c:
        out.append({"type": "ineq", "fun": lambda u: c["opening_max"] - MARGIN - problem.opening(u, psi),
                    "jac": lambda u: -opening_jacobian(u)})
    return out


def optimize_rotor(problem: RotorProblem | Mapping | str | Path) -> RotorOptimum:
    """An optimal schedule for the damper on its blade (see the module docstring)."""
    from scipy.optimize import minimize

    problem = problem if isinstance(problem, RotorProblem) else load_rotor_problem(problem)
    ev = _Evaluator(problem)
    u0 = problem.start()
    passive = objective_value(ev.outputs(u0), problem)
    scale = max(abs(passive), 1e-300)

    def fun(u):
        z = ev.vector(u)
        t = ev.jacobian(u)
        n_z = objective_vector(ev.outputs(u), problem).size
        if problem.objective == "damper_peak_force":
            return z[0] / scale, t[0] / scale
        return float(z[:n_z] @ z[:n_z]) / scale, 2.0 * z[:n_z] @ t[:n_z] / scale

    bounds = []
    for name in problem.names:
        if name == "aperture":
            inset = MARGIN if problem.kind == "constant" else 0.0
            low = max(problem.constraints.get("opening_min", 0.05), 0.05) + inset
            high = problem.constraints.get("opening_max", 10.0) - inset
            bounds.append((low, high))
        else:
            bounds.append((-problem.bound, problem.bound))
    rng = np.random.default_rng(0)
    starts = [u0] + [np.clip(u0 + rng.uniform(-0.3, 0.3, u0.size) * problem.bound, *np.array(bounds).T)
                     for _ in range(max(problem.starts - 1, 0))]
    constraints = _constraints(problem, ev)
    best = None
    for start in starts:
        history: list[dict] = []

        def record(u, history=history):
            history.append({"design": [float(v) for v in u], "objective": objective_value(ev.outputs(u), problem)})

        try:
            res = minimize(fun, start, jac=True, method="SLSQP", bounds=bounds, constraints=constraints,
                           callback=record, options={"maxiter": 50, "ftol": 1e-10})
        except (InputError, ConvergenceError) as exc:  # a start that shuts the valve or strokes too far
            history.append({"error": str(exc)})
            continue
        u, message = res.x, str(res.message)
        if not res.success:
            # SLSQP stopped early (the iteration limit) returns its last trial point, which
            # may break a constraint it had met: the best iterate that meets them is reported
            # instead (measured: the constant aperture at a damping floor crawls towards the
            # floor for 50 iterations and then returns a point 0.1 % below it)
            u, message = _best_feasible_iterate(problem, ev, res.x, history, message)
        outcome = _finish(problem, u, passive, bool(res.success), message, history)
        key = (not outcome.feasible, outcome.violation if not outcome.feasible else outcome.objective)
        if best is None or key < best[0]:
            best = (key, outcome)
    if best is None:
        raise InputError("every start of the rotor optimisation left the valid range (valve shut or stroke too long).")
    return best[1]


def _best_feasible_iterate(problem: RotorProblem, ev: _Evaluator, u: np.ndarray, history: list[dict],
                           message: str) -> tuple[np.ndarray, str]:
    """``u`` if it meets the constraints, else the iterate of ``history`` that meets them with
    the lowest objective (``u`` again when none does), and the message saying which."""
    if violation_of(problem, ev.outputs(u), u) == 0.0:
        return u, message
    feasible = [entry for entry in history if "design" in entry
                and violation_of(problem, ev.outputs(np.asarray(entry["design"])), np.asarray(entry["design"])) == 0.0]
    if not feasible:
        return u, message
    best = min(feasible, key=lambda entry: entry["objective"])
    return np.asarray(best["design"]), f"{message}; its last point breaks a constraint: the best feasible iterate"


def _finish(problem: RotorProblem, u: np.ndarray, passive: float, converged: bool, message: str,
            history: list[dict]) -> RotorOptimum:
    from semidamp.rotor import solve_rotor
    from semidamp.solvers.auto import AutoSolver

    mapping = problem.mapping(u)
    result = solve_rotor(mapping, solver=AutoSolver(rtol=1e-12, tolerance=1e-12))
    out = rotor_outputs(result, problem)
    violation = violation_of(problem, out, u)
    hub = out["hub"]
    return RotorOptimum({n: float(v) for n, v in zip(problem.names, u, strict=True)}, mapping,
                        objective_value(out, problem), passive, out["damper_peak_force"],
                        float(math.hypot(*hub)), out["lag_damping_ratio"], out["stroke_max"], violation == 0.0,
                        violation, converged,
                        message if violation == 0.0 else f"infeasible: least violation found {violation:.3g}", history)


# --------------------------------------------------------------------------- the closed loop
def _measure(problem: RotorProblem, result_model, state: np.ndarray, revolutions: int, solver,
             points: int = 256) -> tuple[dict, np.ndarray]:
    """March ``revolutions`` revolutions from ``state`` with the model's schedule and measure the
    objective's quantities on the last one: the damper force harmonics by the trapezoidal rule
    on a uniform grid (exact for a band-limited signal), the hub's N_b/rev force from the
    shears of the blade (identical blades), the peak force and the stroke."""
    from semidamp.analysis import Harmonics
    from semidamp.models.rotor import hub_forces

    system = result_model.compiled()
    psi = np.linspace(0.0, 2 * np.pi, points + 1)
    mode = result_model.initial_mode()
    x = np.asarray(state, dtype=float)
    for _ in range(revolutions):
        states, signals = solver.sample(system, x, mode, psi)
        if not np.all(np.isfinite(states[:, -1])):
            raise ConvergenceError("the marched rotor left the valid range (a chamber emptied or the state became "
                                   "non-finite) during the controller's run.")
        x = states[:, -1]
    names = system.signal_names
    grid = {name: signals[i, :-1] for i, name in enumerate(names)}
    orders = max(max(problem.objective_orders, default=1), 3 * problem_blades(problem) + 1)
    k = np.arange(orders + 1)
    phase = np.outer(k, psi[:-1])

    def harmonics(values):
        cos = 2.0 * (np.cos(phase) @ values) / points
        sin = 2.0 * (np.sin(phase) @ values) / points
        cos[0] /= 2.0
        sin[0] = 0.0
        return Harmonics(k, cos, sin)

    force = harmonics(grid["force"])
    hub = next(f for f in hub_forces(harmonics(grid["shear_lag"]), harmonics(grid["shear_radial"]),
                                     problem_blades(problem)) if f["order"] == problem_blades(problem))
    outputs = {"damper_peak_force": float(np.max(np.abs(grid["force"]))),
               "damper_harmonics": np.array([v for q in problem.objective_orders
                                             for v in (force.cos[q], force.sin[q])]),
               "hub": np.array([hub["H_cos"], hub["H_sin"], hub["Y_cos"], hub["Y_sin"]]),
               "stroke_max": float(np.max(np.abs(grid["displacement"])))}
    return outputs, x


def problem_blades(problem: RotorProblem) -> int:
    return int(problem.case.get("rotor", {}).get("blades", 4))


def _flight_case(problem: RotorProblem, update: int) -> dict:
    """The base case with the flight conditions that apply from ``update`` on."""
    case = copy.deepcopy(problem.case)
    for change in sorted(problem.flight, key=lambda f: f.get("update", 0)):
        if change.get("update", 0) <= update:
            rotor = case.setdefault("rotor", {})
            if "lag_moment" in change:
                rotor["lag_moment"] = dict(change["lag_moment"])
    return case


@dataclass
class ControllerSettings:
    """The keys of ``[controller]``."""

    updates: int = 20
    wait: int = 20  # revolutions between updates: the lag mode's transient must have died out
    relaxation: float = 0.5  # alpha of u <- u + alpha (u* - u)
    weight: float = 0.0  # w of the cost |z|^2 + w |u - u_passive|^2
    estimation: str = "fixed"
    forgetting: float = 0.98  # RLS
    process_noise: float = 1e-4  # Kalman: random-walk variance of T's entries per update, relative
    noise: float = 0.0  # measurement noise, relative to |z| of the passive rotor
    seed: int = 0

    @classmethod
    def from_mapping(cls, settings: Mapping[str, Any]) -> ControllerSettings:
        allowed = tuple(cls.__dataclass_fields__)
        for key in settings:
            if key not in allowed:
                raise InputError(f"unknown key controller.{key}{suggest(key, allowed)}; allowed: {', '.join(allowed)}.")
        out = cls(**{k: type(getattr(cls, k))(v) if k != "estimation" else v for k, v in settings.items()})
        if out.estimation not in ESTIMATORS:
            raise InputError(f"controller.estimation = {out.estimation!r} is unknown"
                             f"{suggest(str(out.estimation), ESTIMATORS)}; allowed: {', '.join(ESTIMATORS)}.")
        if out.updates < 1 or out.wait < 1:
            raise InputError("controller.updates and controller.wait (revolutions) must be integers >= 1.")
        if not 0.0 < out.relaxation <= 1.0:
            raise InputError(f"controller.relaxation = {out.relaxation:g} must be in (0, 1].")
        if not 0.0 < out.forgetting <= 1.0:
            raise InputError(f"controller.forgetting = {out.forgetting:g} must be in (0, 1].")
        if out.noise < 0.0 or out.weight < 0.0 or out.process_noise < 0.0:
            raise InputError("controller.noise, controller.weight and controller.process_noise must be >= 0.")
        return out


class Estimator:
    """The T-matrix of dz = T du, fixed or updated from each measured pair (du, dz).

    ``rls``: recursive least squares with forgetting factor lambda, one covariance shared by
    the rows (they see the same du); ``kalman``: each row a random walk of variance q per
    update (q relative to the initial covariance), measured with the noise's variance.
    """

    def __init__(self, t_matrix: np.ndarray, kind: str, forgetting: float = 0.98, process_noise: float = 1e-4,
                 noise_variance: float = 0.0, covariance: float = 1.0) -> None:
        self.t = np.array(t_matrix, dtype=float)
        self.kind = kind
        self.forgetting = forgetting
        self.process_noise = process_noise
        self.noise_variance = noise_variance
        self.p = np.eye(self.t.shape[1]) * covariance

    def update(self, du: np.ndarray, dz: np.ndarray) -> None:
        if self.kind in ("fixed", "model") or not np.any(du):
            return
        error = dz - self.t @ du
        if self.kind == "rls":
            gain = self.p @ du / (self.forgetting + du @ self.p @ du)
            self.p = (self.p - np.outer(gain, du @ self.p)) / self.forgetting
        else:
            self.p = self.p + self.process_noise * np.trace(self.p) / self.p.shape[0] * np.eye(self.p.shape[0])
            gain = self.p @ du / (du @ self.p @ du + self.noise_variance)
            self.p = self.p - np.outer(gain, du @ self.p)
        self.t = self.t + np.outer(error, gain)


def hhc_loop(measure, t_matrix: np.ndarray, u0: np.ndarray, settings: ControllerSettings, low: np.ndarray,
             high: np.ndarray, acceptable=None, reference: np.ndarray | None = None,
             relinearize=None) -> dict[str, list]:
    """The HHC iteration on any plant: ``measure(u, update)`` returns the measured harmonics z
    after the wait; each update moves u toward u* = argmin |z + T (u* - u)|^2 + w |u* - u_ref|^2
    within [low, high] (bounded least squares), by alpha, halving the step until
    ``acceptable(u)`` holds (opening, damping floor); T comes from the :class:`Estimator`, or
    (``estimation = "model"``) from ``relinearize(u, update)``, the model's T at the current
    schedule."""
    from scipy.optimize import lsq_linear

    estimator = Estimator(t_matrix, settings.estimation, settings.forgetting, settings.process_noise)
    reference = np.asarray(u0 if reference is None else reference, dtype=float)
    u = np.asarray(u0, dtype=float).copy()
    history: dict[str, list] = {"design": [], "measurement": [], "step_scale": [], "t_matrix": []}
    previous = None
    root = math.sqrt(settings.weight)
    for update in range(settings.updates + 1):
        z = np.asarray(measure(u, update), dtype=float)
        if settings.estimation == "model" and relinearize is not None:
            estimator.t = np.asarray(relinearize(u, update), dtype=float)
        elif previous is not None:
            estimator.update(u - previous[0], z - previous[1])
        history["design"].append(u.copy())
        history["measurement"].append(z.copy())
        history["t_matrix"].append(estimator.t.copy())
        previous = (u.copy(), z.copy())
        if update == settings.updates:
            history["step_scale"].append(0.0)
            break
        t = estimator.t
        system = np.vstack([t, root * np.eye(u.size)])
        rhs = np.concatenate([-z + t @ u, root * reference])
        target = lsq_linear(system, rhs, bounds=(low, high)).x
        step = settings.relaxation * (target - u)
        scale = 1.0
        while acceptable is not None and not acceptable(u + scale * step):
            scale /= 2.0
            if scale < 1e-3:
                scale = 0.0
                break
        history["step_scale"].append(scale)
        u = u + scale * step
    return history


def control(problem: RotorProblem | Mapping | str | Path, out: str | Path | None = None):
    """Run the closed-loop HHC controller on the rotor; returns its history as an xarray Dataset
    (and writes it as NetCDF to ``out``). Every update marches the blade and damper ``wait``
    revolutions with the current schedule from where the last one ended (transients and all),
    measures the objective's harmonics on the last revolution and updates the schedule."""
    import xarray as xr

    from semidamp.rotor import solve_rotor
    from semidamp.solvers.compiled import CompiledShooting

    problem = problem if isinstance(problem, RotorProblem) else load_rotor_problem(problem)
    if problem.objective == "damper_peak_force":
        raise InputError("the HHC controller minimises harmonics: use objective.minimize = 'hub_force' or "
                         "'damper_amplitude'.")
    settings = ControllerSettings.from_mapping(problem.controller)
    rng = np.random.default_rng(settings.seed)
    floor = problem.constraints.get("lag_damping_min")
    lowest = problem.constraints.get("opening_min", 0.05)
    highest = problem.constraints.get("opening_max", np.inf)
    psi = np.linspace(0.0, 2 * np.pi, OPENING_SAMPLES, endpoint=False)
    ev = _Evaluator(problem, rtol=1e-9)
    marcher = CompiledShooting(rtol=1e-8, tolerance=1e-8)
    u0 = problem.start()
    case0 = _flight_case(problem, 0)
    start = solve_rotor(problem.mapping(u0, case0), solver=ev.solver)
    n_z = objective_vector(rotor_outputs(start, problem), problem).size
    t_matrix = ev.jacobian(u0, case0)[:n_z]  # the controller's model: T of the periodic solutions at the start
    noise_scale = settings.noise * float(np.linalg.norm(objective_vector(rotor_outputs(start, problem), problem)))
    log: dict[str, list] = {"damping_ratio": [], "peak_force": [], "stroke": [], "flight": []}
    current = {"state": start.solution.periodic_state}

    def measure(u, update):
        case = _flight_case(problem, update)
        model = load_case(problem.mapping(u, case)).model()
        outputs, current["state"] = _measure(problem, model, current["state"], settings.wait, marcher)
        log["damping_ratio"].append(ev.outputs(u, case)["lag_damping_ratio"])
        log["peak_force"].append(outputs["damper_peak_force"])
        log["stroke"].append(outputs["stroke_max"])
        log["flight"].append(sum(1 for f in problem.flight if f.get("update", 0) <= update))
        current["update"] = update
        z = objective_vector(outputs, problem)
        return z + rng.normal(0.0, noise_scale, z.size) if noise_scale > 0.0 else z

    def acceptable(u):
        _, harmonic = problem.split(u)
        opening = problem.opening(u, psi)
        if np.min(opening) < lowest or np.max(opening) > highest:
            return False
        if floor is None:
            return True
        try:
            return ev.outputs(u, _flight_case(problem, current["update"]))["lag_damping_ratio"] >= floor
        except (InputError, ConvergenceError):
            return False

    names = np.array(problem.names)
    low = np.where(names == "aperture", lowest, -problem.bound)
    high = np.where(names == "aperture", 10.0, problem.bound)
    def relinearize(u, update):
        return ev.jacobian(u, _flight_case(problem, update))[:n_z]

    history = hhc_loop(measure, t_matrix, u0, settings, low, high, acceptable, relinearize=relinearize)
    z = np.array(history["measurement"])
    index = np.arange(z.shape[0])
    components = (["H_cos", "H_sin", "Y_cos", "Y_sin"] if problem.objective == "hub_force"
                  else [f"{p}[{k}]" for k in problem.objective_orders for p in ("force_cos", "force_sin")])
    data = xr.Dataset(
        {
            "design": (("update", "parameter"), np.array(history["design"]), {"long_name": "valve schedule"}),
            "measurement": (("update", "component"), z, {"units": "N", "long_name": "measured harmonics"}),
            "objective": (("update",), np.sum(z * z, axis=1), {"units": "N^2", "long_name": "sum of squares"}),
            "t_matrix": (("update", "component", "parameter"), np.array(history["t_matrix"]), {"units": "N"}),
            "lag_damping_ratio": (("update",), np.array(log["damping_ratio"]), {"units": "1"}),
            "damper_peak_force": (("update",), np.array(log["peak_force"]), {"units": "N"}),
            "stroke_max": (("update",), np.array(log["stroke"]), {"units": "m"}),
            "flight_condition": (("update",), np.array(log["flight"], dtype=np.int64)),
            "step_scale": (("update",), np.array(history["step_scale"])),
        },
        coords={"update": index, "revolution": ("update", (index + 1) * settings.wait),
                "parameter": list(problem.names), "component": components},
        attrs={"objective": problem.objective, "estimation": settings.estimation,
               "wait_revolutions": settings.wait, "relaxation": settings.relaxation, "weight": settings.weight,
               "lag_damping_min": floor if floor is not None else float("nan")},
    )
    if out is not None:
        from semidamp.studies.sweep import write_netcdf

        write_netcdf(data, Path(out))
    return data
