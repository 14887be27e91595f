"""Identify a damper's parameters from test-rig loops: ``semidamp fit``.

Each test is a record of the damper stroked periodically on a rig (:mod:`semidamp.rig`).
The model is solved in its periodic steady state with each test's measured stroke as the
excitation, and the parameters named in the fit file are found by SciPy's bounded least
squares (trust-region reflective) on the force error over the cycle:

    r_t,j = sqrt(w_t / N_t) (F_model(psi_j; theta) - F_measured,j),

optionally with the force harmonics (``harmonics``, ``harmonics_weight``) and the work per
cycle ((W_model - W_measured) / (pi A_1), a force, with ``work_weight``). The parameters are
searched in [0, 1] (log-scaled when their bounds span a decade or more), from the initial
point and optionally from further quasi-random starts; the Jacobian comes from forward
differences of periodic solutions solved as one batch (:func:`semidamp.api.solve_many`), and
central differences at the end for the uncertainty.

Uncertainty: the covariance (J'J)^-1 (sum_t s_t^2 J_t'J_t) (J'J)^-1 with each test's own residual
variance s_t^2 (s^2 (J'J)^-1 when the tests scatter alike), standard errors, 95 % intervals with
Student's t, the correlation matrix. Identifiability: the singular values of
the Jacobian in relative parameters (d F / d ln theta over the rms measured force); a small one
means a combination the data cannot separate, reported in words with the test that would.
"""

from __future__ import annotations

import copy
import math
import re
import tomllib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semidamp.cases import LIST, NUMBER, SCHEMA, load_case, read_source, read_toml
from semidamp.errors import ConvergenceError, InputError, shown, suggest
from semidamp.rig import Record, read_record

#: Keys of the fit file's [fit] table: (default, check, what is allowed).
FIT_OPTIONS: dict[str, tuple[Any, Any, str]] = {
    "starts": (1, lambda v: isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 100,
               "an integer in [1, 100]"),
    "max_evaluations": (100, lambda v: isinstance(v, int) and not isinstance(v, bool) and 2 <= v <= 10_000,
                        "an integer in [2, 10000]"),
    "rtol": (1e-10, lambda v: isinstance(v, NUMBER) and 1e-13 <= v <= 1e-4, "a number in [1e-13, 1e-4]"),
    "harmonics": (0, lambda v: isinstance(v, int) and not isinstance(v, bool) and 0 <= v <= 20,
                  "an integer in [0, 20]"),
    "harmonics_weight": (0.0, lambda v: isinstance(v, NUMBER) and 0.0 <= v <= 1e6, "a number in [0, 1e6]"),
    "work_weight": (0.0, lambda v: isinstance(v, NUMBER) and 0.0 <= v <= 1e6, "a number in [0, 1e6]"),
    "seed": (0, lambda v: isinstance(v, int) and not isinstance(v, bool) and v >= 0, "an integer >= 0"),
    "workers": (None, lambda v: v is None or (isinstance(v, int) and not isinstance(v, bool) and v >= 1),
                "an integer >= 1"),
}

#: Tables whose numbers may not be identified: the stroke is measured, the rest are settings.
FIXED_TABLES = {"excitation": "the stroke is each test's measured displacement",
                "solver": "the solver's settings are not physics", "output": "the outputs are not physics"}

_KEY = re.compile(r"^(?P<table>[a-z_.]+)\.(?P<key>[a-z_0-9]+)(?:\[(?P<index>\d+)\])?$")

#: Parameters that enter the model only together, and what to do about it.
ORIFICE_KEYS = {"valve.discharge_coefficient", "valve.opening", "valve.width", "fluid.density"}
MODULUS_KEYS = {"fluid.bulk_modulus", "fluid.compressibility"}
KNOWN_PAIRS: list[tuple[set[str], set[str], str]] = [
    (ORIFICE_KEYS, ORIFICE_KEYS,
     "they enter the turbulent orifice law only as the ratio of density to the square of discharge coefficient "
     "times flow area (Q = C_d A sqrt(2 dp / rho)): no stroking test separates them. Fix all of them but one "
     "(the discharge coefficient from the valve's data, the width and density from the drawing and the oil's "
     "data sheet) and fit the other."),
    (MODULUS_KEYS, {"damper.chamber_volume"},
     "the chambers' stiffness is E A_P^2 / V: only the bulk modulus over the chamber volume counts. Fix the "
     "chamber volume from the drawing."),
    ({"fluid.air_fraction"}, MODULUS_KEYS,
     "entrained air makes the effective modulus depend on the pressure; the air fraction and the liquid's "
     "modulus separate only across different mean pressures: add a test at another damper.charge_pressure, "
     "or with a larger stroke that spans more pressure."),
    ({"friction.coulomb"}, {"friction.viscous"},
     "Coulomb and viscous friction separate only across different velocities: add a test at another "
     "frequency or amplitude."),
    ({"relief.crack_pressure"}, {"relief.full_open_pressure", "relief.max_area"},
     "the relief valve's crack pressure and its slope separate only when a test opens the valve fully: add "
     "a faster or longer stroke."),
]

#: A singular value below this fraction of the largest marks a combination the data cannot separate.
IDENTIFIABLE_RATIO = 1e-3

#: A parameter whose standard error is above this fraction of its value is reported as poorly determined.
POORLY_DETERMINED = 0.25

#: Parameter points whose solutions are kept (a Jacobian needs the point and one per parameter).
CACHE_SIZE = 64

#: Forward-difference step in the scaled parameters ([0, 1]); with solutions at rtol 1e-10 it
#: balances the truncation error (about the step) against the solver's noise (rtol / step).
STEP = 1e-5


@dataclass(frozen=True)
class Parameter:
    """One identified case key with its bounds; searched as u in [0, 1] (log when ``log``)."""

    key: str
    initial: float
    low: float
    high: float
    log: bool

    def to_unit(self, value: float) -> float:
        if self.log:
            return math.log(value / self.low) / math.log(self.high / self.low)
        return (value - self.low) / (self.high - self.low)

    def from_unit(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        if self.log:
            return self.low * (self.high / self.low) ** u
        return self.low + u * (self.high - self.low)

    def derivative(self, u: float) -> float:
        """d value / d u."""
        if self.log:
            return self.from_unit(u) * math.log(self.high / self.low)
        return self.high - self.low


@dataclass
class Test:
    """One [[test]] entry: its record, weight and the case mapping that its stroke drives."""

    record: Record
    weight: float
    mapping: dict

    @property
    def name(self) -> str:
        return self.record.name


@dataclass
class FitProblem:
    """A validated fit file."""

    base: dict
    tests: list[Test]
    parameters: list[Parameter]
    options: dict = field(default_factory=dict)
    base_dir: Path | None = None

    @property
    def keys(self) -> list[str]:
        return [p.key for p in self.parameters]

    def case_mapping(self, values: Sequence[float], test: Test | None = None) -> dict:
        """The case mapping with ``values`` set (the base case's, or a test's)."""
        mapping = copy.deepcopy(test.mapping if test is not None else self.base)
        for parameter, value in zip(self.parameters, values, strict=True):
            set_key(mapping, parameter.key, float(value))
        return mapping


def _parse_key(key: str) -> tuple[str, str, int | None]:
    match = _KEY.match(key)
    if not match:
        raise InputError(f"parameters: '{key}' is not a dotted case key like 'fluid.bulk_modulus' or "
                         "'activity.cos[2]'.")
    table, name, index = match["table"], match["key"], match["index"]
    if table not in SCHEMA:
        raise InputError(f"parameters: '{key}': unknown table [{table}]{suggest(table, SCHEMA)}.")
    if table in FIXED_TABLES:
        raise InputError(f"parameters: '{key}' cannot be identified: {FIXED_TABLES[table]}.")
    if table.startswith("rotor"):
        raise InputError(f"parameters: '{key}': a fit identifies the damper on its rig, not the rotor.")
    if name not in SCHEMA[table]:
        raise InputError(f"parameters: unknown key '{key}'{suggest(name, SCHEMA[table])}; keys of [{table}]: "
                         f"{', '.join(SCHEMA[table])}.")
    spec = SCHEMA[table][name]
    numeric = spec.type is NUMBER or (isinstance(spec.type, tuple) and float in spec.type)
    if spec.type is LIST:
        if index is None:
            raise InputError(f"parameters: '{key}' is a list: name one entry, e.g. '{key}[1]'.")
    elif index is not None:
        raise InputError(f"parameters: '{key}': {table}.{name} is not a list.")
    elif not numeric:
        raise InputError(f"parameters: '{key}' is not a number and cannot be identified.")
    return table, name, None if index is None else int(index)


def _list_position(table: str, name: str, index: int) -> int:
    if name in ("cos", "sin"):
        if index < 1:
            raise InputError(f"parameters: '{table}.{name}[{index}]': harmonic orders start at 1.")
        return index - 1  # cos[k] multiplies cos(k psi), the list's entry k - 1
    return index


def get_key(mapping: Mapping, key: str) -> float | None:
    """The value of a dotted key in a case mapping, or None when the mapping leaves it to the default."""
    table, name, index = _parse_key(key)
    value = mapping.get(table, {}).get(name)
    if index is not None:
        values = list(value or [])
        position = _list_position(table, name, index)
        return float(values[position]) if position < len(values) else None
    if value is None and key in MODULUS_KEYS:
        other = "compressibility" if name == "bulk_modulus" else "bulk_modulus"
        beta = mapping.get("fluid", {}).get(other, SCHEMA["fluid"]["compressibility"].default
                                            if other == "compressibility" else None)
        return None if not beta else 1.0 / beta
    return None if value is None else float(value)


def set_key(mapping: dict, key: str, value: float) -> None:
    """Set a dotted key in a case mapping (in place); setting the bulk modulus drops the
    compressibility and the other way round, since a case gives one of them."""
    table, name, index = _parse_key(key)
    content = mapping.setdefault(table, {})
    if index is None:
        content[name] = value
    else:
        position = _list_position(table, name, index)
        values = list(content.get(name, []))
        values += [0.0] * (position + 1 - len(values))
        values[position] = value
        content[name] = values
    if key in MODULUS_KEYS:
        content.pop("compressibility" if name == "bulk_modulus" else "bulk_modulus", None)


def _number(value: Any, where: str, unit: str = "") -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise InputError(f"{where} = {shown(value)} must be a finite number{f' ({unit})' if unit else ''}.")
    return float(value)


def _parameter(key: str, entry: Any, base: Mapping) -> Parameter:
    table, name, _ = _parse_key(key)
    unit = SCHEMA[table][name].unit
    if not isinstance(entry, Mapping):
        raise InputError(f"parameters.\"{key}\" must be a table like {{initial = 1.0, bounds = [0.5, 2.0]}}, got "
                         f"{shown(entry)}.")
    for k in entry:
        if k not in ("initial", "bounds", "scale"):
            raise InputError(f"parameters.\"{key}\".{k} is unknown{suggest(k, ('initial', 'bounds', 'scale'))}; "
                             "allowed: initial, bounds, scale.")
    if "initial" in entry:
        initial = _number(entry["initial"], f"parameters.\"{key}\".initial", unit)
    else:
        initial = get_key(base, key)
        if initial is None:
            initial = SCHEMA[table][name].default
        if initial is None:
            raise InputError(f"parameters.\"{key}\" needs an initial value: the base case does not give one.")
    if "bounds" in entry:
        bounds = entry["bounds"]
        if not isinstance(bounds, list) or len(bounds) != 2:
            raise InputError(f"parameters.\"{key}\".bounds must be [low, high] in {unit or 'its unit'}, got "
                             f"{shown(bounds)}.")
        low, high = (_number(b, f"parameters.\"{key}\".bounds", unit) for b in bounds)
    elif initial > 0.0:
        low, high = initial / 10.0, initial * 10.0
    else:
        raise InputError(f"parameters.\"{key}\" needs bounds = [low, high] (its initial value is {initial:g}).")
    if not low < high:
        raise InputError(f"parameters.\"{key}\".bounds = [{low:g}, {high:g}]: low must be below high.")
    if not low <= initial <= high:
        raise InputError(f"parameters.\"{key}\".initial = {initial:g} {unit} is outside its bounds "
                         f"[{low:g}, {high:g}].")
    spec = SCHEMA[table][name]
    if spec.low is not None and (low < spec.low or high > spec.high):
        raise InputError(f"parameters.\"{key}\".bounds = [{low:g}, {high:g}] {unit} leave the key's allowed range "
                         f"[{spec.low:g}, {spec.high:g}].")
    scale = entry.get("scale", "auto")
    if scale not in ("auto", "log", "linear"):
        raise InputError(f"parameters.\"{key}\".scale = {shown(scale)} is unknown; allowed: auto, log, linear.")
    if scale == "log" and low <= 0.0:
        raise InputError(f"parameters.\"{key}\".scale = 'log' needs bounds above 0, got [{low:g}, {high:g}].")
    log = scale == "log" or (scale == "auto" and low > 0.0 and high / low >= 10.0)
    return Parameter(key, initial, low, high, log)


def load_fit(source: str | Path | Mapping[str, Any]) -> FitProblem:
    """A fit problem from a TOML path or a mapping with ``case``, [[test]], [parameters], [fit]."""
    data, base_dir = read_source(source, "fit file")
    tables = ("case", "test", "parameters", "fit")
    for table in data:
        if table not in tables:
            raise InputError(f"unknown table [{table}] in the fit file{suggest(table, tables)}; allowed: case, "
                             "[[test]], [parameters], [fit].")
    case = data.get("case", {})
    case_dir = base_dir
    if isinstance(case, str):
        path = Path(case) if Path(case).is_absolute() or base_dir is None else base_dir / case
        case, case_dir = read_toml(path, "case file"), path.parent
    if not isinstance(case, Mapping):
        raise InputError(f"case must be a case file's path or [case] tables, got {shown(case)}.")
    base = load_case(case).mapping  # validated here, once
    if any(table.startswith("rotor") for table in base):
        raise InputError("a fit identifies the damper on its rig: the base case must not have a [rotor] table.")
    excitation = base.get("excitation", {})
    if excitation.get("kind") == "sampled" and case_dir is not None:
        file = Path(excitation["file"])
        excitation["file"] = str(file if file.is_absolute() else (case_dir / file).resolve())
    options = {}
    given = data.get("fit", {})
    if not isinstance(given, Mapping):
        raise InputError(f"[fit] must be a table, got {shown(given)}.")
    for key, value in given.items():
        if key not in FIT_OPTIONS:
            raise InputError(f"fit.{key} is unknown{suggest(key, FIT_OPTIONS)}; allowed: {', '.join(FIT_OPTIONS)}.")
        if not FIT_OPTIONS[key][1](value):
            raise InputError(f"fit.{key} = {shown(value)} must be {FIT_OPTIONS[key][2]}.")
    for key, (default, _, _) in FIT_OPTIONS.items():
        options[key] = given.get(key, default)
    entries = data.get("parameters", {})
    if not isinstance(entries, Mapping) or not entries:
        raise InputError("the fit file needs [parameters]: the dotted case keys to identify, e.g. "
                         "\"fluid.bulk_modulus\" = {initial = 7e8, bounds = [1e8, 5e9]}.")
    parameters = [_parameter(key, entry, base) for key, entry in entries.items()]
    if len(MODULUS_KEYS & {p.key for p in parameters}) > 1:
        raise InputError("parameters: identify fluid.bulk_modulus or fluid.compressibility, not both.")
    tests = [_test(n, entry, base, base_dir) for n, entry in enumerate(_test_entries(data))]
    problem = FitProblem(base, tests, parameters, options, base_dir)
    points = sum(t.record.points for t in tests)
    if points <= len(parameters):
        raise InputError(f"{points} measured points cannot identify {len(parameters)} parameters.")
    return problem


def _test_entries(data: Mapping) -> list:
    entries = data.get("test")
    if not entries:
        raise InputError("the fit file needs at least one [[test]] with a file = \"record.csv\".")
    if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
        raise InputError("test must be a list of tables ([[test]] in TOML), each with a file.")
    return entries


def _test(n: int, entry: Mapping, base: dict, base_dir: Path | None) -> Test:
    for key in entry:
        if key not in ("file", "frequency", "weight"):
            raise InputError(f"test[{n}].{key} is unknown{suggest(key, ('file', 'frequency', 'weight'))}; "
                             "allowed: file, frequency, weight.")
    if "file" not in entry or not isinstance(entry["file"], str):
        raise InputError(f"test[{n}] needs file = \"record.csv\" (a CSV record, relative to the fit file).")
    path = Path(entry["file"])
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    frequency = entry.get("frequency")
    if frequency is not None:
        frequency = _number(frequency, f"test[{n}].frequency", "Hz")
    weight = _number(entry.get("weight", 1.0), f"test[{n}].weight")
    if not weight > 0.0:
        raise InputError(f"test[{n}].weight = {weight:g} must be > 0.")
    record = read_record(path, frequency)
    mapping = copy.deepcopy(base)
    mapping["excitation"] = record.excitation()
    try:
        load_case(mapping)  # a stroke that empties a chamber is bad data: say so now, naming the file
    except InputError as exc:
        raise InputError(f"test record '{path}': {exc}") from None
    return Test(record, weight, mapping)


@dataclass
class _Evaluation:
    residual: np.ndarray | None
    forces: list[np.ndarray] | None
    results: list | None
    message: str = ""
    sizes: list[int] | None = None  # residual entries of each test, in order


class _Evaluator:
    """Residuals of the fit at parameter points, each point's tests solved as one batch."""

    def __init__(self, problem: FitProblem, progress=None) -> None:
        from semidamp.solvers.auto import AutoSolver

        self.problem = problem
        rtol = problem.options["rtol"]
        self.solver = AutoSolver(rtol=rtol, tolerance=max(rtol, 1e-12))
        self.orders = problem.options["harmonics"]
        self.progress = progress
        self.evaluations = 0
        self.failures = 0
        self.cache: dict[bytes, _Evaluation] = {}
        self.force_scale = math.sqrt(sum(t.weight * float(np.mean(t.record.force ** 2)) for t in problem.tests))
        self.measured_harmonics = [t.record.harmonics(self.orders) for t in problem.tests]
        self.measured_work = [t.record.work_per_cycle() for t in problem.tests]
        self.stroke_amplitude = [max(math.hypot(*[c[0] for c in t.record.stroke()[1:]]), 1e-12)
                                 for t in problem.tests]

    def values(self, u: np.ndarray) -> list[float]:
        return [p.from_unit(x) for p, x in zip(self.problem.parameters, u, strict=True)]

    def cases(self, u: np.ndarray) -> list:
        """The cases of every test at the scaled parameters ``u``."""
        mapping_of = self.problem.case_mapping
        values = self.values(u)
        out = []
        for test in self.problem.tests:
            mapping = mapping_of(values, test)
            mapping.setdefault("output", {})["harmonics"] = max(8, self.orders)
            out.append(load_case(mapping, name=test.name))
        return out

    def evaluate_many(self, points: Sequence[np.ndarray]) -> list[_Evaluation]:
        """The evaluations at many parameter points: every (point, test) solved in one batch."""
        from semidamp.api import solve_many

        todo = [u for u in points if np.asarray(u).tobytes() not in self.cache]
        batch, owners, failed = [], [], {}
        for i, u in enumerate(todo):
            try:
                cases = self.cases(u)
            except InputError as exc:
                failed[i] = str(exc)
                continue
            batch += cases
            owners += [i] * len(cases)
        results: list = []
        try:
            results = solve_many(batch, self.solver, workers=self.problem.options["workers"]) if batch else []
        except (ConvergenceError, InputError):
            results = []
            for case in batch:  # one failed: find which, solving them one at a time
                try:
                    results.append(solve_many([case], self.solver, workers=1)[0])
                except (ConvergenceError, InputError) as exc:
                    results.append(exc)
        grouped: dict[int, list] = {}
        for owner, result in zip(owners, results, strict=True):
            grouped.setdefault(owner, []).append(result)
        for i, u in enumerate(todo):
            self.evaluations += 1
            if self.progress is not None:
                self.progress.update(1)
            outcome = grouped.get(i, [])
            bad = next((r for r in outcome if isinstance(r, Exception)), None)
            if i in failed or bad is not None:
                self.failures += 1
                self.cache[np.asarray(u).tobytes()] = _Evaluation(None, None, None, failed.get(i, str(bad)))
                continue
            self.cache[np.asarray(u).tobytes()] = self._residual(outcome)
        found = [self.cache[np.asarray(u).tobytes()] for u in points]
        while len(self.cache) > CACHE_SIZE:  # the solutions are kept for the last points only
            self.cache.pop(next(iter(self.cache)))
        return found

    def _residual(self, results: list) -> _Evaluation:
        pieces, forces, sizes = [], [], []
        options = self.problem.options
        for n, (test, result) in enumerate(zip(self.problem.tests, results, strict=True)):
            before = len(pieces)
            record = test.record
            force = result.solution.outputs(record.azimuth)["force"]
            forces.append(force)
            pieces.append(math.sqrt(test.weight / record.points) * (force - record.force))
            if options["harmonics_weight"] > 0.0 and self.orders > 0:
                s = result.solution.summary(max(8, self.orders))
                cos, sin = self.measured_harmonics[n]
                k = self.orders + 1
                scale = math.sqrt(options["harmonics_weight"] * test.weight / (2 * k))
                pieces.append(scale * (s.harmonics.cos[:k] - cos))
                pieces.append(scale * (s.harmonics.sin[1:k] - sin[1:]))
            if options["work_weight"] > 0.0:
                work = result.summary.work_per_cycle
                pieces.append(np.array([math.sqrt(options["work_weight"] * test.weight)
                                        * (work - self.measured_work[n]) / (math.pi * self.stroke_amplitude[n])]))
            sizes.append(sum(piece.size for piece in pieces[before:]))
        return _Evaluation(np.concatenate(pieces), forces, results, sizes=sizes)

    def residual(self, u: np.ndarray) -> np.ndarray:
        evaluation = self.evaluate_many([u])[0]
        if evaluation.residual is None:
            # outside where the model has a periodic solution: a large residual makes the
            # trust region shrink back towards the last good point
            return np.full(self.size, 1e3 * self.force_scale / math.sqrt(self.size))
        self.size = evaluation.residual.size
        return evaluation.residual

    def jacobian(self, u: np.ndarray, central: bool = False) -> np.ndarray:
        """d r / d u by differences of periodic solutions, all of them one batch."""
        u = np.asarray(u, dtype=float)
        steps = []
        for j in range(u.size):
            h = STEP if u[j] + STEP <= 1.0 else -STEP
            steps.append(h)
        points = []
        for j, h in enumerate(steps):
            e = np.zeros(u.size)
            e[j] = h
            points.append(u + e)
            if central:
                points.append(u - e)
        evaluations = self.evaluate_many(points + [u])
        base = evaluations[-1].residual
        columns = []
        for j, h in enumerate(steps):
            forward = evaluations[2 * j if central else j].residual
            backward = evaluations[2 * j + 1].residual if central else None
            if forward is None or base is None or (central and backward is None):
                raise ConvergenceError(f"the model has no periodic solution next to the parameters "
                                       f"{self.values(u)}: {evaluations[j].message}")
            columns.append((forward - backward) / (2 * h) if central else (forward - base) / h)
        return np.column_stack(columns)


@dataclass
class FitResult:
    """The identified parameters, their uncertainty and how well the model meets each test."""

    problem: FitProblem
    values: np.ndarray
    stderr: np.ndarray
    ci95: np.ndarray  # (n, 2)
    correlation: np.ndarray
    singular_values: np.ndarray
    cost: float
    rms_error: float
    per_test: list[dict]
    warnings: list[str]
    converged: bool
    message: str
    evaluations: int
    starts: list[dict]
    degrees_of_freedom: int
    residual_std: float
    forces: list[np.ndarray]
    results: list

    @property
    def parameters(self) -> dict[str, float]:
        return dict(zip(self.problem.keys, (float(v) for v in self.values), strict=True))

    def case_mapping(self) -> dict:
        """The base case with the fitted values: a case file for ``semidamp solve``."""
        return self.problem.case_mapping(self.values)

    def to_dict(self) -> dict:
        def number(x):
            return float(x) if math.isfinite(x) else None

        return {
            "parameters": {p.key: {"value": float(v), "stderr": number(s), "ci95": [number(lo), number(hi)],
                                   "initial": p.initial, "bounds": [p.low, p.high]}
                           for p, v, s, (lo, hi) in zip(self.problem.parameters, self.values, self.stderr,
                                                        self.ci95, strict=True)},
            "cost": self.cost,
            "rms_error_N": self.rms_error,
            "residual_std_N": self.residual_std,
            "degrees_of_freedom": self.degrees_of_freedom,
            "per_test": self.per_test,
            "correlation": {"parameters": self.problem.keys,
                            "matrix": [[number(x) for x in row] for row in self.correlation]},
            "singular_values": [float(s) for s in self.singular_values],
            "warnings": self.warnings,
            "converged": self.converged,
            "message": self.message,
            "evaluations": self.evaluations,
            "starts": self.starts,
        }

    def plot(self, test: int):
        """Measured against fitted loops and the residual over the cycle of one test."""
        from semidamp import plotting

        return plotting.plot_fit_test(self, test)


def fit(problem: FitProblem | Mapping | str | Path, progress: bool = False) -> FitResult:
    """Identify the fit file's parameters from its tests (see the module's description)."""
    from scipy.optimize import least_squares
    from scipy.stats import qmc

    problem = problem if isinstance(problem, FitProblem) else load_fit(problem)
    bar = _progress(progress)
    evaluator = _Evaluator(problem, bar)
    n = len(problem.parameters)
    first = np.array([p.to_unit(p.initial) for p in problem.parameters])
    initial = evaluator.evaluate_many([first])[0]
    if initial.residual is None:
        raise InputError(f"the initial parameters give no periodic solution: {initial.message}")
    evaluator.size = initial.residual.size
    starts = [first]
    if problem.options["starts"] > 1:
        sobol = qmc.Sobol(n, scramble=True, seed=problem.options["seed"])
        starts += list(0.05 + 0.9 * sobol.random(problem.options["starts"] - 1))
    runs = []
    try:
        for start in starts:
            try:
                run = least_squares(evaluator.residual, start, jac=evaluator.jacobian, bounds=(0.0, 1.0),
                                    method="trf", x_scale=1.0, ftol=1e-12, xtol=1e-12, gtol=1e-12,
                                    max_nfev=problem.options["max_evaluations"])
            except ConvergenceError as exc:
                runs.append((start, None, str(exc)))
                continue
            runs.append((start, run, run.message))
    finally:
        bar.close()
    good = [(s, r, m) for s, r, m in runs if r is not None]
    if not good:
        raise ConvergenceError(f"no start reached a fit: {runs[0][2]}")
    start, best, message = min(good, key=lambda item: item[1].cost)
    converged = bool(best.status > 0)
    return _finish(problem, evaluator, best.x, converged, message, runs)


def _progress(enabled: bool):
    from semidamp.api import progress_bar

    return progress_bar(None, enabled, unit=" evaluations")  # how many is not known in advance


def _finish(problem: FitProblem, evaluator: _Evaluator, u: np.ndarray, converged: bool, message: str,
            runs: list) -> FitResult:
    from scipy.stats import t as student

    evaluation = evaluator.evaluate_many([u])[0]
    residual = evaluation.residual
    jacobian_u = evaluator.jacobian(u, central=True)
    derivative = np.array([p.derivative(x) for p, x in zip(problem.parameters, u, strict=True)])
    jacobian = jacobian_u / derivative  # d r / d theta
    values = np.array(evaluator.values(u))
    m, n = jacobian.shape
    dof = max(m - n, 1)
    cost = 0.5 * float(residual @ residual)
    # in relative parameters, where the columns are comparable (a modulus in Pa and an opening
    # in m differ by 1e12 in their raw columns, past what a pseudo-inverse resolves)
    scale = np.array([abs(v) if p.log or v != 0.0 else p.high - p.low
                      for p, v in zip(problem.parameters, values, strict=True)])
    relative = jacobian * scale / evaluator.force_scale  # rms relative force per relative parameter
    _, singular, vt = np.linalg.svd(relative, full_matrices=False)
    covariance = (_covariance(relative, residual, evaluation.sizes, singular, vt, n) * np.outer(scale, scale)
                  / evaluator.force_scale ** 2)
    covariance = 0.5 * (covariance + covariance.T)  # symmetric to rounding, made exactly so
    stderr = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    # along a direction the data cannot see, the residual says nothing about the error
    # (without noise it would give a tiny one): such a parameter has no interval
    for i in np.nonzero(singular < IDENTIFIABLE_RATIO * singular[0])[0]:
        stderr[np.abs(vt[i]) > 0.2] = np.inf
    quantile = float(student.ppf(0.975, dof))
    with np.errstate(invalid="ignore"):
        ci95 = np.column_stack((values - quantile * stderr, values + quantile * stderr))
    deviation = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        correlation = covariance / np.outer(deviation, deviation)
    correlation[~np.isfinite(correlation)] = 0.0
    np.fill_diagonal(correlation, 1.0)
    total_weight = sum(t.weight for t in problem.tests)
    per_test = []
    squares = 0.0
    for test, force in zip(problem.tests, evaluation.forces, strict=True):
        error = force - test.record.force
        squares += test.weight * float(np.mean(error ** 2))
        r = test.record
        per_test.append({"file": str(r.path), "name": r.name, "frequency_Hz": r.frequency, "weight": test.weight,
                         "points": r.points, "cycles_used": r.cycles_used, "cycles_dropped": r.cycles_dropped,
                         "force_scatter_N": r.force_scatter, "rms_error_N": float(np.sqrt(np.mean(error ** 2))),
                         "max_error_N": float(np.max(np.abs(error))),
                         "relative_rms_error": float(np.sqrt(np.mean(error ** 2)) / np.max(np.abs(r.force))),
                         "stroke": test.mapping["excitation"]})
    rms = math.sqrt(squares / total_weight)
    warnings = _warnings(problem, evaluator, u, values, stderr, singular, vt, relative)
    if evaluator.failures:
        warnings.append(f"{evaluator.failures} trial points had no periodic solution (the search stepped back "
                        "from them).")
    starts = [{"initial": {p.key: p.from_unit(x) for p, x in zip(problem.parameters, s, strict=True)},
               "cost": None if r is None else float(r.cost), "converged": bool(r is not None and r.status > 0),
               "message": msg} for s, r, msg in runs]
    return FitResult(problem, values, stderr, ci95, correlation, singular, cost, rms, per_test, warnings,
                     converged, message, evaluator.evaluations, starts, dof, rms * math.sqrt(m / dof),
                     evaluation.forces, evaluation.results)


def _covariance(relative: np.ndarray, residual: np.ndarray, sizes: list[int], singular: np.ndarray,
                vt: np.ndarray, n: int) -> np.ndarray:
    """Covariance of the relative parameters, A^-1 B A^-1 with A = J'J and B = sum_t s_t^2 J_t'J_t:
    each test has its own noise variance s_t^2 (a rig's load cell scatters in proportion to
    its range, so a 40 kN test is noisier than a 3 kN one), estimated from its own residual
    with the degrees of freedom shared in proportion to its points. With one variance for
    all tests it is the textbook s^2 (J'J)^-1."""
    m = residual.size
    inverse = (vt.T / np.maximum(singular, 1e-150) ** 2) @ vt
    middle = np.zeros((n, n))
    start = 0
    for size in sizes:
        block = slice(start, start + size)
        variance = float(residual[block] @ residual[block]) / max(size * (1.0 - n / m), 1e-300)
        middle += variance * relative[block].T @ relative[block]
        start += size
    return inverse @ middle @ inverse


def _combination(keys: list[str], vector: np.ndarray) -> str:
    """A null direction in plain words: what the data fix and what they leave free."""
    if len(keys) == 2:
        a, b = vector
        ratio = abs(a / b)
        if 0.8 <= ratio <= 1.25:
            what = "product" if a * b < 0 else "ratio"
            return f"only the {what} of {keys[0]} and {keys[1]}"
        return f"only {keys[0]} x {keys[1]}^{-b / a:.3g}"
    if len(keys) == 1:
        return f"nothing of {keys[0]}: changing it leaves the force as it is"
    return "only one combination of " + ", ".join(keys)


def _warnings(problem: FitProblem, evaluator: _Evaluator, u, values, stderr, singular, vt, relative) -> list[str]:
    warnings = []
    keys = problem.keys
    for p, x, v, s in zip(problem.parameters, u, values, stderr, strict=True):
        if x <= 1e-6 or x >= 1.0 - 1e-6:
            warnings.append(f"{p.key} = {v:.6g} is at its bound [{p.low:g}, {p.high:g}]: the best fit may lie "
                            "beyond it, and its interval means little; widen the bounds.")
        elif v != 0.0 and POORLY_DETERMINED * abs(v) < s < np.inf:
            ratio = singular[-1] / singular[0] if singular.size and singular[0] > 0.0 else 0.0
            warnings.append(f"{p.key} is poorly determined: standard error {s:.3g} against the value {v:.6g}. "
                            + _suggest_test(problem, evaluator, u, relative, ratio, "determine it better"))
    if singular.size and singular[0] > 0.0:
        for i in range(singular.size):
            if singular[i] >= IDENTIFIABLE_RATIO * singular[0]:
                continue
            direction = vt[i]
            involved = [j for j in np.argsort(-np.abs(direction)) if abs(direction[j]) > 0.2]
            names = [keys[j] for j in involved]
            text = (f"not identifiable: the data fix {_combination(names, direction[involved])} "
                    f"(singular value {singular[i]:.2g}, {singular[i] / singular[0]:.1e} of the largest).")
            advice = _known_advice(names)
            if advice is None:
                what = "separate them" if len(names) > 1 else "determine it"
                advice = _suggest_test(problem, evaluator, u, relative, singular[i] / singular[0], what)
            warnings.append(f"{text} {advice}")
    return warnings


def _known_advice(names: list[str]) -> str | None:
    if len(names) != 2:
        return None
    a, b = names
    for first, second, advice in KNOWN_PAIRS:
        if (a in first and b in second) or (b in first and a in second):
            return advice[0].upper() + advice[1:]
    return None


def _suggest_test(problem: FitProblem, evaluator: _Evaluator, u, relative, ratio: float,
                  what: str = "separate them") -> str:
    """The harmonic stroking test (another amplitude, frequency or charge pressure) that best
    separates the parameters: the one that most raises the smallest singular value."""
    candidates = []
    amplitudes = [a for a in evaluator.stroke_amplitude]
    frequencies = [t.record.frequency for t in problem.tests]
    for amplitude in (0.5 * min(amplitudes), 2.0 * max(amplitudes)):
        candidates.append({"amplitude": amplitude, "frequency": float(np.median(frequencies))})
    for frequency in (0.5 * min(frequencies), 2.0 * max(frequencies)):
        candidates.append({"amplitude": float(np.median(amplitudes)), "frequency": frequency})
    two_chamber = problem.base.get("damper", {}).get("model") == "two-chamber"
    if two_chamber:
        charge = float(problem.base["damper"].get("charge_pressure", SCHEMA["damper"]["charge_pressure"].default))
        for factor in (0.5, 2.0):
            candidates.append({"amplitude": float(np.median(amplitudes)), "frequency": float(np.median(frequencies)),
                               "charge_pressure": factor * charge})
    best, best_ratio = None, ratio
    for candidate in candidates:
        rows = _candidate_rows(problem, evaluator, u, candidate)
        if rows is None:
            continue
        augmented = np.vstack((relative, rows))
        singular = np.linalg.svd(augmented, compute_uv=False)
        if singular[0] > 0.0 and singular[-1] / singular[0] > best_ratio:
            best, best_ratio = candidate, singular[-1] / singular[0]
    if best is None or best_ratio < 3.0 * ratio:
        return (f"No stroking test at half or twice the tests' amplitudes and frequencies would {what}: fix "
                "it from other data.")
    where = f"{1e3 * best['amplitude']:.3g} mm at {best['frequency']:.3g} Hz"
    if "charge_pressure" in best:
        where += f" and a charge pressure of {best['charge_pressure'] / 1e6:.3g} MPa"
    return (f"A test with a stroke of {where} would {what} (the smallest relative singular value rises "
            f"from {ratio:.1e} to {best_ratio:.1e}).")


def _candidate_rows(problem: FitProblem, evaluator: _Evaluator, u, candidate: dict) -> np.ndarray | None:
    """Rows of the relative Jacobian a harmonic test ``candidate`` would add (None if the model
    has no periodic solution there)."""
    from semidamp.api import solve_many

    mapping = copy.deepcopy(problem.base)
    mapping["excitation"] = {"kind": "harmonic", "amplitude": candidate["amplitude"],
                             "frequency": candidate["frequency"]}
    if "charge_pressure" in candidate:
        mapping.setdefault("damper", {})["charge_pressure"] = candidate["charge_pressure"]
    values = evaluator.values(u)
    psi = np.linspace(0.0, 2.0 * math.pi, 90, endpoint=False)
    cases = []
    try:
        for j, p in enumerate(problem.parameters):
            for sign in (1.0, -1.0):
                shifted = list(values)
                shifted[j] = p.from_unit(u[j] + sign * STEP)
                changed = copy.deepcopy(mapping)
                for q, v in zip(problem.parameters, shifted, strict=True):
                    set_key(changed, q.key, v)
                cases.append(load_case(changed))
        results = solve_many(cases, evaluator.solver, workers=problem.options["workers"])
    except (InputError, ConvergenceError):
        return None
    columns = []
    for j, p in enumerate(problem.parameters):
        plus = results[2 * j].solution.outputs(psi)["force"]
        minus = results[2 * j + 1].solution.outputs(psi)["force"]
        step = p.from_unit(u[j] + STEP) - p.from_unit(u[j] - STEP)
        value = values[j]
        scale = abs(value) if p.log or value != 0.0 else p.high - p.low
        columns.append((plus - minus) / step * scale / math.sqrt(psi.size) / evaluator.force_scale)
    return np.column_stack(columns)


def write_fit(result: FitResult, out: str | Path) -> list[Path]:
    """Write ``fitted_case.toml`` (a case file for ``semidamp solve``), ``fit_report.json`` and one
    figure per test (``<test>.png``) into the folder ``out``. Everything is computed before the
    first file is written, and each file is renamed into place: nothing half-written stays."""
    import io
    import json

    import tomli_w

    from semidamp.api import atomic_write_bytes

    out = Path(out)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: this is a file, not a folder.")
    case_text = ("# written by semidamp fit: the base case with the identified parameters\n"
                 + tomli_w.dumps(result.case_mapping()))
    load_case(tomllib.loads(case_text))  # what is written must load
    files = {"fitted_case.toml": case_text.encode(),
             "fit_report.json": (json.dumps(result.to_dict(), indent=2) + "\n").encode()}
    names = set()
    for n, test in enumerate(result.problem.tests):
        name = test.name if test.name not in names else f"{test.name}_{n}"
        names.add(name)
        buffer = io.BytesIO()
        result.plot(n).savefig(buffer, format="png", dpi=120)
        files[f"{name}.png"] = buffer.getvalue()
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name, data in files.items():
        atomic_write_bytes(out / name, data)
        written.append(out / name)
    return written
