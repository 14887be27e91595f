"""Test-rig records: reading, checks, start-up, period and stroke (semidamp.rig)."""

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import semidamp as sd
from semidamp.cases import load_case
from semidamp.errors import InputError
from semidamp.rig import detect_frequency, read_record


def write_azimuth_record(path, case, noise=0.0, seed=0, points=361):
    grid = sd.solve(case).solution.grid(points)
    rng = np.random.default_rng(seed)
    force = grid["force"] + noise * np.max(np.abs(grid["force"])) * rng.standard_normal(grid["force"].size)
    rows = zip(np.degrees(grid["azimuth"]), grid["displacement"], force, strict=True)
    path.write_text("azimuth_deg,displacement_m,force_N\n" + "".join(f"{a:.15g},{y:.15g},{f:.15g}\n"
                                                                     for a, y, f in rows))
    return path


def write_time_record(path, case, cycles=6, per_cycle=200, phase_deg=37.0):
    """A rig record from rest (dp = 0): the model marched by SciPy from psi0 = phase_deg, so the
    first cycles carry the start-up transient and the record starts at an arbitrary phase."""
    model = case.model()
    psi0 = math.radians(phase_deg)
    psi = psi0 + np.linspace(0.0, 2 * math.pi * cycles, cycles * per_cycle + 1)
    marched = solve_ivp(model.rhs, (psi[0], psi[-1]), np.zeros(model.n_states), t_eval=psi, method="DOP853",
                        rtol=1e-12, atol=1e-3)
    out = model.outputs(psi, marched.y)
    t = (psi - psi0) / model.angular_frequency
    path.write_text("time_s,displacement_m,force_N\n" + "".join(
        f"{a:.15g},{y:.15g},{f:.15g}\n" for a, y, f in zip(t, out["displacement"], out["force"], strict=True)))
    return path, out["force"]


TRUTH = {"fluid": {"bulk_modulus": 9.0e8}, "valve": {"opening": 0.0021}}


def test_the_solve_csv_grid_is_an_azimuth_record(tmp_path):
    case = load_case({**TRUTH, "excitation": {"amplitude": 0.01, "frequency": 3.0}})
    path = tmp_path / "rig.csv"
    sd.solve(case).write_csv(path)  # extra columns are ignored
    record = read_record(path, 3.0)
    assert record.points == 360 and record.kind == "azimuth"  # the closing sample at 360 deg dropped
    stroke = record.excitation()
    assert stroke["kind"] == "harmonic" and stroke["frequency"] == 3.0
    assert stroke["amplitude"] == pytest.approx(0.01, rel=1e-10)


def test_the_record_s_harmonics_and_work_equal_the_solution_s(tmp_path):
    case = load_case({**TRUTH, "excitation": {"amplitude": 0.01, "frequency": 3.0}})
    record = read_record(write_azimuth_record(tmp_path / "rig.csv", case), 3.0)
    s = sd.solve(case).summary
    cos, sin = record.harmonics(8)
    # 360 samples of a force with corners at the reversals: the sums are trapezoid rules, 1e-8 of the peak
    scale = s.peak_force
    assert np.max(np.abs(cos - s.harmonics.cos)) < 1e-7 * scale
    assert np.max(np.abs(sin - s.harmonics.sin)) < 1e-7 * scale
    assert record.work_per_cycle() == pytest.approx(s.work_per_cycle, rel=1e-8)


def test_a_time_record_drops_its_start_up_and_finds_period_and_phase(tmp_path):
    case = load_case({**TRUTH, "excitation": {"amplitude": 0.01, "frequency": 3.0}})
    path, force = write_time_record(tmp_path / "rig.csv", case)
    record = read_record(path)
    assert record.frequency == pytest.approx(3.0, rel=1e-9)
    assert record.cycles_dropped >= 1 and record.cycles_used + record.cycles_dropped == 6
    assert record.settled
    # the transient is real: the first cycle differs from the last by far more than the tolerance
    assert np.max(np.abs(force[:200] - force[-201:-1])) > 100.0
    stroke = record.excitation()
    assert stroke["kind"] == "harmonic" and stroke["amplitude"] == pytest.approx(0.01, rel=1e-8)
    # the azimuth origin is where the stroke's sine starts: the record began at 37 deg
    assert math.degrees(record.azimuth[0]) == pytest.approx(37.0, abs=1e-5)
    periodic = sd.solve(case).solution.outputs(record.azimuth)["force"]
    # cubic interpolation of 200 samples a cycle: 4e-6 of the peak (rms), 1e-4 next to the reversals' corners
    error = record.force - periodic
    assert np.sqrt(np.mean(error ** 2)) < 5e-6 * np.max(np.abs(periodic))
    assert np.max(np.abs(error)) < 1e-4 * np.max(np.abs(periodic))
    assert record.force_scatter < 1e-5 * np.max(np.abs(periodic))


def test_frequency_detection_is_unbiased_for_a_non_integer_number_of_cycles():
    t = np.linspace(0.0, 2.37, 1500)
    y = 0.004 + 0.01 * np.sin(2 * math.pi * 2.8 * t + 0.4)
    assert detect_frequency(t, y) == pytest.approx(2.8, rel=1e-10)


def test_a_multiharmonic_stroke_drives_a_multiharmonic_excitation(tmp_path):
    case = load_case({**TRUTH, "excitation": {"kind": "multiharmonic", "frequency": 3.0, "mean": 0.001,
                                              "cos": [0.0, 0.0, 0.001], "sin": [0.01, 0.0, 0.0005]}})
    record = read_record(write_azimuth_record(tmp_path / "rig.csv", case), 3.0)
    stroke = record.excitation()
    assert stroke["kind"] == "multiharmonic" and stroke["mean"] == pytest.approx(0.001, rel=1e-9)
    np.testing.assert_allclose(stroke["cos"], [0.0, 0.0, 0.001], atol=1e-12)
    np.testing.assert_allclose(stroke["sin"], [0.01, 0.0, 0.0005], atol=1e-12)


def test_noise_on_the_displacement_does_not_invent_stroke_harmonics(tmp_path):
    psi = np.linspace(0, 360, 361)
    rng = np.random.default_rng(3)
    y = 0.01 * np.sin(np.radians(psi)) + 1e-5 * rng.standard_normal(psi.size)
    y[-1] = y[0]
    path = tmp_path / "rig.csv"
    path.write_text("azimuth_deg,displacement_m,force_N\n" + "".join(f"{a},{b},{1000 * b}\n"
                                                                     for a, b in zip(psi, y, strict=True)))
    stroke = read_record(path, 3.0).excitation()
    assert stroke["kind"] == "harmonic" and stroke["amplitude"] == pytest.approx(0.01, rel=1e-2)


@pytest.mark.parametrize(("text", "frequency", "message"), [
    ("time_s,displacement_m,force_N\n0,0,0\n0.1,nan,1\n", None, "line 3: displacement_m = nan is not a finite"),
    ("time_s,displacement_m,force_N\n0,0,0\n0.1,0.01,abc\n", None, "line 3: force_N = 'abc' is not a number"),
    ("time_s,displacement_m,force_N\n0,0,0\n0.2,0.01,1\n0.1,0,2\n", None, "line 4: time_s = 0.1 does not increase"),
    ("time,x,F\n0,0,0\n", None, "the header must name the columns time_s"),
    ("azimuth_deg,displacement_m,force_N\n0,0,0\n360,0,0\n", None, "give the test's frequency in Hz"),
    ("azimuth_deg,displacement_m,force_N\n" + "".join(f"{a},0.0,0\n" for a in range(0, 360, 45)), 3.0,
     "at least 16 are needed"),
    ("azimuth_deg,displacement_m,force_N\n" + "".join(f"{a},0.0,0\n" for a in range(0, 180, 5)), 3.0,
     "spans only 0 .. 175 deg"),
    ("time_s,displacement_m,force_N\n" + "".join(f"{t / 100},{math.sin(2 * math.pi * 3 * t / 100)},0\n"
                                                 for t in range(20)), 3.0, "no full period"),
    ("time_s,displacement_m,force_N\n" + "".join(f"{t / 100},{math.sin(2 * math.pi * 3 * t / 100)},0\n"
                                                 for t in range(200)), 4.0, "disagrees with the record's stroke"),
    ("time_s,displacement_m,force_N\n" + "".join(f"{t / 10},{math.sin(2 * math.pi * 0.9 * t / 10)},0\n"
                                                 for t in range(40)), None, "samples per cycle"),
    ("", None, "is empty"),
    ("time_s,displacement_m,force_N\n", None, "has a header but no data"),
])
def test_bad_records_name_the_file_and_line(tmp_path, text, frequency, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(InputError, match="bad.csv") as error:
        read_record(path, frequency)
    assert message in str(error.value)
