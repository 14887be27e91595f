from pathlib import Path

import numpy as np
import pytest

import semidamp as sd
from semidamp.activity import MultiharmonicActivity, PiecewiseCubicActivity, SingleHarmonicActivity
from semidamp.restrictors import Parallel, SlotValve

DATA = Path(__file__).parent / "data"


def test_empty_case_is_table2_passive():
    case = sd.load_case({})
    assert case.geometry == sd.DamperGeometry(0.0035, 3e-4, 1.0)
    assert case.fluid == sd.Fluid(1.39e-9, 820.0, 0.03)
    assert case.valve.restrictor == SlotValve(0.005, 0.0019, 0.65, 820.0, 0.03, 0.001, False)
    assert case.valve.activity.is_constant and case.valve.parameter == "opening"
    assert case.excitation == sd.HarmonicMotion(0.01, 3.0)
    assert case.harmonics == 8
    assert sd.load_case(None).geometry == case.geometry


def test_the_issue_example_loads_as_written():
    case = sd.load_case(DATA / "issue_example.toml")
    assert isinstance(case.valve.activity, PiecewiseCubicActivity)
    assert case.valve.activity.value(np.radians(90)) == pytest.approx(0.25)
    assert case.name == "issue_example"


def test_activity_kinds():
    h = sd.load_case({"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": 90}})
    assert h.valve.activity == SingleHarmonicActivity(3, 0.25, np.radians(90))
    m = sd.load_case({"activity": {"kind": "multiharmonic", "cos": [0.1], "sin": [0.0, 0.05]}})
    assert m.valve.activity == MultiharmonicActivity((0.1, 0.0), (0.0, 0.05))
    ap = sd.load_case({"activity": {"kind": "multiharmonic", "amplitude": [0.1, 0.05], "phase_deg": [0, 90]}})
    assert np.allclose(ap.valve.activity.value(np.linspace(0, 6, 50)), m.valve.activity.value(np.linspace(0, 6, 50)))
    ab = sd.load_case({"activity": {"kind": "multiharmonic", "form": "absolute", "mean": 0.002, "cos": [0.0002]}})
    assert ab.valve.parameter_value(0.0) == pytest.approx(0.0022)


def test_relief_valve_and_bulk_modulus_keys():
    case = sd.load_case({"fluid": {"bulk_modulus": 1 / 1.39e-9},
                         "relief": {"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6}})
    assert case.fluid.compressibility == pytest.approx(1.39e-9)
    assert isinstance(case.valve.restrictor, Parallel)


@pytest.mark.parametrize(
    ("mapping", "message"),
    [
        ({"dampr": {}}, r"unknown table \[dampr\] \(did you mean 'damper'\?\)"),
        ({"damper": {"piston_aera": 1.0}}, r"unknown key damper.piston_aera \(did you mean 'piston_area'\?\)"),
        ({"fluid": {"density": "heavy"}}, r"fluid.density must be a number"),
        ({"fluid": {"density": -820.0}},
         r"fluid.density = -820 kg/m\^3 is outside the allowed range \[1, 20000\] kg/m\^3"),
        ({"damper": {"chamber_volume": -3e-4}}, r"damper.chamber_volume = -0.0003 m\^3"),
        ({"fluid": {"compressibility": 1e-9, "bulk_modulus": 1e9}}, "not both"),
        ({"valve": {"kind": "spool"}}, r"valve.kind = 'spool' is unknown; allowed: slot, orifice"),
        ({"valve": {"laminar": 1}}, r"valve.laminar must be true or false"),
        ({"excitation": {"amplitude": 0.2}}, "empties chamber 1"),
        ({"activity": {"kind": "harmonic", "order": 2, "amplitude": 1.5}}, r"non-positive: .* at psi = "),
        ({"activity": {"kind": "harmonic", "amplitude": 0.2}}, r"needs activity.order"),
        ({"activity": {"kind": "piecewise", "azimuth_deg": [0, 360], "perturbation": [0, 0], "order": 3}},
         "not used by activity.kind = 'piecewise'"),
        ({"activity": {"kind": "piecewise", "azimuth_deg": [0, 90, 360], "perturbation": [0, -0.2, 0.1]}},
         "periodic"),
        ({"solver": {"method": "newton"}}, "allowed: auto, compiled, shooting, marching"),
        ({"solver": {"method": "shooting", "max_periods": 3}}, "does not apply"),
        ({"output": {"harmonics": -1}}, "output.harmonics"),
        ({"relief": {"max_area": 1e-5}}, "relief.crack_pressure"),
        ([1, 2], "mapping of tables"),
    ],
)
def test_bad_input_names_the_key(mapping, message):
    with pytest.raises(sd.InputError, match=message):
        sd.load_case(mapping)


def test_bad_toml_and_missing_files_are_input_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[damper\npiston_area = 1")
    with pytest.raises(sd.InputError, match="not valid TOML"):
        sd.load_case(bad)
    with pytest.raises(sd.InputError, match="cannot read case file"):
        sd.load_case(tmp_path / "missing.toml")


def test_sampled_excitation_file_is_relative_to_the_case(tmp_path):
    deg = np.arange(0.0, 360.0, 3.0)
    (tmp_path / "lag.csv").write_text(
        "azimuth_deg,displacement_m\n" + "\n".join(f"{d},{0.01 * np.sin(np.radians(d))}" for d in deg))
    (tmp_path / "case.toml").write_text('[excitation]\nkind = "sampled"\nfile = "lag.csv"\nfrequency = 3.0\n')
    case = sd.load_case(tmp_path / "case.toml")
    assert case.excitation.velocity(0.0) == pytest.approx(2 * np.pi * 3 * 0.01, rel=1e-6)


def test_with_values_makes_a_changed_copy():
    base = sd.load_case({"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25}})
    moved = base.with_values({"activity.phase_deg": 90.0})
    assert moved.valve.activity.phase == pytest.approx(np.pi / 2)
    assert base.valve.activity.phase == 0.0
