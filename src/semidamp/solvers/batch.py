"""Many periodic solutions in one compiled call.

Models whose compiled forms share a structure (the same kernels, state, mode, signal and
switch layout: cases that differ only in numbers) are stacked into arrays, one row a model,
and solved by :func:`semidamp.solvers.periodic.solve_batch`: one compiled loop over the rows,
in parallel on every core, without the GIL. Each row is :func:`~semidamp.solvers.periodic.solve_one`
on exactly the numbers :meth:`CompiledShooting.run <semidamp.solvers.compiled.CompiledShooting.run>`
would pass for that model, so its outcome is the per-case outcome bit for bit; what a solve does
afterwards (AutoSolver's retry of a stalled Newton, the rescaled second solve, the checks) runs
per model as :meth:`~semidamp.solvers.base.AbstractPeriodicSolver.finish`. Results are therefore
independent of the batch's order, its grouping and the number of threads.

While the compiled loop runs on one block of rows, the next block is packed in Python, so the
packing (a model's compiled form, about 0.1 ms) overlaps the integration.

A caller that keeps summaries only (``solve_many(summaries_only=True)``, a sweep) gets them
for a whole block at once (:class:`SummaryRows`): the rows whose solve is done after the
compiled call (converged, the pressure scale guessed well enough, the solver's checks passed:
nearly all of them) are summarized with array arithmetic, the same numbers as a per-case
summary; only the others go through the per-case finish.
"""

from __future__ import annotations

import math
import os
import threading
from collections.abc import Callable, Iterable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Protocol

import numba as nb
import numpy as np

from semidamp.analysis import ENERGY_SIGNALS, DamperSummaries
from semidamp.models.base import AbstractDamperModel, scale_is_off
from semidamp.models.packing import NotCompilable
from semidamp.solvers import integrator as it
from semidamp.solvers import periodic as pr
from semidamp.solvers.base import RESCALE_FACTOR, AbstractPeriodicSolver, energy_closes, energy_limit
from semidamp.solvers.compiled import (
    CompiledOutcome,
    CompiledShooting,
    CompiledSolution,
    converged_message,
    quadrature_size,
    settings,
)

#: Rows packed and solved together: large enough that the compiled loop keeps every core busy,
#: small enough that packing the next block overlaps it.
BLOCK = 256

#: Rows a thread takes at a time inside the compiled loop.
CHUNK = 4

#: One compiled batch at a time in a process: it takes every core itself, and Numba's default
#: threading layer must not be entered from two threads at once (a sweep's Dask tasks, or
#: solve_many called from several threads).
_LOOP_LOCK = threading.Lock()

_LOOP_THREAD: ThreadPoolExecutor | None = None


def _loop_thread() -> ThreadPoolExecutor:
    """The one thread that enters the compiled loops, kept for the process: OpenMP keeps a team
    of threads per thread that enters a parallel loop, and a new thread each block paid for a
    new team, about 6 ms (measured on a block of 32 rows: 0.42 ms a row on two threads against
    0.23 from a thread that stays)."""
    global _LOOP_THREAD
    if _LOOP_THREAD is None:
        with _LOOP_LOCK:
            if _LOOP_THREAD is None:
                _LOOP_THREAD = ThreadPoolExecutor(max_workers=1, thread_name_prefix="semidamp-batch")
    return _LOOP_THREAD


def _forget_loop_thread() -> None:
    """In a forked child: the parent's thread is not there, so the child starts its own."""
    global _LOOP_THREAD, _LOOP_LOCK
    _LOOP_THREAD = None
    _LOOP_LOCK = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_forget_loop_thread)


def first_solver(solver) -> CompiledShooting | None:
    """The compiled solver a periodic solver runs first, or None when it has none."""
    from semidamp.solvers.auto import AutoSolver

    if isinstance(solver, CompiledShooting):
        return solver
    if isinstance(solver, AutoSolver):
        return solver.compiled_solver()
    return None


def _structure(system, compiled: CompiledShooting) -> tuple:
    """What rows of one batch must share."""
    return (id(system.kernels), compiled, compiled.stiff(system), system.n_states, system.params.size,
            len(system.initial_mode), tuple(system.switch_kinds), tuple(system.harmonic_signals),
            tuple(system.integral_signals), tuple(system.extreme_signals), len(system.signal_scale),
            len(system.switch_scale), len(system.invariant_scale), bool(system.has_jacobian),
            int(system.run_in_switch), bool(system.run_in_decay))


@dataclass
class _Block:
    compiled: CompiledShooting
    rows: list = field(default_factory=list)  # (index, model, system, solver)


@dataclass
class SummaryRows:
    """Summaries of some rows of a block, found together: ``indices`` are the cases' numbers in
    the batch; ``summaries`` has their harmonics up to the order asked for."""

    indices: np.ndarray
    summaries: DamperSummaries
    residual: np.ndarray
    iterations: np.ndarray
    nfev: np.ndarray
    messages: list[str]


#: Harmonics of the summary a solver's own checks look at (AbstractPeriodicSolver.check).
CHECKED_ORDERS = 8


def _finished_plainly(solver) -> bool:
    """Whether ``solver`` finishes a first compiled solve by the base class's finish and check."""
    kind = type(solver)
    return kind.finish is AbstractPeriodicSolver.finish and kind.check is AbstractPeriodicSolver.check


def summary_rows(block: _Block, result: CompiledOutcome, orders: int) -> tuple[np.ndarray, SummaryRows | None]:
    """(which rows, summaries of those rows): the rows of ``block`` whose solve ends with the
    compiled call, i.e. :meth:`AbstractPeriodicSolver.finish` would keep the first solution as
    it is (converged, the pressure scale within RESCALE_FACTOR, its checks passed), summarized
    together with :class:`~semidamp.analysis.DamperSummaries`; the others need the per-case
    finish. A block of models that are not dampers has no such rows."""
    rows = len(block.rows)
    none = np.zeros(rows, dtype=bool), None
    compiled, first = block.compiled, block.rows[0][2]
    names = first.signal_names
    if (compiled.orders < max(orders, CHECKED_ORDERS) or "force" not in names or "power_work" not in names
            or names.index("force") not in first.harmonic_signals or names.index("force") not in first.extreme_signals
            or names.index("power_work") not in first.integral_signals):
        return none
    references = np.empty((rows, 3))
    rtol = np.empty(rows)
    for r, (_, model, _, solver) in enumerate(block.rows):
        if not isinstance(model, AbstractDamperModel) or not _finished_plainly(solver):
            return none
        reference = model.scale_reference()
        if reference is None:  # (a scale that is not guessed is never re-derived: every row is plain)
            reference = (1.0, 0.0, math.inf)
        references[r] = reference
        rtol[r] = solver.rtol
    out = result.out
    residual = out[:, pr.OUT_RESIDUAL]
    converged = (out[:, pr.OUT_STATUS] == it.OK) & (residual <= compiled.tolerance)
    s = DamperSummaries.from_quadratures(first, result.quad, result.extremes, compiled.orders, CHECKED_ORDERS)
    actual = (s.peak_force - references[:, 1]) / references[:, 2]
    keep = converged & ~scale_is_off(actual, references[:, 0], RESCALE_FACTOR) & s.finite
    integrated = {names[index] for index in first.integral_signals}
    if integrated & set(ENERGY_SIGNALS.values()):  # (a model without energy terms has no energy checks)
        limit = np.array([energy_limit(value) for value in rtol])
        keep &= energy_closes(s.relative_residual, s.dissipated, s.work_per_cycle, limit)
    taken = np.flatnonzero(keep)
    if taken.size == 0:
        return keep, None
    picked = DamperSummaries(s.peak_force[taken], s.max_force[taken], s.min_force[taken], s.work_per_cycle[taken],
                             s.cos[taken, : orders + 1], s.sin[taken, : orders + 1], s.dissipated[taken],
                             s.relative_residual[taken], s.finite[taken])
    iterations = out[taken, pr.OUT_ITERATIONS].astype(np.int64)
    nfev = out[taken, pr.OUT_NFEV].astype(np.int64)
    messages = [converged_message(int(n), float(x)) for n, x in zip(iterations, residual[taken], strict=True)]
    indices = np.array([block.rows[r][0] for r in taken], dtype=np.int64)
    return keep, SummaryRows(indices, picked, residual[taken], iterations, nfev, messages)


def _run_block(block: _Block, threads: int) -> CompiledOutcome:
    """Solve one block's rows in one compiled call: their outcome, every array with a leading row axis."""
    compiled = block.compiled
    first = block.rows[0][2]
    n, rows = first.n_states, len(block.rows)
    pi, pf, harm, integ, ext = settings(compiled, first, compiled.orders)
    kinks = [np.asarray(system.stops, float) for _, _, system, _ in block.rows]
    width = max(1, max(k.size for k in kinks))
    P = np.stack([system.params for _, _, system, _ in block.rows]).astype(float)
    X0 = np.stack([np.asarray(system.initial_state, float) for _, _, system, _ in block.rows])
    MODE0 = np.stack([np.asarray(system.initial_mode, np.int64) for _, _, system, _ in block.rows])
    KINKS = np.zeros((rows, width))
    n_kinks = np.zeros(rows, dtype=np.int64)
    for r, k in enumerate(kinks):
        KINKS[r, : k.size] = k
        n_kinks[r] = k.size
    XSCALE = np.stack([np.asarray(system.state_scale, float) for _, _, system, _ in block.rows])
    SIG = np.stack([np.asarray(system.signal_scale, float) for _, _, system, _ in block.rows])
    SW = np.stack([np.asarray(system.switch_scale, float) for _, _, system, _ in block.rows])
    INV = np.zeros((rows, len(first.invariant_scale)))
    for r, (_, _, system, _) in enumerate(block.rows):
        INV[r] = np.asarray(system.invariant_scale, float)
    X_OUT = np.zeros((rows, n))
    MODE_OUT = np.zeros_like(MODE0)
    MONODROMY = np.zeros((rows, n, n))
    QUAD = np.zeros((rows, max(quadrature_size(first, compiled.orders), 1)))
    EXTREMES = np.zeros((rows, len(first.extreme_signals), 4))
    OUT = np.zeros((rows, pr.N_OUT))
    COUNTERS = np.zeros((rows, 4), dtype=np.int64)
    with _LOOP_LOCK:
        previous = nb.get_num_threads()
        # no more threads than chunks: a thread with nothing to do would still be woken for the
        # loop and wait at its closing barrier (a block of one row: the optimiser's, a mixed batch's)
        nb.set_num_threads(max(1, min(threads, nb.config.NUMBA_NUM_THREADS, -(-rows // CHUNK))))
        # dynamic scheduling, one chunk of CHUNK rows at a time: with the default static split
        # a thread slowed down (the Python thread packing the next block shares its core) holds
        # up the whole block while the other has finished its half
        previous_chunk = nb.set_parallel_chunksize(1)
        try:
            pr.solve_batch(first.kernels, np.ascontiguousarray(P), X0, MODE0, KINKS, n_kinks, pi, pf, XSCALE,
                           harm, integ, ext, SIG, np.array(first.switch_kinds, dtype=np.int64), SW, INV, X_OUT,
                           MODE_OUT, MONODROMY, QUAD, EXTREMES, OUT, COUNTERS, CHUNK, stiff=compiled.stiff(first))
        finally:
            nb.set_parallel_chunksize(previous_chunk)
            nb.set_num_threads(previous)
    return CompiledOutcome(X_OUT, MODE_OUT, MONODROMY, QUAD, EXTREMES, OUT, COUNTERS)


class SummaryConsumer(Protocol):
    """Where a batch that keeps summaries only puts them: ``orders`` harmonics (known once the
    first case is built), ``add`` takes each block's :class:`SummaryRows`."""

    orders: int | None

    def add(self, rows: SummaryRows) -> None: ...


def solve_batch(items: Iterable[tuple], threads: int, done: Callable[[int, object], None],
                summaries: SummaryConsumer | None = None) -> None:
    """Solve the i-th ``(model, solver)`` of ``items`` as ``solver.solve(model)`` would, the
    compiled part of all of them in blocks of one compiled call each; ``done(i, result)``
    receives each solution, or the ConvergenceError or InputError that :meth:`solve` would
    raise. ``items`` is consumed as it goes (a generator keeps 10^5 cases out of memory: only
    about two blocks are alive at once). A model without a compiled form, or a solver without a
    compiled path, is solved on its own.

    With ``summaries``, a caller that keeps summaries only gets those of each block's plainly
    finished rows as :class:`SummaryRows` (see :func:`summary_rows`) instead of solutions
    through ``done``."""
    pending: dict[tuple, _Block] = {}
    running: list = []  # the block in the compiled loop now: (future, block)

    def finish(block: _Block, result: CompiledOutcome) -> None:
        handled = np.zeros(len(block.rows), dtype=bool)
        if summaries is not None:
            handled, rows = summary_rows(block, result, summaries.orders)
            if rows is not None:
                summaries.add(rows)
        for r in np.flatnonzero(~handled):
            index, model, system, solver = block.rows[r]
            outcome = result.row(r)
            try:
                solution = CompiledSolution(model, block.compiled.report(outcome, model), system, outcome,
                                            block.compiled)
                if solver is not block.compiled:  # an AutoSolver: its retry where Newton stalled
                    solution = solver.after_compiled(model, solution)
                solution = solver.finish(model, solution)
            except Exception as exc:  # noqa: BLE001 - handed to the caller as solve() would raise it
                solution = exc
            done(index, solution)

    def collect() -> tuple[_Block, CompiledOutcome] | None:
        if not running:
            return None
        future, block = running.pop()
        return block, future.result()  # (re-raises what the compiled loop raised)

    def launch(block: _Block | None) -> None:
        """Start ``block`` in the compiled loop, then finish the one before it meanwhile."""
        previous = collect()
        if block is not None:
            running.append((_loop_thread().submit(_run_block, block, threads), block))
        if previous is not None:
            finish(*previous)

    for index, (model, solver) in enumerate(items):
        compiled = first_solver(solver)
        try:
            system = model.compiled() if compiled is not None and model.n_states > 0 else None
        except NotCompilable:
            system = None
        if system is None:
            try:
                solution = solver.solve(model)
            except Exception as exc:  # noqa: BLE001 - as solve() would raise it
                solution = exc
            done(index, solution)
            continue
        key = _structure(system, compiled)
        block = pending.setdefault(key, _Block(compiled))
        block.rows.append((index, model, system, solver))
        if len(block.rows) >= BLOCK:
            launch(pending.pop(key))
    for block in list(pending.values()):
        launch(block)
    launch(None)
