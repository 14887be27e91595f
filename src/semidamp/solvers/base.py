"""Shared machinery of the periodic solvers: the outcome checks every solver applies, and
one period with SciPy's ``solve_ivp`` for the reference solvers."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, replace

import numpy as np

from semidamp.errors import ConvergenceError, InputError
from semidamp.models.base import AbstractModel
from semidamp.models.kernels import EVENT, FAIL
from semidamp.solution import PeriodicSolution, SolverReport, Trajectory

TWO_PI = 2.0 * np.pi

#: Integrators of scipy.integrate.solve_ivp a periodic solver may march with. The
#: multistep methods (BDF, LSODA) are not among them: these solvers restart at every
#: non-smooth point (a sqrt law's zero crossing), where a multistep method starts from
#: first order again, and LSODA's dense output does not reproduce its own step ends, so
#: SciPy cannot even locate the crossings with it.
INTEGRATORS = ("DOP853", "RK45", "Radau")
REFUSED_INTEGRATORS = {"BDF": "a multistep method restarts at first order at every sqrt-law crossing",
                       "LSODA": "its dense output does not reproduce its own step ends, so SciPy cannot locate "
                                "the crossings of dp = 0 where these solvers restart"}

#: Above this Jacobian magnitude (per rad) "auto" switches to the implicit Radau method.
#: It is high because near a sqrt-law zero crossing even Radau needs tiny steps (for
#: accuracy, not stability), and DOP853's dense output is far more accurate.
STIFF_THRESHOLD = 1e4

#: Largest h |lambda| an explicit step may take, so that its dense output stays accurate.
MAX_STEP_STIFFNESS = 1.0

#: A segment that starts on a switch reads it as crossed for this long (rad).
START_WINDOW = 1e-10

#: A converged solution passes its own checks when its energy identity closes to this
#: many times the integrator's tolerance (the cycle integrals are accurate to about rtol;
#: the identity's residual is far below it on every healthy solution and of order one on
#: a wrong one).
ENERGY_FACTOR = 100.0

#: The periodicity residual cannot be resolved much below the integrator's own error:
#: solver.tolerance must be at least this fraction of solver.rtol.
TOLERANCE_FLOOR = 0.1

def energy_limit(rtol: float) -> float:
    """The relative residual of the energy identity a solution at ``rtol`` may have."""
    return max(ENERGY_FACTOR * rtol, 1e-12)


def energy_closes(residual, dissipated, work, limit):
    """Whether the energy identity closes to ``limit`` with no energy generated (the energy
    checks of :meth:`AbstractPeriodicSolver.check`; on arrays, for a batch's rows)."""
    if np.ndim(residual) == 0 and np.ndim(dissipated) == 0 and np.ndim(work) == 0 and np.ndim(limit) == 0:
        return residual <= limit and dissipated >= -limit * max(abs(work), 1e-300)
    return (np.asarray(residual) <= limit) & (np.asarray(dissipated) >= -limit * np.maximum(np.abs(work), 1e-300))


#: The state scale is re-derived from the solution when the one the model guessed is off
#: by more than this factor (a nearly closing valve: the quasi-static guess is 1e10 too
#: large, and an absolute tolerance tied to it would be useless).
RESCALE_FACTOR = 10.0


@dataclass
class PeriodResult:
    """One integrated period: dense output pieces, end state and counters."""

    breakpoints: np.ndarray
    pieces: list
    z_end: np.ndarray
    nfev: int
    njev: int
    crossings: int
    modes: list | None = None
    mode_end: np.ndarray | None = None


@dataclass(frozen=True)
class AbstractPeriodicSolver(ABC):
    """Finds the periodic orbit x(psi + 2 pi) = x(psi) of a model.

    ``rtol`` is the integrator's relative tolerance (its absolute tolerance is ``rtol``
    times the model's state scale); ``tolerance`` the periodicity residual to reach,
    relative to the state scale. ``integrator="auto"`` picks DOP853 (an accurate
    8th-order dense output) unless the model is stiff, then Radau.

    A solution is reported converged only when it also passes its own checks: finite
    numbers, and for a damper the energy identity closed to ENERGY_FACTOR x rtol and no
    element generating energy; otherwise the report says what failed and what to change.
    ``max_events`` bounds the zero crossings and mode changes of one period.
    """

    rtol: float = 1e-10
    tolerance: float | None = None  # None: solver.rtol
    integrator: str = "auto"
    raise_on_failure: bool = True
    max_events: int = 10_000  # more crossings or mode changes in one period: it chatters

    def __post_init__(self) -> None:
        if self.tolerance is None:
            object.__setattr__(self, "tolerance", self.rtol)
        for name in ("rtol", "tolerance"):
            value = getattr(self, name)
            if isinstance(value, bool) or not (isinstance(value, int | float) and 1e-14 <= value < 1):
                raise InputError(f"solver.{name} = {value!r} must be a number in [1e-14, 1).")
        if self.newton and self.tolerance < TOLERANCE_FLOOR * self.rtol:
            raise InputError(
                f"solver.tolerance = {self.tolerance:g} is tighter than solver.rtol = {self.rtol:g} allows: the "
                f"periodicity of an orbit integrated to rtol can be resolved to about {TOLERANCE_FLOOR:g} x rtol. "
                f"Set solver.tolerance >= {TOLERANCE_FLOOR * self.rtol:g} (or leave it out: it defaults to "
                "solver.rtol), or tighten solver.rtol."
            )
        if self.integrator in REFUSED_INTEGRATORS:
            raise InputError(f"solver.integrator = '{self.integrator}' cannot be used by the periodic solvers: "
                             f"{REFUSED_INTEGRATORS[self.integrator]}. Allowed: auto, {', '.join(INTEGRATORS)}.")
        if self.integrator != "auto" and self.integrator not in INTEGRATORS:
            raise InputError(
                f"solver.integrator = '{self.integrator}' is unknown; allowed: auto, {', '.join(INTEGRATORS)}."
            )

    name: str = "abstract"
    #: Newton's method needs a map smooth in the start state: an adaptive integrator's
    #: map is so only to about its tolerance (marching needs no such smoothness).
    newton = True

    def solve(self, model: AbstractModel, x0: np.ndarray | None = None) -> PeriodicSolution:
        """The periodic solution from the model's guess or from the state ``x0`` at psi = 0.

        Raises :class:`ConvergenceError` (or :class:`InputError` when the solution leaves
        the model's valid range) unless ``raise_on_failure=False``.
        """
        if model.n_states == 0:
            report = SolverReport("memoryless", True, 0, 0.0, self.tolerance, 0, 0,
                                  "memoryless model: the force follows the input directly", rtol=self.rtol)
            return PeriodicSolution(model, None, report)
        if x0 is not None:
            x0 = np.asarray(x0, dtype=float)
            if x0.shape != (model.n_states,):
                raise InputError(f"x0 must have {model.n_states} values ({', '.join(model.state_names)}), "
                                 f"got shape {x0.shape}.")
        return self.finish(model, self._solve(model, x0), x0)

    def finish(self, model: AbstractModel, solution: PeriodicSolution, x0: np.ndarray | None = None
               ) -> PeriodicSolution:
        """What :meth:`solve` does after the first solve: solve again on a rescaled model where
        the pressure scale was far off, check the solution, raise unless asked not to. A batch
        of first solves (:mod:`semidamp.solvers.batch`) ends here too, so its results are the
        ones of :meth:`solve`."""
        for _ in range(3):
            rescaled = model.rescaled(solution, RESCALE_FACTOR) if solution.report.converged and hasattr(
                model, "rescaled") else None
            if rescaled is None:
                break
            model = rescaled
            solution = self._solve(model, x0)
        if solution.report.rtol != float(self.rtol):  # a new report would drop the summary kept for it
            solution.report = replace(solution.report, rtol=float(self.rtol))
        if solution.report.converged:
            failure = self.check(solution)
            if failure:
                solution.report = replace(solution.report, converged=False, status="not-converged", message=failure)
        if not solution.report.converged and self.raise_on_failure:
            if solution.report.status == "invalid-input":
                raise InputError(solution.report.message)
            raise ConvergenceError(solution.report.message, solution.report)
        return solution

    def check(self, solution: PeriodicSolution) -> str:
        """'' when the solution passes its own checks, else what failed and what to change."""
        if not hasattr(solution.model, "excitation"):
            return ""
        summary = solution.summary()
        if not summary.finite():
            return ("the periodic solution holds non-finite numbers: the case is outside what the model can "
                    "represent. Check the valve's opening and the fluid's compressibility.")
        limit = energy_limit(self.rtol)
        residual = summary.energy.get("relative_residual")
        if residual is None:  # a model without energy terms
            return ""
        if residual > limit:
            return (f"the energy identity of the solution does not close: relative residual {residual:.2e} > "
                    f"{limit:.1e} ({ENERGY_FACTOR:g} x solver.rtol): the orbit is not accurate (a nearly closing "
                    "valve or an extreme stiffness). Tighten solver.rtol, or use solver.method = 'compiled'.")
        dissipated = summary.energy["dissipated"]
        if not energy_closes(residual, dissipated, summary.work_per_cycle, limit):
            return (f"the solution's restrictors generate energy ({dissipated:.4g} J per cycle): it is not "
                    "accurate. Tighten solver.rtol.")
        return ""

    @abstractmethod
    def _solve(self, model: AbstractModel, x0: np.ndarray | None = None) -> PeriodicSolution:
        """The numerics; returns a solution whose report says whether it converged."""

    def choose_integrator(self, model: AbstractModel) -> str:
        if self.integrator != "auto":
            return self.integrator
        return "Radau" if model.stiffness() > STIFF_THRESHOLD else "DOP853"

    @staticmethod
    def _settle(model, kinds, psi, z, mode) -> None:
        """Apply the transitions of EVENT switches at or below zero at (psi, z), a bounded
        number of times (a start on a switching surface, a transition that lands on another)."""
        for _ in range(8):
            g = model.switches(psi, z, mode)
            again = [j for j, kind in enumerate(kinds) if kind == EVENT and g[j] <= 0.0]
            if not again:
                break
            model.transition(again[0], psi, z, mode)

    @staticmethod
    def _dip_below_a_floor(model, sol, ts, kinds, mode, n) -> tuple[int, float] | None:
        """(switch, azimuth) where a FAIL switch first falls to zero inside a step whose ends
        are above it, or None: solve_ivp's events see a sign change between step ends only,
        and a chamber of a liquid without air can dip below zero absolute and back within one
        step (measured: shooting and marching at rtol 1e-6 reported a converged orbit through
        negative pressure on a plain two-chamber damper, 5 MPa charge, moved by two harmonics,
        whose chamber 1 meets the floor at 170.78 deg). Looked for at a quarter, half and three
        quarters of each step on its dense output, as the compiled integrators look at its
        middle and its lowest point."""
        from scipy.optimize import brentq

        fails = [k for k, kind in enumerate(kinds) if kind == FAIL]
        if not fails:
            return None

        def floor(k, psi):
            return float(model.switches(psi, sol(psi)[:n], mode)[k])

        for start, end in zip(ts[:-1], ts[1:], strict=True):
            for fraction in (0.25, 0.5, 0.75):
                psi = start + fraction * (end - start)
                g = model.switches(psi, sol(psi)[:n], mode)
                for k in fails:
                    if g[k] <= 0.0 and floor(k, start) > 0.0:
                        return k, brentq(lambda t, k=k: floor(k, t), start, psi, xtol=1e-12)
        return None

    def integrate_period(self, model, fun, x0, atol, method, jac=None, mode0=None) -> PeriodResult:
        """One period [0, 2 pi] with solve_ivp, restarted at every zero crossing of the
        model's ``crossing_states``, at every crossing of its switches and at every one of
        its ``kinks``; an EVENT switch applies the model's transition, a FAIL switch raises.

        ``fun(psi, z, mode)`` is the right-hand side in a mode. Where dp crosses zero the
        sqrt law makes the solution C^1 but not C^2; a step that straddles the crossing can
        pass the error test while its dense output is far off. Stopping exactly at the
        crossing and restarting there keeps the non-smooth point on a step boundary, where
        the step control sees it.
        """
        from scipy.integrate import solve_ivp  # here: the compiled path never needs scipy.integrate

        stiffness = model.stiffness()
        kwargs = {}
        if method in ("DOP853", "RK45") and stiffness > 0:
            # An explicit step near its stability limit (h |lambda| ~ 4) still ends
            # accurately, but its dense output does not: keep h |lambda| <= 1.
            kwargs["max_step"] = MAX_STEP_STIFFNESS / stiffness
        watched = tuple(model.crossing_states)
        kinds = tuple(model.switch_kinds())
        n = model.n_states
        kinks = np.asarray(model.kinks(), dtype=float)
        stops = list(np.unique(kinks[(kinks > 0.0) & (kinks < TWO_PI)])) + [TWO_PI]
        t0, z = 0.0, np.array(x0, dtype=float)
        mode = np.array(model.initial_mode() if mode0 is None else mode0, dtype=np.int64)
        if EVENT in kinds:
            # a start beyond an EVENT switch (a seated poppet with more than its preload on it)
            # changes mode there, as the compiled integrators do: no crossing would show it to
            # the events, and the period ran on in the wrong mode (measured: from the guess of a
            # damper whose poppet must lift at once, chamber 2 fell to the floor at 0.70 deg)
            self._settle(model, kinds, t0, z, mode)
        directions = {i: self._direction_after(lambda t, y: fun(t, y, mode), t0, z, i) for i in watched}
        landed: dict[int, tuple[float, float]] = {}  # switch -> (side, direction), see _switch_event
        previous: dict[int, tuple[float, float]] = {}
        breakpoints: list[np.ndarray] = []
        pieces: list = []
        modes: list = []
        nfev = njev = crossings = 0
        result = None
        while True:
            while stops[0] <= t0:
                stops.pop(0)
            current = mode.copy()

            def rhs(t, y, current=current):
                return fun(t, y, current)

            events = [self._crossing_event(i, directions[i]) for i in watched]
            events += [self._switch_event(model, k, kind, current, n, landed.get(k), t0)
                       for k, kind in enumerate(kinds)]
            options = dict(kwargs)
            if jac is not None and method == "Radau":
                options["jac"] = lambda t, y, current=current: jac(t, y, current)
            result = solve_ivp(rhs, (t0, stops[0]), z, method=method, rtol=self.rtol, atol=atol,
                               dense_output=True, events=events or None, **options)
            nfev += result.nfev
            njev += result.njev
            if result.status == -1 or not np.all(np.isfinite(result.y[:, -1])):
                raise ConvergenceError(
                    f"the {method} integrator failed over one period: {result.message}. "
                    "Try a looser solver.rtol or another solver.integrator."
                )
            ts = np.asarray(result.sol.ts)
            dip = self._dip_below_a_floor(model, result.sol, ts, kinds, current, n)
            if dip is not None:
                raise InputError(model.switch_message(*dip))
            breakpoints.append(ts if not breakpoints else ts[1:])
            pieces.extend(result.sol.interpolants)
            modes.extend([current] * len(result.sol.interpolants))
            previous, landed = landed, {}
            if result.status != 1:
                if stops[0] >= TWO_PI:
                    break
                t0, z = stops[0], np.array(result.y[:, -1], dtype=float)
                directions = {i: directions[i] if z[i] == 0.0 else 0.0 for i in watched}
                continue
            k = next(j for j, te in enumerate(result.t_events) if len(te))
            t0 = float(result.t_events[k][0])
            z = np.array(result.y_events[k][0], dtype=float)
            crossings += 1
            if crossings > self.max_events:
                raise ConvergenceError(
                    f"more than {self.max_events} crossings or mode changes in one period: the solution "
                    "chatters. Check the valve law or loosen solver.rtol."
                )
            if k < len(watched):
                index = watched[k]
                sign_before = np.sign(result.y[index, 0]) or -directions[index]
                z[index] = 0.0
                directions = {i: self._direction_after(lambda t, y: fun(t, y, mode), t0, z, i) for i in watched}
                directions[index] = float(sign_before)  # the next crossing goes back
                continue
            switch = k - len(watched)
            kind = kinds[switch]
            if kind == FAIL:
                raise InputError(model.switch_message(switch, t0))
            if kind == EVENT:
                model.transition(switch, t0, z, mode)
                self._settle(model, kinds, t0, z, mode)
            else:
                # a LAND switch: the next segment starts on it, and only a crossing back (to the
                # side it came from) counts, not the same crossing found again at the start
                start = float(result.t[0])
                if previous.get(switch, (0.0, 0.0))[1] and t0 - start <= 2.0 * START_WINDOW:
                    # found again at once: the solution only grazed the switch and stays on
                    # the side it came from; the next crossing is the real one, either way
                    landed[switch] = (-previous[switch][0], 0.0)
                    continue
                just_before = t0 - 1e-6 * max(t0 - start, 1e-9)
                before = model.switches(just_before, result.sol(just_before)[:n], current)[switch]
                came_from = float(np.sign(before)) or previous.get(switch, (0.0, 0.0))[0]
                landed[switch] = (-came_from, came_from)
        return PeriodResult(np.concatenate(breakpoints), pieces, z_end=result.y[:, -1], nfev=nfev, njev=njev,
                            crossings=crossings, modes=modes if kinds else None, mode_end=mode)

    @staticmethod
    def _direction_after(fun, t0, z, index) -> float:
        """Direction of the next zero crossing of state ``index`` (0: either)."""
        if z[index] != 0.0:
            return 0.0
        slope = float(np.asarray(fun(t0, z))[index])
        return -float(np.sign(slope))

    @staticmethod
    def _crossing_event(index: int, direction: float):
        def event(t, z):
            return z[index]

        event.terminal = True
        event.direction = direction
        return event

    @staticmethod
    def _switch_event(model, k: int, kind: int, mode: np.ndarray, n: int, landed: tuple[float, float] | None,
                      start: float):
        """Switch ``k`` as a solve_ivp event. ``landed`` = (side, direction) when the segment
        starts on this switch: there it reads as on ``side`` (so the crossing just found is
        not found again) and only a crossing in ``direction`` counts (0: either)."""
        side, direction = landed or (0.0, 0.0)

        def event(t, z):
            if side and t - start <= START_WINDOW:
                return side
            return float(model.switches(t, z[:n], mode)[k])

        event.terminal = True
        # EVENT and FAIL switches fire going down; a LAND switch either way, or, on the
        # segment that starts on it, only back toward the side it came from
        event.direction = -1.0 if kind in (EVENT, FAIL) else direction
        return event

    @staticmethod
    def trajectory(period: PeriodResult, n_states: int) -> Trajectory:
        return Trajectory(period.breakpoints, period.pieces, n_states, period.modes)

