import csv
import json
import subprocess
import sys

import pytest

from semidamp.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_solve_default_case_prints_a_summary(capsys):
    code, out, err = run(capsys, "solve")
    assert code == 0 and err == ""
    assert "peak force" in out and "work per cycle" in out and "converged" in out
    assert "in 1 Newton iterations" not in out


def test_solve_prints_no_phase_for_a_harmonic_below_the_solve_s_accuracy(capsys):
    """Table 2's loop is antisymmetric: its even harmonics are the integrator's noise (about
    1e-11 N against a 16 kN peak), and a phase printed for them would be noise too."""
    code, out, _ = run(capsys, "solve")
    data = json.loads(run(capsys, "solve", "--json")[1])
    rows = {int(line.split()[0]): line.split() for line in out.splitlines()[7:16]}
    for h in data["harmonics"]:
        phase = rows[h["order"]][-1]
        if h["amplitude"] < 1e-6 * data["peak_force"]:
            assert phase == "-"
        else:
            assert float(phase) == pytest.approx(h["phase_deg"], abs=1e-3)
    assert sum(row[-1] == "-" for row in rows.values()) == 5  # orders 0, 2, 4, 6, 8


def test_solve_json_has_the_documented_keys(capsys):
    code, out, _ = run(capsys, "solve", "--json")
    data = json.loads(out)
    for key in ("peak_force", "max_force", "min_force", "work_per_cycle", "harmonics", "solver"):
        assert key in data
    assert [h["order"] for h in data["harmonics"]] == list(range(9))
    assert set(data["harmonics"][1]) == {"order", "cos", "sin", "amplitude", "phase_deg"}
    assert data["solver"]["converged"] is True and data["solver"]["iterations"] >= 1
    assert data["work_per_cycle"] > 0


def test_solve_writes_csv_and_plot(tmp_path, capsys):
    case = tmp_path / "c.toml"
    case.write_text('[activity]\nkind = "harmonic"\norder = 3\namplitude = 0.25\nphase_deg = 90\n')
    code, _, err = run(capsys, "solve", str(case), "--csv", str(tmp_path / "g.csv"), "--plot", str(tmp_path / "p.png"))
    assert code == 0, err
    with (tmp_path / "g.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 361 and float(rows[-1]["azimuth_deg"]) == 360.0
    assert "force_N" in rows[0] and "flow_compressibility_m3_per_s" in rows[0]
    assert (tmp_path / "p.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("[fluid]\ndensity = -1.0\n", "fluid.density"),
        ("[valv]\n", "did you mean 'valve'"),
        ("[activity]\nkind = 'harmonic'\norder = 1\namplitude = 1.1\n", "non-positive"),
    ],
)
def test_bad_input_exits_2_with_one_message_and_writes_nothing(tmp_path, capsys, content, message):
    case = tmp_path / "bad.toml"
    case.write_text(content)
    out_csv = tmp_path / "g.csv"
    code, out, err = run(capsys, "solve", str(case), "--csv", str(out_csv))
    assert code == 2 and out == ""
    assert message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out_csv.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml"]


def test_bad_output_path_and_usage_errors(tmp_path, capsys):
    code, _, err = run(capsys, "solve", "--plot", str(tmp_path / "p.gif"))
    assert code == 2 and ".png" in err
    with pytest.raises(SystemExit) as info:
        main(["solve", "--bogus"])
    assert info.value.code == 2


def test_entry_point_runs_as_a_fresh_process(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[damper]\nvolume_ratio = 0\n")
    proc = subprocess.run([sys.executable, "-m", "semidamp.cli", "solve", str(bad)], capture_output=True, text=True)
    assert proc.returncode == 2
    assert proc.stderr.startswith("semidamp: error: damper.volume_ratio") and "Traceback" not in proc.stderr


def test_rotor_json_has_the_documented_keys_and_the_damper_summary_of_solve(tmp_path, capsys):
    code, out, err = run(capsys, "rotor", "--json", "--csv", str(tmp_path / "r.csv"), "--plot", str(tmp_path / "r.png"))
    assert code == 0, err
    data = json.loads(out)
    for key in ("lag_angle", "root_shear", "damper", "stroke_max", "hub_forces", "lag_damping_ratio",
                "lag_frequency_per_rev", "floquet_multipliers", "solver"):
        assert key in data, key
    assert set(data["lag_angle"][1]) == {"order", "cos", "sin", "amplitude", "phase_deg"}
    assert set(data["root_shear"]) == {"lag", "radial"}
    assert [h["order"] for h in data["hub_forces"]] == [0, 4, 8, 12]
    assert set(data["hub_forces"][1]) == {"order", "H_cos", "H_sin", "Y_cos", "Y_sin", "amplitude"}
    damper = data["damper"]
    for key in ("peak_force", "work_per_cycle", "harmonics", "energy", "solver"):
        assert key in damper
    assert 0.005 < data["stroke_max"] < 0.015  # the reference flight condition strokes about 8-12 mm
    assert 0.0 < data["lag_damping_ratio"] < 1.0 and data["lag_mode_stable"] is True
    assert all(len(m) == 2 for m in data["floquet_multipliers"])
    with (tmp_path / "r.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 361 and float(rows[-1]["azimuth_deg"]) == 360.0
    assert {"lag_angle_rad", "force_N", "shear_lag_N", "shear_radial_N"} <= set(rows[0])
    assert (tmp_path / "r.png").stat().st_size > 10_000


def test_rotor_text_output_and_bad_input(tmp_path, capsys):
    code, out, err = run(capsys, "rotor")
    assert code == 0, err
    assert "lag mode" in out and "hub forces" in out and "stable" in out
    bad = tmp_path / "bad.toml"
    bad.write_text("[rotor]\nblades = 1\n")
    code, out, err = run(capsys, "rotor", str(bad), "--csv", str(tmp_path / "never.csv"))
    assert code == 2 and out == ""
    assert err.strip() == "semidamp: error: rotor.blades = 1 is outside the allowed range [2, 12]."
    assert not (tmp_path / "never.csv").exists()
    code, _, err = run(capsys, "solve", str(tmp_path / "bad.toml"))
    assert code == 2


def test_control_writes_its_history_and_a_plot(tmp_path, capsys):
    problem = tmp_path / "hhc.toml"
    problem.write_text('[case.rotor]\n[design]\nkind = "multiharmonic"\norders = [2]\n[objective]\nminimize = '
                       '"hub_force"\n[constraints]\nlag_damping_min = 0.05\n[controller]\nupdates = 2\nwait = 10\n')
    code, out, err = run(capsys, "control", str(problem), "--out", str(tmp_path / "h.nc"), "--plot",
                         str(tmp_path / "h.png"))
    assert code == 0, err
    assert "objective" in out and (tmp_path / "h.nc").exists() and (tmp_path / "h.png").stat().st_size > 10_000
    code, _, err = run(capsys, "control", str(problem), "--out", str(tmp_path / "h.csv"))
    assert code == 2 and "must end in .nc" in err


def test_optimize_takes_rotor_problems(tmp_path, capsys):
    problem = tmp_path / "opt.toml"
    problem.write_text('[case.rotor]\n[design]\nkind = "constant"\n[objective]\nminimize = "damper_peak_force"\n'
                       '[constraints]\nlag_damping_min = 0.13\n[method]\nstarts = 1\n')
    code, out, err = run(capsys, "optimize", str(problem), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["feasible"] is True and data["lag_damping_ratio"] >= 0.13
    assert data["damper_peak_force"] > 0 and "aperture" in data["design"]


def test_an_unstable_lag_mode_is_reported_and_exits_1(monkeypatch, capsys):
    # a passive damper cannot make the isolated blade unstable; the report path is checked with a
    # lag mode replaced by a growing one
    from semidamp.models.rotor import LagMode
    from semidamp.rotor import RotorResult

    growing = LagMode(complex(0.0, 1.05), complex(0.05, 4.7), -0.0106, 0.25, False)
    monkeypatch.setattr(RotorResult, "lag_mode", property(lambda self: growing))
    code, out, err = run(capsys, "rotor")
    assert code == 1
    assert "UNSTABLE" in out
    assert err.strip() == ("semidamp: the lag mode is unstable: Floquet multiplier |lambda| = 1.050000 >= 1, so the "
                           "periodic orbit is not what the rotor settles to.")
