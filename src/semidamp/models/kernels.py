"""The compiled form of a model: a few Numba functions with fixed signatures and a flat
parameter array. The compiled solvers see only this, never a damper.

A model written against this interface runs on the compiled path (and, through the same
functions, on the SciPy reference path) without any change to the integrator:

``rhs(psi, c, s, x, mode, p, f)``
    dx/dpsi into ``f`` (state units per rad) at azimuth ``psi`` (rad), with ``c, s`` =
    cos psi, sin psi (the integrator supplies them cheaply), state ``x`` (float64),
    discrete modes ``mode`` (int64, e.g. a poppet seated or free) and parameters ``p``.
``signals(psi, c, s, x, mode, p, out)``
    Named outputs (force, pressures, powers, ...) into ``out``. The solver integrates the
    harmonics of some, the cycle integrals of others and finds the extremes of others.
``jacobian(psi, c, s, x, mode, p, J)`` (optional)
    d(dx/dpsi)/dx into ``J`` (N x N); without it the solvers use finite differences.
``switches(psi, c, s, x, mode, p, g)`` (optional)
    Switching functions: where one changes sign the solution is not smooth (LAND: the
    integrator ends a step exactly there), a mode changes (EVENT: it then calls
    ``transition``), or the solution leaves its valid range (FAIL: the solve stops with a
    message naming the switch). An EVENT or FAIL switch is positive while nothing happens.
``transition(k, psi, c, s, x, mode, p)`` (optional)
    What happens when EVENT switch ``k`` reaches zero: changes ``mode`` and ``x`` in place.
``invariants(psi, c, s, x, mode, p, out)`` (optional)
    Residuals of quantities the orbit must keep (a conserved mass minus its value); the
    periodic solver adds them to Newton's equations, which are singular without them.
``rhs_signals(psi, c, s, x, mode, p, out)`` (optional, for speed)
    dx/dpsi into ``out[:n]`` and the signals into ``out[n:]`` in one call. Every stage of
    a step with harmonics or cycle integrals needs both; a model whose signals repeat its
    right-hand side's work (flows, openings) saves that work by sharing it here.

Decorate each with :func:`rhs_kernel` (the rhs, signals, switches and invariants share
one signature), :func:`jacobian_kernel` or :func:`transition_kernel`; they compile once
and are cached on disk.
"""

from __future__ import annotations

import threading
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numba as nb
import numpy as np
from numba import types
from numba.core import cgutils
from numba.experimental.function_type import _get_jit_address, _get_wrapper_address
from numba.extending import intrinsic

from semidamp.errors import InputError
from semidamp.models import compile_cache  # noqa: F401 - stamps the compile cache before anything compiles


def _defer_numpy_f2py() -> None:
    """Load ``numpy.f2py`` (NumPy's Fortran wrapper generator) on its first use instead of
    at start-up. Numba's first load of a cached function imports SciPy's BLAS, and SciPy's
    array-API layer copies NumPy's namespace, which imports ``numpy.f2py``: 0.07-0.1 s of
    the about 1 s a warm ``semidamp solve`` takes (its parser compiles its regular
    expressions at import). semidamp never uses it; whoever does gets it loaded on first
    attribute access (the standard library's ``importlib.util.LazyLoader``)."""
    import importlib.util
    import sys

    if "numpy.f2py" in sys.modules:
        return
    spec = importlib.util.find_spec("numpy.f2py")
    if spec is None or spec.loader is None:
        return
    spec.loader = importlib.util.LazyLoader(spec.loader)
    module = importlib.util.module_from_spec(spec)
    sys.modules["numpy.f2py"] = module
    spec.loader.exec_module(module)
    np.f2py = module  # (else NumPy's module __getattr__ imports it again, and finds it half-made)


_defer_numpy_f2py()

VECTOR = types.float64[::1]
MODES = types.int64[::1]
MATRIX = types.float64[:, ::1]
RHS_SIGNATURE = types.void(types.float64, types.float64, types.float64, VECTOR, MODES, VECTOR, VECTOR)
JACOBIAN_SIGNATURE = types.void(types.float64, types.float64, types.float64, VECTOR, MODES, VECTOR, MATRIX)
TRANSITION_SIGNATURE = types.void(types.int64, types.float64, types.float64, types.float64, VECTOR, MODES,
                                  VECTOR)
RHS_TYPE = types.FunctionType(RHS_SIGNATURE)
JACOBIAN_TYPE = types.FunctionType(JACOBIAN_SIGNATURE)
TRANSITION_TYPE = types.FunctionType(TRANSITION_SIGNATURE)

#: Options of every compiled function of semidamp: no GIL (solves run in parallel
#: threads), cached on disk (a fresh process loads instead of compiling).
JIT = {"nogil": True, "cache": True, "fastmath": False, "error_model": "numpy"}
#: Options of compiled helpers only called from compiled code: without the wrappers that
#: make a function callable from Python, each compiles in a fraction of the time; and
#: without the runtime's reference counting (they allocate nothing), a call that LLVM does
#: not inline costs a few nanoseconds instead of tens: every array argument would
#: otherwise be counted up and down, atomically, at every call.
INNER = dict(JIT, no_cpython_wrapper=True, no_cfunc_wrapper=True, _nrt=False)
#: Helpers that allocate work arrays keep the reference counting.
ALLOCATING = dict(JIT, no_cpython_wrapper=True, no_cfunc_wrapper=True)
#: The kernels themselves: callable from Python (the SciPy solvers use them) and from the
#: solvers as first-class functions, without reference counting.
KERNEL = dict(JIT, _nrt=False)

#: Switch kinds (see the module docstring).
LAND, EVENT, FAIL = 0, 1, 2


_LOCK = threading.RLock()


def compile_for(dispatcher, signature) -> None:
    """Compile ``dispatcher`` for its one ``signature`` (or load it from the cache) and
    forbid any other: a wrong argument type then fails loudly instead of compiling again."""
    with warnings.catch_warnings():
        # First-class function types are what let one integrator run every model.
        warnings.simplefilter("ignore", nb.errors.NumbaExperimentalFeatureWarning)
        dispatcher.compile(signature)
    dispatcher.disable_compile()


def function_addresses(dispatcher, signature) -> tuple[int, int]:
    """(C wrapper address, Numba-convention address) of ``dispatcher`` compiled for
    ``signature``: what a first-class function value holds, as plain integers."""
    return _get_wrapper_address(dispatcher, signature), _get_jit_address(dispatcher, signature)


def from_addresses_of(function_type):
    """An intrinsic making a first-class function value of ``function_type`` from the two
    addresses of :func:`function_addresses`.

    Compiled entry points take their functions this way, as an int64 array: Numba types a
    dispatcher passed from Python anew at every call (some 40 microseconds each, with the
    GIL held), an integer costs nothing."""

    @intrinsic
    def from_addresses(typingctx, c_address, jit_address):
        def codegen(context, builder, signature, args):
            value = cgutils.create_struct_proxy(function_type)(context, builder)
            pointer = context.get_value_type(types.voidptr)
            value.c_addr = builder.inttoptr(args[0], pointer)
            value.jit_addr = builder.inttoptr(args[1], pointer)
            value.py_addr = context.get_constant_null(types.voidptr)
            return value._getvalue()

        return function_type(types.int64, types.int64), codegen

    return from_addresses


rhs_from_addresses = from_addresses_of(RHS_TYPE)
jacobian_from_addresses = from_addresses_of(JACOBIAN_TYPE)
transition_from_addresses = from_addresses_of(TRANSITION_TYPE)


class Kernel:
    """A model function compiled for its one signature on first use (or loaded from the
    cache), not at import: importing a model costs nothing, and a process that never
    solves one never compiles it. Call it like the function; ``.dispatcher`` is the
    compiled Numba dispatcher the solvers take as a first-class function."""

    def __init__(self, function: Callable, signature) -> None:
        self.function = function
        self.signature = signature
        self._dispatcher = None
        self.__doc__ = function.__doc__
        self.__name__ = function.__name__

    @property
    def dispatcher(self):
        if self._dispatcher is None:
            with _LOCK:  # threads solving at once compile it once
                if self._dispatcher is None:
                    dispatcher = nb.njit(**KERNEL)(self.function)
                    compile_for(dispatcher, self.signature)
                    self._dispatcher = dispatcher
        return self._dispatcher

    @property
    def addresses(self) -> tuple[int, int]:
        """:func:`function_addresses` of the compiled function (compiling it if needed)."""
        if getattr(self, "_addresses", None) is None:
            self._addresses = function_addresses(self.dispatcher, self.signature)
        return self._addresses

    def __call__(self, *args):
        return self.dispatcher(*args)


def rhs_kernel(function: Callable) -> Kernel:
    """A right-hand side, signals, switches or invariants function (compiled on first use)."""
    return Kernel(function, RHS_SIGNATURE)


def jacobian_kernel(function: Callable) -> Kernel:
    """A Jacobian function (compiled on first use)."""
    return Kernel(function, JACOBIAN_SIGNATURE)


def transition_kernel(function: Callable) -> Kernel:
    """A transition function (compiled on first use)."""
    return Kernel(function, TRANSITION_SIGNATURE)


def _compiled(function):
    return function.dispatcher if isinstance(function, Kernel) else function


@rhs_kernel
def no_switches(psi, c, s, x, mode, p, out):  # pragma: no cover - compiled
    """The stand-in for a model without switches or invariants (writes nothing)."""


@jacobian_kernel
def no_jacobian(psi, c, s, x, mode, p, jac):  # pragma: no cover - compiled
    """The stand-in for a model without an analytic Jacobian (the solver differentiates)."""


@transition_kernel
def no_transition(k, psi, c, s, x, mode, p):  # pragma: no cover - compiled
    """The stand-in for a model without modes."""


@dataclass(frozen=True)
class Kernels:
    """The compiled functions of one model family (see the module docstring)."""

    rhs: Callable
    signals: Callable
    jacobian: Callable | None = None
    switches: Callable | None = None
    transition: Callable | None = None
    invariants: Callable | None = None
    #: optional, for speed: dx/dpsi into out[:n] and the signals into out[n:] in one call,
    #: for the integrator's stages, which need both (without it they call rhs and signals)
    rhs_signals: Callable | None = None

    def functions(self) -> tuple:
        """(rhs, jacobian, signals, switches, transition, invariants, rhs_signals), compiled,
        with stand-ins."""
        return tuple(_compiled(f) for f in self._with_stand_ins())

    def _with_stand_ins(self) -> tuple:
        return (self.rhs, self.jacobian or no_jacobian, self.signals, self.switches or no_switches,
                self.transition or no_transition, self.invariants or no_switches, self.rhs_signals or no_switches)

    def addresses(self) -> np.ndarray:
        """The :func:`function_addresses` of :meth:`functions`, flat (14 int64): how the
        compiled solvers take them."""
        cached = self.__dict__.get("_addresses")
        if cached is None:
            pairs = []
            signatures = (RHS_SIGNATURE, JACOBIAN_SIGNATURE, RHS_SIGNATURE, RHS_SIGNATURE, TRANSITION_SIGNATURE,
                          RHS_SIGNATURE, RHS_SIGNATURE)
            for function, signature in zip(self._with_stand_ins(), signatures, strict=True):
                if isinstance(function, Kernel):
                    pairs.extend(function.addresses)
                else:  # a plain Numba dispatcher
                    pairs.extend(function_addresses(function, signature))
            cached = np.array(pairs, dtype=np.int64)
            object.__setattr__(self, "_addresses", cached)
        return cached


@dataclass(frozen=True)
class CompiledSystem:
    """One model as the compiled solvers take it: kernels, parameters and layout.

    ``harmonic_signals`` get Fourier coefficients up to the solver's order,
    ``integral_signals`` cycle integrals (int over psi in [0, 2 pi] of signal dpsi) and
    ``extreme_signals`` their maximum and minimum over the cycle with the azimuth. Scales
    give the typical magnitude of each state, signal and switch: absolute tolerances are
    ``rtol`` times them. ``stops`` are azimuths in (0, 2 pi) every step ends on (kinks of
    the inputs). ``run_in_switch`` is a LAND switch whose first crossing starts the
    Newton window (passing a sqrt-law crossing wipes out a transient), or -1. With
    ``run_in_decay`` the run-in with DOP853 may end sooner, once the fastest dynamics (the integrator's
    estimate of them) have damped the guess's transient to a hundredth of the tolerance: right
    where those dynamics are the transient's own (a damper's chambers through the valve), wrong
    where they are a fast part's (a poppet's lift, an actuator): the window then starts amid
    the part's motion, and Newton took 3-5 windows instead of 1-2 on the relief poppets of
    benchmarks/bench_models.py.
    ``stiffness`` tells the solvers how fast the fastest dynamics are (per rad of psi): above
    :data:`semidamp.solvers.compiled.STIFF_THRESHOLD` the compiled solver integrates with
    Radau instead of DOP853.
    """

    kernels: Kernels
    params: np.ndarray
    state_names: tuple[str, ...]
    state_scale: np.ndarray
    initial_state: np.ndarray
    signal_names: tuple[str, ...]
    signal_scale: np.ndarray
    harmonic_signals: tuple[int, ...] = ()
    integral_signals: tuple[int, ...] = ()
    extreme_signals: tuple[int, ...] = ()
    switch_kinds: tuple[int, ...] = ()
    switch_scale: np.ndarray = field(default_factory=lambda: np.empty(0))
    switch_names: tuple[str, ...] = ()
    n_invariants: int = 0
    invariant_scale: np.ndarray = field(default_factory=lambda: np.empty(0))
    initial_mode: np.ndarray = field(default_factory=lambda: np.zeros(1, dtype=np.int64))
    stops: np.ndarray = field(default_factory=lambda: np.empty(0))
    run_in_switch: int = -1
    run_in_decay: bool = False
    has_jacobian: bool = False
    stiffness: float = 0.0  # the largest |eigenvalue| per rad expected (fast poppets, actuators)
    #: how fast (per rad) the chambers settle through the valve: the explicit integrator stays
    #: the better choice there (measured: at 1e4 Radau takes 2.7x DOP853's evaluations, with the
    #: reversals of a sqrt law in every period), but past about 1e5 neither follows it. Only
    #: a failed solve's message uses it; a model with a ``relaxation()`` method (the damper)
    #: gives it from there instead, computed only then
    relaxation: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.state_names)
        checks = [(self.state_scale, n, "state_scale"), (self.initial_state, n, "initial_state"),
                  (self.signal_scale, len(self.signal_names), "signal_scale"),
                  (self.switch_scale, len(self.switch_kinds), "switch_scale"),
                  (self.invariant_scale, self.n_invariants, "invariant_scale")]
        for array, size, name in checks:
            shape = array.shape if isinstance(array, np.ndarray) else np.shape(array)
            if shape != (size,):
                raise InputError(f"CompiledSystem.{name} must have {size} values, got shape {shape}.")
        if n == 0:
            raise InputError("a compiled system needs at least one state.")
        indices = self.harmonic_signals + self.integral_signals + self.extreme_signals
        if indices and not 0 <= min(indices) <= max(indices) < len(self.signal_names):
            outside = next(i for i in indices if not 0 <= i < len(self.signal_names))
            raise InputError(f"signal index {outside} is outside the {len(self.signal_names)} signals.")
        object.__setattr__(self, "params", np.ascontiguousarray(self.params, dtype=np.float64))
        mode = self.initial_mode
        if not (isinstance(mode, np.ndarray) and mode.dtype == np.int64 and mode.ndim == 1
                and mode.flags.c_contiguous):
            object.__setattr__(self, "initial_mode", np.ascontiguousarray(np.atleast_1d(mode), dtype=np.int64))

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    def signal_index(self, name: str) -> int:
        return self.signal_names.index(name)
