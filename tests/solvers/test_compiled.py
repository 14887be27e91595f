"""The compiled fast path against the SciPy reference path."""

import numpy as np
import pytest

import semidamp as sd
from semidamp.solvers import Shooting
from semidamp.solvers.compiled import CompiledShooting, NotCompilable, pack

from ..conftest import PAPER_CASES

TABLE1 = PAPER_CASES["table1-perturbed"]["activity"]


def compare(mapping, tol=1e-8):
    case = sd.load_case(mapping)
    model = case.model()
    fast = CompiledShooting().solve(model).summary(8)
    ref = Shooting().solve(model).summary(8)
    peak = ref.peak_force
    assert np.max(np.abs(fast.harmonics.cos - ref.harmonics.cos)) < tol * peak
    assert np.max(np.abs(fast.harmonics.sin - ref.harmonics.sin)) < tol * peak
    assert abs(fast.peak_force - peak) < tol * peak
    assert abs(fast.max_force - ref.max_force) < tol * peak and abs(fast.min_force - ref.min_force) < tol * peak
    assert abs(fast.work_per_cycle - ref.work_per_cycle) < tol * abs(ref.work_per_cycle)
    assert fast.energy["relative_residual"] < 1e-8
    return fast, ref


@pytest.mark.parametrize("name", list(PAPER_CASES))
def test_fast_path_matches_the_reference_on_the_paper_cases(paper_results, name):
    case = sd.load_case(PAPER_CASES[name])
    fast = CompiledShooting().solve(case.model())
    ref = paper_results[name]["shooting"].summary
    s = fast.summary(8)
    assert fast.report.converged and fast.report.method == "compiled"
    for got, want in ((s.harmonics.cos, ref.harmonics.cos), (s.harmonics.sin, ref.harmonics.sin)):
        assert np.max(np.abs(got - want)) < 1e-8 * ref.peak_force
    assert abs(s.peak_force - ref.peak_force) < 1e-8 * ref.peak_force
    assert abs(s.azimuth_max_deg - ref.azimuth_max_deg) < 1e-3


@pytest.mark.parametrize(
    "mapping",
    [
        {"valve": {"laminar": True}},
        {"valve": {"kind": "orifice", "diameter": 0.003, "laminar": True}, "fluid": {"compressibility": 1.39e-8}},
        {"damper": {"volume_ratio": 0.4}, "activity": TABLE1},
        {"relief": {"max_area": 2e-5, "crack_pressure": 3e6, "full_open_pressure": 4e6}},
        {"valve": {"kind": "pseudosection", "control_table": [0.0, 0.5, 1.0, 1.5, 2.0],
                   "pseudosection_table": [0.0, 1.2e-7, 3.05e-7, 4.2e-7, 5e-7]},
         "activity": {"kind": "harmonic", "order": 2, "amplitude": 0.3, "phase_deg": 45}},
        {"valve": {"kind": "rational", "coefficients": [1e9, 1.07e13], "exponents": [1.0, 2.0]}},
        {"valve": {"kind": "polynomial", "coefficient": 1e10, "exponent": 1.5}},
        {"activity": {"kind": "multiharmonic", "cos": [0.1, 0.0, 0.2], "sin": [0.0, -0.15]}},
        {"activity": {"kind": "multiharmonic", "form": "absolute", "mean": 0.0017, "cos": [0.0002]}},
        {"activity": {"kind": "harmonic", "order": 1, "amplitude": 0.4, "phase_deg": 30, "parameter": "width"}},
        {"activity": {"kind": "harmonic", "order": 2, "amplitude": 1.3, "saturate": True, "minimum": 0.2}},
        {"excitation": {"kind": "multiharmonic", "frequency": 4.0, "sin": [0.008, 0.0, 0.002]}},
    ],
    ids=["laminar-slot", "laminar-orifice", "asymmetric-table1", "relief", "pseudosection", "rational",
         "polynomial", "multiharmonic", "absolute-form", "active-width", "saturated", "multiharmonic-motion"],
)
def test_fast_path_covers_every_construct(mapping):
    compare(mapping)


def test_fast_path_drives_a_sampled_record(tmp_path):
    deg = np.arange(0.0, 360.0, 1.0)
    y = 0.01 * np.sin(np.radians(deg)) + 0.001 * np.sin(np.radians(3 * deg + 20))
    (tmp_path / "lag.csv").write_text(
        "azimuth_deg,displacement_m\n" + "\n".join(f"{float(d)!r},{float(v)!r}" for d, v in zip(deg, y, strict=True)))
    compare({"excitation": {"kind": "sampled", "file": str(tmp_path / "lag.csv"), "frequency": 3.0}})


def test_what_the_kernels_cannot_pack_falls_back_to_the_reference_path():
    nested = sd.series(sd.parallel(sd.SlotValve(), sd.CircularOrifice(diameter=0.001)), sd.SlotValve())
    with pytest.raises(NotCompilable, match="parallel branches"):
        pack(sd.SingleStateDamper(sd.DamperGeometry(), sd.Fluid(), sd.ActiveValve(nested), sd.HarmonicMotion()))
    # an active relief valve is not packed either; its reference path is cheap
    case = sd.load_case({"relief": {"max_area": 2e-5, "crack_pressure": 3e6, "full_open_pressure": 4e6},
                         "activity": {"kind": "harmonic", "order": 2, "amplitude": 0.2,
                                      "parameter": "crack_pressure"}})
    with pytest.raises(NotCompilable, match="relief"):
        pack(case.model())
    result = sd.solve(case)
    assert result.solution.report.method == "shooting" and result.solution.report.converged


def test_auto_uses_the_fast_path_and_grids_match_the_reference():
    result = sd.solve({"activity": TABLE1})
    assert result.solution.report.method == "compiled"
    grid = result.grid(181)
    ref = Shooting().solve(result.case.model())
    dp = ref.state(grid["azimuth"])[0]
    assert np.max(np.abs(grid["pressure_difference"] - dp)) < 1e-8 * np.max(np.abs(dp))
    balance = grid["flow_piston"] - grid["flow_compressibility"] - grid["flow_valve"]
    assert np.sqrt(np.mean(balance**2)) < 1e-6 * np.sqrt(np.mean(grid["flow_piston"] ** 2))
    # the lazily integrated trajectory serves outputs at any azimuth
    assert result.solution.outputs(np.array([1.0]))["force"][0] == pytest.approx(
        ref.outputs(np.array([1.0]))["force"][0], rel=1e-8)


def test_more_harmonics_than_integrated_are_computed_on_request():
    solution = CompiledShooting().solve(sd.load_case({"activity": TABLE1}).model())
    many = solution.summary(20)
    ref = Shooting().solve(sd.load_case({"activity": TABLE1}).model()).summary(20)
    assert np.max(np.abs(many.harmonics.cos - ref.harmonics.cos)) < 1e-8 * ref.peak_force


def test_batch_results_do_not_depend_on_order_or_workers():
    maps = [{"activity": {"kind": "harmonic", "order": 3, "amplitude": a, "phase_deg": p}}
            for a in (0.1, 0.25) for p in (0.0, 90.0, 200.0)]
    one = sd.solve_many(maps, workers=1, summaries_only=True)
    two = sd.solve_many(maps[::-1], workers=2, summaries_only=True)
    assert np.array_equal(one.harmonics_cos, two.harmonics_cos[::-1])
    assert np.array_equal(one.peak_force, two.peak_force[::-1])
    assert one.converged.all() and one.nbytes / len(one) < 1000


def test_a_failed_case_is_a_row_not_an_exception_in_a_batch():
    maps = [{}, {"fluid": {"compressibility": 50 * 1.39e-9}, "solver": {"method": "compiled", "max_iterations": 1}}]
    batch = sd.solve_many(maps, summaries_only=True)
    assert list(batch.converged) == [True, False]
    assert "not converged" in batch.messages[1] and np.isnan(batch.peak_force[1])
    with pytest.raises(sd.ConvergenceError, match="max_iterations"):
        sd.solve_many(maps)


def test_the_summary_is_kept_per_order_and_follows_a_replaced_report():
    from dataclasses import replace

    import semidamp as sd
    from semidamp.solvers.compiled import CompiledShooting

    solution = CompiledShooting(rtol=1e-8, tolerance=1e-8).solve(sd.load_case(None).model())
    first = solution.summary(8)
    assert solution.summary(8) is first  # the solve's own checks and its caller share one
    assert solution.summary(4) is not first and solution.summary(4).harmonics.cos.size == 5
    solution.report = replace(solution.report, message="replaced")
    again = solution.summary(8)
    assert again is not first and again.solver.message == "replaced"
    assert again.peak_force == first.peak_force


def test_a_step_failure_on_chambers_that_settle_too_fast_says_so():
    """The relaxation rate is computed only for the message of such a failure. Small chambers
    behind a slot forty times wider than Table 2's settle far faster than any integrator
    follows, and the message names the rate."""
    case = sd.load_case({"valve": {"width": 0.2}, "damper": {"chamber_volume": 8.6e-5}})
    model = case.model()
    rate = model.relaxation()
    assert rate > 5e4
    solution = CompiledShooting(rtol=1e-6, tolerance=1e-6, max_steps=300, raise_on_failure=False).solve(model)
    assert not solution.report.converged
    assert "settle through the valve" in solution.report.message and f"{rate:.2g}" in solution.report.message


def test_a_single_state_s_relaxation_is_its_stiffness():
    """Two estimates of 1/tau per rad, E (1/V1 + 1/V2) dQ/d dp / Omega: the packed one at the
    chambers' mid volumes, the NumPy model's over the stroke."""
    model = sd.load_case(None).model()
    assert model.relaxation() == pytest.approx(model.stiffness(), rel=0.05)


def test_a_solve_builds_its_summary_once(monkeypatch):
    """The solve's own checks and its caller share one summary: the report's rtol is set only
    when it differs, since a new report drops the summary kept for the old one."""
    from semidamp.analysis import SignalSummary

    calls = []
    original = SignalSummary.from_quadratures.__func__

    def counted(cls, *args, **kwargs):
        calls.append(1)
        return original(cls, *args, **kwargs)

    monkeypatch.setattr(SignalSummary, "from_quadratures", classmethod(counted))
    solution = CompiledShooting(rtol=1e-8, tolerance=1e-8).solve(sd.load_case(None).model())
    solution.summary(8)
    assert len(calls) == 1


RADAU_CASES = {
    "3R phase 36 deg": {"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": 36.0}},
    "Table 1": {"activity": {"kind": "piecewise", "azimuth_deg": [0, 45, 75, 105, 135, 360],
                             "perturbation": [0, 0, -0.75, -0.75, 0, 0]}},
    "2R, 0.4": {"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.4, "phase_deg": 150.0}},
}


@pytest.mark.parametrize("rtol", [1e-4, 1e-5])
@pytest.mark.parametrize("name", list(RADAU_CASES))
def test_radau_s_quadratures_are_error_controlled_like_dop853_s(name, rtol):
    """The compiled Radau's harmonics and W_PC are within rtol / 10 of the peak force, as DOP853's
    are (its stages are of order 3 only, and next to a reversal their error is the quadratures':
    without the quadratures in its error control, 1.6e-5 of the peak at rtol 1e-4 on the 3R case and
    up to 4.6e-3 on the paper's cases)."""
    model = sd.load_case(RADAU_CASES[name]).model()
    reference = CompiledShooting(rtol=1e-11, tolerance=1e-11).solve(model).summary(8)
    for integrator in ("Radau", "DOP853"):
        got = CompiledShooting(rtol=rtol, tolerance=rtol, integrator=integrator).solve(model).summary(8)
        error = max(np.max(np.abs(got.harmonics.cos - reference.harmonics.cos)),
                    np.max(np.abs(got.harmonics.sin - reference.harmonics.sin)))
        assert error <= rtol / 10 * reference.peak_force, integrator
        assert abs(got.work_per_cycle - reference.work_per_cycle) <= rtol / 10 * abs(reference.work_per_cycle)


def test_an_overdamped_poppet_is_as_stiff_as_its_fast_eigenvalue_and_auto_integrates_it_with_radau():
    """m x'' + c x' + k x: the fastest eigenvalue is omega_n (zeta + sqrt(zeta^2 - 1)) beyond critical
    damping; at 1 kHz and zeta = 4 that is past the threshold, where Radau is measured cheaper."""
    import math

    from semidamp.solvers.compiled import STIFF_THRESHOLD

    base = {"activity": {"kind": "piecewise", "azimuth_deg": [0, 45, 75, 105, 135, 360],
                         "perturbation": [0, 0, -0.75, -0.75, 0, 0]},
            "damper": {"model": "two-chamber", "charge_pressure": 3e6}, "fluid": {"air_fraction": 0.01}}
    poppets = {"model": "dynamic", "max_area": 3e-5, "crack_pressure": 3.0e6, "full_open_pressure": 3.6e6,
               "mass": 0.004 / 16, "seat_diameter": 0.006}
    for zeta, expected in ((0.7, 1.0), (4.0, 4.0 + math.sqrt(15.0))):
        case = sd.load_case(dict(base, relief=dict(poppets, damping_ratio=zeta)))
        model = case.model()
        per_rad = 2 * math.pi * case.relief.natural_frequency / model.excitation.angular_frequency
        assert model.compiled().stiffness == pytest.approx(per_rad * expected)
    assert per_rad < STIFF_THRESHOLD < model.compiled().stiffness
    assert sd.solve(dict(base, relief=dict(poppets, damping_ratio=4.0))).solution.report.integrator.startswith("Radau")


def test_the_peak_is_found_after_a_poppet_cracks():
    """The force overshoots when a light relief poppet cracks and then rings on a plateau a few
    newtons lower. The step that ended on the crack had run its stages on past it in the old
    mode, and their values set an estimate of the extreme above the true peak: the steps within
    1 % of the true one were not refined, and DOP853 reported 14438.9 N against 14442.9 N."""
    case = {"activity": {"kind": "harmonic", "order": 4, "amplitude": 0.489, "phase_deg": 221.0},
            "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 4e6, "full_open_pressure": 4.8e6,
                       "mass": 0.001, "seat_diameter": 0.006, "damping_ratio": 4.0},
            "damper": {"model": "two-chamber", "charge_pressure": 3e6},
            "friction": {"coulomb": 50.0, "viscous": 0.0, "smoothing_velocity": 0.01}}
    model = sd.load_case(case).model()
    peaks = {}
    for integrator in ("DOP853", "Radau"):
        solution = CompiledShooting(rtol=1e-9, tolerance=1e-9, integrator=integrator).solve(model)
        peaks[integrator] = solution.summary(8).peak_force
        psi = np.linspace(0.0, 2 * np.pi, 40_001)
        sampled = np.max(np.abs(solution.outputs(psi)["force"]))
        assert sampled <= peaks[integrator] * (1 + 1e-9)
        assert sampled >= peaks[integrator] * (1 - 1e-5)  # a 0.01 deg grid next to a sharp peak
    assert peaks["DOP853"] == pytest.approx(peaks["Radau"], rel=1e-8)


def test_a_grid_finer_than_the_step_budget_is_sampled_to_its_end():
    """Every azimuth of a grid ends a step: a grid of more azimuths than the period's step
    budget ran out of steps before its end, and left the rest of it NaN without a word."""
    model = sd.load_case({}).model()
    solution = CompiledShooting(rtol=1e-6, tolerance=1e-6, max_steps=2000).solve(model)
    grid = solution.grid(5001)
    assert np.all(np.isfinite(grid["force"]))
    coarse = solution.grid(11)
    np.testing.assert_allclose(grid["force"][::500], coarse["force"], rtol=0, atol=1e-6 * solution.summary().peak_force)


def test_a_sample_that_cannot_reach_its_last_azimuth_raises_instead_of_leaving_nan():
    model = sd.load_case({}).model()
    solution = CompiledShooting(rtol=1e-6, tolerance=1e-6).solve(model)
    starved = CompiledShooting(rtol=1e-6, tolerance=1e-6, max_steps=5)
    with pytest.raises(sd.ConvergenceError, match=r"sampling the periodic orbit stopped at psi = .* more than 5 steps"):
        starved.sample(solution.system, solution.outcome.periodic_state, solution.outcome.periodic_mode,
                       np.linspace(0.0, 2 * np.pi, 3))


#: Found by benchmarks/study_crosscheck.py (seed 47, rtol 1e-6): a 4 g relief poppet at zeta 2
#: (264 per rad, below the stiffness threshold: auto takes DOP853) and a rate-limited actuator.
OVERDAMPED_AND_RATE_LIMITED = {
    "activity": {"kind": "harmonic", "order": 2, "amplitude": 0.377, "phase_deg": 106.2},
    "damper": {"model": "two-chamber", "charge_pressure": 5e6},
    "relief": {"model": "dynamic", "max_area": 3e-05, "crack_pressure": 2e6, "full_open_pressure": 2.4e6,
               "mass": 0.004, "seat_diameter": 0.006, "damping_ratio": 2.0},
    "actuator": {"kind": "second-order", "natural_frequency": 20.0, "damping_ratio": 0.7, "rate_limit": 5.0},
}


def test_auto_solves_with_radau_where_newton_does_not_converge_with_the_dop853_it_chose():
    """DOP853's Newton went round a cycle of window starts for all 30 iterations (residual 0.7)
    at rtol 1e-6, so the default solver raised; Radau converges there in 3."""
    model = sd.load_case(OVERDAMPED_AND_RATE_LIMITED).model()
    assert not CompiledShooting().stiff(model.compiled())  # auto's first choice is DOP853
    dop853 = CompiledShooting(rtol=1e-6, tolerance=1e-6, integrator="DOP853", raise_on_failure=False).solve(model)
    assert not dop853.report.converged
    solution = sd.solvers.AutoSolver(rtol=1e-6, tolerance=1e-6).solve(model)
    assert solution.report.converged
    assert solution.report.integrator == "Radau (compiled)"
    assert "with DOP853, which auto picks" in solution.report.message
    reference = CompiledShooting(rtol=1e-10, tolerance=1e-10, integrator="Radau").solve(model).summary(8)
    assert solution.summary(8).peak_force == pytest.approx(reference.peak_force, rel=1e-6)
