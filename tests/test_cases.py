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


# ------------------------------------------------------------ every key's range, at its edges
def _bounded_keys():
    from semidamp.cases import SCHEMA

    for table, keys in SCHEMA.items():
        for key, spec in keys.items():
            if spec.low is not None and spec.type is not list:
                yield table, key, spec


@pytest.mark.parametrize(("table", "key", "spec"), list(_bounded_keys()), ids=lambda v: str(v)[:24])
def test_every_number_is_accepted_at_its_bounds_and_refused_just_beyond(table, key, spec):
    from semidamp.cases import validate_mapping

    kind = int if spec.type is int else float
    for edge in (spec.low, spec.high):
        assert validate_mapping({table: {key: kind(edge)}})[table][key] == kind(edge)
    below = spec.low - 1 if kind is int else spec.low - max(abs(spec.low), 1e-300) * 1e-9
    above = spec.high + 1 if kind is int else spec.high + abs(spec.high) * 1e-9
    for outside in (below, above):
        with pytest.raises(sd.InputError, match=rf"{table}\.{key} = .* is outside the allowed range \["):
            validate_mapping({table: {key: outside}})


def test_a_list_names_the_item_out_of_range_and_the_unit():
    with pytest.raises(sd.InputError, match=r"activity.azimuth_deg\[2\] = 400 deg is outside the allowed range "
                                            r"\[0, 360\] deg"):
        sd.load_case({"activity": {"kind": "piecewise", "azimuth_deg": [0, 90, 400], "perturbation": [0, 0, 0]}})
    with pytest.raises(sd.InputError, match=r"valve.pseudosection_table\[1\] = nan must be a finite number "
                                            r"\(in m\^3/\(s Pa\^0.5\)\)"):
        sd.load_case({"valve": {"kind": "pseudosection", "control_table": [0, 1],
                                "pseudosection_table": [0, float("nan")]}})


@pytest.mark.parametrize(
    ("value", "message"),
    [(True, "must be a number, got True"), ("1e-3", "must be a number"), (10**400, "must be a finite number"),
     (float("inf"), "must be a finite number"), ([0.002], "must be a number")],
)
def test_a_number_key_refuses_what_is_not_a_finite_number(value, message):
    with pytest.raises(sd.InputError, match=rf"valve.opening (= .* )?{message}"):
        sd.load_case({"valve": {"opening": value}})


def test_type_names_in_messages():
    with pytest.raises(sd.InputError, match="activity.order must be an integer"):
        sd.load_case({"activity": {"kind": "harmonic", "order": 2.0, "amplitude": 0.2}})
    with pytest.raises(sd.InputError, match="activity.amplitude must be a number or a list"):
        sd.load_case({"activity": {"kind": "harmonic", "order": 2, "amplitude": "big"}})
    with pytest.raises(sd.InputError, match="valve.kind must be a string"):
        sd.load_case({"valve": {"kind": 3}})
    with pytest.raises(sd.InputError, match=r"\[damper\] must be a table of keys"):
        sd.load_case({"damper": 3})


# ------------------------------------------------------------ what each builder makes
def test_every_valve_kind_builds_its_restrictor_from_its_keys():
    from semidamp.restrictors import (
        CircularOrifice,
        PolynomialLaw,
        Pseudosection,
        RationalPolynomialLaw,
        ReynoldsOrifice,
    )

    fluid = {"density": 850.0, "viscosity": 0.02}
    built = {
        "slot": sd.load_case({"fluid": fluid, "valve": {"width": 0.004, "opening": 0.002, "discharge_coefficient": 0.7,
                                                          "length": 0.002, "laminar": True}}),
        "orifice": sd.load_case({"fluid": fluid, "valve": {"kind": "orifice", "diameter": 0.003, "length": 0.002}}),
        "pseudo": sd.load_case({"valve": {"kind": "pseudosection", "control_table": [0, 1, 2],
                                          "pseudosection_table": [0, 1e-7, 2e-7], "control": 1.5, "u_min": 0.5}}),
        "poly": sd.load_case({"valve": {"kind": "polynomial", "coefficient": 2e9, "exponent": 1.0}}),
        "rational": sd.load_case({"valve": {"kind": "rational", "coefficients": [1e9, 4e12],
                                            "exponents": [1.0, 2.0]}}),
        "reynolds": sd.load_case({"fluid": fluid, "valve": {"kind": "orifice", "diameter": 0.003,
                                                            "transition": "reynolds", "critical_reynolds": 500.0}}),
        "reynolds-slot": sd.load_case({"valve": {"transition": "reynolds", "opening": 0.0015}}),
    }
    assert built["slot"].valve.restrictor == SlotValve(0.004, 0.002, 0.7, 850.0, 0.02, 0.002, True)
    assert built["orifice"].valve.restrictor == CircularOrifice(0.003, 0.65, 850.0, 0.02, 0.002, False)
    assert built["pseudo"].valve.restrictor == Pseudosection((0, 1, 2), (0, 1e-7, 2e-7), 1.5, 0.5, 2.0)
    assert built["poly"].valve.restrictor == PolynomialLaw(2e9, 1.0)
    assert built["rational"].valve.restrictor == RationalPolynomialLaw((1e9, 4e12), (1.0, 2.0))
    assert built["reynolds"].valve.restrictor == ReynoldsOrifice(0.003, 0.0, 0.65, 850.0, 0.02, 500.0)
    assert built["reynolds-slot"].valve.restrictor == ReynoldsOrifice(0.0015, 0.005, 0.65, 820.0, 0.03, 1000.0)


def test_the_fluid_takes_a_bulk_modulus_or_a_compressibility():
    assert sd.load_case({"fluid": {"bulk_modulus": 2e9}}).fluid.compressibility == pytest.approx(5e-10, rel=1e-15)
    assert sd.load_case({"fluid": {"compressibility": 0.0}}).fluid.incompressible
    with pytest.raises(sd.InputError, match=r"fluid.compressibility = 1e-13 1/Pa is not allowed: it must be 0"):
        sd.load_case({"fluid": {"compressibility": 1e-13}})
    assert sd.load_case({"fluid": {"compressibility": 1e-12}}).fluid.compressibility == 1e-12


def test_the_parts_build_from_their_tables():
    from semidamp.parts import Actuator, Friction, Replenishment

    case = sd.load_case({"damper": {"model": "two-chamber", "charge_pressure": 2e6},
                         "actuator": {"kind": "second-order", "natural_frequency": 40.0, "damping_ratio": 0.6,
                                      "rate_limit": 50.0, "minimum": 0.1, "maximum": 2.0},
                         "replenishment": {"pressure": 3e5, "crack_pressure": 2e4},
                         "friction": {"coulomb": 100.0, "viscous": 50.0}})
    assert case.chambers == "two-chamber" and case.geometry.charge_pressure == 2e6
    assert case.actuator == Actuator("second-order", natural_frequency=40.0, damping_ratio=0.6, rate_limit=50.0,
                                     minimum=0.1, maximum=2.0)
    assert case.replenishment == Replenishment(3e5, 2e4, 1e-5, 0.65, 820.0)
    assert case.friction == Friction(100.0, 50.0, 1e-3)
    assert not case.plain and sd.load_case({}).plain
    first = sd.load_case({"actuator": {"bandwidth": 20.0}})
    assert first.actuator == Actuator("first-order", bandwidth=20.0) and first.actuator.natural_frequency == np.inf


def test_a_dynamic_relief_builds_a_poppet_and_a_massless_one_is_static():
    from semidamp.parts import DynamicRelief

    relief = {"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6}
    dynamic = sd.load_case({"relief": dict(relief, model="dynamic", mass=0.01, seat_diameter=0.005)})
    assert dynamic.relief == DynamicRelief(2e-5, 4e6, 6e6, 0.01, 0.005, 0.5, 0.65, 820.0)
    assert isinstance(dynamic.valve.restrictor, SlotValve)
    massless = sd.load_case({"relief": dict(relief, model="dynamic", mass=0.0, seat_diameter=0.005)})
    assert massless.relief is None and isinstance(massless.valve.restrictor, Parallel)


@pytest.mark.parametrize(
    ("mapping", "message"),
    [
        ({"valve": {"kind": "orifice", "critical_reynolds": 500.0}}, "applies with valve.transition = 'reynolds'"),
        ({"valve": {"transition": "turbulent"}}, "valve.transition = 'turbulent' is unknown"),
        ({"valve": {"transition": "reynolds", "laminar": True}}, "choose one"),
        ({"valve": {"kind": "pseudosection", "control_table": [0, 1]}}, "needs valve.control_table and"),
        ({"valve": {"kind": "polynomial"}}, "needs valve.coefficient"),
        ({"valve": {"kind": "rational", "coefficients": [1e9]}}, "needs valve.coefficients and valve.exponents"),
        ({"valve": {"kind": "polynomial", "coefficient": 1e9, "opening": 0.001}}, "not used by valve.kind"),
        ({"relief": {"model": "poppet"}}, "relief.model = 'poppet' is unknown"),
        ({"relief": {"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6, "mass": 0.01}},
         "relief.mass belongs to relief.model = 'dynamic'"),
        ({"relief": {"model": "dynamic", "mass": 0.01, "max_area": 2e-5}},
         "needs relief.crack_pressure, relief.full_open_pressure, relief.seat_diameter"),
        ({"actuator": {"kind": "second-order"}}, r"needs actuator.natural_frequency \(Hz\)"),
        ({"actuator": {"kind": "first-order", "bandwidth": 10.0, "natural_frequency": 3.0}}, "not used by"),
        ({"actuator": {"kind": "third-order"}}, "actuator.kind = 'third-order' is unknown"),
        ({"damper": {"model": "two-chamber"}, "replenishment": {"area": 1e-5}}, "needs replenishment.pressure"),
        ({"damper": {"model": "three-chamber"}}, "damper.model = 'three-chamber' is unknown"),
        ({"damper": {"charge_pressure": 2e6}}, "damper.charge_pressure belongs to damper.model = 'two-chamber'"),
        ({"fluid": {"air_fraction": 0.01}}, "needs absolute chamber pressures"),
        ({"activity": {"kind": "harmonic", "order": 2, "amplitude": [0.1]}}, "takes one activity.amplitude"),
        ({"activity": {"kind": "multiharmonic", "form": "polar", "cos": [0.1]}}, "activity.form = 'polar' is unknown"),
        ({"activity": {"kind": "multiharmonic", "amplitude": [0.1], "cos": [0.1]}}, "cannot be combined"),
        ({"activity": {"kind": "multiharmonic", "form": "absolute", "mean": 1.0, "amplitude": [0.1]}},
         "takes activity.cos and activity.sin"),
        ({"activity": {"kind": "multiharmonic", "cos": [0.1], "mean": 1.0}}, "belongs to activity.form = 'absolute'"),
        ({"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.2, "saturate": True}}, "needs activity.minimum"),
        ({"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.2, "maximum": 1.1}},
         "only apply with activity.saturate = true"),
        ({"excitation": {"kind": "sampled"}}, "needs excitation.file"),
        ({"excitation": {"kind": "harmonic", "sin": [0.01]}}, "not used by excitation.kind = 'harmonic'"),
        ({"solver": {"method": "marching", "max_iterations": 3}}, "solver.max_iterations does not apply"),
        ({"output": {"points": 2}}, "output.points"),
    ],
)
def test_every_builder_names_what_is_wrong(mapping, message):
    with pytest.raises(sd.InputError, match=message):
        sd.load_case(mapping)


def test_saturation_and_forms_of_activities_build_as_asked():
    from semidamp.activity import SaturatedActivity

    sat = sd.load_case({"activity": {"kind": "harmonic", "order": 2, "amplitude": 1.2, "saturate": True,
                                     "minimum": 0.1, "maximum": 1.8}})
    assert sat.valve.activity == SaturatedActivity(SingleHarmonicActivity(2, 1.2, 0.0), 0.1, 1.8)
    one = sd.load_case({"activity": {"kind": "multiharmonic", "form": "amplitude-phase", "amplitude": 0.1,
                                     "phase_deg": 90}})
    np.testing.assert_allclose(one.valve.activity.sin, [0.1], rtol=1e-15)
    shift = sd.load_case({"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.2, "phase_deg": -30,
                                       "phase_convention": "shift", "parameter": "width"}})
    assert shift.valve.activity == SingleHarmonicActivity(3, 0.2, np.radians(-30), "shift")
    assert shift.valve.parameter == "width"


def test_the_excitation_kinds_build_their_motions():
    multi = sd.load_case({"excitation": {"kind": "multiharmonic", "frequency": 4.0, "sin": [0.008], "cos": [0, 0.001],
                                         "mean": 0.001}})
    assert multi.excitation == sd.MultiharmonicMotion(4.0, (0.0, 0.001), (0.008,), 0.001)
    assert sd.load_case({"excitation": {"amplitude": 0.005, "frequency": 5.0}}).excitation == sd.HarmonicMotion(
        0.005, 5.0)


def test_solver_settings_reach_the_solver():
    case = sd.load_case({"solver": {"method": "marching", "rtol": 1e-8, "tolerance": 1e-7, "max_periods": 7}})
    assert type(case.solver).__name__ == "TimeMarching"
    assert (case.solver.rtol, case.solver.tolerance, case.solver.max_periods) == (1e-8, 1e-7, 7)
    assert sd.load_case({"solver": {"max_iterations": 5}}).solver.max_iterations == 5
    assert sd.load_case({"output": {"harmonics": 12, "points": 91}}).points == 91


def test_with_values_refuses_a_key_without_a_table():
    with pytest.raises(sd.InputError, match="not a dotted case key"):
        sd.load_case({}).with_values({"amplitude": 0.2})


def test_a_case_is_named_after_its_file_or_given_name(tmp_path):
    (tmp_path / "rig.toml").write_text("[excitation]\namplitude = 0.005\n")
    assert sd.load_case(tmp_path / "rig.toml").name == "rig"
    assert sd.load_case(str(tmp_path / "rig.toml"), name="other").name == "other"
    assert sd.load_case(None).name == "table2" and sd.load_case({}).name == "case"


def test_the_model_carries_every_part_of_the_case():
    case = sd.load_case({"damper": {"model": "two-chamber"}, "actuator": {"bandwidth": 30.0},
                         "relief": {"model": "dynamic", "max_area": 2e-5, "crack_pressure": 4e6,
                                    "full_open_pressure": 6e6, "mass": 0.005, "seat_diameter": 0.006},
                         "replenishment": {"pressure": 3e5}, "friction": {"coulomb": 50.0}})
    model = case.model()
    assert model.actuator is case.actuator and model.relief is case.relief
    assert model.replenishment is case.replenishment and model.friction is case.friction
    assert model.fluid is case.fluid and model.geometry is case.geometry and model.chambers == "two-chamber"
    memoryless = sd.load_case({"fluid": {"compressibility": 0.0}}).model()
    assert type(memoryless).__name__ == "IncompressibleDamper" and memoryless.fluid.incompressible


def test_edge_values_of_the_output_and_solver_keys_are_accepted():
    assert sd.load_case({"output": {"harmonics": 0, "points": 3}}).harmonics == 0
    solver = sd.load_case({"solver": {"method": "compiled", "integrator": "Radau", "max_iterations": 7}}).solver
    assert (solver.integrator, solver.max_iterations) == ("Radau", 7)
    assert sd.load_case({"solver": {"method": "shooting", "max_iterations": 9}}).solver.max_iterations == 9
    assert sd.load_case({"solver": {"method": "marching", "start": "zero"}}).solver.start == "zero"


def test_a_massless_dynamic_relief_is_the_static_valve_and_a_multiharmonic_motion_has_no_mean_by_default():
    relief = {"model": "dynamic", "max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6}
    case = sd.load_case({"relief": relief})
    assert case.relief is None and isinstance(case.valve.restrictor, Parallel)
    motion = sd.load_case({"excitation": {"kind": "multiharmonic", "frequency": 3.0, "sin": [0.01]}}).excitation
    assert motion.mean == 0.0 and motion.cos == (0.0,)
    phased = sd.load_case({"activity": {"kind": "multiharmonic", "amplitude": [0.1, 0.2]}}).valve.activity
    np.testing.assert_allclose(phased.cos, [0.1, 0.2]) and np.testing.assert_allclose(phased.sin, [0.0, 0.0])


@pytest.mark.parametrize(("key", "value"), [("mass", 0.5), ("seat_diameter", 0.005), ("damping_ratio", 0.5)])
def test_a_static_relief_refuses_each_poppet_key(key, value):
    relief = {"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6, key: value}
    with pytest.raises(sd.InputError) as error:
        sd.load_case({"relief": relief})
    assert str(error.value) == f"relief.{key} belongs to relief.model = 'dynamic'."


def test_the_incompressible_damper_stores_nothing():
    result = sd.solve({"fluid": {"compressibility": 0.0}})
    assert result.summary.energy["stored"] == 0.0
    assert result.summary.energy["valve"] == pytest.approx(result.work_per_cycle, rel=1e-10)
