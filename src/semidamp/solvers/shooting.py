"""Shooting: Newton's method on the one-period map with the variational equation.

Find x0 with G(x0) = phi(x0) - x0 = 0, phi the map over one period. Its exact
derivative is the monodromy matrix M = dphi/dx0, integrated alongside the state from
dM/dpsi = J(psi, x) M, M(0) = I; the Newton step solves (M - I) dx = -G.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from semidamp.errors import ConvergenceError, InputError
from semidamp.models.base import AbstractDamperModel
from semidamp.solution import PeriodicSolution, SolverReport
from semidamp.solvers.base import AbstractPeriodicSolver


@dataclass(frozen=True)
class Shooting(AbstractPeriodicSolver):
    """Newton shooting from the model's quasi-static guess.

    Converges in 2-3 iterations on the paper's cases (the map is strongly contracting);
    a failure to reach ``tolerance`` in ``max_iterations`` is reported, never hidden.
    """

    max_iterations: int = 30
    name: str = "shooting"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise InputError(f"solver.max_iterations = {self.max_iterations!r} must be an integer >= 1.")

    def _solve(self, model: AbstractDamperModel) -> PeriodicSolution:
        n = model.n_states
        method = self.choose_integrator(model)
        scale = model.state_scale()
        atol = np.concatenate([self.rtol * scale, np.full(n * n, self.rtol)])

        def augmented(psi, z):
            x = z[:n]
            m = z[n:].reshape(n, n)
            dx = model.rhs(psi, x)
            dm = model.jacobian(psi, x) @ m
            return np.concatenate([dx, dm.ravel()])

        def augmented_jac(psi, z):
            # Block-diagonal approximation: enough for the implicit integrator's Newton.
            jx = model.jacobian(psi, z[:n])
            return np.kron(np.eye(n + 1), jx)

        x = model.initial_state().astype(float)
        nfev = njev = 0
        residual = np.inf
        result = None
        iteration = 0
        try:
            while iteration < self.max_iterations:
                iteration += 1
                z0 = np.concatenate([x, np.eye(n).ravel()])
                result = self.integrate_period(model, augmented, z0, atol, method, jac=augmented_jac)
                nfev += result.nfev
                njev += result.njev
                x_end = result.z_end[:n]
                monodromy = result.z_end[n:].reshape(n, n)
                g = x_end - x
                residual = float(np.max(np.abs(g) / scale))
                if residual <= self.tolerance:
                    break
                try:
                    step = np.linalg.solve(monodromy - np.eye(n), -g)
                except np.linalg.LinAlgError:
                    raise ConvergenceError(
                        "the monodromy matrix has an eigenvalue 1: the orbit is not isolated. "
                        "Use the marching solver."
                    ) from None
                # Limit the step to the state scale: far from the orbit Newton can overshoot.
                limit = np.max(np.abs(step) / scale)
                x = x + (step if limit <= 1.0 else step / limit)
        except ConvergenceError as exc:
            report = SolverReport(self.name, False, iteration, residual, self.tolerance, nfev,
                                  iteration, str(exc), njev, method)
            return PeriodicSolution(model, None, report)
        converged = residual <= self.tolerance
        message = (
            f"converged in {iteration} Newton iterations: periodicity residual {residual:.2e} of the state scale"
            if converged
            else f"not converged after {iteration} Newton iterations: periodicity residual "
            f"{residual:.2e} > tolerance {self.tolerance:.1e}. Try increasing `max_iterations` "
            "or use the marching solver."
        )
        report = SolverReport(self.name, converged, iteration, residual, self.tolerance, nfev,
                              iteration, message, njev, method)
        return PeriodicSolution(model, self.trajectory(result, n), report)
