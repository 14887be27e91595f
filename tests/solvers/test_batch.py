"""Many solutions in one compiled call (semidamp.solvers.batch) give the per-case results exactly."""

import numpy as np
import pytest

import semidamp as sd
from semidamp.cases import load_case
from semidamp.errors import ConvergenceError
from semidamp.solvers import batch
from semidamp.solvers.compiled import CompiledShooting


def grid(n):
    return [{"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.05 + 0.4 * i / n, "phase_deg": 37.0 * i}}
            for i in range(n)]


def per_case(mappings, solver=None):
    return [(solver or load_case(m).solver).solve(load_case(m).model()).summary(8) for m in mappings]


@pytest.mark.parametrize("workers", [1, 2])
def test_a_batch_of_more_than_one_block_equals_the_cases_solved_one_by_one(workers, monkeypatch):
    monkeypatch.setattr(batch, "BLOCK", 16)  # several blocks, each packed while the one before runs
    mappings = grid(40)
    solver = CompiledShooting(rtol=1e-6, tolerance=1e-6)
    got = sd.solve_many([load_case(m) for m in mappings], solver, workers=workers, summaries_only=True)
    for i, s in enumerate(per_case(mappings, solver)):
        assert got.peak_force[i] == s.peak_force and got.work_per_cycle[i] == s.work_per_cycle
        assert np.array_equal(got.harmonics_cos[i], s.harmonics.cos)
        assert np.array_equal(got.harmonics_sin[i], s.harmonics.sin)
        assert got.nfev[i] == s.solver.nfev


def test_mixed_structures_order_and_solvers_in_one_call():
    mappings = grid(6) + [
        {"damper": {"model": "two-chamber"}, "fluid": {"air_fraction": 0.01}},
        {"relief": {"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 8e6}},
        {"solver": {"method": "shooting", "rtol": 1e-8, "tolerance": 1e-8}},  # the SciPy path, on its own
        {"fluid": {"compressibility": 0.0}},  # memoryless: no states to integrate
    ]
    order = np.random.default_rng(3).permutation(len(mappings))
    shuffled = [mappings[i] for i in order]
    got = sd.solve_many(shuffled, summaries_only=True)
    expected = per_case(shuffled)
    assert got.converged.all()
    np.testing.assert_array_equal(got.peak_force, [s.peak_force for s in expected])
    np.testing.assert_array_equal(got.work_per_cycle, [s.work_per_cycle for s in expected])
    results = sd.solve_many(shuffled)
    assert [r.summary.peak_force for r in results] == [s.peak_force for s in expected]
    assert [r.case.mapping for r in results] == [load_case(m).mapping for m in shuffled]


def test_a_failed_case_is_a_row_with_its_message_or_the_error_solve_raises():
    mappings = grid(3) + [{"fluid": {"compressibility": 50 * 1.39e-9}, "solver": {"max_iterations": 1}}]
    with pytest.raises(ConvergenceError) as error:
        sd.solve(load_case(mappings[-1]))
    got = sd.solve_many(mappings, summaries_only=True)
    assert got.converged.tolist() == [True, True, True, False]
    assert got.messages[-1] == str(error.value) and np.isnan(got.peak_force[-1])
    with pytest.raises(ConvergenceError):
        sd.solve_many(mappings)


def test_rows_summarized_together_are_the_per_case_summaries_and_the_rest_take_the_per_case_finish(monkeypatch):
    rescaled = {"activity": {"kind": "harmonic", "order": 1, "amplitude": 0.9999, "phase_deg": 90.0},
                "fluid": {"compressibility": 1e-10}}  # the quasi-static scale is 16x the peak: solved again
    mappings = grid(4) + [
        rescaled,
        {"damper": {"model": "two-chamber", "charge_pressure": 3e6}, "fluid": {"air_fraction": 0.01}},
        {"relief": {"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 8e6}},
        {"friction": {"coulomb": 200.0, "viscous": 50.0, "smoothing_velocity": 0.01}},
        {"fluid": {"compressibility": 50 * 1.39e-9}, "solver": {"max_iterations": 1}},  # not converged
    ]
    together = []
    plain = batch.summary_rows

    def counted(block, result, orders):
        taken, rows = plain(block, result, orders)
        together.extend([] if rows is None else rows.indices.tolist())
        return taken, rows

    monkeypatch.setattr(batch, "summary_rows", counted)
    got = sd.solve_many(mappings, summaries_only=True)
    assert sorted(together) == [0, 1, 2, 3, 5, 6, 7]  # not the rescaled one, not the failed one
    for i, m in enumerate(mappings[:-1]):
        s = load_case(m).solver.solve(load_case(m).model()).summary(8)
        assert (got.peak_force[i], got.max_force[i], got.min_force[i], got.work_per_cycle[i]) == (
            s.peak_force, s.max_force, s.min_force, s.work_per_cycle)
        assert np.array_equal(got.harmonics_cos[i], s.harmonics.cos)
        assert np.array_equal(got.harmonics_sin[i], s.harmonics.sin)
        r = s.solver
        assert (got.converged[i], got.iterations[i], got.nfev[i], got.residual[i], got.messages[i]) == (
            r.converged, r.iterations, r.nfev, r.residual, r.message)
    assert not got.converged[-1] and got.messages[-1].startswith("not converged")


def test_rows_that_break_the_energy_check_are_left_to_the_per_case_finish(monkeypatch):
    from semidamp.solvers import base

    monkeypatch.setattr(base, "ENERGY_FACTOR", 1e-9)  # no real solution closes its energy identity this well
    got = sd.solve_many(grid(3), CompiledShooting(rtol=1e-4, tolerance=1e-4, raise_on_failure=False),
                        summaries_only=True)
    assert not got.converged.any()
    assert all(m.startswith("the energy identity of the solution does not close") for m in got.messages)


def test_the_compiled_loop_keeps_one_thread_batch_after_batch():
    sd.solve_many(grid(2), summaries_only=True)
    first = batch._loop_thread()
    again = sd.solve_many(grid(2), summaries_only=True)
    assert batch._loop_thread() is first and again.converged.all()
    batch._forget_loop_thread()  # as in a forked child: a new thread, the same results
    assert batch._loop_thread() is not first
    assert sd.solve_many(grid(2), summaries_only=True).peak_force.tolist() == again.peak_force.tolist()
    first.shutdown(wait=True)
