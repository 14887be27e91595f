"""The compiled solver: any model with a compiled form (:meth:`AbstractModel.compiled`),
solved by :mod:`semidamp.solvers.periodic` (Numba, cached on disk).

It returns the periodic state, the monodromy matrix and the cycle summary (harmonics,
integrals, extremes of the model's signals) without storing a trajectory; outputs at
any azimuths are integrated from the periodic state on demand, on the same path.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from semidamp.errors import ConvergenceError, InputError
from semidamp.models.packing import NotCompilable
from semidamp.solution import PeriodicSolution, SolverReport, floquet_multipliers
from semidamp.solvers import integrator as it
from semidamp.solvers import periodic as pr
from semidamp.solvers.base import AbstractPeriodicSolver
from semidamp.text import counted

TWO_PI = 2.0 * math.pi

#: Above this stiffness (the model's fastest eigenvalue, per rad of psi) "auto" integrates
#: with Radau. Below it DOP853 is limited by stability but still the cheaper: measured in
#: benchmarks/bench_models.py (its crossover table) at the same accuracy, relief poppets of
#: 87, 346 and 682 per rad (buzzing ones of 260 Hz and 1 kHz, damped ones of 260 Hz) cost
#: 5.4, 22.2 and 4.4 ms with DOP853, 12.3, 25.3 and 6.6 ms with Radau; from 1386 per rad
#: (buzzing of 4 kHz, damped of 1 and 4 kHz: 1386, 2727, 10,909) Radau is the cheaper, 3.8,
#: 7.1 and 3.9 ms against 9.0, 10.9 and 38.6. (At 500, the threshold until then, the damped
#: 260 Hz poppets went to Radau: 1.5 times DOP853's cost in two stops' runs.)
STIFF_THRESHOLD = 1000.0

#: A relaxation rate (per rad, CompiledSystem.relaxation) past which a step failure is explained
#: by it: measured, DOP853 follows a Table 2 damper up to about 4e4 (a slot forty times wider, 0.2 m).
EXTREME_RELAXATION = 5e4

STATUS_MESSAGES = {
    it.STEP_TOO_SMALL: "the step size fell below 1e-14 rad: the solution has a feature the integrator cannot "
                       "resolve. Check the inputs, or loosen solver.rtol.",
    it.TOO_MANY_STEPS: "the integrator took more than {max_steps} steps in one period: the solution has "
                       "features finer than solver.rtol can follow. Loosen solver.rtol or check the inputs.",
    it.NOT_FINITE: "the state became non-finite (an input far outside the damper's range?).",
    it.TOO_MANY_EVENTS: "more than {max_events} mode changes in one period: the solution chatters (a poppet or "
                        "actuator hitting its stops again and again). Check their damping and stops.",
}


@dataclass
class CompiledOutcome:
    """The numbers one compiled solve returns."""

    periodic_state: np.ndarray
    periodic_mode: np.ndarray
    monodromy: np.ndarray
    quad: np.ndarray
    extremes: np.ndarray
    out: np.ndarray
    counters: np.ndarray  # accepted steps, rejected steps, landing trials, extremum refinements

    def row(self, r: int) -> CompiledOutcome:
        """Case ``r`` of a batch's outcome (every array with a leading row axis, one row per case)."""
        return CompiledOutcome(*(getattr(self, f.name)[r].copy() for f in fields(self)))

    @property
    def status(self) -> int:
        return int(self.out[pr.OUT_STATUS])

    @property
    def iterations(self) -> int:
        return int(self.out[pr.OUT_ITERATIONS])

    @property
    def residual(self) -> float:
        return float(self.out[pr.OUT_RESIDUAL])

    @property
    def nfev(self) -> int:
        return int(self.out[pr.OUT_NFEV])


def settings(solver, system, orders: int) -> tuple[np.ndarray, ...]:
    """(pi, pf, harm, integ, ext) arrays of :func:`semidamp.solvers.periodic.solve_periodic`."""
    pi = np.zeros(pr.N_PI, dtype=np.int64)
    pi[pr.PI_ORDERS] = orders
    pi[pr.PI_HAS_JAC] = int(system.has_jacobian and system.kernels.jacobian is not None)
    pi[pr.PI_RUN_IN] = system.run_in_switch
    pi[pr.PI_MAX_STEPS] = solver.max_steps
    pi[pr.PI_MAX_EVENTS] = solver.max_events
    pi[pr.PI_MAX_ITERATIONS] = solver.max_iterations
    pi[pr.PI_BOTH] = int(system.kernels.rhs_signals is not None)
    pi[pr.PI_RUN_IN_DECAY] = int(system.run_in_decay and not solver.stiff(system))  # (Radau lands on the crossing)
    pf = np.array([solver.rtol, solver.tolerance], dtype=float)
    indices = [np.array(group, dtype=np.int64)
               for group in (system.harmonic_signals, system.integral_signals, system.extreme_signals)]
    return (pi, pf, *indices)


def converged_message(iterations: int, residual: float) -> str:
    """A converged compiled solve's report message."""
    return (f"converged in {counted(iterations, 'Newton iteration')}: periodicity residual {residual:.2e} of the "
            "state scale")


def quadrature_size(system, orders: int) -> int:
    return len(system.harmonic_signals) * 2 * (orders + 1) + len(system.integral_signals)


@dataclass(frozen=True)
class CompiledShooting(AbstractPeriodicSolver):
    """Newton shooting with compiled DOP853 periods (see :mod:`semidamp.solvers.periodic`).

    Same tolerances as :class:`~semidamp.solvers.shooting.Shooting`; ``orders`` is the
    highest harmonic integrated, ``max_steps`` bounds the steps of one period.
    """

    max_iterations: int = 30
    max_steps: int = 200_000
    orders: int = 8
    name: str = "compiled"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.integrator not in ("auto", "DOP853", "Radau"):
            raise InputError("the compiled solver integrates with DOP853 or Radau; solver.integrator must be auto, "
                             "DOP853 or Radau.")

    def stiff(self, system) -> bool:
        """Radau for this system? (``integrator="auto"``: when its stiffness is above STIFF_THRESHOLD)."""
        if self.integrator == "auto":
            return system.stiffness > STIFF_THRESHOLD
        return self.integrator == "Radau"

    def run(self, system, x0=None, mode0=None, orders: int | None = None) -> CompiledOutcome:
        """Solve a :class:`~semidamp.models.kernels.CompiledSystem`; returns the raw numbers."""
        n = system.n_states
        orders = self.orders if orders is None else orders
        pi, pf, harm, integ, ext = settings(self, system, orders)
        x0 = np.array(system.initial_state if x0 is None else x0, dtype=float)
        if x0.shape != (n,):
            raise InputError(f"the initial state must have {n} values ({', '.join(system.state_names)}), "
                             f"got shape {x0.shape}.")
        mode0 = np.array(system.initial_mode if mode0 is None else mode0, dtype=np.int64)
        x_out = np.zeros(n)
        mode_out = np.zeros_like(mode0)
        monodromy = np.zeros((n, n))
        quad = np.zeros(max(quadrature_size(system, orders), 1))
        extremes = np.zeros((len(system.extreme_signals), 4))
        out = np.zeros(pr.N_OUT)
        counters = np.zeros(4, dtype=np.int64)
        it.start_background_compile()  # before the kernels compile, on a cold cache
        pr.solve_periodic(system.kernels, system.params, x0, mode0, np.asarray(system.stops, float),
                          pi, pf, np.asarray(system.state_scale, float), harm, integ, ext,
                          np.asarray(system.signal_scale, float), np.array(system.switch_kinds, dtype=np.int64),
                          np.asarray(system.switch_scale, float), np.asarray(system.invariant_scale, float),
                          x_out, mode_out, monodromy, quad, extremes, out, counters, stiff=self.stiff(system))
        return CompiledOutcome(x_out, mode_out, monodromy, quad, extremes, out, counters)

    def report(self, outcome: CompiledOutcome, model) -> SolverReport:
        status = outcome.status
        converged = status == it.OK and outcome.residual <= self.tolerance
        kind = "ok"
        if converged:
            message = converged_message(outcome.iterations, outcome.residual)
        elif status == it.FAILED_SWITCH:
            message = model.switch_message(int(outcome.out[pr.OUT_SWITCH]), float(outcome.out[pr.OUT_FAIL_PSI]))
            kind = "invalid-input"
        elif status == it.STALLED:
            message = (f"not converged: the periodicity residual stalls at {outcome.residual:.2e} after "
                       f"{counted(outcome.iterations, 'Newton iteration')}, above solver.tolerance = "
                       f"{self.tolerance:.1e}: "
                       f"that is the integrator's own noise at solver.rtol = {self.rtol:.1e} (a solution with "
                       f"many events amplifies it). Tighten solver.rtol to {self.tolerance / 10:.0e} or loosen "
                       "solver.tolerance.")
        elif status in STATUS_MESSAGES:
            message = "the compiled integrator failed: " + STATUS_MESSAGES[status].format(
                max_steps=self.max_steps, max_events=self.max_events)
            relaxation = model.relaxation() if hasattr(model, "relaxation") else model.compiled().relaxation
            if status == it.TOO_MANY_STEPS and relaxation > EXTREME_RELAXATION:
                message += (f" Here the chambers settle through the valve {relaxation:.2g} times per radian of the "
                            "cycle, faster than an integrator follows through the valve's reversals: a valve this "
                            "wide for these chambers leaves almost no damping force (check valve.width, "
                            "valve.opening, valve.diameter against damper.chamber_volume).")
        else:
            message = (f"not converged after {counted(outcome.iterations, 'Newton iteration')}: periodicity residual "
                       f"{outcome.residual:.2e} > solver.tolerance = {self.tolerance:.1e}. Raise "
                       f"solver.max_iterations (now {self.max_iterations}) or loosen solver.tolerance.")
        monodromy = outcome.monodromy if np.isfinite(outcome.monodromy).all() else None
        integrator = "Radau (compiled)" if self.stiff(model.compiled()) else "DOP853 (compiled)"
        return SolverReport(self.name, converged, outcome.iterations, outcome.residual, self.tolerance,
                            outcome.nfev, outcome.iterations, message, int(outcome.out[pr.OUT_NJEV]),
                            integrator, self.rtol, status=kind,
                            monodromy=None if monodromy is None else tuple(map(tuple, monodromy)),
                            floquet_multipliers=floquet_multipliers(monodromy),
                            events=int(outcome.out[pr.OUT_EVENTS]),
                            monodromy_azimuth_deg=math.degrees(float(outcome.out[pr.OUT_PSI_W])))

    def _solve(self, model, x0=None) -> PeriodicSolution:
        system = model.compiled()
        outcome = self.run(system, x0)
        return CompiledSolution(model, self.report(outcome, model), system, outcome, self)

    def sample(self, system, x0: np.ndarray, mode0: np.ndarray, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(states (N, m), signals (n_signals, m)) of the orbit through (x0, mode0) at psi = 0,
        at azimuths psi in [0, 2 pi] (any order)."""
        psi = np.asarray(psi, dtype=float)
        order = np.argsort(psi, kind="stable")
        grid = np.ascontiguousarray(psi[order])
        if grid.size and (grid[0] < 0.0 or grid[-1] > TWO_PI):
            raise InputError("sample azimuths must lie in [0, 2 pi].")
        n = system.n_states
        grid_x = np.full((grid.size, n), np.nan)
        grid_mode = np.zeros((grid.size, len(mode0)), dtype=np.int64)
        grid_sig = np.full((grid.size, len(system.signal_names)), np.nan)
        pi, pf, harm, integ, ext = settings(self, system, 0)
        info = np.zeros(it.N_INFO)
        pr.sample(system.kernels, system.params, np.ascontiguousarray(x0, float), np.ascontiguousarray(mode0, np.int64),
                  np.asarray(system.stops, float), grid, pi, pf, np.asarray(system.state_scale, float), harm, integ,
                  ext, np.asarray(system.signal_scale, float), np.array(system.switch_kinds, dtype=np.int64),
                  np.asarray(system.switch_scale, float), grid_x, grid_mode, grid_sig, info, np.zeros(4, np.int64),
                  stiff=self.stiff(system))
        status = int(info[it.INFO_STATUS])
        if status != it.OK:  # the rest of the grid would be left NaN
            where = f"at psi = {math.degrees(float(info[it.INFO_PSI])):.3f} deg"
            if status == it.FAILED_SWITCH:
                reason = system.switch_names[int(info[it.INFO_SWITCH])] if system.switch_names else "a FAIL switch"
            else:
                reason = STATUS_MESSAGES.get(status, f"status {status}").format(max_steps=self.max_steps,
                                                                                 max_events=self.max_events)
            raise ConvergenceError(f"sampling the periodic orbit stopped {where}, before the last of the "
                                   f"{grid.size} azimuths asked for: {reason}")
        states = np.empty((n, grid.size))
        signals = np.empty((len(system.signal_names), grid.size))
        states[:, order] = grid_x.T
        signals[:, order] = grid_sig.T
        return states, signals


class CompiledSolution(PeriodicSolution):
    """A periodic solution found by the compiled solver: the periodic state, modes and
    monodromy matrix, the cycle integrals and extremes of the model's signals; outputs at
    any azimuths are integrated from the periodic state on demand."""

    def __init__(self, model, report: SolverReport, system, outcome: CompiledOutcome, solver: CompiledShooting):
        super().__init__(model, None, report, self._integrate_trajectory)
        self.system = system
        self.outcome = outcome
        self.solver = solver

    def _integrate_trajectory(self):
        """A dense trajectory (SciPy DOP853, one period from the periodic state) for the
        NumPy analysis of :mod:`semidamp.analysis`; the compiled results need none."""
        if not self.report.converged:
            return None
        from semidamp.solvers.marching import TimeMarching

        marching = TimeMarching(rtol=self.solver.rtol, tolerance=max(self.report.tolerance, 1e-12), max_periods=1,
                                raise_on_failure=False, monodromy=False)
        return marching.solve_from(self.model, self.periodic_state, self.periodic_mode).trajectory

    @property
    def periodic_state(self) -> np.ndarray:
        return self.outcome.periodic_state.copy()

    @property
    def periodic_mode(self) -> np.ndarray:
        return self.outcome.periodic_mode.copy()

    def state(self, psi):
        states, _ = self.solver.sample(self.system, self.outcome.periodic_state, self.outcome.periodic_mode,
                                       np.atleast_1d(np.mod(psi, TWO_PI)))
        return states

    def outputs(self, psi) -> dict[str, np.ndarray]:
        psi = np.asarray(psi, dtype=float)
        flat = psi.ravel()
        wrapped = np.where((flat >= 0.0) & (flat <= TWO_PI), flat, np.mod(flat, TWO_PI))
        _, signals = self.solver.sample(self.system, self.outcome.periodic_state, self.outcome.periodic_mode,
                                        wrapped)
        out = {"azimuth": psi}
        for name, values in zip(self.system.signal_names, signals, strict=True):
            out[name] = values.reshape(psi.shape)
        return out

    def grid(self, points: int = 361, endpoint: bool = True) -> dict[str, np.ndarray]:
        return self.outputs(np.linspace(0.0, TWO_PI, points, endpoint=endpoint))

    def signal_summary(self, orders: int | None = None):
        """Harmonics, integrals and extremes of the model's signals (see :class:`SignalSummary`)."""
        from semidamp.analysis import SignalSummary

        outcome, integrated = self.outcome, self.solver.orders
        if orders is not None and orders > integrated:
            solver = CompiledShooting(rtol=self.solver.rtol, tolerance=self.solver.tolerance, orders=orders,
                                      max_iterations=self.solver.max_iterations)
            outcome = solver.run(self.system, self.outcome.periodic_state, self.outcome.periodic_mode)
            integrated = orders
        return SignalSummary.from_quadratures(self.system, outcome.quad, outcome.extremes, integrated,
                                              orders if orders is not None else integrated, self.report)

    def summary(self, orders: int = 8):
        from semidamp.analysis import damper_summary

        # kept per order and report: a solve's own checks ask for it, then its caller does
        key = (orders, id(self.report))
        cached = self.__dict__.setdefault("_summaries", {}).get(key)
        if cached is not None and cached[0] is self.report:
            return cached[1]
        signals = self.signal_summary(orders)
        summary = signals if "force" not in self.system.signal_names else damper_summary(signals, self.model)
        self._summaries[key] = (self.report, summary)
        return summary


def pack(model):
    """The compiled form of a model (raises :class:`NotCompilable` when there is none)."""
    try:
        return model.compiled()
    except AttributeError:
        raise NotCompilable(f"{type(model).__name__} has no compiled form.") from None
