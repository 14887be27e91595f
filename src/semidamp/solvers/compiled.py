"""The fast path: the single-state damper packed into arrays and solved by compiled kernels.

:class:`CompiledShooting` covers the model, restrictors, activities and excitations of
semidamp with :mod:`semidamp.solvers.kernels` (Numba, cached on disk). It returns the
periodic state and the cycle summary (extremes, W_PC, energy terms, harmonics) without
storing a trajectory; a trajectory for plots or arbitrary azimuths is integrated from the
periodic state on demand. A restrictor network it cannot pack (a parallel group inside a
series) raises :class:`NotCompilable`, and ``solve`` then falls back to :class:`Shooting`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semidamp.activity import (
    ConstantActivity,
    MultiharmonicActivity,
    PiecewiseCubicActivity,
    SaturatedActivity,
    SingleHarmonicActivity,
)
from semidamp.analysis import Harmonics, Summary
from semidamp.errors import InputError
from semidamp.excitation import HarmonicMotion, MultiharmonicMotion, SampledMotion
from semidamp.models.single_state import SingleStateDamper
from semidamp.restrictors import (
    CircularOrifice,
    LaminarTurbulent,
    Parallel,
    PolynomialLaw,
    Pseudosection,
    RationalPolynomialLaw,
    ReliefValve,
    Series,
    SlotValve,
)
from semidamp.solution import PeriodicSolution, SolverReport
from semidamp.solvers import kernels
from semidamp.solvers.base import AbstractPeriodicSolver
from semidamp.solvers.marching import TimeMarching

TWO_PI = 2.0 * np.pi

#: How D1 and D2 of a quadratic-loss law scale with each parameter: (e1, e2) in
#: D1 ~ p^e1, D2 ~ p^e2 (slot: D2 = rho/(2 (C_D b x)^2), D1 = 12 eta l/(b x^3); orifice:
#: D2 ~ (C_D d^2)^-2, D1 = 128 eta l/(pi d^4)).
QUADRATIC_EXPONENTS = {
    SlotValve: {"opening": (-3.0, -2.0), "width": (-1.0, -2.0), "discharge_coefficient": (0.0, -2.0),
                "length": (1.0, 0.0)},
    CircularOrifice: {"diameter": (-4.0, -4.0), "discharge_coefficient": (0.0, -2.0), "length": (1.0, 0.0)},
    LaminarTurbulent: {"linear": (1.0, 0.0), "quadratic": (0.0, 1.0)},
}

STATUS_MESSAGES = {
    kernels.STEP_TOO_SMALL: "the step size fell below 1e-14 rad. Try a looser solver.rtol.",
    kernels.TOO_MANY_STEPS: "more than max_steps steps in one period. Try increasing `max_steps`.",
    kernels.NOT_FINITE: "the state became non-finite.",
}


class NotCompilable(InputError):
    """The model uses a construct the compiled kernels do not cover."""


@dataclass(frozen=True)
class PackedModel:
    """A single-state damper as the flat arrays of :mod:`semidamp.solvers.kernels`."""

    geo: np.ndarray
    exc_kind: int
    exc: np.ndarray
    act: np.ndarray
    elem: np.ndarray
    branch_start: np.ndarray
    terms: np.ndarray
    kinks: np.ndarray
    scale: float
    x_guess: float


def _pack_excitation(excitation) -> tuple[int, np.ndarray]:
    if isinstance(excitation, HarmonicMotion):
        return 0, np.array([0.0, 1.0, 0.0, excitation.amplitude])
    if isinstance(excitation, MultiharmonicMotion):
        n = len(excitation.cos)
        return 0, np.concatenate([[excitation.mean, n], excitation.cos, excitation.sin])
    if isinstance(excitation, SampledMotion):
        spline = excitation._spline
        n = spline.c.shape[1]
        return 1, np.concatenate([[n, spline.x[0]], spline.x, spline.c[0], spline.c[1], spline.c[2], spline.c[3]])
    raise NotCompilable(f"the compiled solver does not know the excitation {type(excitation).__name__}.")


def _pack_activity(valve) -> np.ndarray:
    activity = valve.activity
    lower, upper = -np.inf, np.inf
    if isinstance(activity, SaturatedActivity):
        lower, upper, activity = activity.lower, activity.upper, activity.inner
    own_reference = float(valve.restrictor.parameter(valve.parameter))
    ratio = valve.reference / own_reference
    head = [0.0, ratio, lower, upper]
    if isinstance(activity, ConstantActivity):
        return np.array(head + [activity.level])
    if isinstance(activity, PiecewiseCubicActivity):
        head[0] = 1.0
        n = len(activity.azimuth)
        return np.concatenate([head, [n], activity.azimuth, activity.perturbation])
    if isinstance(activity, MultiharmonicActivity):
        head[0] = 2.0
        n = len(activity.cos)
        return np.concatenate([head, [n], activity.cos, activity.sin])
    if isinstance(activity, SingleHarmonicActivity):
        # 1 + X cos(k psi + theta) = 1 + X cos(theta) cos(k psi) - X sin(theta) sin(k psi)
        head[0] = 2.0
        k = activity.order
        cos, sin = np.zeros(k), np.zeros(k)
        cos[k - 1] = activity.amplitude * np.cos(activity.offset)
        sin[k - 1] = -activity.amplitude * np.sin(activity.offset)
        return np.concatenate([head, [k], cos, sin])
    raise NotCompilable(f"the compiled solver does not know the activity {type(activity).__name__}.")


def _flatten(restrictor, kind) -> list:
    if isinstance(restrictor, kind):
        return _flatten(restrictor.first, kind) + _flatten(restrictor.second, kind)
    return [restrictor]


def _pack_network(restrictor, parameter: str, reference: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rows: list[list[float]] = []
    terms: list[float] = []
    starts = [0]
    for b, branch in enumerate(_flatten(restrictor, Parallel)):
        leaves = _flatten(branch, Series)
        for leaf in leaves:
            if isinstance(leaf, Parallel | Series):
                raise NotCompilable("the compiled solver packs parallel branches of series elements only.")
            active = parameter in leaf.parameters
            # with_parameter sets every leaf with this field to reference * p_bar: fold the
            # leaf's own reference into its coefficient so a single scale drives them all.
            rel = reference / float(getattr(leaf, parameter)) if active else 1.0
            if type(leaf) in QUADRATIC_EXPONENTS:
                e1, e2 = QUADRATIC_EXPONENTS[type(leaf)][parameter] if active else (0.0, 0.0)
                d1, d2 = float(leaf.d1), float(leaf.d2)
                rows.append([kernels.QUADRATIC, b, d1 * rel**e1, d2 * rel**e2, e1, e2, 0.0, 0.0])
            elif isinstance(leaf, Pseudosection):
                interp = leaf._interpolant
                n = interp.c.shape[1]
                offset = len(terms)
                terms.extend(np.concatenate([interp.x, interp.c[0], interp.c[1], interp.c[2], interp.c[3]]))
                control = float(leaf.control) * (rel if active else 1.0)
                rows.append([kernels.PSEUDOSECTION, b, control, 1.0 if active else 0.0, offset, n, 0.0, 0.0])
            elif isinstance(leaf, PolynomialLaw):
                if leaf.exponent == 0.0:
                    raise NotCompilable("a friction law has no flow function.")
                rows.append([kernels.POLYNOMIAL, b, leaf.coefficient * (rel if active else 1.0), leaf.exponent,
                             1.0 if active else 0.0, 0.0, 0.0, 0.0])
            elif isinstance(leaf, RationalPolynomialLaw):
                offset = len(terms)
                for d, k in zip(leaf.coefficients, leaf.exponents, strict=True):
                    terms.extend([d * leaf.scale * (rel if active else 1.0), k])
                rows.append([kernels.RATIONAL, b, offset, len(leaf.coefficients), 1.0 if active else 0.0,
                             0.0, 0.0, 0.0])
            elif isinstance(leaf, ReliefValve):
                if active or len(leaves) > 1:
                    raise NotCompilable("a relief valve must be its own, passive, parallel branch.")
                rows.append([kernels.RELIEF, b, leaf.max_area, leaf.crack_pressure, leaf.full_open_pressure,
                             leaf.discharge_coefficient * np.sqrt(2.0 / leaf.density), 0.0, 0.0])
            else:
                raise NotCompilable(f"the compiled solver does not know the restrictor {type(leaf).__name__}.")
        starts.append(len(rows))
    return np.array(rows, dtype=float), np.array(starts, dtype=np.int64), np.array(terms + [0.0], dtype=float)


def pack(model) -> PackedModel:
    """The arrays of the kernels for a :class:`SingleStateDamper` (raises NotCompilable)."""
    if not isinstance(model, SingleStateDamper):
        raise NotCompilable(f"the compiled solver covers SingleStateDamper, not {type(model).__name__}.")
    g, fl, valve = model.geometry, model.fluid, model.valve
    omega = model.angular_frequency
    geo = np.array([g.piston_area, g.chamber_volume, g.chamber_volume_2, fl.compressibility, omega,
                    1.0 / fl.compressibility, 1.0 / omega])
    exc_kind, exc = _pack_excitation(model.excitation)
    act = _pack_activity(valve)
    elem, starts, terms = _pack_network(valve.restrictor, valve.parameter, float(valve.restrictor.parameter(
        valve.parameter)))
    kinks = np.asarray(model.kinks(), dtype=float)
    kinks = np.unique(kinks[(kinks > 0.0) & (kinks < TWO_PI)])
    return PackedModel(geo, exc_kind, exc, act, elem, starts, terms, kinks, float(model.state_scale()[0]),
                       float(model.initial_state()[0]))


@dataclass
class CompiledOutcome:
    """The numbers one compiled solve returns."""

    periodic_state: float
    iterations: int
    residual: float
    nfev: int
    status: int
    monodromy: float
    quad: np.ndarray
    extremes: np.ndarray
    counters: np.ndarray  # accepted steps, rejected steps, crossing trials, extremum trials


@dataclass(frozen=True)
class CompiledShooting(AbstractPeriodicSolver):
    """Newton shooting with compiled DOP853 periods (see :mod:`semidamp.solvers.kernels`).

    Same tolerances as :class:`Shooting`; ``orders`` is the highest harmonic integrated.
    """

    max_iterations: int = 30
    max_steps: int = 1_000_000
    orders: int = 8
    name: str = "compiled"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.integrator not in ("auto", "DOP853"):
            raise InputError("the compiled solver integrates with DOP853; solver.integrator must be auto or DOP853.")

    def run(self, packed: PackedModel, orders: int | None = None, x0: float | None = None) -> CompiledOutcome:
        n = self.orders if orders is None else orders
        quad = np.zeros(2 * n + 6)
        extremes = np.zeros(4)
        info = np.zeros(7)
        counters = np.zeros(4, dtype=np.int64)
        kernels.solve_periodic(packed.x_guess if x0 is None else x0, self.rtol, self.rtol * packed.scale,
                               self.tolerance, packed.scale, packed.geo, packed.exc_kind, packed.exc, packed.act,
                               packed.elem, packed.branch_start, packed.terms, packed.kinks, n,
                               self.max_iterations, self.max_steps, quad, extremes, info, counters)
        extremes[0] %= TWO_PI
        extremes[2] %= TWO_PI
        return CompiledOutcome(float(info[0]), int(info[1]), float(info[2]), int(info[3]), int(info[4]),
                               float(info[5]), quad, extremes, counters)

    def report(self, outcome: CompiledOutcome) -> SolverReport:
        converged = outcome.status == kernels.OK and outcome.residual <= self.tolerance
        if converged:
            message = (f"converged in {outcome.iterations} Newton iterations: periodicity residual "
                       f"{outcome.residual:.2e} of the state scale")
        elif outcome.status != kernels.OK:
            message = f"the compiled integrator failed: {STATUS_MESSAGES[outcome.status]}"
        else:
            message = (f"not converged after {outcome.iterations} Newton iterations: periodicity residual "
                       f"{outcome.residual:.2e} > tolerance {self.tolerance:.1e}. Try increasing `max_iterations`.")
        return SolverReport(self.name, converged, outcome.iterations, outcome.residual, self.tolerance,
                            outcome.nfev, outcome.iterations, message, 0, "DOP853 (compiled)")

    def _solve(self, model) -> PeriodicSolution:
        return self.solve_packed(model, pack(model))

    def solve_packed(self, model, packed: PackedModel) -> PeriodicSolution:
        """Solve a model already packed by :func:`pack`."""
        outcome = self.run(packed)
        return CompiledSolution(model, self.report(outcome), packed, outcome, self.rtol)

    def sample(self, packed: PackedModel, x0: float, psi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """dp and d dp/dpsi of the orbit through dp(0) = x0 at sorted azimuths psi in [0, 2 pi]."""
        psi = np.asarray(psi, dtype=float)
        stops = np.unique(np.concatenate([packed.kinks, psi[(psi > 0.0) & (psi < TWO_PI)], [TWO_PI]]))
        x = np.full(psi.size, np.nan)
        dx = np.full(psi.size, np.nan)
        kernels.integrate(x0, 0.0, 1e-2, self.rtol, self.rtol * packed.scale, 1e-12 * packed.scale, packed.geo,
                          packed.exc_kind, packed.exc, packed.act, packed.elem, packed.branch_start, packed.terms,
                          stops, False, 0, self.max_steps, np.zeros(6), np.zeros(4), psi, x, dx,
                          np.zeros(4, dtype=np.int64))
        if psi.size and psi[-1] == TWO_PI:
            x[-1], dx[-1] = x[0], dx[0]  # the orbit is periodic: close it exactly
        return x, dx


def summary_from(outcome: CompiledOutcome, orders: int, report: SolverReport) -> Summary:
    """The cycle summary of a compiled solve, in the conventions of :mod:`semidamp.analysis`."""
    q = outcome.quad
    k = np.arange(orders + 1)
    cos = q[: orders + 1] / np.pi
    sin = q[orders + 1 : 2 * orders + 2] / np.pi
    cos[0] /= 2.0
    sin[0] = 0.0
    base = 2 * orders + 2
    work, dissipated, stored = float(q[base]), float(q[base + 1]), float(q[base + 2])
    psi_max, f_max, psi_min, f_min = outcome.extremes
    energy = {
        "dissipated": dissipated,
        "stored": stored,
        "work_per_cycle": work,
        "relative_residual": abs(work - dissipated - stored) / max(abs(work), 1e-300),
    }
    return Summary(
        peak_force=float(max(abs(f_max), abs(f_min))),
        max_force=float(f_max),
        min_force=float(f_min),
        azimuth_max_deg=float(np.degrees(psi_max)),
        azimuth_min_deg=float(np.degrees(psi_min)),
        work_per_cycle=work,
        energy=energy,
        flow_balance_residual=None,
        harmonics=Harmonics(k, cos, sin),
        solver=report,
    )


class CompiledSolution(PeriodicSolution):
    """A periodic solution found by the compiled solver.

    Holds the periodic state and the kernel's cycle integrals; the dense trajectory (for
    outputs at arbitrary azimuths) is integrated from the periodic state, one period with
    SciPy's DOP853, on first use.
    """

    def __init__(self, model, report: SolverReport, packed: PackedModel, outcome: CompiledOutcome,
                 rtol: float) -> None:
        super().__init__(model, None, report, self._integrate_trajectory)
        self.packed = packed
        self.outcome = outcome
        self.rtol = rtol

    @property
    def periodic_state(self) -> np.ndarray:
        return np.array([self.outcome.periodic_state])

    def _integrate_trajectory(self):
        if not self.report.converged:
            return None
        marching = TimeMarching(rtol=self.rtol, tolerance=max(self.report.tolerance, 1e-12), max_periods=1,
                                raise_on_failure=False)
        return marching.solve_from(self.model, self.periodic_state).trajectory

    def summary(self, orders: int = 8) -> Summary:
        integrated = (self.outcome.quad.size - 6) // 2
        if orders <= integrated:
            full = summary_from(self.outcome, integrated, self.report)
            h = full.harmonics
            full.harmonics = Harmonics(h.order[: orders + 1], h.cos[: orders + 1], h.sin[: orders + 1])
            return full
        solver = CompiledShooting(rtol=self.rtol, tolerance=self.report.tolerance, orders=orders)
        return summary_from(solver.run(self.packed, orders, x0=self.outcome.periodic_state), orders, self.report)

    def grid(self, points: int = 361, endpoint: bool = True) -> dict[str, np.ndarray]:
        psi = np.linspace(0.0, TWO_PI, points, endpoint=endpoint)
        x, dx = CompiledShooting(rtol=self.rtol).sample(self.packed, self.outcome.periodic_state, psi)
        return self.model.outputs(psi, x[np.newaxis], dx[np.newaxis])
