import numpy as np
import pytest

import semidamp as sd
from semidamp.analysis import Harmonics, loop_area


def test_harmonic_convention_and_phase():
    h = Harmonics(np.arange(3), np.array([1.0, 3.0, 0.0]), np.array([0.0, 4.0, -2.0]))
    assert np.allclose(h.amplitude, [1, 5, 2])
    assert h.phase_deg[1] == pytest.approx(np.degrees(np.arctan2(4, 3)))
    assert h.phase_deg[2] == pytest.approx(-90)
    assert h.synthesize(np.array([0.0]))[0] == pytest.approx(1 + 3)


def test_fourier_resynthesis_and_parseval(paper_results):
    r = paper_results["table1-perturbed"]["shooting"]
    psi = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    force = r.solution.outputs(psi)["force"]
    errors = []
    for orders in (100, 400):
        h = sd.Analysis(r.solution, orders=orders).harmonics
        errors.append(np.max(np.abs(h.synthesize(psi) - force)) / r.peak_force)
    # F_D is C^1 with |tau|^1.5 terms where dp crosses zero: coefficients decay like
    # k^-2.5 and the truncation error like N^-1.5, a factor 8 from 100 to 400 orders.
    assert errors[1] < errors[0] / 5 and errors[1] < 5e-4
    analysis = sd.Analysis(r.solution, orders=400)
    q = analysis.quadrature
    mean_square = q.integral(q.outputs["force"] ** 2) / (2 * np.pi)
    h = analysis.harmonics
    parseval = h.cos[0] ** 2 + 0.5 * np.sum(h.amplitude[1:] ** 2)
    assert parseval == pytest.approx(mean_square, rel=1e-8)


def test_extremes_are_true_extremes(paper_results):
    r = paper_results["eq30-3R-90deg"]["shooting"]
    psi = np.linspace(0, 2 * np.pi, 200_001)
    force = r.solution.outputs(psi)["force"]
    s = r.summary
    assert s.max_force >= force.max() - 1e-9 * s.peak_force
    assert s.max_force - force.max() < 1e-6 * s.peak_force
    assert s.min_force <= force.min() + 1e-9 * s.peak_force
    assert s.peak_force == max(abs(s.max_force), abs(s.min_force))


def test_work_per_cycle_equals_the_force_displacement_loop_area(paper_results):
    r = paper_results["table1-perturbed"]["marching"]
    g = r.grid(20001)
    area = loop_area(g["displacement"][:-1], g["force"][:-1])
    # the loop runs clockwise in (y_P, F_D) for positive dissipation
    assert -area == pytest.approx(r.work_per_cycle, rel=1e-6)


def test_loop_area_of_a_circle():
    t = np.linspace(0, 2 * np.pi, 10001)[:-1]
    assert loop_area(2 * np.cos(t), 2 * np.sin(t)) == pytest.approx(4 * np.pi, rel=1e-6)


def test_perturbation_raises_the_work_per_cycle(paper_results):
    # paper Fig. 8: the Table 1 perturbation increases W_PC
    nominal = paper_results["table2-passive"]["shooting"].work_per_cycle
    perturbed = paper_results["table1-perturbed"]["shooting"].work_per_cycle
    assert perturbed > nominal


# ---------------------------------------------------------------- a synthetic solution
# A stand-in with known closed forms: y_P = A sin psi, F_D = c v + F1 cos(psi + shift),
# so every field of the summary has an exact value to compare with.
AMPLITUDE, OMEGA, DAMPING, F1, SHIFT, EPS = 0.01, 2 * np.pi * 3.0, 1.0e4, 500.0, 0.1, 1e-3


class _Report:
    rtol = 1e-6

    def to_dict(self):
        return {"method": "synthetic"}


class _Model:
    angular_frequency = OMEGA

    def energy_terms(self, out):
        return {"dissipated": out["force"] * out["velocity"] * 0.75, "stored": out["force"] * out["velocity"] * 0.25}


class _Solution:
    model = _Model()
    report = _Report()

    def breakpoints(self):
        return np.linspace(0.0, 2 * np.pi, 65)

    def outputs(self, psi):
        psi = np.asarray(psi, dtype=float)
        v = AMPLITUDE * OMEGA * np.cos(psi)
        force = DAMPING * v + F1 * np.cos(psi + SHIFT)
        return {"force": force, "velocity": v, "flow_piston": np.sin(psi),
                "flow_compressibility": 0.5 * np.sin(psi), "flow_valve": 0.5 * np.sin(psi) - EPS * np.cos(3 * psi),
                "relief_open": (psi % (2 * np.pi) < np.pi).astype(float)}


@pytest.fixture
def synthetic():
    return sd.Analysis(_Solution(), orders=3)


def test_harmonics_of_a_trigonometric_force_are_exact(synthetic):
    h = synthetic.harmonics
    c1 = DAMPING * AMPLITUDE * OMEGA + F1 * np.cos(SHIFT)
    np.testing.assert_allclose(h.cos, [0.0, c1, 0.0, 0.0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(h.sin, [0.0, -F1 * np.sin(SHIFT), 0.0, 0.0], rtol=0, atol=1e-9)


def test_extremes_and_their_azimuths_wrap_into_one_turn(synthetic):
    # F = R cos(psi + delta): maximum at -delta (wrapped to 2 pi - delta), minimum at pi - delta
    c, s = DAMPING * AMPLITUDE * OMEGA + F1 * np.cos(SHIFT), F1 * np.sin(SHIFT)
    r, delta = np.hypot(c, s), np.arctan2(s, c)
    summary = synthetic.summary()
    assert summary.max_force == pytest.approx(r, rel=1e-12)
    assert summary.min_force == pytest.approx(-r, rel=1e-12)
    assert summary.peak_force == pytest.approx(r, rel=1e-12)
    assert summary.azimuth_max_deg == pytest.approx(360.0 - np.degrees(delta), abs=1e-5)
    assert summary.azimuth_min_deg == pytest.approx(180.0 - np.degrees(delta), abs=1e-5)


def test_work_per_cycle_and_the_energy_identity_of_a_linear_damper(synthetic):
    # W = int F (v / omega) dpsi: the viscous part gives pi c omega A^2 and
    # int F1 cos(psi + shift) A cos psi dpsi = pi F1 A cos(shift)
    expected = np.pi * DAMPING * OMEGA * AMPLITUDE**2 + np.pi * F1 * AMPLITUDE * np.cos(SHIFT)
    assert synthetic.work_per_cycle == pytest.approx(expected, rel=1e-12)
    energy = synthetic.energy
    assert energy["valve"] == pytest.approx(0.75 * expected, rel=1e-12)
    assert energy["stored"] == pytest.approx(0.25 * expected, rel=1e-12)
    assert energy["relative_residual"] == pytest.approx(0.0, abs=1e-12)


def test_the_flow_balance_residual_is_the_relative_rms_of_the_gap(synthetic):
    # gap = EPS cos 3 psi against Q_P = sin psi: the ratio of RMS values is EPS exactly
    assert synthetic.flow_balance_residual == pytest.approx(EPS, rel=1e-12)


def test_an_indicator_output_gives_the_fraction_of_the_cycle():
    from semidamp.analysis import CycleQuadrature, fraction_of

    assert fraction_of(CycleQuadrature(_Solution()), "relief_open") == pytest.approx(0.5, rel=1e-12)


def test_the_summary_dictionary_carries_every_field(synthetic):
    summary = synthetic.summary()
    d = summary.to_dict()
    for key in ("peak_force", "max_force", "min_force", "azimuth_max_deg", "azimuth_min_deg", "work_per_cycle",
                "flow_balance_residual", "chamber_pressure_min", "chamber_pressure_max", "relief_open_fraction",
                "actuator_saturated_fraction"):
        assert d[key] == getattr(summary, key), key
    assert d["energy"] == summary.energy and d["energy"] is not summary.energy
    assert d["harmonics"] == summary.harmonics.to_list()
    assert d["harmonics"][1]["amplitude"] == pytest.approx(summary.harmonics.amplitude[1])
    assert d["solver"] == {"method": "synthetic"}
    # a synthetic model without parts reports none of their fields
    assert d["relief_open_fraction"] is None and d["chamber_pressure_min"] is None


def test_the_zero_level_is_tied_to_the_tolerance_and_the_peak(synthetic):
    summary = synthetic.summary()
    assert summary.zero_level == pytest.approx(100 * 1e-6 * summary.peak_force, rel=1e-15)


def test_the_energy_balance_of_terms():
    from semidamp.analysis import energy_balance

    e = energy_balance(10.0, {"valve": 6.0, "relief": 3.0, "stored": 0.5})
    assert e["dissipated"] == 9.0 and e["stored"] == 0.5 and e["relief"] == 3.0
    assert e["relative_residual"] == pytest.approx(0.05, rel=1e-15)
    assert energy_balance(2.0, {}) == {"work_per_cycle": 2.0}


def test_loop_area_is_signed_by_the_direction():
    t = np.linspace(0, 2 * np.pi, 4001)[:-1]
    assert loop_area(np.cos(t), 3 * np.sin(t)) == pytest.approx(3 * np.pi, rel=1e-5)
    assert loop_area(np.cos(t), -3 * np.sin(t)) == pytest.approx(-3 * np.pi, rel=1e-5)


def test_the_compiled_summary_maps_every_signal_to_its_field():
    from types import SimpleNamespace

    from semidamp.analysis import Harmonics, SignalSummary, damper_summary

    force = Harmonics(np.arange(2), np.array([1.0, 2.0]), np.array([0.0, 3.0]))
    integrals = {"power_work": 10.0, "power_valve": 6.0, "power_relief": 2.0, "power_leakage": 0.5,
                 "power_check": 0.25, "power_friction": 0.75, "power_stored": 0.5, "relief_open": np.pi,
                 "actuator_saturated": np.pi / 2}
    extremes = {"force": (1.0, -900.0, 4.0, 1200.0), "pressure_1": (0.0, 2e6, 1.0, 4e6),
                "pressure_2": (0.0, 1.5e6, 1.0, 4.5e6)}
    signals = SignalSummary({"force": force}, integrals, extremes, _Report())
    model = SimpleNamespace(two_chamber=True, relief=object(), actuator=object())
    s = damper_summary(signals, model)
    assert (s.peak_force, s.max_force, s.min_force) == (1200.0, 1200.0, -900.0)
    assert s.azimuth_max_deg == pytest.approx(np.degrees(4.0)) and s.azimuth_min_deg == pytest.approx(np.degrees(1.0))
    assert s.work_per_cycle == 10.0 and s.harmonics is force
    assert s.energy == {"dissipated": 9.5, "stored": 0.5, "valve": 6.0, "relief": 2.0, "leakage": 0.5,
                        "check_valves": 0.25, "friction": 0.75, "work_per_cycle": 10.0, "relative_residual": 0.0}
    assert (s.chamber_pressure_min, s.chamber_pressure_max) == (1.5e6, 4.5e6)
    assert s.relief_open_fraction == pytest.approx(0.5) and s.actuator_saturated_fraction == pytest.approx(0.25)
    assert s.flow_balance_residual is None
    plain = damper_summary(SignalSummary({"force": force}, {"power_work": 4.0, "power_valve": 4.0}, extremes,
                                         _Report()), SimpleNamespace())
    assert plain.peak_force == 1200.0 and plain.energy["relative_residual"] == 0.0
    assert plain.chamber_pressure_min is None and plain.relief_open_fraction is None
    assert plain.actuator_saturated_fraction is None


def test_signal_summaries_unpack_the_quadrature_blocks():
    from types import SimpleNamespace

    from semidamp.analysis import SignalSummary

    system = SimpleNamespace(signal_names=("force", "power", "pressure"), harmonic_signals=(0,),
                             integral_signals=(1,), extreme_signals=(2,))
    # integrated orders 0..2: cos block [2 pi F0, pi C1, pi C2], then the sin block
    quad = np.array([2 * np.pi * 5.0, np.pi * 3.0, np.pi * 1.0, 7.0, np.pi * 4.0, np.pi * 2.0, 42.0])
    s = SignalSummary.from_quadratures(system, quad, np.array([[0.5, -1.0, 2.5, 9.0]]), 2, 1, _Report())
    h = s.harmonics["force"]
    np.testing.assert_allclose(h.cos, [5.0, 3.0]) and np.testing.assert_allclose(h.sin, [0.0, 4.0])
    assert list(h.order) == [0, 1]
    assert s.integrals == {"power": 42.0}
    assert s.extremes == {"pressure": (0.5, -1.0, 2.5, 9.0)}
    d = s.to_dict()
    assert d["extremes"]["pressure"] == {"psi_min": 0.5, "min": -1.0, "psi_max": 2.5, "max": 9.0}
    assert d["harmonics"]["force"][1] == {"order": 1, "cos": 3.0, "sin": 4.0, "amplitude": 5.0,
                                          "phase_deg": pytest.approx(np.degrees(np.arctan2(4, 3)))}
    assert d["integrals"] == {"power": 42.0} and d["solver"] == {"method": "synthetic"}


class _TwoChamberSolution(_Solution):
    """The synthetic solution with the outputs of a two-chamber damper with relief and actuator:
    p1 = 3 MPa + 0.5 MPa sin psi, p2 = 3 MPa - 0.8 MPa cos psi; the relief open on
    [0, pi/2), the actuator saturated on [pi, 3 pi/2) (breakpoints fall on both)."""

    def __init__(self):
        from types import SimpleNamespace

        self.model = SimpleNamespace(two_chamber=True, relief=object(), actuator=object(), valve=None,
                                     angular_frequency=OMEGA, energy_terms=_Model().energy_terms)

    def outputs(self, psi):
        out = super().outputs(psi)
        psi = np.mod(np.asarray(psi, dtype=float), 2 * np.pi)
        out["pressure_1"] = 3e6 + 5e5 * np.sin(psi)
        out["pressure_2"] = 3e6 - 8e5 * np.cos(psi)
        out["relief_open"] = (psi < np.pi / 2).astype(float)
        out["actuator_saturated"] = ((psi >= np.pi) & (psi < 1.5 * np.pi)).astype(float)
        return out


def test_the_summary_of_a_two_chamber_solution_reads_its_chambers_and_parts():
    s = sd.Analysis(_TwoChamberSolution(), orders=3).summary()
    # min over both chambers: p2 at psi = 0 (2.2 MPa); max: p2 at psi = pi (3.8 MPa)
    assert s.chamber_pressure_min == pytest.approx(2.2e6, rel=1e-12)
    assert s.chamber_pressure_max == pytest.approx(3.8e6, rel=1e-12)
    assert s.relief_open_fraction == pytest.approx(0.25, rel=1e-12)
    assert s.actuator_saturated_fraction == pytest.approx(0.25, rel=1e-12)
    assert s.flow_balance_residual == pytest.approx(EPS, rel=1e-12)


def test_the_chambers_extremes_are_each_chamber_s_own():
    class Swapped(_TwoChamberSolution):
        def outputs(self, psi):
            out = super().outputs(psi)
            out["pressure_1"], out["pressure_2"] = out["pressure_2"] + 1e5, out["pressure_1"] - 1e5
            return out

    s = sd.Analysis(Swapped(), orders=3).summary()
    # p1' = 3.1 MPa - 0.8 MPa cos psi in [2.3, 3.9] MPa; p2' = 2.9 MPa + 0.5 MPa sin psi in [2.4, 3.4] MPa:
    # both extremes now come from chamber 1
    assert s.chamber_pressure_min == pytest.approx(2.3e6, rel=1e-12)
    assert s.chamber_pressure_max == pytest.approx(3.9e6, rel=1e-12)


def test_a_model_without_parts_reports_none_of_their_fields(synthetic):
    s = synthetic.summary()
    assert s.chamber_pressure_min is None and s.chamber_pressure_max is None
    assert s.relief_open_fraction is None and s.actuator_saturated_fraction is None


class _PeakAt(_Solution):
    """F = cos(psi - peak): the maximum at ``peak``, which may sit next to 0 or 2 pi, where the
    quadrature's first and last nodes wrap."""

    def __init__(self, peak):
        self.peak = peak

    def outputs(self, psi):
        out = super().outputs(psi)
        out["force"] = 1000.0 * np.cos(np.asarray(psi, dtype=float) - self.peak)
        return out


@pytest.mark.parametrize("peak", [1e-5, 2 * np.pi - 1e-5, 0.5 * np.pi])
def test_an_extremum_next_to_the_period_s_ends_is_found_to_1e_9_rad(peak):
    s = sd.Analysis(_PeakAt(peak), orders=2).summary()
    assert s.max_force == pytest.approx(1000.0, rel=1e-14)
    assert np.radians(s.azimuth_max_deg) == pytest.approx(peak, abs=1e-9)
    assert np.radians(s.azimuth_min_deg) == pytest.approx((peak + np.pi) % (2 * np.pi), abs=1e-9)


def test_damper_summaries_of_many_rows_are_damper_summary_of_each_bit_for_bit():
    from semidamp.analysis import DamperSummaries, damper_summary
    from semidamp.solvers.compiled import CompiledShooting

    mapping = {"damper": {"model": "two-chamber", "charge_pressure": 3e6}, "fluid": {"air_fraction": 0.01},
               "relief": {"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 8e6},
               "friction": {"coulomb": 200.0, "viscous": 50.0, "smoothing_velocity": 0.01}}
    solver = CompiledShooting(rtol=1e-6, tolerance=1e-6)
    solutions = [solver.solve(sd.load_case(dict(mapping, excitation={"amplitude": a})).model())
                 for a in (0.004, 0.006)]
    system = solutions[0].system
    quad = np.stack([s.outcome.quad for s in solutions])
    extremes = np.stack([s.outcome.extremes for s in solutions])
    rows = DamperSummaries.from_quadratures(system, quad, extremes, solver.orders, 8)
    for r, solution in enumerate(solutions):
        s = damper_summary(solution.signal_summary(8), solution.model)
        assert (rows.peak_force[r], rows.max_force[r], rows.min_force[r], rows.work_per_cycle[r]) == (
            s.peak_force, s.max_force, s.min_force, s.work_per_cycle)
        assert np.array_equal(rows.cos[r], s.harmonics.cos) and np.array_equal(rows.sin[r], s.harmonics.sin)
        assert rows.dissipated[r] == s.energy["dissipated"]
        assert rows.relative_residual[r] == s.energy["relative_residual"]
        assert rows.finite[r] == np.all(np.isfinite(s.values()))
    width = 2 * (solver.orders + 1)
    valve = len(system.harmonic_signals) * width + system.integral_signals.index(system.signal_index("power_valve"))
    quad[1, valve] = np.nan  # an energy term's integral
    assert DamperSummaries.from_quadratures(system, quad, extremes, solver.orders, 8).finite.tolist() == [True, False]
