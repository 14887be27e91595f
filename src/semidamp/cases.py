"""Case files: one TOML file (or a mapping of the same structure) describes one case.

Every key is optional; an omitted key takes its Table 2 value, so an empty file is the
paper's passive nominal case. Unknown keys, wrong types and non-physical values raise
:class:`~semidamp.errors.InputError` naming the key (with the nearest valid key for a
typo). Azimuths and phases are in degrees here and radians everywhere inside.
"""

from __future__ import annotations

import copy
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from semidamp.activity import (
    MAX_ORDER,
    AbstractActivity,
    ConstantActivity,
    MultiharmonicActivity,
    PiecewiseCubicActivity,
    SaturatedActivity,
    SingleHarmonicActivity,
)
from semidamp.errors import InputError, shown, suggest
from semidamp.excitation import AbstractExcitation, HarmonicMotion, MultiharmonicMotion, SampledMotion
from semidamp.models import AbstractDamperModel, HydraulicDamper, IncompressibleDamper, SingleStateDamper
from semidamp.models.rotor import DEFAULT_LAG_MOMENT, HarmonicSeries, MemorylessRotorModel, Rotor, RotorModel
from semidamp.params import DamperGeometry, Fluid
from semidamp.parts import ACTUATOR_KINDS, Actuator, DynamicRelief, Friction, Replenishment
from semidamp.restrictors import (
    AbstractRestrictor,
    CircularOrifice,
    PolynomialLaw,
    Pseudosection,
    RationalPolynomialLaw,
    ReliefValve,
    ReynoldsOrifice,
    SlotValve,
    parallel,
)
from semidamp.solvers import SOLVERS, AbstractPeriodicSolver
from semidamp.valve import ActiveValve

NUMBER = (int, float)
LIST = list


class Key(NamedTuple):
    """One case-file key: its type, default, unit and the physical range it must lie in.

    ``low``/``high`` bound a number, or every number of a list (None: unbounded); they
    are the envelope of hydraulic dampers this tool is made for, wide enough for any real
    device and narrow enough that the numerics stay meaningful (a 1e-300 m opening or a
    1e300 1/Pa compressibility is a typo, not a damper).
    """

    type: Any
    default: Any
    unit: str = ""
    low: float | None = None
    high: float | None = None


#: The smallest nonzero compressibility (a bulk modulus of 1 TPa); 0 is the incompressible model.
MIN_COMPRESSIBILITY = 1e-12

#: Every key a case file may hold: table -> key -> Key.
SCHEMA: dict[str, dict[str, Key]] = {
    "damper": {
        "model": Key(str, "single-state"),
        "piston_area": Key(NUMBER, 0.0035, "m^2", 1e-6, 1.0),
        "chamber_volume": Key(NUMBER, 3.0e-4, "m^3", 1e-8, 1.0),
        "volume_ratio": Key(NUMBER, 1.0, "", 0.01, 100.0),
        "charge_pressure": Key(NUMBER, 3.0e6, "Pa", 1e3, 1e9),
        "leakage": Key(NUMBER, 0.0, "m^3/(s Pa)", 0.0, 1e-6),
    },
    "fluid": {
        # 0 selects the incompressible model; otherwise a bulk modulus of 1 MPa to 1 TPa
        "compressibility": Key(NUMBER, 1.39e-9, "1/Pa", 0.0, 1e-6),
        "bulk_modulus": Key(NUMBER, None, "Pa", 1e6, 1e12),
        "density": Key(NUMBER, 820.0, "kg/m^3", 1.0, 2e4),
        "viscosity": Key(NUMBER, 0.03, "Pa s", 1e-6, 1e3),
        "air_fraction": Key(NUMBER, 0.0, "", 0.0, 10.0),
        "polytropic_index": Key(NUMBER, 1.0, "", 1.0, 1.4),
        "atmospheric_pressure": Key(NUMBER, 101325.0, "Pa", 1e3, 1e7),
        "min_pressure": Key(NUMBER, 1.0, "Pa", 1e-3, 1e8),
    },
    "valve": {
        "kind": Key(str, "slot"),
        "discharge_coefficient": Key(NUMBER, 0.65, "", 0.01, 1.0),
        "width": Key(NUMBER, 0.005, "m", 1e-5, 1.0),
        "opening": Key(NUMBER, 0.0019, "m", 1e-6, 0.1),
        "diameter": Key(NUMBER, 0.0035, "m", 1e-5, 0.5),
        "length": Key(NUMBER, 0.001, "m", 1e-6, 1.0),
        "laminar": Key(bool, False),
        "control_table": Key(LIST, None, "", -1e6, 1e6),
        "pseudosection_table": Key(LIST, None, "m^3/(s Pa^0.5)", 0.0, 1.0),
        "control": Key(NUMBER, 1.0, "", -1e6, 1e6),
        "u_min": Key(NUMBER, None, "", -1e6, 1e6),
        "u_max": Key(NUMBER, None, "", -1e6, 1e6),
        "coefficient": Key(NUMBER, None, "Pa (s/m^3)^alpha", 1e-3, 1e25),
        "exponent": Key(NUMBER, 2.0, "", 0.0, 3.0),
        "coefficients": Key(LIST, None, "", 0.0, 1e25),
        "exponents": Key(LIST, None, "", 0.0, 3.0),
        "transition": Key(str, "none"),
        "critical_reynolds": Key(NUMBER, 1000.0, "", 1.0, 1e6),
    },
    "relief": {
        "model": Key(str, "static"),
        "max_area": Key(NUMBER, None, "m^2", 1e-9, 1.0),
        "crack_pressure": Key(NUMBER, None, "Pa", 1e3, 1e9),
        "full_open_pressure": Key(NUMBER, None, "Pa", 1e3, 1e9),
        "discharge_coefficient": Key(NUMBER, 0.65, "", 0.01, 1.0),
        "mass": Key(NUMBER, None, "kg", 0.0, 10.0),
        "damping_ratio": Key(NUMBER, 0.5, "", 0.0, 10.0),
        "seat_diameter": Key(NUMBER, None, "m", 1e-4, 0.1),
    },
    "replenishment": {
        "pressure": Key(NUMBER, None, "Pa", 1e3, 1e9),
        "crack_pressure": Key(NUMBER, 0.0, "Pa", 0.0, 1e8),
        "area": Key(NUMBER, 1e-5, "m^2", 1e-9, 1.0),
        "discharge_coefficient": Key(NUMBER, 0.65, "", 0.01, 1.0),
    },
    "actuator": {
        "kind": Key(str, "first-order"),
        "bandwidth": Key(NUMBER, None, "Hz", 1e-2, 1e6),
        "natural_frequency": Key(NUMBER, None, "Hz", 1e-2, 1e6),
        "damping_ratio": Key(NUMBER, 0.7, "", 1e-3, 10.0),
        "rate_limit": Key(NUMBER, None, "1/s", 1e-3, 1e9),
        "minimum": Key(NUMBER, None, "", -100.0, 100.0),
        "maximum": Key(NUMBER, None, "", -100.0, 100.0),
    },
    "friction": {
        "coulomb": Key(NUMBER, 0.0, "N", 0.0, 1e7),
        "viscous": Key(NUMBER, 0.0, "N s/m", 0.0, 1e9),
        "smoothing_velocity": Key(NUMBER, 1e-3, "m/s", 1e-7, 10.0),
    },
    "excitation": {
        "kind": Key(str, "harmonic"),
        "amplitude": Key(NUMBER, 0.01, "m", 1e-6, 10.0),
        "frequency": Key(NUMBER, 3.0, "Hz", 1e-3, 1e4),
        "cos": Key(LIST, None, "m", -10.0, 10.0),
        "sin": Key(LIST, None, "m", -10.0, 10.0),
        "mean": Key(NUMBER, 0.0, "m", -10.0, 10.0),
        "file": Key(str, None),
    },
    "activity": {
        "kind": Key(str, "constant"),
        "parameter": Key(str, None),
        "azimuth_deg": Key(LIST, None, "deg", 0.0, 360.0),
        "perturbation": Key(LIST, None, "", -100.0, 100.0),
        "order": Key(int, None, "", 1, MAX_ORDER),
        "amplitude": Key((int, float, list), None, "", -100.0, 100.0),
        "phase_deg": Key((int, float, list), 0.0, "deg", -1e4, 1e4),
        "phase_convention": Key(str, "eq30"),
        "cos": Key(LIST, None, "", -100.0, 100.0),
        "sin": Key(LIST, None, "", -100.0, 100.0),
        "form": Key(str, "normalized"),
        "mean": Key(NUMBER, None, "", -1e6, 1e6),
        "saturate": Key(bool, False),
        "minimum": Key(NUMBER, None, "", -100.0, 100.0),
        "maximum": Key(NUMBER, None, "", -100.0, 100.0),
    },
    "solver": {
        "method": Key(str, "auto"),
        "rtol": Key(NUMBER, 1e-10, "", 1e-13, 1e-2),
        "tolerance": Key(NUMBER, 1e-10, "", 1e-13, 1e-2),
        "integrator": Key(str, "auto"),
        "max_iterations": Key(int, 30, "", 1, 1000),
        "max_periods": Key(int, 200, "", 1, 100000),
        "start": Key(str, "quasi-static"),
    },
    "output": {
        "harmonics": Key(int, 8, "", 0, MAX_ORDER),
        "points": Key(int, 361, "", 3, 100001),
    },
    # the damper on a blade's lag hinge (MODEL.md section 9); defaults: the reference rotor
    "rotor": {
        "variant": Key(str, "articulated"),
        "blades": Key(int, 4, "", 2, 12),
        "frequency": Key(NUMBER, 3.0, "Hz", 0.1, 100.0),
        "radius": Key(NUMBER, 11.0, "m", 0.1, 100.0),
        "hinge_offset": Key(NUMBER, 0.45, "m", 0.0, 10.0),
        "blade_mass": Key(NUMBER, 150.0, "kg", 1e-3, 1e5),
        "blade_inertia": Key(NUMBER, 5565.0, "kg m^2", 1e-6, 1e7),
        "blade_first_moment": Key(NUMBER, 791.0, "kg m", 1e-6, 1e6),
        "lag_stiffness": Key(NUMBER, 0.0, "N m/rad", 0.0, 1e9),
        "structural_damping": Key(NUMBER, 0.0, "N m s/rad", 0.0, 1e8),
        "damper_arm": Key(NUMBER, 0.25, "m", 1e-3, 10.0),
    },
    "rotor.lag_moment": {
        "mean": Key(NUMBER, 0.0, "N m", -1e7, 1e7),
        "cos": Key(LIST, None, "N m", -1e7, 1e7),
        "sin": Key(LIST, None, "N m", -1e7, 1e7),
    },
    "rotor.flap": {
        "mean": Key(NUMBER, 0.0, "rad", -1.0, 1.0),
        "cos": Key(LIST, None, "rad", -1.0, 1.0),
        "sin": Key(LIST, None, "rad", -1.0, 1.0),
    },
    "rotor.lag_force": {
        "mean": Key(NUMBER, 0.0, "N", -1e8, 1e8),
        "cos": Key(LIST, None, "N", -1e8, 1e8),
        "sin": Key(LIST, None, "N", -1e8, 1e8),
    },
}
#: The embedded reference rotors (MODEL.md section 9): rotor.variant sets these defaults.
ROTOR_VARIANTS = {"articulated": {}, "soft-inplane": {"lag_stiffness": 0.71e6}}
#: Tables inside a table ([rotor.lag_moment] is the key lag_moment of [rotor] in TOML).
SUBTABLES = {"rotor": ("lag_moment", "flap", "lag_force")}

VALVE_KINDS = {
    "slot": {"discharge_coefficient", "width", "opening", "diameter", "length", "laminar", "transition",
             "critical_reynolds"},
    "orifice": {"discharge_coefficient", "width", "opening", "diameter", "length", "laminar", "transition",
                "critical_reynolds"},
    "pseudosection": {"control_table", "pseudosection_table", "control", "u_min", "u_max"},
    "polynomial": {"coefficient", "exponent"},
    "rational": {"coefficients", "exponents"},
}
ACTIVITY_KINDS = {
    "constant": {"parameter"},
    "piecewise": {"parameter", "azimuth_deg", "perturbation"},
    "harmonic": {"parameter", "order", "amplitude", "phase_deg", "phase_convention"},
    "multiharmonic": {"parameter", "cos", "sin", "amplitude", "phase_deg", "form", "mean"},
}
ACTIVITY_COMMON = {"kind", "saturate", "minimum", "maximum"}
EXCITATION_KINDS = {
    "harmonic": {"amplitude", "frequency"},
    "multiharmonic": {"frequency", "cos", "sin", "mean"},
    "sampled": {"file", "frequency"},
}
MULTIHARMONIC_FORMS = ("normalized", "absolute", "amplitude-phase")
TRANSITIONS = ("none", "reynolds")
RELIEF_MODELS = ("static", "dynamic")
DAMPER_MODELS = ("single-state", "two-chamber")


def _type_name(kind: Any) -> str:
    names = {int: "an integer", float: "a number", str: "a string", bool: "true or false", list: "a list"}
    if kind == NUMBER:
        return "a number"
    if isinstance(kind, tuple):
        if int in kind and float in kind:  # an integer is a number: say it once
            kind = tuple(k for k in kind if k is not int)
        return " or ".join(dict.fromkeys(names.get(k, k.__name__) for k in kind))
    return names.get(kind, kind.__name__)


def _number(value: Any) -> float | None:
    """The value as a finite float, or None when it is not one (an int too large for a
    float, 10**400, is not one either)."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    try:
        number = float(value)
    except OverflowError:
        return None
    return number if math.isfinite(number) else None


def _range_text(spec: Key) -> str:
    unit = f" {spec.unit}" if spec.unit else ""
    return f"[{spec.low:g}, {spec.high:g}]{unit}"


def _check_value(key: str, value: Any, spec: Key) -> None:
    """Raise an InputError naming ``key`` unless ``value`` has the key's type and lies in its range."""
    kinds = spec.type if isinstance(spec.type, tuple) else (spec.type,)
    ok = isinstance(value, kinds) and not (isinstance(value, bool) and bool not in kinds)
    if not ok:
        raise InputError(f"{key} must be {_type_name(spec.type)}, got {shown(value)}.")
    items = value if isinstance(value, list) else [value]
    if isinstance(value, str) or bool in kinds:
        return
    for i, item in enumerate(items):
        name = f"{key}[{i}]" if isinstance(value, list) else key
        number = _number(item)
        if number is None:
            unit = f" (in {spec.unit})" if spec.unit else ""
            raise InputError(f"{name} = {shown(item)} must be a finite number{unit}.")
        if spec.low is not None and not (spec.low <= number <= spec.high):
            raise InputError(f"{name} = {number:g}{f' {spec.unit}' if spec.unit else ''} is outside the allowed "
                             f"range {_range_text(spec)}.")


def validate_mapping(mapping: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Check structure, keys and types; return a deep copy with defaults not yet filled."""
    if not isinstance(mapping, Mapping):
        raise InputError(f"a case must be a mapping of tables, got {type(mapping).__name__}.")
    checked: dict[str, dict[str, Any]] = {}
    flat: dict[str, Any] = {}
    blades = None
    for table, content in mapping.items():
        if table == "rotor.blade":  # the flat form of [[rotor.blade]] (a case's own mapping)
            blades = _check_blades(content)
            continue
        flat[table] = content
        if table == "rotor" and isinstance(content, Mapping) and "blade" in content:
            content = {k: v for k, v in content.items() if k != "blade"}
            flat[table] = content
            blades = _check_blades(mapping["rotor"]["blade"])
        if table in SUBTABLES and isinstance(content, Mapping):
            inner = {k: v for k, v in content.items() if k in SUBTABLES[table] and isinstance(v, Mapping)}
            flat[table] = {k: v for k, v in content.items() if k not in inner}
            flat.update({f"{table}.{k}": v for k, v in inner.items()})
    for table, content in flat.items():
        if table not in SCHEMA:
            raise InputError(
                f"unknown table [{table}]{suggest(table, SCHEMA)}; allowed: {', '.join(SCHEMA)}."
            )
        if not isinstance(content, Mapping):
            raise InputError(f"[{table}] must be a table of keys, got {content!r}.")
        keys = SCHEMA[table]
        for key, value in content.items():
            if key in SUBTABLES.get(table, ()):  # a sub-table given as a value
                raise InputError(f"{table}.{key} must be a table of keys ([{table}.{key}] in TOML), got "
                                 f"{shown(value)}.")
            if key not in keys:
                names = list(keys) + [f"[{table}.{sub}]" for sub in SUBTABLES.get(table, ())]
                near = suggest(key, list(keys) + list(SUBTABLES.get(table, ())))
                raise InputError(f"unknown key {table}.{key}{near}; allowed in [{table}]: {', '.join(names)}.")
            _check_value(f"{table}.{key}", value, keys[key])
        checked[table] = copy.deepcopy(dict(content))
    if blades is not None:
        checked["rotor.blade"] = blades
    return checked


#: The tables a [[rotor.blade]] entry may change for its blade (its damper and valve schedule).
BLADE_TABLES = ("damper", "fluid", "valve", "activity", "relief", "replenishment", "actuator", "friction")


def _check_blades(entries: Any) -> list[dict]:
    """[[rotor.blade]] entries: ``index`` (1..N_b) and the damper tables that differ on that blade."""
    if not isinstance(entries, list) or not all(isinstance(e, Mapping) for e in entries):
        raise InputError("rotor.blade must be a list of tables ([[rotor.blade]] in TOML), each with an index.")
    out, seen = [], set()
    for n, entry in enumerate(entries):
        if "index" not in entry:
            raise InputError(f"rotor.blade[{n}] needs an index (the blade's number, 1..rotor.blades).")
        index = entry["index"]
        if isinstance(index, bool) or not isinstance(index, int) or index < 1:
            raise InputError(f"rotor.blade[{n}].index must be an integer >= 1, got {shown(index)}.")
        if index in seen:
            raise InputError(f"rotor.blade index {index} is given twice.")
        seen.add(index)
        tables = {k: v for k, v in entry.items() if k != "index"}
        for table in tables:
            if table not in BLADE_TABLES:
                raise InputError(f"rotor.blade[{n}].{table}: a blade may change only "
                                 f"{', '.join(BLADE_TABLES)}{suggest(table, BLADE_TABLES)}.")
        try:
            validate_mapping(tables)  # the same keys, types and ranges as the case's own tables
        except InputError as exc:
            raise InputError(f"rotor.blade[{n}] (blade {index}): {exc}") from None
        out.append({"index": index, **copy.deepcopy(tables)})
    return out


def _get(spec: Mapping[str, Any], table: str, key: str) -> Any:
    value = spec.get(table, {}).get(key)
    return SCHEMA[table][key][1] if value is None else value


def _only(spec: Mapping[str, Any], table: str, allowed: set[str], kind: str) -> None:
    for key in spec.get(table, {}):
        if key != "kind" and key not in allowed:
            raise InputError(
                f"{table}.{key} is not used by {table}.kind = '{kind}'; "
                f"keys of this kind: {', '.join(sorted(allowed))}."
            )


def _kind(spec, table: str, kinds: Mapping[str, Any]) -> str:
    kind = _get(spec, table, "kind")
    if kind not in kinds:
        raise InputError(f"{table}.kind = '{kind}' is unknown{suggest(kind, kinds)}; allowed: {', '.join(kinds)}.")
    return kind


def build_fluid(spec) -> Fluid:
    fluid = spec.get("fluid", {})
    if "compressibility" in fluid and "bulk_modulus" in fluid:
        raise InputError("give fluid.compressibility (1/Pa) or fluid.bulk_modulus (Pa), not both.")
    if "bulk_modulus" in fluid:
        modulus = fluid["bulk_modulus"]
        if not modulus > 0:
            raise InputError(f"fluid.bulk_modulus = {modulus:g} Pa must be > 0.")
        beta = 1.0 / modulus
    else:
        beta = _get(spec, "fluid", "compressibility")
        if 0.0 < beta < MIN_COMPRESSIBILITY:
            raise InputError(
                f"fluid.compressibility = {beta:g} 1/Pa is not allowed: it must be 0 (the incompressible model) "
                f"or in [{MIN_COMPRESSIBILITY:g}, {SCHEMA['fluid']['compressibility'].high:g}] 1/Pa."
            )
    return Fluid(beta, _get(spec, "fluid", "density"), _get(spec, "fluid", "viscosity"),
                 _get(spec, "fluid", "air_fraction"), _get(spec, "fluid", "polytropic_index"),
                 _get(spec, "fluid", "atmospheric_pressure"), _get(spec, "fluid", "min_pressure"))


def build_restrictor(spec, fluid: Fluid) -> AbstractRestrictor:
    kind = _kind(spec, "valve", VALVE_KINDS)
    _only(spec, "valve", VALVE_KINDS[kind], kind)

    def g(key):
        return _get(spec, "valve", key)

    transition = g("transition")
    if transition not in TRANSITIONS:
        raise InputError(f"valve.transition = {transition!r} is unknown{suggest(str(transition), TRANSITIONS)}; "
                         f"allowed: {', '.join(TRANSITIONS)}.")
    if transition == "none" and "critical_reynolds" in spec.get("valve", {}):
        raise InputError("valve.critical_reynolds applies with valve.transition = 'reynolds'.")
    if transition == "reynolds":
        if g("laminar"):
            raise InputError("valve.laminar and valve.transition = 'reynolds' both model the laminar flow: choose one.")
        length = g("opening") if kind == "slot" else g("diameter")
        main: AbstractRestrictor = ReynoldsOrifice(length, g("width") if kind == "slot" else 0.0,
                                                   g("discharge_coefficient"), fluid.density, fluid.viscosity,
                                                   g("critical_reynolds"))
    elif kind == "slot":
        main = SlotValve(g("width"), g("opening"), g("discharge_coefficient"),
                         fluid.density, fluid.viscosity, g("length"), g("laminar"))
    elif kind == "orifice":
        main = CircularOrifice(g("diameter"), g("discharge_coefficient"), fluid.density,
                               fluid.viscosity, g("length"), g("laminar"))
    elif kind == "pseudosection":
        if g("control_table") is None or g("pseudosection_table") is None:
            raise InputError("valve.kind = 'pseudosection' needs valve.control_table and valve.pseudosection_table.")
        main = Pseudosection(tuple(g("control_table")), tuple(g("pseudosection_table")), g("control"),
                             g("u_min"), g("u_max"))
    elif kind == "polynomial":
        if g("coefficient") is None:
            raise InputError("valve.kind = 'polynomial' needs valve.coefficient (q_E of Eq. 8).")
        main = PolynomialLaw(g("coefficient"), g("exponent"))
    else:
        if g("coefficients") is None or g("exponents") is None:
            raise InputError("valve.kind = 'rational' needs valve.coefficients and valve.exponents.")
        main = RationalPolynomialLaw(tuple(g("coefficients")), tuple(g("exponents")))
    if "relief" in spec and not _dynamic_relief(spec):
        missing = [k for k in ("max_area", "crack_pressure", "full_open_pressure") if k not in spec["relief"]]
        if missing:
            raise InputError(f"[relief] needs {', '.join('relief.' + k for k in missing)}.")
        relief = ReliefValve(_get(spec, "relief", "max_area"), _get(spec, "relief", "crack_pressure"),
                             _get(spec, "relief", "full_open_pressure"),
                             _get(spec, "relief", "discharge_coefficient"), fluid.density)
        main = parallel(main, relief)
    return main


def build_activity(spec) -> AbstractActivity:
    kind = _kind(spec, "activity", ACTIVITY_KINDS)
    _only(spec, "activity", ACTIVITY_KINDS[kind] | ACTIVITY_COMMON, kind)
    table = spec.get("activity", {})

    def need(key):
        if key not in table:
            raise InputError(f"activity.kind = '{kind}' needs activity.{key}.")
        return table[key]

    if kind == "constant":
        activity: AbstractActivity = ConstantActivity()
    elif kind == "piecewise":
        activity = PiecewiseCubicActivity.from_degrees(need("azimuth_deg"), need("perturbation"))
    elif kind == "harmonic":
        amplitude = need("amplitude")
        phase = table.get("phase_deg", 0.0)
        if isinstance(amplitude, list) or isinstance(phase, list):
            raise InputError("activity.kind = 'harmonic' takes one activity.amplitude and one activity.phase_deg.")
        activity = SingleHarmonicActivity(need("order"), float(amplitude), math.radians(phase),
                                          table.get("phase_convention", "eq30"))
    else:
        form = table.get("form", "normalized")
        if form not in MULTIHARMONIC_FORMS:
            raise InputError(
                f"activity.form = '{form}' is unknown{suggest(form, MULTIHARMONIC_FORMS)}; "
                f"allowed: {', '.join(MULTIHARMONIC_FORMS)}."
            )
        if form == "amplitude-phase" or ("amplitude" in table and form == "normalized"):
            for key in ("cos", "sin", "mean"):
                if key in table:
                    raise InputError(f"activity.{key} cannot be combined with activity.amplitude / phase_deg.")
            amplitude = need("amplitude")
            phase = table.get("phase_deg", [0.0] * len(amplitude) if isinstance(amplitude, list) else 0.0)
            amplitude = amplitude if isinstance(amplitude, list) else [amplitude]
            phase = phase if isinstance(phase, list) else [phase]
            activity = MultiharmonicActivity.from_amplitude_phase(amplitude, np.radians(phase))
        else:
            if "amplitude" in table or "phase_deg" in table:
                raise InputError(
                    f"activity.form = '{form}' takes activity.cos and activity.sin, not amplitude/phase_deg."
                )
            cos, sin = table.get("cos", []), table.get("sin", [])
            if form == "absolute":
                activity = MultiharmonicActivity.from_absolute(need("mean"), cos, sin)
            else:
                if "mean" in table:
                    raise InputError("activity.mean belongs to activity.form = 'absolute' (Eq. 26).")
                activity = MultiharmonicActivity(tuple(cos), tuple(sin))
    if table.get("saturate", False):
        lower = table.get("minimum")
        if lower is None:
            raise InputError("activity.saturate = true needs activity.minimum (normalized, > 0).")
        activity = SaturatedActivity(activity, float(lower), float(table.get("maximum", np.inf)))
    elif "minimum" in table or "maximum" in table:
        raise InputError("activity.minimum / activity.maximum only apply with activity.saturate = true.")
    return activity


def build_excitation(spec, base_dir: Path | None) -> AbstractExcitation:
    kind = _kind(spec, "excitation", EXCITATION_KINDS)
    _only(spec, "excitation", EXCITATION_KINDS[kind], kind)
    table = spec.get("excitation", {})
    if kind == "harmonic":
        return HarmonicMotion(_get(spec, "excitation", "amplitude"), _get(spec, "excitation", "frequency"))
    if kind == "multiharmonic":
        return MultiharmonicMotion(_get(spec, "excitation", "frequency"), tuple(table.get("cos", [])),
                                   tuple(table.get("sin", [])), table.get("mean", 0.0))
    if "file" not in table:
        raise InputError("excitation.kind = 'sampled' needs excitation.file (a CSV record).")
    path = Path(table["file"])
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    return SampledMotion.from_csv(path, table.get("frequency"))


def _dynamic_relief(spec) -> bool:
    """relief.model = 'dynamic' with a mass > 0 (a massless poppet is the static valve)."""
    table = spec.get("relief", {})
    model = table.get("model", "static")
    if model not in RELIEF_MODELS:
        raise InputError(f"relief.model = {model!r} is unknown{suggest(str(model), RELIEF_MODELS)}; "
                         f"allowed: {', '.join(RELIEF_MODELS)}.")
    if model == "static":
        for key in ("mass", "seat_diameter", "damping_ratio"):
            if key in table:
                raise InputError(f"relief.{key} belongs to relief.model = 'dynamic'.")
        return False
    return table.get("mass", 0.0) > 0.0


def build_dynamic_relief(spec, fluid: Fluid) -> DynamicRelief | None:
    if "relief" not in spec or not _dynamic_relief(spec):
        return None
    table = spec["relief"]
    missing = [k for k in ("max_area", "crack_pressure", "full_open_pressure", "mass", "seat_diameter")
               if k not in table]
    if missing:
        raise InputError(f"relief.model = 'dynamic' needs {', '.join('relief.' + k for k in missing)}.")
    return DynamicRelief(table["max_area"], table["crack_pressure"], table["full_open_pressure"], table["mass"],
                         table["seat_diameter"], _get(spec, "relief", "damping_ratio"),
                         _get(spec, "relief", "discharge_coefficient"), fluid.density)


def build_actuator(spec) -> Actuator | None:
    if "actuator" not in spec:
        return None
    table = spec["actuator"]
    kind = _kind(spec, "actuator", {k: None for k in ACTUATOR_KINDS})
    own = {"first-order": {"bandwidth"}, "second-order": {"natural_frequency", "damping_ratio"}}[kind]
    common = {"rate_limit", "minimum", "maximum"}
    _only(spec, "actuator", own | common, kind)
    needed = "bandwidth" if kind == "first-order" else "natural_frequency"
    if needed not in table:
        raise InputError(f"actuator.kind = '{kind}' needs actuator.{needed} (Hz).")
    return Actuator(kind, bandwidth=table.get("bandwidth", np.inf), natural_frequency=table.get("natural_frequency",
                    np.inf), damping_ratio=_get(spec, "actuator", "damping_ratio"),
                    rate_limit=table.get("rate_limit", np.inf), minimum=table.get("minimum", -np.inf),
                    maximum=table.get("maximum", np.inf))


def build_replenishment(spec, fluid: Fluid) -> Replenishment | None:
    if "replenishment" not in spec:
        return None
    if "pressure" not in spec["replenishment"]:
        raise InputError("[replenishment] needs replenishment.pressure (Pa absolute, the compensator's).")
    return Replenishment(spec["replenishment"]["pressure"], _get(spec, "replenishment", "crack_pressure"),
                         _get(spec, "replenishment", "area"), _get(spec, "replenishment", "discharge_coefficient"),
                         fluid.density)


def build_friction(spec) -> Friction | None:
    if "friction" not in spec:
        return None
    return Friction(_get(spec, "friction", "coulomb"), _get(spec, "friction", "viscous"),
                    _get(spec, "friction", "smoothing_velocity"))


def build_solver(spec) -> AbstractPeriodicSolver:
    table = spec.get("solver", {})
    method = _get(spec, "solver", "method")
    if method not in SOLVERS:
        raise InputError(
            f"solver.method = '{method}' is unknown{suggest(method, SOLVERS)}; allowed: {', '.join(SOLVERS)}."
        )
    common = {k: table[k] for k in ("rtol", "tolerance", "integrator") if k in table}
    own = {"auto": ("max_iterations",), "compiled": ("max_iterations",), "shooting": ("max_iterations",),
           "marching": ("max_periods", "start")}[method]
    for key in table:
        if key not in common and key != "method" and key not in own:
            raise InputError(f"solver.{key} does not apply to solver.method = '{method}'.")
    extra = {k: table[k] for k in own if k in table}
    return SOLVERS[method](**common, **extra)


@dataclass
class Case:
    """A validated case: the physical objects and the settings to solve and report it."""

    geometry: DamperGeometry
    fluid: Fluid
    valve: ActiveValve
    excitation: AbstractExcitation
    solver: AbstractPeriodicSolver
    harmonics: int = 8
    points: int = 361
    mapping: dict[str, dict[str, Any]] = field(default_factory=dict)
    name: str = "case"
    chambers: str = "single-state"
    actuator: Actuator | None = None
    relief: DynamicRelief | None = None
    replenishment: Replenishment | None = None
    friction: Friction | None = None
    rotor: Rotor | None = None
    _model: AbstractDamperModel | None = field(default=None, repr=False, compare=False)

    @property
    def plain(self) -> bool:
        """The paper's model: a single state, no actuator, no dynamic parts, no friction."""
        return (self.chambers == "single-state" and self.actuator is None and self.relief is None
                and self.replenishment is None and self.friction is None and self.geometry.leakage == 0.0)

    def model(self) -> AbstractDamperModel:
        """The state equation: the memoryless damper for beta0 = 0 (Eq. 8), the paper's
        single-state damper (Eq. 16, the NumPy implementation), or the hydraulic damper of
        the real device's parts (two chambers, actuator, relief poppets, friction)."""
        if self._model is None and self.rotor is not None:
            parts = {"geometry": self.geometry, "fluid": self.fluid, "valve": self.valve, "chambers": self.chambers,
                     "actuator": self.actuator, "relief": self.relief, "replenishment": self.replenishment,
                     "friction": self.friction}
            self._model = (MemorylessRotorModel(parts, self.rotor) if self.fluid.incompressible
                           else RotorModel(parts, self.rotor))
        if self._model is None:
            if self.fluid.incompressible:
                if not self.plain:
                    raise InputError("fluid.compressibility = 0 (the memoryless model) cannot carry "
                                     "damper.model = 'two-chamber', an [actuator], a dynamic relief valve, "
                                     "[replenishment] or [friction]: give the fluid a compressibility.")
                self._model = IncompressibleDamper(self.geometry, self.fluid, self.valve, self.excitation)
            elif self.plain:
                self._model = SingleStateDamper(self.geometry, self.fluid, self.valve, self.excitation)
            else:
                self._model = HydraulicDamper(self.geometry, self.fluid, self.valve, self.excitation, self.chambers,
                                              self.actuator, self.relief, self.replenishment, self.friction)
        return self._model

    def with_values(self, changes: Mapping[str, Any]) -> Case:
        """A new case with dotted keys changed, e.g. ``{"activity.phase_deg": 90}``."""
        return load_case(with_dotted_values(self.mapping, changes), name=self.name)


def with_dotted_values(mapping: Mapping[str, Any], changes: Mapping[str, Any]) -> dict:
    """A deep copy of a case mapping with dotted keys changed (``{"activity.phase_deg": 90}``)."""
    mapping = copy.deepcopy(dict(mapping))
    for dotted, value in changes.items():
        table, _, key = dotted.partition(".")
        if not key:
            raise InputError(f"'{dotted}' is not a dotted case key like 'activity.phase_deg'.")
        mapping.setdefault(table, {})[key] = value
    return mapping


def read_toml(path: Path, what: str) -> dict:
    """The mapping of a TOML file; a missing or malformed file is an InputError naming it."""
    try:
        return tomllib.loads(Path(path).read_text())
    except OSError as exc:
        raise InputError(f"cannot read {what} '{path}': {exc.strerror}.") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"{what} '{path}' is not valid TOML: {exc}.") from None


def read_source(source: str | Path | Mapping[str, Any], what: str) -> tuple[dict, Path | None]:
    """(mapping, folder for relative paths) of a TOML path or a mapping given directly."""
    if isinstance(source, str | Path):
        return read_toml(Path(source), what), Path(source).parent
    return dict(source), None


def load_case(source: str | Path | Mapping[str, Any] | None = None, name: str | None = None) -> Case:
    """A case from a TOML file path, a mapping of the TOML's structure, or None (Table 2)."""
    base_dir = None
    if source is None:
        mapping: Mapping[str, Any] = {}
        name = name or "table2"
    elif isinstance(source, str | Path):
        path = Path(source)
        mapping = read_toml(path, "case file")
        base_dir = path.parent
        name = name or path.stem
    else:
        mapping = source
    return _build_case(validate_mapping(mapping), base_dir, name)


#: The tables each part of a case is built from: a :class:`CaseFamily` member rebuilds a part
#: only when one of them changed, and shares the others with the family's base case.
PART_TABLES: dict[str, frozenset[str]] = {
    "fluid": frozenset({"fluid"}),
    "geometry": frozenset({"damper"}),
    "restrictor": frozenset({"valve", "relief", "fluid"}),
    "activity": frozenset({"activity"}),
    "valve": frozenset({"valve", "relief", "fluid", "activity"}),
    "excitation": frozenset({"excitation"}),
    "solver": frozenset({"solver"}),
    "actuator": frozenset({"actuator"}),
    "relief": frozenset({"relief", "fluid"}),
    "replenishment": frozenset({"replenishment", "fluid"}),
    "friction": frozenset({"friction"}),
}


def _build_case(spec: dict, base_dir: Path | None, name: str | None, like: Case | None = None,
                changed: frozenset[str] = frozenset()) -> Case:
    """The case of a validated ``spec``. With ``like`` (a case of the same spec except the
    ``changed`` tables, and no rotor) the parts built only from unchanged tables are taken
    from it; every check that involves a changed table runs again."""

    def reused(part: str) -> bool:
        return like is not None and not (PART_TABLES[part] & changed)

    fluid = like.fluid if reused("fluid") else build_fluid(spec)
    chambers = _get(spec, "damper", "model")
    if chambers not in DAMPER_MODELS:
        raise InputError(f"damper.model = {chambers!r} is unknown{suggest(str(chambers), DAMPER_MODELS)}; "
                         f"allowed: {', '.join(DAMPER_MODELS)}.")
    if chambers == "single-state":
        for key in ("charge_pressure",):
            if key in spec.get("damper", {}):
                raise InputError(f"damper.{key} belongs to damper.model = 'two-chamber'.")
        for key in ("air_fraction", "polytropic_index", "atmospheric_pressure", "min_pressure"):
            if key in spec.get("fluid", {}):
                raise InputError(f"fluid.{key} needs absolute chamber pressures: set damper.model = 'two-chamber'.")
    if reused("geometry"):
        geometry = like.geometry
    else:
        geometry = DamperGeometry(_get(spec, "damper", "piston_area"), _get(spec, "damper", "chamber_volume"),
                                  _get(spec, "damper", "volume_ratio"), _get(spec, "damper", "charge_pressure"),
                                  _get(spec, "damper", "leakage"))
    if reused("valve"):
        valve = like.valve
    else:
        restrictor = like.valve.restrictor if reused("restrictor") else build_restrictor(spec, fluid)
        activity = like.valve.activity if reused("activity") else build_activity(spec)
        parameter = spec.get("activity", {}).get("parameter", "")
        valve = ActiveValve(restrictor, activity, parameter)
    rotor = build_rotor(spec)
    excitation = like.excitation if reused("excitation") else build_excitation(spec, base_dir)
    harmonics = _get(spec, "output", "harmonics")
    points = _get(spec, "output", "points")
    if harmonics < 0:
        raise InputError(f"output.harmonics = {harmonics} must be >= 0.")
    if points < 3:
        raise InputError(f"output.points = {points} must be >= 3.")
    case = Case(geometry, fluid, valve, excitation, like.solver if reused("solver") else build_solver(spec),
                harmonics, points, spec, name or "case", chambers,
                like.actuator if reused("actuator") else build_actuator(spec),
                like.relief if reused("relief") else build_dynamic_relief(spec, fluid),
                like.replenishment if reused("replenishment") else build_replenishment(spec, fluid),
                like.friction if reused("friction") else build_friction(spec), rotor)
    model = case.model()  # checks the stroke against the chambers now, at the boundary
    if rotor is not None:
        case.excitation = model.excitation  # the blade's motion, as first estimated
    return case


class CaseFamily:
    """Cases that differ from one base mapping only in the values of some keys: a sweep's
    points, an optimiser's or a Monte Carlo's trial cases.

    The base is validated and built once. A member checks only its changed values (type and
    range, the same errors as :func:`load_case`) and rebuilds only the parts built from the
    tables they are in; the other parts are the base's own objects. A member equals
    :func:`load_case` of its whole mapping. A base with a rotor, or a change outside the
    plain case tables, takes the whole :func:`load_case` path.
    """

    def __init__(self, base: Mapping[str, Any] | None = None, name: str | None = None,
                 base_dir: Path | None = None) -> None:
        self.mapping = copy.deepcopy(dict(base or {}))
        self.name = name
        self.base_dir = base_dir
        self.spec = validate_mapping(self.mapping)
        self.base = _build_case(self.spec, base_dir, name)
        self.plain = self.base.rotor is None and not any(t in SUBTABLES or t not in SCHEMA for t in self.spec)

    def case(self, changes: Mapping[str, Any]) -> Case:
        """The base case with dotted keys changed, e.g. ``{"activity.phase_deg": 90.0}``."""
        spec = dict(self.spec)  # tables shared with the base until a change copies them
        changed: set[str] = set()
        for dotted, value in changes.items():
            table, _, key = dotted.partition(".")
            keys = SCHEMA.get(table)
            if not self.plain or table in SUBTABLES or keys is None or key not in keys:
                return load_case(with_dotted_values(self.mapping, changes), self.name)
            _check_value(dotted, value, keys[key])
            if table not in changed:
                spec[table] = dict(spec.get(table, {}))
                changed.add(table)
            spec[table][key] = value if type(value) in (int, float, bool, str) else copy.deepcopy(value)
        return _build_case(spec, self.base_dir, self.name, self.base, frozenset(changed))

    def member(self, mapping: Mapping[str, Any]) -> Case:
        """The case of a whole ``mapping``: a member when it has the base's tables and keys
        (values may differ; keys may be added), else :func:`load_case` of it."""
        if (not self.plain or not isinstance(mapping, Mapping)
                or any(t not in SCHEMA or t in SUBTABLES or t.startswith("rotor") for t in mapping)):
            return load_case(mapping, self.name)
        changes: dict[str, Any] = {}
        for table, content in mapping.items():
            if not isinstance(content, Mapping):
                return load_case(mapping, self.name)
            base = self.mapping.get(table, {})
            if set(base) - set(content):  # a key of the base left out: its default applies
                return load_case(mapping, self.name)
            changes.update({f"{table}.{key}": value for key, value in content.items()
                            if key not in base or base[key] != value or type(base[key]) is not type(value)})
        if set(self.mapping) - set(mapping):
            return load_case(mapping, self.name)
        return self.case(changes)


def build_rotor(spec) -> Rotor | None:
    """The rotor of a case with a [rotor] table (or any of its sub-tables), else None."""
    if not any(table == "rotor" or table.startswith("rotor.") for table in spec):
        return None
    if "excitation" in spec:
        raise InputError("a [rotor] case moves the damper by the blade's lag motion: remove the [excitation] table "
                         "(the damper's stroke is y_P = rotor.damper_arm * zeta).")

    def series(name: str, unit: str, default: HarmonicSeries | None) -> HarmonicSeries | None:
        table = spec.get(f"rotor.{name}")
        if table is None:
            return default
        return HarmonicSeries(table.get("mean", 0.0), tuple(table.get("cos", [])), tuple(table.get("sin", [])),
                              f"rotor.{name}", unit)

    variant = _get(spec, "rotor", "variant")
    if variant not in ROTOR_VARIANTS:
        raise InputError(f"rotor.variant = {variant!r} is unknown{suggest(str(variant), ROTOR_VARIANTS)}; allowed: "
                         f"{', '.join(ROTOR_VARIANTS)}.")
    given = spec.get("rotor", {})
    values = {key: given.get(key, ROTOR_VARIANTS[variant].get(key, SCHEMA["rotor"][key].default))
              for key in SCHEMA["rotor"] if key != "variant"}
    for entry in spec.get("rotor.blade", []):
        if entry["index"] > values["blades"]:
            raise InputError(f"rotor.blade index {entry['index']} is beyond rotor.blades = {values['blades']}.")
    return Rotor(**values,
                 lag_moment=series("lag_moment", "N m", DEFAULT_LAG_MOMENT), flap=series("flap", "rad", None),
                 lag_force=series("lag_force", "N", None))
