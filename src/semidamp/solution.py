"""A periodic solution as data: the orbit, its outputs on any grid, and how it was found."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

TWO_PI = 2.0 * np.pi


def floquet_multipliers(monodromy) -> tuple[tuple[float, float], ...]:
    """Eigenvalues of a monodromy matrix as (re, im) pairs, largest modulus first."""
    if monodromy is None:
        return ()
    matrix = np.asarray(monodromy, dtype=float)
    if matrix.shape == (1, 1):  # the single-state damper: no eigensolver needed
        return ((float(matrix[0, 0]), 0.0),)
    values = np.linalg.eigvals(matrix)
    values = values[np.argsort(-np.abs(values), kind="stable")]
    return tuple((float(v.real), float(v.imag)) for v in values)


@dataclass(frozen=True)
class SolverReport:
    """Outcome of a periodic solve.

    ``residual`` is the periodicity residual max|x(2 pi) - x(0)| relative to the state
    scale; ``nfev`` counts right-hand-side evaluations, ``periods`` integrated periods.
    ``monodromy`` is the monodromy matrix d x(psi_0 + 2 pi) / d x(psi_0) of the orbit, with
    psi_0 = ``monodromy_azimuth_deg`` (where the solver's last period starts: 0 for the SciPy
    solvers, the end of the run-in for the compiled one, which starts its Newton window on
    the first crossing of dp = 0 or once the guess's transient has decayed), and
    ``floquet_multipliers`` its eigenvalues (re, im), largest first: inside the unit circle
    the orbit is stable, a multiplier 1 belongs to a conserved quantity. The eigenvalues are
    the same from any psi_0; the matrix and its eigenvectors are those at psi_0. ``status`` is
    ``"ok"``, ``"not-converged"`` or ``"invalid-input"`` (the solution left the model's
    valid range, e.g. a chamber pressure below the floor). ``events`` counts the mode
    changes (a poppet seating or lifting) and switch landings of the last period.
    """

    method: str
    converged: bool
    iterations: int
    residual: float
    tolerance: float
    nfev: int
    periods: int
    message: str
    njev: int = 0
    integrator: str = ""
    rtol: float = float("nan")  # the integrator's relative tolerance
    status: str = "ok"
    monodromy: tuple[tuple[float, ...], ...] | None = None
    floquet_multipliers: tuple[tuple[float, float], ...] = ()
    events: int = 0
    monodromy_azimuth_deg: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["monodromy"] = None if self.monodromy is None else [list(row) for row in self.monodromy]
        out["floquet_multipliers"] = [list(pair) for pair in self.floquet_multipliers]
        return out


class Trajectory:
    """The state x(psi) on [0, 2 pi] as the integrator's piecewise dense output.

    Breakpoints are the integrator's steps, which it shrank where the solution is
    least smooth (dp crossing zero), so quadrature per segment inherits its accuracy.
    ``modes`` holds the discrete state of each piece (hybrid models), or None.
    """

    def __init__(self, breakpoints: np.ndarray, pieces: list, n_states: int, modes: list | None = None) -> None:
        self.breakpoints = np.asarray(breakpoints, dtype=float)
        self._pieces = pieces
        self.n_states = n_states
        self._modes = modes

    def modes(self, psi: np.ndarray) -> np.ndarray | None:
        """The modes (n_modes, len(psi)) at azimuths psi, or None for a smooth model."""
        if self._modes is None:
            return None
        seg = self._segments(np.mod(np.asarray(psi, dtype=float).ravel(), TWO_PI))
        return np.stack([self._modes[j] for j in seg], axis=1)

    def _segments(self, psi: np.ndarray) -> np.ndarray:
        index = np.searchsorted(self.breakpoints, psi, side="right") - 1
        return np.clip(index, 0, len(self._pieces) - 1)

    def _evaluate(self, psi: np.ndarray, derivative: bool) -> np.ndarray:
        psi = np.mod(np.asarray(psi, dtype=float), TWO_PI)
        flat = psi.ravel()
        out = np.empty((self.n_states, flat.size))
        seg = self._segments(flat)
        order = np.argsort(seg, kind="stable")
        bounds = np.flatnonzero(np.diff(seg[order])) + 1
        for group in np.split(order, bounds):
            if group.size == 0:
                continue
            j = seg[group[0]]
            piece = self._pieces[j]
            t = flat[group]
            if not derivative:
                out[:, group] = piece(t)[: self.n_states]
                continue
            # Fourth-order central difference on this segment's own polynomial: exact
            # to rounding for the interpolant, and never straddles a step boundary.
            h = 1e-3 * (self.breakpoints[j + 1] - self.breakpoints[j])
            d = (
                -piece(t + 2 * h) + 8 * piece(t + h) - 8 * piece(t - h) + piece(t - 2 * h)
            ) / (12.0 * h)
            out[:, group] = d[: self.n_states]
        return out.reshape((self.n_states,) + psi.shape)

    def __call__(self, psi: np.ndarray | float) -> np.ndarray:
        return self._evaluate(psi, derivative=False)

    def derivative(self, psi: np.ndarray | float) -> np.ndarray:
        """dx/dpsi of the interpolant itself (not of the model)."""
        return self._evaluate(psi, derivative=True)


class PeriodicSolution:
    """The periodic steady state of a model.

    ``trajectory`` is None for a memoryless (incompressible) model; a solver may instead
    give a ``trajectory_factory`` that integrates it on first use. Outputs are computed on
    demand at any azimuth; :meth:`grid` samples them uniformly.
    """

    def __init__(self, model: Any, trajectory: Trajectory | None, report: SolverReport,
                 trajectory_factory: Callable[[], Trajectory | None] | None = None) -> None:
        self.model = model
        self._trajectory = trajectory
        self._factory = trajectory_factory
        self.report = report

    @property
    def trajectory(self) -> Trajectory | None:
        if self._trajectory is None and self._factory is not None:
            self._trajectory, self._factory = self._factory(), None
        return self._trajectory

    def summary(self, orders: int = 8):
        """The cycle summary (:class:`semidamp.analysis.Summary`) with harmonics to ``orders``."""
        from semidamp.analysis import Analysis

        return Analysis(self, orders).summary()

    def state(self, psi: np.ndarray | float) -> np.ndarray | None:
        if self.trajectory is None:
            return None
        return self.trajectory(psi)

    def outputs(self, psi: np.ndarray | float) -> dict[str, np.ndarray]:
        """All model outputs at azimuths psi (rad)."""
        psi = np.asarray(psi, dtype=float)
        if self.trajectory is None:
            return self.model.outputs(psi, None)
        modes = self.trajectory.modes(psi)
        if modes is None:
            return self.model.outputs(psi, self.trajectory(psi), self.trajectory.derivative(psi))
        return self.model.outputs(psi, self.trajectory(psi), self.trajectory.derivative(psi), modes)

    def grid(self, points: int = 361, endpoint: bool = True) -> dict[str, np.ndarray]:
        """Outputs on a uniform azimuth grid over [0, 2 pi] (``endpoint`` closes loops)."""
        psi = np.linspace(0.0, TWO_PI, points, endpoint=endpoint)
        return self.outputs(psi)

    def breakpoints(self, max_width: float = TWO_PI / 64) -> np.ndarray:
        """Segment ends for quadrature: solver steps and kinks, no wider than ``max_width``."""
        if self.trajectory is not None:
            base = self.trajectory.breakpoints  # the solver already stopped at the kinks
        else:
            base = np.concatenate(([0.0, TWO_PI], self.model.kinks()))
        base = np.unique(np.clip(base, 0.0, TWO_PI))
        pieces = [base[:1]]
        for a, b in zip(base[:-1], base[1:], strict=True):
            n = max(1, int(np.ceil((b - a) / max_width)))
            pieces.append(np.linspace(a, b, n + 1)[1:])
        return np.concatenate(pieces)
