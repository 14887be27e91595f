"""Shooting: Newton's method on the one-period map.

Find x0 with G(x0) = phi(x0) - x0 = 0, phi the map over one period. Its derivative is
the monodromy matrix M = dphi/dx0, integrated alongside the state from dM/dpsi = J M,
M(0) = I, for a smooth model; for a hybrid model (poppets, actuator stops) it is taken by
differences of the map. The Newton step solves (M - I) dx = -G, with the model's
invariants C dx = -r appended where a conserved quantity makes M - I singular; the period's
end is moved back to the invariants' values at its start (the integrator's drift off them)
and M made to keep them, as the flow does.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semidamp.errors import ConvergenceError, InputError
from semidamp.models.base import AbstractModel
from semidamp.models.kernels import EVENT, FAIL
from semidamp.solution import PeriodicSolution, SolverReport, floquet_multipliers
from semidamp.solvers.base import AbstractPeriodicSolver
from semidamp.text import counted


def held_states(monodromy: np.ndarray, scale: np.ndarray, tol: float) -> np.ndarray:
    """The states a mode held over the period (a seated or stopped poppet's lift, a saturated
    actuator): their monodromy row is e_i within ``tol`` (scaled). See
    :func:`semidamp.solvers.periodic.held_state`."""
    off = np.abs(monodromy - np.eye(scale.size)) * scale[None, :] / scale[:, None]
    return np.all(off <= tol, axis=1)


def held_by_mode(model, psi: float, x: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """The states the mode holds at (psi, x): zero derivative that no state changes (a seated
    poppet's lift, an actuator at a stop). They are no unknowns of the period's start even
    where the mode changes inside the period. See :func:`semidamp.solvers.periodic.held_by_mode`."""
    rate = np.asarray(model.rhs_in_mode(psi, x, mode), dtype=float)
    jacobian = np.asarray(model.jacobian_in_mode(psi, x, mode), dtype=float)
    return (rate == 0.0) & np.all(jacobian == 0.0, axis=1)


def _changes_mode(result, mode: np.ndarray) -> bool:
    """Whether a period integrated from ``mode`` changed mode anywhere (its variational
    equation then misses the saltations)."""
    if result.mode_end is not None and not np.array_equal(result.mode_end, mode):
        return True
    return any(not np.array_equal(m, mode) for m in (result.modes or ()))


def newton_step(monodromy, gap, residual, gradient, scale, invariant_scale, held=None) -> np.ndarray:
    """(M - I) dx = -G and C dx = -r in scaled variables, by least squares; the ``held``
    states (a mode holds them) are not unknowns: their step is 0."""
    n = gap.size
    free = np.ones(n, dtype=bool) if held is None else ~np.asarray(held, dtype=bool)
    system = (monodromy - np.eye(n)) * scale[None, :] / scale[:, None]
    rhs = -gap / scale
    if residual.size:
        system = np.vstack([system, gradient * scale[None, :] / invariant_scale[:, None]])
        rhs = np.concatenate([rhs, -residual / invariant_scale])
    step = np.zeros(n)
    step[free] = np.linalg.lstsq(system[:, free], rhs, rcond=None)[0] * scale[free]
    return step


def beyond_domain(model: AbstractModel, psi: float, x: np.ndarray, mode: np.ndarray) -> int | None:
    """The first FAIL switch of ``model`` at or below zero at (psi, x, mode): x is outside the
    model's domain (a chamber below its pressure floor, ...), where no crossing would show it;
    or None (the compiled solver's :func:`semidamp.solvers.periodic.outside`)."""
    kinds = model.switch_kinds()
    if FAIL not in kinds:
        return None
    g = model.switches(psi, x, mode)
    for k, kind in enumerate(kinds):
        if kind == FAIL and not g[k] > 0.0:
            return k
    return None


#: Halvings of a Newton step that would leave the model's domain (see :func:`beyond_domain`).
MAX_HALVINGS = 30


def step_inside(model: AbstractModel, x: np.ndarray, step: np.ndarray, mode: np.ndarray) -> np.ndarray:
    """x + step, the step halved until the state at psi = 0 stays inside the model's domain
    (or MAX_HALVINGS times: the next period's start then says which switch it is beyond)."""
    new = x + step
    for _ in range(MAX_HALVINGS):
        if beyond_domain(model, 0.0, new, mode) is None:
            break
        step = 0.5 * step
        new = x + step
    return new


def keep_invariants(monodromy, start_gradient, end_gradient, scale, invariant_scale) -> np.ndarray:
    """M with the least change (in scaled variables) that keeps the invariants exactly,
    C1 M = C0 (their gradients at the period's end and start): the flow keeps them, so the
    exact M does. See :func:`semidamp.solvers.periodic.conserve_invariants`; measured here on
    the two-chamber damper on the blade at rtol 1e-8, the multiplier along the family of
    orbits (exactly 1) came out 7.9e-5 from 1 as integrated, 9e-7 kept."""
    c0 = start_gradient * scale[None, :] / invariant_scale[:, None]
    c1 = end_gradient * scale[None, :] / invariant_scale[:, None]
    scaled = monodromy * scale[None, :] / scale[:, None]
    correction = c1.T @ np.linalg.lstsq(c1 @ c1.T, c0 - c1 @ scaled, rcond=None)[0]
    return (scaled + correction) * scale[:, None] / scale[None, :]


def project_onto_invariants(x, drift, gradient, scale, invariant_scale) -> np.ndarray:
    """The period's end x moved, by the least change in scaled variables, back to the
    invariants' values at the period's start (``drift`` how far it is off them, ``gradient``
    their gradient at x): the flow keeps them and the integrator drifts off them by its
    error, a drift no Newton step can remove from the periodicity gap (C (M - I) = 0; the
    start's own distance from the orbit's values is the invariant rows' to remove). Measured
    on the two-chamber damper on the blade: without it, Newton stopped at a gap of 3.6e-7 of
    the scale at rtol = tolerance = 1e-8, after 30 iterations."""
    c = gradient * scale[None, :] / invariant_scale[:, None]
    shift = c.T @ np.linalg.lstsq(c @ c.T, drift / invariant_scale, rcond=None)[0]
    return x - shift * scale


@dataclass(frozen=True)
class Shooting(AbstractPeriodicSolver):
    """Newton shooting from the model's quasi-static guess (or a given state).

    Converges in 2-3 iterations on the paper's cases (the map is strongly contracting);
    a failure to reach ``tolerance`` in ``max_iterations`` is reported, never hidden.
    """

    max_iterations: int = 30
    name: str = "shooting"

    def __post_init__(self) -> None:
        super().__post_init__()
        if isinstance(self.max_iterations, bool) or not (isinstance(self.max_iterations, int)
                                                         and self.max_iterations >= 1):
            raise InputError(f"solver.max_iterations = {self.max_iterations!r} must be an integer >= 1.")

    def monodromy_by_differences(self, model, x, mode, atol, method, base) -> tuple[np.ndarray, int]:
        """M by forward differences of the period map (hybrid models), and the evaluations."""
        scale = model.state_scale()
        n = x.size
        monodromy = np.empty((n, n))
        nfev = 0
        for j in range(n):
            h = 1e-6 * max(abs(x[j]), scale[j])
            shifted = x.copy()
            shifted[j] += h
            result = self.integrate_period(model, model.rhs_in_mode, shifted, atol, method, mode0=mode.copy())
            monodromy[:, j] = (result.z_end - base) / h
            nfev += result.nfev
        return monodromy, nfev

    def _solve(self, model: AbstractModel, x0: np.ndarray | None = None) -> PeriodicSolution:
        n = model.n_states
        method = self.choose_integrator(model)
        scale = model.state_scale()
        hybrid = EVENT in model.switch_kinds()
        atol = self.rtol * scale
        atol_augmented = np.concatenate([atol, np.full(n * n, self.rtol)])
        # A hybrid model's monodromy matrix comes from the variational equation while its periods
        # change no mode (a damper's layout has EVENT switches for parts it may not have, or whose
        # poppets stay seated), else from differences of the period map, which reach only about
        # rtol / 1e-6 (measured: on a blade with chambers near 10 kPa Newton then stalled at
        # 1e-7 for 30 iterations at rtol 1e-8, where the compiled solvers converge in 3)
        variational = True

        def augmented(psi, z, mode):
            x = z[:n]
            m = z[n:].reshape(n, n)
            dx = model.rhs_in_mode(psi, x, mode)
            dm = model.jacobian_in_mode(psi, x, mode) @ m
            return np.concatenate([dx, dm.ravel()])

        def augmented_jac(psi, z, mode):
            # Block-diagonal approximation: enough for the implicit integrator's Newton.
            return np.kron(np.eye(n + 1), model.jacobian_in_mode(psi, z[:n], mode))

        x = (model.initial_state() if x0 is None else np.asarray(x0)).astype(float)
        mode = model.initial_mode()
        nfev = njev = 0
        residual = np.inf
        result = None
        monodromy = None
        iteration = 0
        try:
            while iteration < self.max_iterations:
                beyond = beyond_domain(model, 0.0, x, mode)
                if beyond is not None:
                    raise InputError(model.switch_message(beyond, 0.0))
                iteration += 1
                if variational:
                    z0 = np.concatenate([x, np.eye(n).ravel()])
                    result = self.integrate_period(model, augmented, z0, atol_augmented, method, jac=augmented_jac,
                                                   mode0=mode.copy())
                    x_end = result.z_end[:n]
                    monodromy = result.z_end[n:].reshape(n, n)
                    variational = not (hybrid and _changes_mode(result, mode))
                    if not variational:  # its periods change mode: differences from here on
                        monodromy, evals = self.monodromy_by_differences(model, x, mode, atol, method, x_end)
                        nfev += evals
                else:
                    result = self.integrate_period(model, model.rhs_in_mode, x, atol, method, mode0=mode.copy())
                    x_end = result.z_end[:n]
                    monodromy, evals = self.monodromy_by_differences(model, x, mode, atol, method, x_end)
                    nfev += evals
                nfev += result.nfev
                njev += result.njev
                invariants = model.invariants(0.0, x, mode)
                gradient = model.invariant_gradient(0.0, x, mode) if invariants.size else np.empty((0, n))
                if invariants.size:  # the flow keeps them: so do the period's end and its monodromy
                    mode_end = mode if result.mode_end is None else result.mode_end
                    end_gradient = model.invariant_gradient(2.0 * np.pi, x_end, mode_end)
                    drift = model.invariants(2.0 * np.pi, x_end, mode_end) - invariants
                    x_end = project_onto_invariants(x_end, drift, end_gradient, scale, model.invariant_scale())
                    monodromy = keep_invariants(monodromy, gradient, end_gradient, scale, model.invariant_scale())
                g = x_end - x
                residual = float(np.max(np.abs(g) / scale))
                if invariants.size:
                    residual = max(residual, float(np.max(np.abs(invariants) / model.invariant_scale())))
                if residual <= self.tolerance:
                    break
                # differences of the period map give a held state's row to rounding only
                held = held_states(monodromy, scale, 1e-12 if variational else 1e-6)
                if hybrid:
                    held |= held_by_mode(model, 0.0, x, mode)
                step = newton_step(monodromy, g, invariants, gradient, scale, model.invariant_scale(), held)
                # Limit the step to the state scale: far from the orbit Newton can overshoot.
                limit = np.max(np.abs(step) / scale)
                if result.mode_end is not None:
                    mode = result.mode_end.copy()
                x = step_inside(model, x, step if limit <= 1.0 else step / limit, mode)
                if hybrid:  # what the end's mode holds takes the end's value, the one that mode gave it
                    kept = held_by_mode(model, 0.0, x, mode)
                    x[kept] = x_end[kept]
        except ConvergenceError as exc:
            report = SolverReport(self.name, False, iteration, residual, self.tolerance, nfev,
                                  iteration, str(exc), njev, method, status="not-converged")
            return PeriodicSolution(model, None, report)
        converged = residual <= self.tolerance
        message = (
            f"converged in {counted(iteration, 'Newton iteration')}: periodicity residual {residual:.2e} of the "
            "state scale"
            if converged
            else f"not converged after {counted(iteration, 'Newton iteration')}: periodicity residual "
            f"{residual:.2e} > solver.tolerance = {self.tolerance:.1e}. Raise solver.max_iterations, loosen "
            "solver.tolerance or use the marching solver."
        )
        report = SolverReport(self.name, converged, iteration, residual, self.tolerance, nfev,
                              iteration, message, njev, method, status="ok" if converged else "not-converged",
                              monodromy=tuple(map(tuple, monodromy)),
                              floquet_multipliers=floquet_multipliers(monodromy), events=result.crossings)
        return PeriodicSolution(model, self.trajectory(result, n), report)
