"""Identification from rig records (semidamp fit): round trips, identifiability, the CLI."""

import json
import math

import numpy as np
import pytest

import semidamp as sd
from semidamp.cases import load_case
from semidamp.cli import main
from semidamp.errors import InputError
from semidamp.studies.fit import fit, load_fit, set_key
from tests.test_rig import write_azimuth_record, write_time_record

TRUTH = {"fluid": {"bulk_modulus": 9.0e8}, "valve": {"opening": 0.0021}}
TESTS = [(a, f) for a in (0.005, 0.01, 0.015) for f in (3.0, 4.5)]  # three amplitudes, two frequencies
PARAMETERS = ('"fluid.bulk_modulus" = {initial = 7.0e8, bounds = [1.0e8, 5.0e9]}\n'
              '"valve.opening" = {initial = 0.0017, bounds = [0.001, 0.004]}\n')


def write_fit_file(folder, noise=0.0, parameters=PARAMETERS, extra="", truth=TRUTH, seed=0):
    entries = []
    for n, (amplitude, frequency) in enumerate(TESTS):
        case = load_case({**truth, "excitation": {"amplitude": amplitude, "frequency": frequency}})
        name = f"rig_{1e3 * amplitude:g}mm_{frequency:g}Hz.csv"
        write_azimuth_record(folder / name, case, noise=noise, seed=seed + n)
        entries.append(f'[[test]]\nfile = "{name}"\nfrequency = {frequency}\n')
    path = folder / "fit.toml"
    path.write_text("".join(entries) + "[parameters]\n" + parameters + extra)
    return path


@pytest.fixture(scope="module")
def exact(tmp_path_factory):
    folder = tmp_path_factory.mktemp("exact")
    path = write_fit_file(folder)
    return path, fit(path)


def test_noise_free_records_are_fitted_back_to_rounding(exact):
    _, result = exact
    assert result.converged
    assert result.parameters["fluid.bulk_modulus"] == pytest.approx(9.0e8, rel=1e-6)
    assert result.parameters["valve.opening"] == pytest.approx(0.0021, rel=1e-6)
    peak = max(np.max(np.abs(t.record.force)) for t in result.problem.tests)
    assert result.rms_error < 1e-8 * peak  # the solver's rounding, not a fit error
    assert not result.warnings


def test_records_with_one_percent_noise_are_fitted_back_within_their_intervals(tmp_path):
    # one draw of the noise (seeded); that the intervals hold 95 % over many draws is the next test
    result = fit(write_fit_file(tmp_path, noise=0.01, seed=100))
    assert result.converged
    for key, truth in (("fluid.bulk_modulus", 9.0e8), ("valve.opening", 0.0021)):
        low, high = result.ci95[result.problem.keys.index(key)]
        assert low <= truth <= high, (key, low, high)
        assert result.stderr[result.problem.keys.index(key)] < 0.02 * truth  # an interval that says something
    # the residual is the noise: its standard deviation is the 1 % of each test's peak put in
    for entry, test in zip(result.per_test, result.problem.tests, strict=True):
        assert entry["rms_error_N"] == pytest.approx(0.01 * np.max(np.abs(test.record.force)), rel=0.15)
    assert abs(result.correlation[0, 1]) < 1.0
    assert result.correlation[0, 1] == pytest.approx(result.correlation[1, 0], rel=1e-12)


@pytest.mark.slow
def test_the_intervals_are_calibrated_over_many_noise_draws(tmp_path):
    """(value - truth) / stderr over 12 draws: its mean square near 1 (chi-square, 12 degrees of
    freedom: 95 % of draws between 0.37 and 1.94) and 95 % intervals that hold about 95 % of the time."""
    z, inside = [], 0
    for seed in range(12):
        folder = tmp_path / str(seed)
        folder.mkdir()
        result = fit(write_fit_file(folder, noise=0.01, seed=1000 * seed))
        truth = np.array([9.0e8, 0.0021])
        z.append((result.values - truth) / result.stderr)
        inside += int(np.sum((result.ci95[:, 0] <= truth) & (truth <= result.ci95[:, 1])))
    mean_square = np.mean(np.square(z), axis=0)
    assert np.all((0.37 < mean_square) & (mean_square < 1.94)), mean_square
    assert inside >= 20  # of 24 intervals; 22.8 expected


def test_a_product_only_pair_is_flagged_as_not_identifiable(tmp_path):
    parameters = PARAMETERS + '"valve.discharge_coefficient" = {initial = 0.7, bounds = [0.3, 1.0]}\n'
    result = fit(write_fit_file(tmp_path, parameters=parameters))
    warning = " ".join(result.warnings)
    assert "not identifiable" in warning
    assert "product of valve.discharge_coefficient and valve.opening" in warning
    assert "no stroking test separates them" in warning
    assert result.singular_values[-1] < 1e-3 * result.singular_values[0]
    keys = result.problem.keys
    assert math.isinf(result.stderr[keys.index("valve.opening")])
    assert math.isinf(result.stderr[keys.index("valve.discharge_coefficient")])
    assert math.isfinite(result.stderr[keys.index("fluid.bulk_modulus")])
    # what the data do fix, the product, is fitted exactly
    values = result.parameters
    product = values["valve.opening"] * values["valve.discharge_coefficient"]
    assert product == pytest.approx(0.0021 * 0.65, rel=1e-6)
    assert values["fluid.bulk_modulus"] == pytest.approx(9.0e8, rel=1e-6)
    report = result.to_dict()
    assert report["parameters"]["valve.opening"]["stderr"] is None


def test_a_test_that_would_separate_air_from_the_liquid_s_modulus_is_suggested(tmp_path):
    # one test at one charge pressure: the air fraction and the liquid's modulus are barely
    # separable; a test at another charge pressure spans other pressures and separates them
    truth = {"damper": {"model": "two-chamber", "charge_pressure": 3e6},
             "fluid": {"air_fraction": 0.02, "bulk_modulus": 1.5e9}}
    case = load_case({**truth, "excitation": {"amplitude": 0.005, "frequency": 3.0}})
    write_azimuth_record(tmp_path / "rig.csv", case, noise=0.01)
    path = tmp_path / "fit.toml"
    path.write_text('case = {damper = {model = "two-chamber", charge_pressure = 3e6}}\n'
                    '[[test]]\nfile = "rig.csv"\nfrequency = 3.0\n[parameters]\n'
                    '"fluid.air_fraction" = {initial = 0.01, bounds = [0.001, 0.1]}\n'
                    '"fluid.bulk_modulus" = {initial = 1e9, bounds = [3e8, 3e9]}\n')
    result = fit(path)
    warning = " ".join(result.warnings)
    assert "poorly determined" in warning or "not identifiable" in warning
    assert "a charge pressure of 1.5 MPa would" in warning


def test_a_record_with_a_start_up_transient_is_fitted_without_it(tmp_path):
    case = load_case({**TRUTH, "excitation": {"amplitude": 0.01, "frequency": 3.0}})
    write_time_record(tmp_path / "rig.csv", case)
    path = tmp_path / "fit.toml"
    path.write_text('[[test]]\nfile = "rig.csv"\n[parameters]\n' + PARAMETERS)
    result = fit(path)
    assert result.per_test[0]["cycles_dropped"] >= 1
    assert result.parameters["fluid.bulk_modulus"] == pytest.approx(9.0e8, rel=1e-4)
    assert result.parameters["valve.opening"] == pytest.approx(0.0021, rel=1e-6)


def test_harmonics_and_work_in_the_residual_keep_the_exact_answer(tmp_path):
    extra = "[fit]\nharmonics = 4\nharmonics_weight = 1.0\nwork_weight = 1.0\n"
    result = fit(write_fit_file(tmp_path, extra=extra))
    assert result.converged
    assert result.parameters["fluid.bulk_modulus"] == pytest.approx(9.0e8, rel=1e-6)
    assert result.parameters["valve.opening"] == pytest.approx(0.0021, rel=1e-6)


def test_several_starts_are_reported_and_the_best_kept(tmp_path):
    result = fit(write_fit_file(tmp_path, extra="[fit]\nstarts = 3\nseed = 2\n"))
    assert len(result.starts) == 3
    costs = [s["cost"] for s in result.starts if s["cost"] is not None]
    assert result.cost == pytest.approx(min(costs), rel=1e-6, abs=1e-12)


def test_set_key_swaps_compressibility_and_bulk_modulus():
    mapping = {"fluid": {"compressibility": 1e-9}}
    set_key(mapping, "fluid.bulk_modulus", 8e8)
    assert mapping == {"fluid": {"bulk_modulus": 8e8}}
    set_key(mapping, "activity.cos[2]", 0.3)
    assert mapping["activity"]["cos"] == [0.0, 0.3]


@pytest.mark.parametrize(("parameters", "message"), [
    ('"fluid.bulk_modulu" = {initial = 7e8, bounds = [1e8, 5e9]}\n',
     "unknown key 'fluid.bulk_modulu' (did you mean 'bulk_modulus'?)"),
    ('"excitation.amplitude" = {initial = 0.01}\n', "the stroke is each test's measured displacement"),
    ('"valve.opening" = {initial = 0.01, bounds = [0.001, 0.004]}\n', "outside its bounds"),
    ('"valve.opening" = {initial = 0.002, bounds = [0.004, 0.001]}\n', "low must be below high"),
    ('"valve.kind" = {initial = 1.0}\n', "is not a number"),
    ('"valve.opening" = {start = 0.002}\n', "parameters.\"valve.opening\".start is unknown"),
])
def test_bad_parameters_are_refused_by_name(tmp_path, parameters, message):
    with pytest.raises(InputError) as error:
        load_fit(write_fit_file(tmp_path, parameters=parameters))
    assert message in str(error.value)


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_writes_a_case_that_solve_reproduces(exact, tmp_path, capsys):
    path, result = exact
    out = tmp_path / "out"
    code, text, err = run(capsys, "fit", str(path), "--out", str(out), "--json", "--quiet")
    assert code == 0, err
    report = json.loads(text)
    assert set(report) >= {"parameters", "cost", "rms_error_N", "per_test", "correlation", "warnings", "converged"}
    assert set(report["parameters"]["valve.opening"]) >= {"value", "stderr", "ci95"}
    assert json.loads((out / "fit_report.json").read_text())["converged"] is True
    assert len(list(out.glob("*.png"))) == len(TESTS)
    fitted = load_case(out / "fitted_case.toml")
    assert fitted.fluid.compressibility == pytest.approx(1 / 9.0e8, rel=1e-6)
    # the fitted case driven by a test's stroke gives that test's fitted force
    test = result.problem.tests[2]
    mapping = dict(fitted.mapping, excitation=test.mapping["excitation"])
    force = sd.solve(load_case(mapping)).solution.outputs(test.record.azimuth)["force"]
    np.testing.assert_allclose(force, result.forces[2], atol=1e-7 * np.max(np.abs(force)))


def test_cli_bad_data_exits_2_naming_the_file_and_line(tmp_path, capsys):
    path = write_fit_file(tmp_path)
    record = tmp_path / "rig_5mm_3Hz.csv"
    lines = record.read_text().splitlines()
    lines[7] = "6,nan,1.0"
    record.write_text("\n".join(lines) + "\n")
    code, out, err = run(capsys, "fit", str(path), "--out", str(tmp_path / "out"), "--quiet")
    assert code == 2 and out == ""
    assert "rig_5mm_3Hz.csv', line 8: displacement_m = nan" in err and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_cli_a_stroke_that_empties_a_chamber_exits_2(tmp_path, capsys):
    write_azimuth_record(tmp_path / "rig.csv", load_case({"excitation": {"amplitude": 0.01}}))
    record = tmp_path / "rig.csv"
    rows = [line.split(",") for line in record.read_text().splitlines()]
    rows[1:] = [[a, str(10 * float(y)), f] for a, y, f in rows[1:]]  # a 0.1 m stroke in a 0.086 m damper
    record.write_text("\n".join(",".join(r) for r in rows) + "\n")
    path = tmp_path / "fit.toml"
    path.write_text('[[test]]\nfile = "rig.csv"\nfrequency = 3.0\n[parameters]\n' + PARAMETERS)
    code, _, err = run(capsys, "fit", str(path), "--out", str(tmp_path / "out"), "--quiet")
    assert code == 2 and "rig.csv" in err and "chamber" in err


def test_cli_unknown_key_exits_2(tmp_path, capsys):
    path = write_fit_file(tmp_path, parameters='"valve.openin" = {initial = 0.002, bounds = [0.001, 0.004]}\n')
    code, _, err = run(capsys, "fit", str(path), "--out", str(tmp_path / "out"), "--quiet")
    assert code == 2 and "valve.openin" in err and "did you mean 'opening'" in err


def test_cli_a_fit_that_does_not_converge_exits_3_with_its_best_point(tmp_path, capsys):
    path = write_fit_file(tmp_path, extra="[fit]\nmax_evaluations = 2\n")
    out = tmp_path / "out"
    code, text, err = run(capsys, "fit", str(path), "--out", str(out), "--quiet")
    assert code == 3
    assert "NOT CONVERGED" in text and "did not converge" in err
    report = json.loads((out / "fit_report.json").read_text())
    assert report["converged"] is False
    assert math.isfinite(report["cost"]) and report["cost"] > 0.0  # the best point found is reported
    fitted = load_case(out / "fitted_case.toml")  # and written as a case
    assert fitted.fluid.compressibility == pytest.approx(1 / report["parameters"]["fluid.bulk_modulus"]["value"])
    assert fitted.valve.restrictor.opening == report["parameters"]["valve.opening"]["value"]


@pytest.mark.parametrize(("base", "truth", "parameters", "strokes"), [
    ({"damper": {"model": "two-chamber"}},
     {"damper": {"model": "two-chamber", "leakage": 2e-11}, "friction": {"coulomb": 500.0}},
     {"damper.leakage": (1e-11, [1e-13, 1e-9]), "friction.coulomb": (200.0, [0.0, 2000.0])},
     ((0.003, 3.0), (0.005, 1.5), (0.005, 4.5))),
    ({"relief": {"max_area": 2e-5, "full_open_pressure": 8e6, "crack_pressure": 3e6}},
     {"relief": {"max_area": 2e-5, "full_open_pressure": 8e6, "crack_pressure": 4e6}},
     {"relief.crack_pressure": (3e6, [1e6, 7e6])},
     ((0.01, 3.0), (0.015, 4.5))),
])
def test_the_real_damper_s_parameters_are_fitted_back(tmp_path, base, truth, parameters, strokes):
    for n, (amplitude, frequency) in enumerate(strokes):
        case = load_case({**truth, "excitation": {"amplitude": amplitude, "frequency": frequency}})
        write_azimuth_record(tmp_path / f"rig{n}.csv", case)
    problem = {"case": base, "test": [{"file": str(tmp_path / f"rig{n}.csv"), "frequency": f}
                                      for n, (_, f) in enumerate(strokes)],
               "parameters": {k: {"initial": v, "bounds": b} for k, (v, b) in parameters.items()}}
    result = fit(problem)
    assert result.converged and not result.warnings
    for key in parameters:
        table, name = key.split(".")
        assert result.parameters[key] == pytest.approx(truth[table][name], rel=1e-6)
