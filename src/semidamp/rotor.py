"""The damper in its rotor, as a user asks about it: :func:`solve_rotor` and :class:`RotorResult`.

One periodic solution of the blade-and-damper system (:mod:`semidamp.models.rotor`) answers
the rotor questions of MODEL.md section 9: the lag motion, the damper's own loads (the same
summary as ``semidamp solve``), the root shears, the fixed-frame hub forces of N_b identical
blades, and the lag mode's damping from the Floquet multipliers of the orbit.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from semidamp.api import CaseLike, atomic_write_rows
from semidamp.cases import Case, load_case
from semidamp.errors import InputError
from semidamp.models.rotor import LagMode, hub_forces, hub_forces_of_blades, lag_mode
from semidamp.solution import PeriodicSolution
from semidamp.solvers import AbstractPeriodicSolver
from semidamp.solvers.auto import AutoSolver

#: Grid columns of ``semidamp rotor --csv``: (signal, header).
ROTOR_COLUMNS = [
    ("azimuth", "azimuth_deg"),
    ("lag_angle", "lag_angle_rad"),
    ("lag_rate", "lag_rate_rad_per_s"),
    ("lag_moment", "lag_moment_Nm"),
    ("displacement", "displacement_m"),
    ("velocity", "velocity_m_per_s"),
    ("force", "force_N"),
    ("valve_parameter", "valve_parameter"),
    ("shear_lag", "shear_lag_N"),
    ("shear_radial", "shear_radial_N"),
]


@dataclass
class RotorResult:
    """A solved rotor case: the periodic orbit of one blade with its damper, and what follows."""

    case: Case
    solution: PeriodicSolution
    solver: AbstractPeriodicSolver | None = None

    @property
    def rotor(self):
        return self.case.rotor

    @property
    def orders(self) -> int:
        """Harmonics integrated: the case's, and at least 3 N_b + 1 (the hub's orders 0, N_b,
        2 N_b, 3 N_b need the shears' N_b +- 1 of each)."""
        return max(self.case.harmonics, 3 * self.rotor.blades + 1)

    @cached_property
    def signals(self):
        """Harmonics, cycle integrals and extremes of the rotor's signals: integrated with the
        orbit on the compiled path, by quadrature on the trajectory's own steps otherwise (the
        memoryless damper's SciPy path)."""
        if hasattr(self.solution, "signal_summary"):
            return self.solution.signal_summary(self.orders)
        from semidamp.analysis import CycleQuadrature, SignalSummary, extreme, harmonics_of

        quadrature = CycleQuadrature(self.solution)
        harmonics = {name: harmonics_of(quadrature, name, self.orders)
                     for name in ("force", "lag_angle", "shear_lag", "shear_radial")}
        integrals = {name: quadrature.integral(quadrature.outputs[name])
                     for name in ("power_work", "power_aero", "power_coriolis", "power_structural")}
        extremes = {}
        for name in ("force", "displacement"):
            (psi_max, high), (psi_min, low) = (extreme(self.solution, quadrature, name, +1.0),
                                               extreme(self.solution, quadrature, name, -1.0))
            extremes[name] = (psi_min, low, psi_max, high)
        return SignalSummary(harmonics, integrals, extremes, self.solution.report)

    @cached_property
    def damper(self):
        """The damper's own :class:`~semidamp.analysis.Summary` (as ``semidamp solve`` gives it)."""
        return self.solution.summary(self.case.harmonics)

    @property
    def lag_angle(self):
        return self.signals.harmonics["lag_angle"]

    @property
    def shear_lag(self):
        return self.signals.harmonics["shear_lag"]

    @property
    def shear_radial(self):
        return self.signals.harmonics["shear_radial"]

    @cached_property
    def dissimilar(self) -> dict[int, RotorResult]:
        """The blades that differ ([[rotor.blade]]), each solved on its own: index -> result."""
        out = {}
        for entry in self.case.mapping.get("rotor.blade", []):
            mapping = copy.deepcopy({k: v for k, v in self.case.mapping.items() if k != "rotor.blade"})
            for table, values in entry.items():
                if table != "index":
                    mapping.setdefault(table, {}).update(values)
            out[entry["index"]] = solve_rotor(load_case(mapping, name=f"{self.case.name}, blade {entry['index']}"),
                                              self.solver)
        return out

    @cached_property
    def hub_forces(self) -> list[dict]:
        """The N_b/rev harmonics of identical blades; every order when some blades differ."""
        if not self.dissimilar:
            return hub_forces(self.shear_lag, self.shear_radial, self.rotor.blades)
        shears = []
        for m in range(1, self.rotor.blades + 1):
            blade = self.dissimilar.get(m, self)
            shears.append((blade.shear_lag, blade.shear_radial))
        return hub_forces_of_blades(shears)

    @property
    def stroke_max(self) -> float:
        """max |y_P| over the cycle, m."""
        _, low, _, high = self.signals.extremes["displacement"]
        return float(max(abs(low), abs(high)))

    @cached_property
    def lag_mode(self) -> LagMode:
        model = self.solution.model
        return lag_mode(np.array(self.solution.report.monodromy), model.lag_index, model.state_scale(), self.rotor)

    @property
    def energy(self) -> dict[str, float]:
        """The blade's energy balance per cycle (J): the aerodynamic (and Coriolis) work in equals
        the damper's W_PC plus the structural damping's dissipation."""
        integrals = self.signals.integrals
        supplied = integrals["power_aero"] + integrals["power_coriolis"]
        used = integrals["power_work"] + integrals["power_structural"]
        return {"aerodynamic": integrals["power_aero"], "coriolis": integrals["power_coriolis"],
                "damper": integrals["power_work"], "structural": integrals["power_structural"],
                "relative_residual": abs(supplied - used) / max(abs(supplied), 1e-300)}

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``semidamp rotor --json`` (SI units, angles in rad)."""
        mode = self.lag_mode
        damper = {"case": self.case.name}
        damper.update(self.damper.to_dict())
        return {
            "case": self.case.name,
            "lag_angle": self.lag_angle.to_list(),
            "root_shear": {"lag": self.shear_lag.to_list(), "radial": self.shear_radial.to_list()},
            "damper": damper,
            "stroke_max": self.stroke_max,
            "hub_forces": self.hub_forces,
            "lag_damping_ratio": mode.damping_ratio,
            "lag_frequency_per_rev": mode.frequency_per_rev,
            "lag_mode_stable": mode.stable,
            "lag_multiplier": [mode.multiplier.real, mode.multiplier.imag],
            "floquet_multipliers": [list(m) for m in self.solution.report.floquet_multipliers],
            "dissimilar_blades": [{"index": m, "damper_peak_force": r.damper.peak_force,
                                   "work_per_cycle": r.damper.work_per_cycle,
                                   "lag_damping_ratio": r.lag_mode.damping_ratio, "stroke_max": r.stroke_max}
                                  for m, r in self.dissimilar.items()],
            "energy": self.energy,
            "solver": self.solution.report.to_dict(),
        }

    def grid(self, points: int | None = None) -> dict[str, np.ndarray]:
        return self.solution.grid(points or self.case.points)

    def write_csv(self, path: str | Path, points: int | None = None) -> None:
        grid = self.grid(points)
        grid = dict(grid, azimuth=np.degrees(grid["azimuth"]))
        atomic_write_rows(path, [h for _, h in ROTOR_COLUMNS], zip(*(grid[n] for n, _ in ROTOR_COLUMNS),
                                                                    strict=True))

    def plot(self):
        from semidamp import plotting

        return plotting.plot_rotor(self)


def solve_rotor(case: CaseLike = None, solver: AbstractPeriodicSolver | None = None) -> RotorResult:
    """The periodic steady state of a blade with its damper.

    ``case`` is a case with a ``[rotor]`` table (a :class:`Case`, a mapping, a TOML path), or
    None for the reference rotor with the Table 2 damper.
    """
    if case is None:
        case = load_case({"rotor": {}}, name="reference-rotor")
    case = case if isinstance(case, Case) else load_case(case)
    if case.rotor is None:
        raise InputError(f"case '{case.name}' has no [rotor] table: solve_rotor needs one (an empty [rotor] is the "
                         "reference rotor).")
    solver = solver or case.solver
    if isinstance(solver, AutoSolver):  # integrate the hub's harmonics with the orbit, in one pass
        solver = replace(solver, orders=max(solver.orders, case.harmonics, 3 * case.rotor.blades + 1))
    solution = solver.solve(case.model())
    if solution.report.monodromy is None:
        raise InputError("the rotor's lag damping needs the monodromy matrix: use solver.method = 'auto' or "
                         "'compiled' (or 'shooting').")
    return RotorResult(case, solution, solver)
