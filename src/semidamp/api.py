"""The top-level verbs: solve one case, or many."""

from __future__ import annotations

import csv
import os
import tempfile
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from semidamp.analysis import Analysis, Summary
from semidamp.cases import Case, load_case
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
        return self.analysis.summary()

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

    def write_csv(self, path: str | Path, points: int | None = None) -> None:
        """Write the grid as CSV (one row per azimuth), atomically."""
        grid = self.grid(points)
        grid = dict(grid, azimuth=np.degrees(grid["azimuth"]))
        atomic_write_rows(
            path,
            [header for _, header in GRID_COLUMNS],
            zip(*(grid[name] for name, _ in GRID_COLUMNS), strict=True),
        )

    def plot(self, **kwargs):
        """Force, velocity and valve activity over azimuth and the two loops (Matplotlib figure)."""
        from semidamp import plotting

        return plotting.plot_result(self, **kwargs)


def atomic_write_rows(path: str | Path, header: list[str], rows: Iterable[Iterable[Any]]) -> None:
    """Write a CSV next to ``path`` and rename it into place: never a half-written file."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(fd, "w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(header)
            for row in rows:
                writer.writerow([f"{float(v):.12g}" for v in row])
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _as_case(case: CaseLike) -> Case:
    return case if isinstance(case, Case) else load_case(case)


def solve(case: CaseLike = None, solver: AbstractPeriodicSolver | None = None) -> Result:
    """Solve one case for its periodic steady state.

    ``case`` is a :class:`Case`, a mapping of the case-file structure, a TOML path, or
    None for the paper's Table 2 passive case. ``solver`` overrides the case's.
    """
    case = _as_case(case)
    solution = (solver or case.solver).solve(case.model())
    return Result(case, solution)


def solve_many(cases: Iterable[CaseLike], solver: AbstractPeriodicSolver | None = None) -> list[Result]:
    """Solve a list of cases; results come back in the order of ``cases``."""
    return [solve(case, solver) for case in cases]
