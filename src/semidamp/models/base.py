"""The general damper state-space form (paper Eqs. 17-18).

``dx/dt = f(x, psi; p_V,S, p_V,A(psi))``, ``r = g(x, psi; ...)``, x in R^N_D. Models
are written with the azimuth psi (rad) as independent variable, so one period is
[0, 2 pi] whatever the frequency: ``dx/dpsi = f / Omega``. Solvers only see this
interface, so models with more states (two chambers, valve actuator, a damper in a
structure) fit without changing them.
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from semidamp.excitation import AbstractExcitation

#: Units of every output a model may report (SI).
OUTPUT_UNITS = {
    "azimuth": "rad",
    "displacement": "m",
    "velocity": "m/s",
    "valve_parameter": "",
    "pressure_difference": "Pa",
    "force": "N",
    "flow_piston": "m^3/s",
    "flow_valve": "m^3/s",
    "flow_compressibility": "m^3/s",
}


class AbstractDamperModel(ABC):
    """A damper model driven by a periodic piston motion."""

    #: Names of the states, in order; empty for a memoryless model.
    state_names: tuple[str, ...] = ()
    #: Indices of states whose zero crossings are non-smooth points of the solution
    #: (a sqrt flow law); solvers stop and restart there.
    crossing_states: tuple[int, ...] = ()
    excitation: AbstractExcitation

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    def angular_frequency(self) -> float:
        return self.excitation.angular_frequency

    @abstractmethod
    def rhs(self, psi: float | np.ndarray, x: np.ndarray) -> np.ndarray:
        """dx/dpsi (state units per rad), shape of ``x``; broadcasts over a trailing axis."""

    @abstractmethod
    def jacobian(self, psi: float, x: np.ndarray) -> np.ndarray:
        """d(dx/dpsi)/dx as an (N_D, N_D) array, finite everywhere."""

    @abstractmethod
    def outputs(
        self, psi: np.ndarray, x: np.ndarray | None, dxdpsi: np.ndarray | None = None
    ) -> dict[str, np.ndarray]:
        """Derived outputs at azimuths psi (Eq. 18 and the flow balance of Sec. V.B).

        ``x`` has shape (N_D, len(psi)); ``dxdpsi`` is the derivative of the solution
        itself (not of the model), so flows computed from it expose solver error.
        Must contain at least ``force``, ``displacement`` and ``velocity``.
        """

    @abstractmethod
    def initial_state(self) -> np.ndarray:
        """A guess of the periodic state at psi = 0 (e.g. the quasi-static solution)."""

    @abstractmethod
    def state_scale(self) -> np.ndarray:
        """Typical magnitude of each state over a period, for absolute tolerances."""

    def stiffness(self) -> float:
        """Largest |eigenvalue| of the Jacobian (per rad) expected away from singular points."""
        return 0.0

    def energy_terms(self, outputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Powers (W) whose cycle integrals add up to the work per cycle."""
        return {}

    def kinks(self) -> np.ndarray:
        """Azimuths (rad) in (0, 2 pi) where the inputs are not smooth (e.g. the knots of a
        piecewise activity). Solvers end a step there, since an embedded error estimate
        is unreliable across a jump in a low derivative; quadrature splits there too."""
        return np.empty(0)
