import re

import numpy as np
import pytest

from semidamp import InputError
from semidamp.restrictors import (
    CircularOrifice,
    LaminarTurbulent,
    PolynomialLaw,
    Pseudosection,
    RationalPolynomialLaw,
    ReliefValve,
    ReynoldsOrifice,
    SlotValve,
    parallel,
    series,
)

DP = np.array([-8e6, -1e5, -3.0, 0.0, 1e-6, 2.5, 4e4, 1e6, 9e6])
Q = np.array([-1e-3, -2e-5, -1e-9, 0.0, 1e-12, 3e-7, 5e-4, 2e-3])


EVERY_RESTRICTOR = [
    SlotValve(),
    SlotValve(laminar=True),
    CircularOrifice(),
    CircularOrifice(laminar=True),
    LaminarTurbulent(2e9, 1e13),
    PolynomialLaw(2e9, 1.0),
    PolynomialLaw(5e12, 2.0),
    PolynomialLaw(1e10, 1.5),
    Pseudosection([0.0, 0.5, 1.0, 2.0], [0.0, 1e-7, 3e-7, 5e-7], control=1.3),
    RationalPolynomialLaw((1e9, 4e12, 1e14), (1.0, 2.0, 2.5)),
    series(SlotValve(), CircularOrifice(), LaminarTurbulent(1e8, 1e12)),
    parallel(SlotValve(), CircularOrifice()),
    parallel(SlotValve(), ReliefValve(2e-5, 4e6, 8e6)),
    ReynoldsOrifice(0.0035),
    ReynoldsOrifice(0.0019, width=0.005),
]


def test_slot_valve_matches_the_orifice_equation_by_hand():
    # Eq. 28 with Table 2: Q = C_D b_V x_V sqrt(2 dp / rho)
    q = SlotValve().flow(1.0e6)
    assert q == pytest.approx(0.65 * 0.005 * 0.0019 * (2.0e6 / 820.0) ** 0.5, rel=1e-15)
    assert SlotValve().flow(-1.0e6) == pytest.approx(-q, rel=1e-15)
    # dp = rho / (2 (C_D A)^2) Q|Q|
    d2 = 820.0 / (2.0 * (0.65 * 0.005 * 0.0019) ** 2)
    assert SlotValve().pressure_drop(3e-4) == pytest.approx(d2 * 9e-8, rel=1e-14)


def test_circular_orifice_area_and_laminar_coefficient():
    o = CircularOrifice(diameter=0.004, laminar=True)
    assert o.area == pytest.approx(np.pi * 0.004**2 / 4)
    assert o.d1 == pytest.approx(128 * 0.03 * 0.001 / (np.pi * 0.004**4))
    s = SlotValve(laminar=True)
    assert s.d1 == pytest.approx(12 * 0.03 * 0.001 / (0.005 * 0.0019**3))


@pytest.mark.parametrize("restrictor", [r for r in EVERY_RESTRICTOR if r.has_pressure_drop],
                         ids=lambda r: type(r).__name__)
def test_flow_and_pressure_drop_are_inverse(restrictor):
    assert np.allclose(restrictor.pressure_drop(restrictor.flow(DP)), DP, rtol=1e-12, atol=1e-12)
    assert np.allclose(restrictor.flow(restrictor.pressure_drop(Q)), Q, rtol=1e-12, atol=1e-22)
    # directional law: odd in dp
    assert np.array_equal(restrictor.flow(-DP), -restrictor.flow(DP))


def test_turbulent_slope_is_infinite_at_zero_and_laminar_term_bounds_it():
    with np.errstate(divide="ignore"):
        assert np.isinf(SlotValve().flow_derivative(0.0))
    s = SlotValve(laminar=True)
    assert s.flow_derivative(0.0) == pytest.approx(1.0 / s.d1)


def test_eq9_does_not_cancel_when_the_laminar_term_dominates():
    law = LaminarTurbulent(1e12, 1e10)
    dp = 1e-3  # D1^2 >> 4 D2 dp: the textbook root would lose every digit here
    series_expansion = dp / law.d1 - law.d2 * dp**2 / law.d1**3
    assert law.flow(dp) == pytest.approx(series_expansion, rel=1e-15)


def test_series_and_parallel_of_orifices_have_closed_forms():
    a, b = SlotValve(width=0.005), SlotValve(width=0.003)
    # in series: 1 / A_eff^2 = 1/A_1^2 + 1/A_2^2 ; in parallel: areas add
    area_series = (1 / a.area**2 + 1 / b.area**2) ** -0.5
    eq_series = SlotValve(width=area_series / a.opening)
    eq_parallel = SlotValve(width=(a.area + b.area) / a.opening)
    assert np.allclose(series(a, b).flow(DP), eq_series.flow(DP), rtol=1e-12, atol=0)
    assert np.allclose(parallel(a, b).flow(DP), eq_parallel.flow(DP), rtol=1e-14, atol=0)
    assert np.allclose(parallel(a, b, a).flow(DP), (2 * a.flow(DP) + b.flow(DP)), rtol=1e-14)


def test_polynomial_law_friction_linear_quadratic():
    assert PolynomialLaw(3e6, 0.0).pressure_drop(-2e-4) == -3e6
    assert PolynomialLaw(2e9, 1.0).flow(4e6) == pytest.approx(2e-3)
    assert PolynomialLaw(5e12, 2.0).flow(5e6) == pytest.approx(1e-3)
    with pytest.raises(InputError, match="friction"):
        PolynomialLaw(3e6, 0.0).flow(1.0)


def test_rational_polynomial_law_by_hand():
    law = RationalPolynomialLaw((1e9, 4e12), (1.0, 2.0))
    # 1e9 Q + 4e12 Q^2 = dp at Q = 1e-3: 1e6 + 4e6
    assert law.flow(5e6) == pytest.approx(1e-3, rel=1e-13)


def test_relief_valve_opens_between_crack_and_full_pressure():
    r = ReliefValve(max_area=2e-5, crack_pressure=4e6, full_open_pressure=8e6)
    assert r.flow(3.9e6) == 0.0
    assert r.flow(6e6) == pytest.approx(0.65 * 1e-5 * (2 * 6e6 / 820) ** 0.5)
    assert r.flow(-9e6) == pytest.approx(-0.65 * 2e-5 * (2 * 9e6 / 820) ** 0.5)
    assert not r.has_pressure_drop
    with pytest.raises(InputError, match="full_open_pressure"):
        ReliefValve(2e-5, 8e6, 4e6)


def test_relief_valve_caps_the_pressure_of_the_combination():
    main = SlotValve(opening=0.0005)
    relieved = parallel(main, ReliefValve(1e-4, 4e6, 4.5e6))
    q = 1e-3
    assert main.pressure_drop(q) > 4e7
    assert 4e6 < relieved.pressure_drop(q) < 4.5e6


def test_pseudosection_bounds_are_enforced():
    with pytest.raises(InputError, match=r"outside \[u_min, u_max\]"):
        Pseudosection([0.0, 1.0, 2.0], [0.0, 1e-7, 2e-7], control=1.0, u_min=1.2, u_max=2.0)
    with pytest.raises(InputError, match="increasing"):
        Pseudosection([0.0, 1.0, 1.0], [0.0, 1e-7, 2e-7])


def test_with_parameter_broadcasts_and_rejects_unknown_names():
    s = SlotValve()
    openings = np.array([0.001, 0.002])
    assert np.allclose(s.with_parameter("opening", openings).flow(1e6),
                       [SlotValve(opening=0.001).flow(1e6), SlotValve(opening=0.002).flow(1e6)])
    with pytest.raises(InputError, match="did you mean 'opening'"):
        s.with_parameter("openning", 0.001)


@pytest.mark.parametrize("kwargs", [{"width": -1.0}, {"opening": 0.0}, {"density": float("nan")}])
def test_non_physical_values_are_rejected(kwargs):
    with pytest.raises(InputError, match=next(iter(kwargs))):
        SlotValve(**kwargs)


def test_the_reynolds_orifice_is_laminar_near_zero_and_turbulent_far_above():
    o = ReynoldsOrifice(0.0035)
    turbulent = CircularOrifice(diameter=0.0035)
    # far above the critical flow number: the orifice of Eqs. 10-11, to tanh's tail
    assert o.flow(2e7) == pytest.approx(turbulent.flow(2e7), rel=1e-12)
    # near zero: Q = k g dp, a laminar law with a finite slope, no sqrt corner
    slope = o.flow_derivative(0.0)
    assert np.isfinite(slope) and slope > 0
    assert o.flow(1e-3) == pytest.approx(slope * 1e-3, rel=1e-6)
    # lambda = lambda_crit / 2 gives tanh(1): where the discharge coefficient is 76 % of C_D
    nu = o.viscosity / o.density
    dp = (0.5 * o.critical_reynolds * nu / o.hydraulic_diameter) ** 2 * o.density / 2
    assert o.flow(dp) / turbulent.flow(dp) == pytest.approx(np.tanh(1.0), rel=1e-12)


def test_a_reynolds_orifice_modulates_its_diameter_and_a_reynolds_slot_its_opening():
    import semidamp as sd

    orifice = sd.load_case({"valve": {"kind": "orifice", "diameter": 0.0035, "transition": "reynolds"}})
    slot = sd.load_case({"valve": {"transition": "reynolds"}})
    assert orifice.valve.parameter == "diameter" and slot.valve.parameter == "opening"
    assert sd.solve(orifice).peak_force > 0


@pytest.mark.parametrize("restrictor", EVERY_RESTRICTOR, ids=lambda r: type(r).__name__)
def test_every_flow_derivative_is_the_slope_of_its_flow_to_1e_7(restrictor):
    # Relative comparison with no absolute floor: the slopes are 1e-13..1e-9 m^3/(s Pa),
    # far below any default atol, and a doubled or halved derivative must fail.
    dp = np.array([-7e6, -2e5, -3e3, 3e3, 2e5, 5e6, 6.5e6])
    h = 1e-5 * np.abs(dp)
    fd = (restrictor.flow(dp + h) - restrictor.flow(dp - h)) / (2 * h)
    np.testing.assert_allclose(restrictor.flow_derivative(dp), fd, rtol=1e-7, atol=0)


@pytest.mark.parametrize(
    "restrictor", [r for r in EVERY_RESTRICTOR if r.has_pressure_drop], ids=lambda r: type(r).__name__
)
def test_every_pressure_drop_derivative_is_the_slope_of_its_pressure_drop_to_1e_7(restrictor):
    q = np.array([-1e-3, -2e-5, -4e-7, 4e-7, 2e-5, 5e-4, 2e-3])
    h = 1e-5 * np.abs(q)
    fd = (restrictor.pressure_drop(q + h) - restrictor.pressure_drop(q - h)) / (2 * h)
    np.testing.assert_allclose(restrictor.pressure_drop_derivative(q), fd, rtol=1e-7, atol=0)
    # and the two slopes are reciprocal along the law
    np.testing.assert_allclose(
        restrictor.pressure_drop_derivative(q) * restrictor.flow_derivative(restrictor.pressure_drop(q)),
        1.0, rtol=1e-9,
    )


def test_the_friction_law_has_a_zero_pressure_drop_slope_and_no_flow_slope():
    law = PolynomialLaw(3e6, 0.0)
    assert np.array_equal(law.pressure_drop_derivative([-1e-3, 2e-4]), [0.0, 0.0])
    with pytest.raises(InputError, match="friction"):
        law.flow_derivative(1e5)


def test_the_linear_law_has_the_constant_slopes_of_a_laminar_resistance():
    law = PolynomialLaw(2e9, 1.0)
    assert np.all(law.flow_derivative([-3e6, 0.0, 1e5]) == 1.0 / 2e9)
    assert np.all(law.pressure_drop_derivative([-1e-3, 0.0, 4e-4]) == 2e9)


@pytest.mark.parametrize(
    "make, key",
    [
        (lambda: Pseudosection([0.0, 1.0], [0.0, -1e-7]), "pseudosection_table"),
        (lambda: Pseudosection([0.0, 1.0], [0.0, float("nan")]), "pseudosection_table"),
        (lambda: Pseudosection([0.0, 1.0, 2.0], [0.0, 1e-7, 2e-7], control=1.0, u_min=1.0, u_max=1.0), "u_min"),
        (lambda: Pseudosection([0.0, 1.0, 2.0], [0.0, 1e-7, 2e-7], control=1.0, u_min=-0.5), "u_min"),
        (lambda: Pseudosection([0.0, 1.0, 2.0], [0.0, 1e-7, 2e-7], control=2.0 + 1e-12), "control"),
        (lambda: Pseudosection([0.0], [0.0]), "same length"),
        (lambda: PolynomialLaw(0.0, 2.0), "coefficient"),
        (lambda: PolynomialLaw(1e9, -1.0), "exponent"),
        (lambda: RationalPolynomialLaw((0.0, 0.0), (1.0, 2.0)), "coefficients"),
        (lambda: RationalPolynomialLaw((1e9, 1e12), (0.0, 2.0)), "exponents"),
    ],
)
def test_restrictor_validation_names_the_key(make, key):
    with pytest.raises(InputError, match=key):
        make()


def test_a_control_exactly_at_a_bound_is_allowed():
    table = ([0.0, 1.0, 2.0], [0.0, 1e-7, 2e-7])
    assert Pseudosection(*table, control=2.0).flow(1e6) == pytest.approx(2e-7 * 1e3, rel=1e-12)
    assert Pseudosection(*table, control=0.5, u_min=0.5).u_min == 0.5


def test_a_network_keeps_every_branch_when_a_parameter_changes():
    net = parallel(SlotValve(), CircularOrifice(diameter=0.002), ReliefValve(2e-5, 4e6, 8e6))
    assert set(net.parameters) >= {"opening", "diameter"}
    changed = net.with_parameter("opening", 0.001)
    expected = (SlotValve(opening=0.001).flow(6e6) + CircularOrifice(diameter=0.002).flow(6e6)
                + ReliefValve(2e-5, 4e6, 8e6).flow(6e6))
    assert changed.flow(6e6) == pytest.approx(expected, rel=1e-14)
    assert changed.parameter("opening") == 0.001
    assert changed.parameter("diameter") == 0.002


@pytest.mark.parametrize(
    "law, allowed",
    [(PolynomialLaw(1e20, 3.0), False), (PolynomialLaw(1e15, 2.5), False), (PolynomialLaw(5e12, 2.0), True),
     (RationalPolynomialLaw((1e9, 1e20), (1.0, 3.0)), True), (RationalPolynomialLaw((1e20,), (3.0,)), False),
     (parallel(SlotValve(), PolynomialLaw(1e20, 3.0)), False), (series(SlotValve(), CircularOrifice()), True)],
)
def test_laws_steeper_than_quadratic_at_zero_are_refused_for_compressible_models(law, allowed):
    from semidamp.restrictors import require_integrable_at_zero

    if allowed:
        require_integrable_at_zero(law)
    else:
        with pytest.raises(InputError, match="at most quadratic"):
            require_integrable_at_zero(law)


# Each constructor checks each of its numbers, naming the case key and unit: (factory of
# keyword arguments -> restrictor, field, the message's key, unit, may the field be zero?)
VALIDATED = [
    (SlotValve, "width", "valve.width", "m", False),
    (SlotValve, "opening", "valve.opening", "m", False),
    (SlotValve, "discharge_coefficient", "valve.discharge_coefficient", "", False),
    (SlotValve, "density", "valve.density", "kg/m^3", False),
    (SlotValve, "viscosity", "valve.viscosity", "Pa s", False),
    (SlotValve, "length", "valve.length", "m", False),
    (CircularOrifice, "diameter", "valve.diameter", "m", False),
    (CircularOrifice, "discharge_coefficient", "valve.discharge_coefficient", "", False),
    (CircularOrifice, "density", "valve.density", "kg/m^3", False),
    (CircularOrifice, "viscosity", "valve.viscosity", "Pa s", False),
    (CircularOrifice, "length", "valve.length", "m", False),
    (lambda **k: ReynoldsOrifice(**{"length": 0.0019, "width": 0.005, **k}), "length", "valve.opening", "m", False),
    (lambda **k: ReynoldsOrifice(**{"length": 0.0035, **k}), "length", "valve.diameter", "m", False),
    (lambda **k: ReynoldsOrifice(**{"length": 0.0035, **k}), "width", "valve.width", "m", True),
    (lambda **k: ReynoldsOrifice(**{"length": 0.0035, **k}), "discharge_coefficient", "valve.discharge_coefficient",
     "", False),
    (lambda **k: ReynoldsOrifice(**{"length": 0.0035, **k}), "critical_reynolds", "valve.critical_reynolds", "",
     False),
    (lambda **k: LaminarTurbulent(**{"linear": 1e9, "quadratic": 1e12, **k}), "linear", "linear", "Pa s/m^3", True),
    (lambda **k: LaminarTurbulent(**{"linear": 1e9, "quadratic": 1e12, **k}), "quadratic", "quadratic",
     "Pa s^2/m^6", False),
    (lambda **k: PolynomialLaw(**{"coefficient": 1e9, **k}), "coefficient", "valve.coefficient", "Pa (s/m^3)^alpha",
     False),
    (lambda **k: PolynomialLaw(**{"coefficient": 1e9, **k}), "exponent", "valve.exponent", "", True),
    (lambda **k: ReliefValve(**{"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6, **k}),
     "max_area", "relief.max_area", "m^2", False),
    (lambda **k: ReliefValve(**{"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6, **k}),
     "crack_pressure", "relief.crack_pressure", "Pa", False),
    (lambda **k: ReliefValve(**{"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6, **k}),
     "full_open_pressure", "relief.full_open_pressure", "Pa", False),
    (lambda **k: ReliefValve(**{"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6, **k}),
     "discharge_coefficient", "relief.discharge_coefficient", "", False),
    (lambda **k: ReliefValve(**{"max_area": 2e-5, "crack_pressure": 4e6, "full_open_pressure": 6e6, **k}),
     "density", "relief.density", "kg/m^3", False),
]


@pytest.mark.parametrize(("make", "name", "key", "unit", "zero_allowed"), VALIDATED,
                         ids=[f"{v[2]}-{i}" for i, v in enumerate(VALIDATED)])
def test_every_restrictor_number_is_checked_by_its_key_and_unit(make, name, key, unit, zero_allowed):
    suffix = f" {unit}" if unit else " "
    sign = ">=" if zero_allowed else ">"
    with pytest.raises(InputError) as negative:
        make(**{name: -2.0})
    assert str(negative.value) == f"{key} = -2{suffix} is not allowed: it must be {sign} 0."
    if not zero_allowed:
        with pytest.raises(InputError, match=rf"^{re.escape(key)} = 0 .*must be > 0\.$"):
            make(**{name: 0.0})
    with pytest.raises(InputError, match=rf"^{re.escape(key)} must be finite"):
        make(**{name: float("nan")})
    with pytest.raises(InputError, match=rf"^{re.escape(key)} must be a number"):
        make(**{name: "1"})


def test_a_relief_valve_opens_after_it_cracks_and_its_slope_is_the_opening_law():
    r = ReliefValve(max_area=2e-5, crack_pressure=4e6, full_open_pressure=8e6)
    with pytest.raises(InputError, match=r"relief.full_open_pressure = 4e\+06 Pa must be greater than "
                                         r"relief.crack_pressure = 4e\+06 Pa"):
        ReliefValve(2e-5, 4e6, 4e6)
    assert np.array_equal(r.opening_fraction([-9e6, -6e6, 0.0, 3e6, 6e6, 9e6]), [1.0, 0.5, 0.0, 0.0, 0.5, 1.0])
    assert np.array_equal(r.flow_derivative([-3e6, 0.0, 3.9e6]), [0.0, 0.0, 0.0])
    dp = np.array([-7e6, -5e6, 4.5e6, 7.9e6, 8.5e6])
    h = 1e-5 * np.abs(dp)
    fd = (r.flow(dp + h) - r.flow(dp - h)) / (2 * h)
    np.testing.assert_allclose(r.flow_derivative(dp), fd, rtol=1e-7, atol=0)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: RationalPolynomialLaw((1e9,), (1.0, 2.0)), "non-empty lists of equal length"),
        (lambda: RationalPolynomialLaw((), ()), "non-empty lists of equal length"),
        (lambda: RationalPolynomialLaw((-1e9, 1e12), (1.0, 2.0)), ">= 0 with at least one > 0"),
        (lambda: RationalPolynomialLaw((1e9, float("nan")), (1.0, 2.0)), "valve.coefficients"),
        (lambda: RationalPolynomialLaw((1e9, 1e12), (1.0, float("inf"))), "valve.exponents"),
        (lambda: series(), r"series\(\) needs at least one"),
        (lambda: parallel(), r"parallel\(\) needs at least one"),
        (lambda: series(SlotValve(), ReliefValve(2e-5, 4e6, 8e6)), "ReliefValve cannot be put in series"),
    ],
)
def test_laws_and_networks_refuse_what_they_cannot_be(make, message):
    with pytest.raises(InputError, match=message):
        make()


def test_one_restrictor_is_its_own_network():
    s = SlotValve()
    assert series(s) is s and parallel(s) is s


def test_parameters_are_read_and_changed_by_name():
    r = ReynoldsOrifice(0.0019, width=0.005)
    assert r.parameter("opening") == 0.0019
    assert r.with_parameter("opening", 0.001).parameter("opening") == 0.001
    assert ReynoldsOrifice(0.0035).parameter("diameter") == 0.0035
    with pytest.raises(InputError, match="'diameter' is not a parameter of this slot"):
        r.parameter("diameter")
    with pytest.raises(InputError, match="'opening' is not a parameter of this orifice"):
        ReynoldsOrifice(0.0035).with_parameter("opening", 0.001)
    with pytest.raises(InputError, match=r"'widht' is not a parameter of SlotValve \(did you mean 'width'\?\); "
                                         r"allowed: width, opening, discharge_coefficient, length"):
        SlotValve().parameter("widht")
    with pytest.raises(InputError, match="allowed: max_area, crack_pressure, full_open_pressure"):
        ReliefValve(2e-5, 4e6, 8e6).parameter("opening")
    net = parallel(SlotValve(), CircularOrifice())
    with pytest.raises(InputError, match=r"not a parameter of this restrictor network; allowed: width"):
        net.with_parameter("bogus", 1.0)
    with pytest.raises(InputError, match="not a parameter"):
        net.parameter("bogus")


@pytest.mark.parametrize("restrictor", EVERY_RESTRICTOR, ids=lambda r: type(r).__name__)
def test_a_slope_at_zero_flow_is_computed_without_floating_point_warnings(restrictor):
    # the solvers evaluate slopes at dp = 0 and Q = 0: an infinite slope is an answer there, not
    # a warning (the suite turns NumPy warnings into errors)
    with np.errstate(divide="warn", invalid="warn", over="warn", under="ignore"):
        slope = restrictor.flow_derivative(np.array([0.0, 1e5]))
        assert slope[1] > 0 and (np.isinf(slope[0]) or slope[0] > 0)
        if restrictor.has_pressure_drop:
            assert np.all(restrictor.pressure_drop_derivative(np.array([0.0, 1e-4])) >= 0)


def test_a_steep_law_is_refused_wherever_it_sits_in_a_network():
    from semidamp.restrictors import require_integrable_at_zero

    for net in (parallel(PolynomialLaw(1e20, 3.0), SlotValve()), series(PolynomialLaw(1e20, 3.0), SlotValve())):
        with pytest.raises(InputError) as error:
            require_integrable_at_zero(net)
        assert str(error.value) == (
            "valve.exponent = 3: with a compressible fluid the law must be at most quadratic near Q = 0 (exponent "
            "<= 2); steeper, its slope dQ/d dp at dp = 0 makes the state equation infinitely stiff there. Use an "
            "exponent <= 2 (a rational law may add higher terms to a low one), or fluid.compressibility = 0 (the "
            "incompressible model takes any exponent > 0).")
    with pytest.raises(InputError, match=r"^valve.exponents = 2.5: "):
        require_integrable_at_zero(RationalPolynomialLaw((1e9, 1e20), (2.5, 3.0)))


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Pseudosection([0.0, 1.0], [0.0, -1e-7]),
         "valve.pseudosection_table values (m^3/(s Pa^0.5)) must be >= 0."),
        (lambda: Pseudosection([0.0, 0.0], [0.0, 1e-7]), "valve.control_table must be strictly increasing."),
        (lambda: RationalPolynomialLaw((1e9,), (1.0,), scale=0.0), "valve.scale = 0  is not allowed: it must be > 0."),
        (lambda: RationalPolynomialLaw((-1.0,), (1.0,)),
         "valve.coefficients must be finite, >= 0 with at least one > 0."),
        (lambda: RationalPolynomialLaw((1.0,), (0.0,)),
         "valve.exponents must all be finite and > 0 (k_j = 0 is a friction law)."),
    ],
)
def test_law_messages_word_for_word(make, message):
    with pytest.raises(InputError) as error:
        make()
    assert str(error.value) == message


def test_a_restrictor_with_a_changed_parameter_keeps_nothing_packed_for_the_original():
    from semidamp.models.packing import memo

    slot = SlotValve()
    memo(slot, "probe", lambda: ("packed",))
    assert "_packed" not in slot.with_parameter("opening", 0.001).__dict__
