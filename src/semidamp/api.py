"""The top-level verbs: solve one case, or many."""

from __future__ import annotations

import csv
import os
import sys
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from semidamp.analysis import Analysis, Summary
from semidamp.cases import Case, CaseFamily, load_case
from semidamp.errors import ConvergenceError, InputError
from semidamp.solution import PeriodicSolution
from semidamp.solvers import AbstractPeriodicSolver

CaseLike = Case | Mapping[str, Any] | str | Path | None

#: CSV columns of a solution grid: (output name, column header).
GRID_COLUMNS = [
    ("azimuth", "azimuth_deg"),
    ("displacement", "displacement_m"),
    ("velocity", "velocity_m_per_s"),
    ("valve_parameter", "valve_parameter"),
    ("pressure_difference", "pressure_difference_Pa"),
    ("force", "force_N"),
    ("flow_piston", "flow_piston_m3_per_s"),
    ("flow_valve", "flow_valve_m3_per_s"),
    ("flow_compressibility", "flow_compressibility_m3_per_s"),
]
#: Columns added where the model has them (two chambers, relief poppets, an actuator).
OPTIONAL_COLUMNS = [
    ("pressure_1", "pressure_1_Pa"),
    ("pressure_2", "pressure_2_Pa"),
    ("flow_relief", "flow_relief_m3_per_s"),
    ("lift_a", "lift_a_m"),
    ("lift_b", "lift_b_m"),
    ("opening_command", "opening_command"),
    ("opening", "opening"),
    ("friction_force", "friction_force_N"),
]


@dataclass
class Result:
    """A solved case: its periodic solution and the analysis of it."""

    case: Case
    solution: PeriodicSolution

    @cached_property
    def analysis(self) -> Analysis:
        return Analysis(self.solution, self.case.harmonics)

    @cached_property
    def summary(self) -> Summary:
        return self.solution.summary(self.case.harmonics)

    @property
    def peak_force(self) -> float:
        return self.summary.peak_force

    @property
    def work_per_cycle(self) -> float:
        return self.summary.work_per_cycle

    @property
    def harmonics(self):
        return self.summary.harmonics

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``semidamp solve --json`` (SI units)."""
        out = {"case": self.case.name}
        out.update(self.summary.to_dict())
        return out

    def grid(self, points: int | None = None) -> dict[str, np.ndarray]:
        """Outputs on a uniform azimuth grid over [0, 360] deg, ``points`` including both ends."""
        return self.solution.grid(points or self.case.points)

    def csv_columns(self) -> list[tuple[str, str]]:
        """(output, header) of the CSV grid: the paper's quantities, then what the model adds."""
        model = self.solution.model
        extra = []
        if getattr(model, "two_chamber", False):
            extra += OPTIONAL_COLUMNS[:2]
        if getattr(model, "relief", None) is not None:
            extra += OPTIONAL_COLUMNS[2:5]
        if getattr(model, "actuator", None) is not None:
            extra += OPTIONAL_COLUMNS[5:7]
        if getattr(model, "friction", None) is not None:
            extra += OPTIONAL_COLUMNS[7:]
        return GRID_COLUMNS + extra

    def write_csv(self, path: str | Path, points: int | None = None) -> None:
        """Write the grid as CSV (one row per azimuth), atomically."""
        grid = self.grid(points)
        grid = dict(grid, azimuth=np.degrees(grid["azimuth"]))
        columns = self.csv_columns()
        atomic_write_rows(path, [header for _, header in columns], zip(*(grid[name] for name, _ in columns),
                                                                        strict=True))

    def plot(self, **kwargs):
        """Force, velocity and valve activity over azimuth and the two loops (Matplotlib figure)."""
        from semidamp import plotting

        return plotting.plot_result(self, **kwargs)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` next to ``path`` and rename it into place: never a half-written file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_rows(path: str | Path, header: list[str], rows: Iterable[Iterable[Any]]) -> None:
    """Write a CSV next to ``path`` and rename it into place: never a half-written file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(header)
            for row in rows:
                writer.writerow([v if isinstance(v, str) else f"{float(v):.12g}" for v in row])
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _as_case(case: CaseLike) -> Case:
    return case if isinstance(case, Case) else load_case(case)


class _Families:
    """Cases of mappings, built as members of one :class:`~semidamp.cases.CaseFamily` per
    structure (tables and their keys): each structure is validated and built once, each
    case checks and builds only what differs from the first of its structure."""

    def __init__(self) -> None:
        self.families: dict[tuple, CaseFamily] = {}

    def case(self, item: CaseLike) -> Case:
        if not isinstance(item, Mapping) or not all(isinstance(t, Mapping) for t in item.values()):
            return _as_case(item)
        structure = tuple(sorted((table, tuple(sorted(content))) for table, content in item.items()))
        family = self.families.get(structure)
        if family is None:
            family = self.families[structure] = CaseFamily(item)
            return family.base
        return family.member(item)


def solve(case: CaseLike = None, solver: AbstractPeriodicSolver | None = None) -> Result:
    """Solve one case for its periodic steady state.

    ``case`` is a :class:`Case`, a mapping of the case-file structure, a TOML path, or
    None for the paper's Table 2 passive case. ``solver`` overrides the case's.
    """
    case = _as_case(case)
    if case.rotor is not None:
        raise InputError(f"case '{case.name}' has a [rotor] table: the damper moves with the blade, so solve it with "
                         "semidamp.solve_rotor (or `semidamp rotor`), which reports the damper's summary too.")
    solution = (solver or case.solver).solve(case.model())
    return Result(case, solution)


@dataclass
class BatchSummary:
    """Summaries of many solves as arrays (no trajectories): what a sweep keeps.

    Rows follow the order of the cases; harmonics have shape (cases, orders + 1).
    """

    peak_force: np.ndarray
    max_force: np.ndarray
    min_force: np.ndarray
    work_per_cycle: np.ndarray
    harmonics_cos: np.ndarray
    harmonics_sin: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    residual: np.ndarray
    nfev: np.ndarray
    messages: list[str]

    def __len__(self) -> int:
        return int(self.peak_force.size)

    @property
    def harmonics_amplitude(self) -> np.ndarray:
        return np.hypot(self.harmonics_cos, self.harmonics_sin)

    @property
    def nbytes(self) -> int:
        arrays = [getattr(self, name) for name in ("peak_force", "max_force", "min_force", "work_per_cycle",
                                                      "harmonics_cos", "harmonics_sin", "converged", "iterations",
                                                      "residual", "nfev")]
        return sum(a.nbytes for a in arrays)


def solve_many(
    cases: Iterable[CaseLike],
    solver: AbstractPeriodicSolver | None = None,
    workers: int | None = None,
    summaries_only: bool = False,
    progress: bool = False,
) -> list[Result] | BatchSummary:
    """Solve many cases on ``workers`` cores (default: every core).

    Cases that differ only in numbers are solved in blocks of one compiled call each, in
    parallel and without the GIL (:mod:`semidamp.solvers.batch`); each case from its own
    initial guess, exactly as :func:`solve` would, so results never depend on the order of
    the cases, their grouping or the number of workers. With ``summaries_only`` the result is
    a :class:`BatchSummary` of arrays (a failed case is a row with ``converged`` false and its
    message, instead of an exception), about 200 bytes a case.
    """
    cases = list(cases)
    workers = os.cpu_count() or 1 if workers is None else int(workers)
    if workers < 1:
        raise InputError(f"workers = {workers} must be >= 1.")
    from semidamp.solvers.batch import solve_batch

    results: list = [None] * len(cases)
    bar = progress_bar(len(cases), progress)
    table = _SummaryTable(len(cases), bar) if summaries_only else None
    built = 0

    families = _Families()

    def items():
        nonlocal built
        for item in cases:  # built as the batch goes: a bad case raises here, before it is solved
            case = families.case(item)
            if table is not None:
                table.order(case.harmonics)
            else:
                results[built] = case
            built += 1
            yield case.model(), solver or case.solver

    def done(index: int, solution) -> None:
        if isinstance(solution, ConvergenceError) and table is not None:
            table.failed(index, str(solution))
        elif isinstance(solution, Exception):
            raise solution
        elif table is not None:
            table.solved(index, solution)
        else:
            results[index] = Result(results[index], solution)
        bar.update(1)

    try:
        solve_batch(items(), workers, done, table)
    finally:
        bar.close()
    return results if table is None else table.summary()


class _SummaryTable:
    """The :class:`BatchSummary` of ``solve_many(summaries_only=True)``, filled as its blocks
    finish: a block's plainly finished rows at once, the others one by one."""

    def __init__(self, n: int, bar) -> None:
        self.n = n
        self.bar = bar
        self.orders: int | None = None
        self.out: BatchSummary | None = None

    def order(self, harmonics: int) -> None:
        """Every case must ask for the same number of harmonics: the arrays have one width."""
        if self.orders is None:
            self.orders = harmonics
            n, k, nan = self.n, harmonics + 1, np.full(self.n, np.nan)
            self.out = BatchSummary(nan.copy(), nan.copy(), nan.copy(), nan.copy(), np.full((n, k), np.nan),
                                    np.full((n, k), np.nan), np.zeros(n, bool), np.zeros(n, np.int64), nan.copy(),
                                    np.zeros(n, np.int64), [""] * n)
        elif harmonics != self.orders:
            raise InputError(f"summaries_only needs one output.harmonics for all cases, got {self.orders} and "
                             f"{harmonics}.")

    def add(self, rows) -> None:
        """A block's :class:`~semidamp.solvers.batch.SummaryRows`."""
        out, i, s = self.out, rows.indices, rows.summaries
        out.peak_force[i], out.max_force[i], out.min_force[i] = s.peak_force, s.max_force, s.min_force
        out.work_per_cycle[i], out.residual[i] = s.work_per_cycle, rows.residual
        out.harmonics_cos[i], out.harmonics_sin[i] = s.cos, s.sin
        out.converged[i], out.iterations[i], out.nfev[i] = True, rows.iterations, rows.nfev
        for index, message in zip(i.tolist(), rows.messages, strict=True):
            out.messages[index] = message
        self.bar.update(len(i))

    def solved(self, index: int, solution) -> None:
        s = solution.summary(self.orders)
        r = s.solver
        out = self.out
        out.peak_force[index], out.max_force[index], out.min_force[index] = s.peak_force, s.max_force, s.min_force
        out.work_per_cycle[index], out.residual[index] = s.work_per_cycle, r.residual
        out.harmonics_cos[index], out.harmonics_sin[index] = s.harmonics.cos, s.harmonics.sin
        out.converged[index], out.iterations[index], out.nfev[index] = r.converged, r.iterations, r.nfev
        out.messages[index] = r.message

    def failed(self, index: int, message: str) -> None:
        self.out.messages[index] = message

    def summary(self) -> BatchSummary:
        if self.out is None:  # no cases
            self.order(0)
        return self.out


class _NoBar:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def progress_bar(total: int | None, enabled: bool, unit: str = "case"):
    """A tqdm bar (rate and time left; a count and rate when ``total`` is None) on a terminal when
    asked for; a silent stand-in otherwise."""
    if not enabled or not sys.stderr.isatty():
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit=unit, dynamic_ncols=True)
