"""Property-based fuzzing of the boundary: ``load_case`` and ``solve`` on random case mappings.

Whatever a user writes, the outcome is one of three: an InputError naming the key at fault, a
ConvergenceError saying what to change, or a converged result whose numbers are finite and
whose work per cycle is that of a dissipative damper (W_PC >= 0). Anything else (another
exception, a NaN, negative work) is a defect.

The examples are derandomized so that CI sees the same cases every run; set
SEMIDAMP_FUZZ_EXAMPLES (and SEMIDAMP_FUZZ_RANDOM=1) to search further by hand.
"""

import math
import os
import re

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import semidamp as sd
from semidamp.cases import SCHEMA

CHOICES = {
    ("damper", "model"): ["single-state", "two-chamber"],
    ("valve", "kind"): ["slot", "orifice", "pseudosection", "polynomial", "rational"],
    ("valve", "transition"): ["none", "reynolds"],
    ("relief", "model"): ["static", "dynamic"],
    ("actuator", "kind"): ["first-order", "second-order"],
    ("excitation", "kind"): ["harmonic", "multiharmonic", "sampled"],
    ("activity", "kind"): ["constant", "piecewise", "harmonic", "multiharmonic"],
    ("activity", "parameter"): ["opening", "width", "diameter", "control", "coefficient"],
    ("activity", "phase_convention"): ["eq30", "shift"],
    ("activity", "form"): ["normalized", "absolute", "amplitude-phase"],
}
#: The solver is fuzzed elsewhere (tests/solvers); here it is fixed so every example stays fast.
FUZZED_TABLES = [t for t in SCHEMA if t not in ("solver", "output")]
ODD_NUMBERS = [0.0, -1.0, 1e-300, 1e300, float("nan"), float("inf"), -float("inf"), 10**400, True, "1e-3"]
TABLE_NAMES = "|".join(SCHEMA)


def _number_in(low, high):
    if low is not None and low > 0:
        return st.floats(math.log10(low), math.log10(high)).map(lambda e: 10.0**e)
    low = -1e6 if low is None else low
    high = 1e6 if high is None else high
    return st.floats(low, high, allow_nan=False)


def _value(table, key, wild=True):
    """Values of one key: in its range (and valid choices) only, or with odd ones mixed in."""
    spec = SCHEMA[table][key]
    if (table, key) in CHOICES:
        return st.sampled_from(CHOICES[(table, key)] + (["bogus"] if wild else []))
    if spec.type is bool:
        return st.booleans()
    if spec.type is str:
        return st.sampled_from(["x.csv", "missing.csv", ""])
    if spec.type is int:
        valid = st.integers(spec.low, spec.high)
        return st.one_of(valid, st.sampled_from([0, -1, 2**63 - 1, 10**7])) if wild else valid
    if spec.type is list:
        item = _number_in(spec.low, spec.high)
        if wild:
            item = st.one_of(item, st.sampled_from(ODD_NUMBERS[:6]))
        return st.lists(item, max_size=6)
    number = _number_in(spec.low, spec.high)
    if isinstance(spec.type, tuple) and list in spec.type:
        number = st.one_of(number, st.lists(number, min_size=1, max_size=4))
    return st.one_of(number, number, st.sampled_from(ODD_NUMBERS)) if wild else number


@st.composite
def case_mappings(draw):
    """Half the cases are wild (many keys, odd values: most are refused), half are plausible
    (a key or two changed within its range: most are solved)."""
    wild = draw(st.booleans())
    mapping = {}
    tables = draw(st.lists(st.sampled_from(FUZZED_TABLES), min_size=1, max_size=4 if wild else 2, unique=True))
    for table in tables:
        keys = draw(st.lists(st.sampled_from(list(SCHEMA[table])), min_size=1, max_size=4 if wild else 2,
                             unique=True))
        mapping[table] = {key: draw(_value(table, key, wild)) for key in keys}
    mapping["solver"] = {"rtol": 1e-6, "tolerance": 1e-6}
    return mapping


EXAMPLES = int(os.environ.get("SEMIDAMP_FUZZ_EXAMPLES", "120"))


@settings(max_examples=EXAMPLES, deadline=None, derandomize=not os.environ.get("SEMIDAMP_FUZZ_RANDOM"),
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much], database=None)
@given(case_mappings())
def test_a_random_case_is_refused_by_name_or_solved_to_finite_dissipative_numbers(mapping):
    with np.errstate(all="ignore"):  # what matters is what reaches the user, not intermediate flags
        try:
            case = sd.load_case(mapping)
            result = sd.solve(case)
        except sd.InputError as exc:
            assert re.search(rf"\b({TABLE_NAMES})\b|excitation file|restrictor", str(exc)), str(exc)
            return
        except sd.ConvergenceError as exc:
            assert len(str(exc)) > 20
            return
    summary = result.summary
    values = summary.values()
    assert np.all(np.isfinite(values)), (mapping, summary.to_dict())
    scale = max(abs(summary.energy.get("dissipated", 0.0)), 1e-300)
    assert summary.work_per_cycle >= -1e-6 * scale, (mapping, summary.work_per_cycle)
    assert summary.peak_force > 0.0
