"""A CaseFamily's members (a sweep's points, solve_many's mappings) equal load_case of their mappings."""

import copy

import numpy as np
import pytest

import semidamp as sd
from semidamp.cases import CaseFamily, load_case
from semidamp.errors import InputError

BASE = {"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": 30.0},
        "solver": {"rtol": 1e-6, "tolerance": 1e-6}}


def merged(changes, base=BASE):
    mapping = copy.deepcopy(base)
    for dotted, value in changes.items():
        table, _, key = dotted.partition(".")
        mapping.setdefault(table, {})[key] = value
    return mapping


def assert_same_case(member, reference):
    """Same parts, same mapping, and the same numbers packed for the compiled solver."""
    for part in ("geometry", "fluid", "excitation", "solver", "harmonics", "points", "chambers", "actuator", "relief",
                 "replenishment", "friction"):
        assert getattr(member, part) == getattr(reference, part), part
    assert member.valve.restrictor == reference.valve.restrictor
    assert member.valve.activity == reference.valve.activity
    assert member.valve.parameter == reference.valve.parameter
    assert member.mapping == reference.mapping
    a, b = member.model().compiled(), reference.model().compiled()
    np.testing.assert_array_equal(a.params, b.params)
    np.testing.assert_array_equal(a.initial_state, b.initial_state)
    np.testing.assert_array_equal(a.state_scale, b.state_scale)
    np.testing.assert_array_equal(a.signal_scale, b.signal_scale)
    np.testing.assert_array_equal(a.stops, b.stops)


@pytest.mark.parametrize("changes", [
    {},
    {"activity.phase_deg": 123.0, "activity.amplitude": 0.1},
    {"fluid.compressibility": 3e-9},  # the restrictor is built with the fluid: rebuilt too
    {"valve.opening": 0.0025, "excitation.amplitude": 0.005},
    {"damper.piston_area": 0.004, "solver.rtol": 1e-7},
    {"output.harmonics": 4},
])
def test_a_member_equals_load_case_of_its_mapping(changes):
    family = CaseFamily(BASE)
    assert_same_case(family.case(changes), load_case(merged(changes)))
    assert_same_case(family.member(merged(changes)), load_case(merged(changes)))


def test_unchanged_parts_are_the_base_objects_and_changed_ones_are_rebuilt():
    family = CaseFamily(BASE)
    member = family.case({"activity.phase_deg": 90.0})
    assert member.excitation is family.base.excitation and member.geometry is family.base.geometry
    assert member.valve.restrictor is family.base.valve.restrictor
    assert member.valve.activity is not family.base.valve.activity
    assert family.base.valve.activity == load_case(BASE).valve.activity  # the base is untouched
    assert family.base.mapping["activity"]["phase_deg"] == 30.0
    refluid = family.case({"fluid.density": 900.0})
    assert refluid.valve.restrictor is not family.base.valve.restrictor
    assert refluid.valve.restrictor.density == 900.0


@pytest.mark.parametrize("changes", [
    {"excitation.amplitude": -0.01},  # the motion's own check
    {"activity.amplitude": 1e9},  # out of range
    {"activity.amplitude": "big"},  # wrong type
    {"activity.order": 0},
    {"valve.kind": "nozzle"},  # unknown kind: the builder's own error
    {"activity.kind": "constant"},  # a kind change: the table is rebuilt and its keys checked
    {"damper.charge_pressure": 3e6},  # belongs to the two-chamber model
])
def test_a_bad_member_raises_the_error_load_case_raises(changes):
    with pytest.raises(InputError) as expected:
        load_case(merged(changes))
    with pytest.raises(InputError) as got:
        CaseFamily(BASE).case(changes)
    assert str(got.value) == str(expected.value)


def test_outside_the_plain_tables_a_member_is_load_case_of_its_mapping():
    family = CaseFamily(BASE)
    unknown = merged({"activity.phase_deg": 10.0}) | {"nonsense": {"a": 1}}
    with pytest.raises(InputError, match="unknown table"):
        family.member(unknown)
    rotor = {"rotor": {"blades": 4}}
    rotor_family = CaseFamily(rotor)
    assert not rotor_family.plain
    member = rotor_family.case({"valve.opening": 0.0025})
    reference = load_case({"rotor": {"blades": 4}, "valve": {"opening": 0.0025}})
    assert member.rotor == reference.rotor and member.valve.restrictor == reference.valve.restrictor


def test_solve_many_of_mappings_equals_the_cases_solved_one_by_one():
    mappings = [merged({"activity.phase_deg": 36.0 * i, "activity.amplitude": 0.05 * (i + 1)}) for i in range(5)]
    mappings.append({"fluid": {"compressibility": 2e-9}})  # another structure: a family of its own
    got = sd.solve_many(mappings, summaries_only=True)
    for i, m in enumerate(mappings):
        s = sd.solve(m).summary
        assert got.peak_force[i] == s.peak_force
        np.testing.assert_array_equal(got.harmonics_cos[i], s.harmonics.cos)


def test_a_sweep_point_is_the_member_of_its_changes():
    from semidamp.studies.sweep import load_study

    study = load_study(dict(BASE, sweep={"activity.phase_deg": [0.0, 90.0], "valve.opening": [0.0015, 0.002]}))
    family = CaseFamily(study.base)
    for index in range(study.size):
        assert_same_case(family.case(study.point(index)), load_case(study.mapping(index)))
