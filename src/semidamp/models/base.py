"""The general state-space form solvers see (paper Eqs. 17-18), and the damper on top of it.

``dx/dpsi = f(psi, x; mode)``, ``r = g(psi, x; mode)``, x in R^N, periodic in the azimuth
psi with period 2 pi, ``mode`` the discrete state of hybrid parts (a poppet seated or
free). Models are written with psi (rad) as independent variable, so one period is
[0, 2 pi] whatever the frequency: ``dx/dpsi = (dx/dt) / Omega``. Solvers only see this
interface: a model that is not a damper (a forced oscillator, a blade) needs nothing
else; see :class:`KernelModel` for one written as compiled kernels.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod

import numpy as np

from semidamp.errors import InputError
from semidamp.excitation import AbstractExcitation

#: Units of every output a damper model may report (SI).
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
    "flow_relief": "m^3/s",
    "flow_leakage": "m^3/s",
    "flow_check": "m^3/s",
    "pressure_1": "Pa",
    "pressure_2": "Pa",
    "lift_a": "m",
    "lift_b": "m",
    "opening_command": "",
    "opening": "",
    "mass": "kg",
    "friction_force": "N",
}


class AbstractModel(ABC):
    """A periodic vector field dx/dpsi = f(psi, x), psi in [0, 2 pi)."""

    #: Names of the states, in order; empty for a memoryless model.
    state_names: tuple[str, ...] = ()
    #: Indices of states whose zero crossings are non-smooth points of the solution
    #: (a sqrt flow law); the SciPy solvers stop and restart there.
    crossing_states: tuple[int, ...] = ()

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    @property
    @abstractmethod
    def angular_frequency(self) -> float:
        """Omega = dpsi/dt in rad/s."""

    @abstractmethod
    def rhs(self, psi: float | np.ndarray, x: np.ndarray) -> np.ndarray:
        """dx/dpsi (state units per rad), shape of ``x``; broadcasts over a trailing axis."""

    def jacobian(self, psi: float, x: np.ndarray) -> np.ndarray:
        """d(dx/dpsi)/dx as an (N, N) array; central differences unless a model knows better."""
        x = np.asarray(x, dtype=float)
        scale = self.state_scale()
        jac = np.empty((x.size, x.size))
        for j in range(x.size):
            h = 1e-7 * max(abs(x[j]), scale[j])
            up, down = x.copy(), x.copy()
            up[j] += h
            down[j] -= h
            jac[:, j] = (np.asarray(self.rhs(psi, up)) - np.asarray(self.rhs(psi, down))) / (2.0 * h)
        return jac

    @abstractmethod
    def outputs(self, psi: np.ndarray, x: np.ndarray | None, dxdpsi: np.ndarray | None = None,
                modes: np.ndarray | None = None) -> dict[str, np.ndarray]:
        """Derived outputs at azimuths psi (Eq. 18): any names the model chooses, each an
        array like psi. ``x`` has shape (N, len(psi)); ``dxdpsi`` is the derivative of
        the solution itself (not of the model), so outputs computed from it expose solver
        error; ``modes`` (n_modes, len(psi)) the discrete states there."""

    @abstractmethod
    def initial_state(self) -> np.ndarray:
        """A guess of the periodic state at psi = 0."""

    @abstractmethod
    def state_scale(self) -> np.ndarray:
        """Typical magnitude of each state over a period, for absolute tolerances."""

    def stiffness(self) -> float:
        """Largest |eigenvalue| of the Jacobian (per rad) expected away from singular points."""
        return 0.0

    def energy_terms(self, outputs: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Powers (W) whose cycle integrals add up to the work per cycle; none by default."""
        return {}

    def kinks(self) -> np.ndarray:
        """Azimuths (rad) in (0, 2 pi) where the inputs are not smooth (e.g. the knots of a
        piecewise activity). Solvers end a step there, since an embedded error estimate
        is unreliable across a jump in a low derivative; quadrature splits there too."""
        return np.empty(0)

    def compiled(self):
        """The model as :class:`semidamp.models.kernels.CompiledSystem`, for the compiled solvers."""
        from semidamp.models.packing import NotCompilable

        raise NotCompilable(f"{type(self).__name__} has no compiled form.")

    # hybrid models (modes) on the SciPy path; a smooth model keeps these defaults
    def initial_mode(self) -> np.ndarray:
        return np.zeros(1, dtype=np.int64)

    def rhs_in_mode(self, psi: float, x: np.ndarray, mode: np.ndarray) -> np.ndarray:
        return self.rhs(psi, x)

    def jacobian_in_mode(self, psi: float, x: np.ndarray, mode: np.ndarray) -> np.ndarray:
        return self.jacobian(psi, x)

    def invariants(self, psi: float, x: np.ndarray, mode: np.ndarray) -> np.ndarray:
        """Residuals of conserved quantities the orbit must keep (none by default)."""
        return np.empty(0)

    def invariant_scale(self) -> np.ndarray:
        return np.empty(0)

    def invariant_gradient(self, psi: float, x: np.ndarray, mode: np.ndarray) -> np.ndarray:
        """d invariants / dx by central differences."""
        x = np.asarray(x, dtype=float)
        scale = self.state_scale()
        rows = []
        for j in range(x.size):
            h = 1e-7 * max(abs(x[j]), scale[j])
            up, down = x.copy(), x.copy()
            up[j] += h
            down[j] -= h
            rows.append((self.invariants(psi, up, mode) - self.invariants(psi, down, mode)) / (2.0 * h))
        return np.array(rows).T.reshape(-1, x.size)

    def switch_kinds(self) -> tuple[int, ...]:
        return ()

    def switches(self, psi: float, x: np.ndarray, mode: np.ndarray) -> np.ndarray:
        return np.empty(0)

    def transition(self, k: int, psi: float, x: np.ndarray, mode: np.ndarray) -> None:  # noqa: B027
        """Apply EVENT switch k to x and mode in place (a smooth model has none)."""

    def switch_message(self, k: int, psi: float) -> str:
        return f"switch {k} of {type(self).__name__} failed at psi = {math.degrees(psi):.2f} deg"


def scale_is_off(actual, guessed, factor: float):
    """Where a state scale ``guessed`` from the inputs is off by more than ``factor`` from the
    ``actual`` one of a solution (a positive finite number; elsewhere the guess is kept): the
    damper models then solve again at the actual scale. Works on arrays, for a batch's rows."""
    if np.ndim(actual) == 0 and np.ndim(guessed) == 0:  # one solution: no NumPy on scalars
        actual, guessed = float(actual), float(guessed)
        if not (math.isfinite(actual) and actual > 0.0):
            return False
        return guessed <= 0.0 or max(actual / guessed, guessed / actual) > factor
    actual = np.asarray(actual, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.maximum(actual / guessed, guessed / actual)
    return np.isfinite(actual) & (actual > 0.0) & (ratio > factor)


class AbstractDamperModel(AbstractModel):
    """A damper driven by a periodic piston motion: outputs include force, displacement
    and velocity, and its energy terms add up to the work per cycle."""

    excitation: AbstractExcitation

    def scale_reference(self) -> tuple[float, float, float] | None:
        """(pressure scale guessed, Pa; force not made by pressure, N; piston area, m^2): the
        actual scale of a solution is (peak force - that force) / area (see :meth:`rescaled`).
        None for a model whose scale is not guessed (nothing to re-derive)."""
        return None

    def rescaled(self, solution, factor: float):
        """This damper with its pressure scale from the solution's peak force, when the
        guessed one is off by more than ``factor`` (:func:`scale_is_off`), else None."""
        reference = self.scale_reference()
        if reference is None:
            return None
        scale, offset, area = reference
        actual = (solution.summary().peak_force - offset) / area
        return self.with_pressure_scale(actual) if scale_is_off(actual, scale, factor) else None

    def with_pressure_scale(self, scale: float):
        """This damper with ``scale`` (Pa) as its states' pressure scale (for :meth:`rescaled`)."""
        raise NotImplementedError(f"{type(self).__name__} has a scale_reference but no with_pressure_scale.")

    @property
    def angular_frequency(self) -> float:
        return self.excitation.angular_frequency


class KernelModel(AbstractModel):
    """A model given by its compiled kernels (:mod:`semidamp.models.kernels`): the compiled
    solvers run it as it is, and the SciPy solvers call the same kernels one point at a
    time, so one set of functions serves both.

    ``frequency`` (Hz) sets Omega = 2 pi f; ``system`` is the
    :class:`~semidamp.models.kernels.CompiledSystem` (kernels, parameters, names, scales).
    """

    def __init__(self, system, frequency: float, kinks: np.ndarray | None = None) -> None:
        if not (isinstance(frequency, int | float) and frequency > 0 and math.isfinite(frequency)):
            raise InputError(f"frequency = {frequency!r} Hz must be a finite number > 0.")
        self.system = system
        self.frequency = float(frequency)
        self.state_names = tuple(system.state_names)
        self._kinks = np.asarray(system.stops if kinks is None else kinks, dtype=float)

    @property
    def angular_frequency(self) -> float:
        return 2.0 * math.pi * self.frequency

    def compiled(self):
        return self.system

    def _call(self, function, psi, x, mode, size):
        out = np.zeros(size)
        function(float(psi), math.cos(psi), math.sin(psi), np.ascontiguousarray(x, dtype=float),
                 np.ascontiguousarray(mode, dtype=np.int64), self.system.params, out)
        return out

    def rhs_in_mode(self, psi, x, mode):
        return self._call(self.system.kernels.rhs, psi, x, mode, self.n_states)

    def rhs(self, psi, x):
        x = np.asarray(x, dtype=float)
        mode = self.initial_mode()
        if np.ndim(psi) == 0 and x.ndim == 1:
            return self.rhs_in_mode(float(psi), x, mode)
        psi = np.broadcast_to(np.asarray(psi, dtype=float), x.shape[1:])
        return np.stack([self.rhs_in_mode(float(a), x[:, i], mode) for i, a in enumerate(psi.ravel())], axis=1)

    def jacobian(self, psi, x):
        return self.jacobian_in_mode(psi, x, self.initial_mode())

    def jacobian_in_mode(self, psi, x, mode):
        x = np.asarray(x, dtype=float)
        if self.system.kernels.jacobian is None:
            scale = self.state_scale()
            jac = np.empty((x.size, x.size))
            for j in range(x.size):
                h = 1e-7 * max(abs(x[j]), scale[j])
                up, down = x.copy(), x.copy()
                up[j] += h
                down[j] -= h
                jac[:, j] = (self.rhs_in_mode(psi, up, mode) - self.rhs_in_mode(psi, down, mode)) / (2.0 * h)
            return jac
        jac = np.zeros((self.n_states, self.n_states))
        self.system.kernels.jacobian(float(psi), math.cos(psi), math.sin(psi), np.ascontiguousarray(x, dtype=float),
                                     np.ascontiguousarray(mode, dtype=np.int64), self.system.params, jac)
        return jac

    def invariants(self, psi, x, mode):
        if not self.system.n_invariants or self.system.kernels.invariants is None:
            return np.empty(0)
        return self._call(self.system.kernels.invariants, psi, x, mode, self.system.n_invariants)

    def invariant_scale(self):
        return np.asarray(self.system.invariant_scale, dtype=float)

    def outputs(self, psi, x, dxdpsi=None, modes=None):
        psi = np.atleast_1d(np.asarray(psi, dtype=float))
        x = np.asarray(x, dtype=float).reshape(self.n_states, -1)
        names = self.system.signal_names
        values = np.empty((len(names), psi.size))
        for i, a in enumerate(psi):
            mode = self.initial_mode() if modes is None else modes[:, i]
            values[:, i] = self._call(self.system.kernels.signals, a, x[:, i], mode, len(names))
        out = {"azimuth": psi}
        out.update({name: values[j] for j, name in enumerate(names)})
        return out

    def initial_state(self):
        return np.array(self.system.initial_state, dtype=float)

    def stiffness(self):
        return float(self.system.stiffness)

    def state_scale(self):
        return np.array(self.system.state_scale, dtype=float)

    def kinks(self):
        return self._kinks

    def initial_mode(self):
        return np.array(self.system.initial_mode, dtype=np.int64)

    def switch_kinds(self):
        return tuple(self.system.switch_kinds)

    def switches(self, psi, x, mode):
        if self.system.kernels.switches is None:
            return np.empty(0)
        return self._call(self.system.kernels.switches, psi, x, mode, len(self.system.switch_kinds))

    def transition(self, k, psi, x, mode):
        if self.system.kernels.transition is not None:
            self.system.kernels.transition(int(k), float(psi), math.cos(psi), math.sin(psi), x, mode,
                                           self.system.params)

    def switch_message(self, k, psi):
        names = self.system.switch_names
        name = names[k] if k < len(names) else f"switch {k}"
        return f"{name} at psi = {math.degrees(psi):.2f} deg"
