import numpy as np
import pytest

from semidamp import InputError
from semidamp.activity import (
    ConstantActivity,
    MultiharmonicActivity,
    PiecewiseCubicActivity,
    SaturatedActivity,
    SingleHarmonicActivity,
)
from semidamp.restrictors import Pseudosection, SlotValve
from semidamp.valve import ActiveValve

TABLE1 = PiecewiseCubicActivity.from_degrees([0, 45, 75, 105, 135, 360], [0, 0, -0.75, -0.75, 0, 0])
PSI = np.linspace(0, 2 * np.pi, 1001)


def fd_slope(activity, psi, h=1e-6):
    return (activity.value(psi + h) - activity.value(psi - h)) / (2 * h)


def test_piecewise_cubic_passes_control_points_with_zero_slope():
    knots = np.radians([0, 45, 75, 105, 135])
    assert np.allclose(TABLE1.value(knots), [1, 1, 0.25, 0.25, 1])
    assert np.allclose(TABLE1.slope(knots), 0.0)
    # mid-segment of A-B: s = 1/2 gives chi = p_A + (p_B - p_A)/2
    assert TABLE1.value(np.radians(60)) == pytest.approx(1 - 0.375)
    assert TABLE1.extremes()[0] == (pytest.approx(np.radians(75)), pytest.approx(0.25))


def test_piecewise_cubic_is_c1_and_its_slope_is_the_derivative():
    psi = PSI[1:-1] + 1e-4  # avoid the control points themselves for the difference
    assert np.allclose(TABLE1.slope(psi), fd_slope(TABLE1, psi), atol=1e-7)
    for knot in np.radians([45, 75, 105, 135]):
        left, right = TABLE1.value(knot - 1e-9), TABLE1.value(knot + 1e-9)
        assert abs(left - right) < 1e-8


@pytest.mark.parametrize(
    ("azimuth", "values", "message"),
    [
        ([0, 90, 360], [0, -0.5, 0.1], "periodic"),
        ([10, 90, 360], [0, -0.5, 0], "start at 0"),
        ([0, 90, 90, 360], [0, -0.5, -0.5, 0], "strictly increasing"),
        ([0, 360], [0], "equal length"),
    ],
)
def test_piecewise_cubic_rejects_bad_control_points(azimuth, values, message):
    with pytest.raises(InputError, match=message):
        PiecewiseCubicActivity.from_degrees(azimuth, values)


def test_multiharmonic_forms_agree():
    normalized = MultiharmonicActivity((0.1, 0.0, -0.05), (0.0, 0.2))
    psi = PSI
    expected = 1 + 0.1 * np.cos(psi) - 0.05 * np.cos(3 * psi) + 0.2 * np.sin(2 * psi)
    assert np.allclose(normalized.value(psi), expected, rtol=0, atol=1e-15)
    absolute = MultiharmonicActivity.from_absolute(0.002, [0.0002, 0.0, -0.0001], [0.0, 0.0004])
    assert np.allclose(absolute.value(psi), expected)
    assert absolute.reference == 0.002
    phase = MultiharmonicActivity.from_amplitude_phase([0.1, 0.2, 0.05], [0.0, np.pi / 2, np.pi])
    assert np.allclose(phase.value(psi), expected)
    assert np.allclose(normalized.slope(psi), fd_slope(normalized, psi), atol=1e-8)


def test_eq30_is_implemented_as_the_paper_writes_it():
    a = SingleHarmonicActivity(order=3, amplitude=0.25, phase=np.radians(90))
    psi = 0.7
    assert a.value(psi) == pytest.approx(1 + 0.25 * np.cos(3 * psi + np.radians(90) / 3))
    (psi_lo, lo), (psi_hi, hi) = a.extremes()
    assert (lo, hi) == (pytest.approx(0.75), pytest.approx(1.25))
    assert a.value(psi_lo) == pytest.approx(0.75)
    assert a.value(psi_hi) == pytest.approx(1.25)
    assert np.allclose(a.slope(PSI), fd_slope(a, PSI), atol=1e-7)


def test_sampled_extremes_find_the_true_minimum():
    a = MultiharmonicActivity((0.3, 0.2), (0.1, -0.25))
    (psi_lo, lo), _ = a.extremes()
    dense = a.value(np.linspace(0, 2 * np.pi, 2_000_001))
    assert lo == pytest.approx(dense.min(), abs=1e-12)


def test_valve_rejects_non_positive_opening_naming_the_azimuth():
    deep = SingleHarmonicActivity(order=2, amplitude=1.2, phase=0.0)
    with pytest.raises(InputError, match=r"valve\.opening non-positive: .* at psi = 90\.00 deg"):
        ActiveValve(SlotValve(), deep)


def test_saturation_is_allowed_when_asked_for():
    deep = SingleHarmonicActivity(order=2, amplitude=1.2, phase=0.0)
    valve = ActiveValve(SlotValve(), SaturatedActivity(deep, 0.05))
    assert valve.parameter_value(np.pi / 2) == pytest.approx(0.05 * 0.0019)


def test_any_valve_parameter_may_be_active():
    valve = ActiveValve(SlotValve(), SingleHarmonicActivity(1, 0.5), parameter="width")
    assert valve.parameter_value(0.0) == pytest.approx(1.5 * 0.005)
    assert valve.flow(1e6, 0.0) == pytest.approx(SlotValve(width=0.0075).flow(1e6))
    with pytest.raises(InputError, match="did you mean 'width'"):
        ActiveValve(SlotValve(), ConstantActivity(), parameter="widht")


def test_pseudosection_control_must_stay_within_bounds():
    table = Pseudosection([0.0, 1.0, 2.0], [0.0, 2e-7, 3e-7], control=1.0, u_min=0.5, u_max=1.8)
    ActiveValve(table, SingleHarmonicActivity(1, 0.4))
    with pytest.raises(InputError, match="outside"):
        ActiveValve(table, SingleHarmonicActivity(1, 0.6))


@pytest.mark.parametrize(("convention", "offset"), [("eq30", 0.5 / 3), ("shift", 0.5)])
def test_single_harmonic_phase_conventions(convention, offset):
    """eq30: 1 + X cos(k psi + phi/k), as printed; shift: 1 + X cos(k (psi + phi/k)) = 1 + X cos(k psi + phi)."""
    a = SingleHarmonicActivity(3, 0.25, 0.5, convention)
    assert np.allclose(a.value(PSI), 1 + 0.25 * np.cos(3 * PSI + offset), rtol=0, atol=1e-15)
    assert np.allclose(a.slope(PSI), -0.75 * np.sin(3 * PSI + offset), rtol=0, atol=1e-15)
    (psi_lo, lo), (psi_hi, hi) = a.extremes()
    assert (lo, hi) == (0.75, 1.25)
    assert a.value(psi_lo) == pytest.approx(0.75, abs=1e-15) and a.value(psi_hi) == pytest.approx(1.25, abs=1e-15)


def test_single_harmonic_rejects_an_unknown_phase_convention_and_a_huge_order():
    with pytest.raises(InputError, match="phase_convention = 'paper' is unknown; allowed: eq30, shift"):
        SingleHarmonicActivity(3, 0.25, 0.5, "paper")
    with pytest.raises(InputError, match="must be <= 64"):
        SingleHarmonicActivity(2**63 - 1, 0.25)


FAMILIES = [
    TABLE1,
    MultiharmonicActivity((0.3, 0.0, -0.1), (0.1, -0.25)),
    SingleHarmonicActivity(3, 0.4, 1.1),
    SingleHarmonicActivity(2, -0.3, -0.7, "shift"),
    SaturatedActivity(SingleHarmonicActivity(2, 0.9, 0.3), 0.3, 1.6),
]


@pytest.mark.parametrize("activity", FAMILIES, ids=lambda a: type(a).__name__)
def test_every_activity_is_2pi_periodic_outside_one_turn(activity):
    psi = np.linspace(0.01, 2 * np.pi - 0.01, 97)
    for turns in (-3, -1, 1, 2, 7):
        np.testing.assert_allclose(activity.value(psi + turns * 2 * np.pi), activity.value(psi), rtol=0, atol=1e-12)
        np.testing.assert_allclose(activity.slope(psi + turns * 2 * np.pi), activity.slope(psi), rtol=0, atol=1e-9)


@pytest.mark.parametrize("activity", FAMILIES, ids=lambda a: type(a).__name__)
def test_every_activity_slope_is_its_derivative_relatively(activity):
    psi = np.linspace(0.013, 2 * np.pi - 0.013, 401)
    # stay off the kinks, where the one-sided slopes differ
    kinks = activity.kinks()
    if kinks.size:
        psi = psi[np.min(np.abs(psi[:, None] - kinks[None, :]), axis=1) > 1e-4]
    fd = fd_slope(activity, psi, h=1e-7)
    exact = activity.slope(psi)
    np.testing.assert_allclose(exact, fd, rtol=1e-6, atol=1e-7 * np.max(np.abs(exact)))
    assert np.max(np.abs(exact)) > 0.1  # the comparison is not of zeros


@pytest.mark.parametrize("activity", FAMILIES, ids=lambda a: type(a).__name__)
def test_every_activity_reports_both_extremes_where_they_are(activity):
    (psi_lo, lo), (psi_hi, hi) = activity.extremes()
    dense = np.linspace(0.0, 2 * np.pi, 400_001)
    values = activity.value(dense)
    assert lo == pytest.approx(values.min(), abs=1e-9) and hi == pytest.approx(values.max(), abs=1e-9)
    assert 0.0 <= psi_lo < 2 * np.pi and 0.0 <= psi_hi < 2 * np.pi
    assert activity.value(psi_lo) == pytest.approx(lo, abs=1e-9)
    assert activity.value(psi_hi) == pytest.approx(hi, abs=1e-9)


def test_a_negative_amplitude_swaps_the_extremes_of_a_harmonic():
    a = SingleHarmonicActivity(2, -0.3, 0.0)
    (psi_lo, lo), (psi_hi, hi) = a.extremes()
    assert (lo, hi) == (0.7, 1.3)
    assert psi_lo == pytest.approx(0.0, abs=1e-15)  # cos(2 psi) = +1 times -0.3
    assert psi_hi == pytest.approx(np.pi / 2, abs=1e-15)


def test_the_extremes_of_a_harmonic_wrap_into_one_turn():
    # eq30 offset phi/k = 3 rad: the minimum at (pi - 3)/1 = 0.14; the maximum at -3 + 2 pi
    (psi_lo, _), (psi_hi, _) = SingleHarmonicActivity(1, 0.5, 3.0).extremes()
    assert psi_lo == pytest.approx(np.pi - 3.0, abs=1e-15)
    assert psi_hi == pytest.approx(2 * np.pi - 3.0, abs=1e-15)


def test_the_maximum_of_a_piecewise_activity_is_its_highest_control_point():
    a = PiecewiseCubicActivity.from_degrees([0, 90, 200, 360], [0.1, 0.4, -0.2, 0.1])
    (psi_lo, lo), (psi_hi, hi) = a.extremes()
    assert (np.degrees(psi_lo), lo) == (pytest.approx(200.0), pytest.approx(0.8))
    assert (np.degrees(psi_hi), hi) == (pytest.approx(90.0), pytest.approx(1.4))


def test_control_points_must_end_at_360_deg():
    with pytest.raises(InputError, match="end at 360 deg, got 0 ... 359 deg"):
        PiecewiseCubicActivity.from_degrees([0, 180, 359], [0, 0.1, 0])
    with pytest.raises(InputError, match="start at 0"):
        PiecewiseCubicActivity.from_degrees([1, 180, 360], [0, 0.1, 0])


def test_saturation_clips_above_and_below_with_kinks_where_the_clip_starts():
    inner = SingleHarmonicActivity(1, 0.5, 0.0)  # 1 + 0.5 cos psi in [0.5, 1.5]
    a = SaturatedActivity(inner, 0.75, 1.25)
    assert a.value(0.0) == 1.25 and a.value(np.pi) == 0.75
    assert a.slope(0.0) == 0.0 and a.slope(np.pi) == 0.0
    assert a.slope(np.pi / 2) == pytest.approx(-0.5)
    # 1 + 0.5 cos psi = 1.25 at psi = pi/3, 5 pi/3; = 0.75 at 2 pi/3, 4 pi/3
    expected = np.array([1, 2, 4, 5]) * np.pi / 3
    np.testing.assert_allclose(a.kinks(), expected, rtol=0, atol=1e-12)
    assert a.extremes() == ((pytest.approx(np.pi), 0.75), (pytest.approx(0.0), 1.25))


def test_the_kinks_of_a_piecewise_activity_are_its_interior_control_points():
    np.testing.assert_allclose(np.degrees(TABLE1.kinks()), [45, 75, 105, 135])


@pytest.mark.parametrize("order", [0, -1, 2.0, True])
def test_a_harmonic_order_must_be_a_positive_integer(order):
    with pytest.raises(InputError, match="activity.order must be an integer >= 1"):
        SingleHarmonicActivity(order, 0.2)


@pytest.mark.parametrize("lower, upper", [(0.5, 0.5), (0.6, 0.5)])
def test_saturation_bounds_must_be_ordered(lower, upper):
    with pytest.raises(InputError, match="activity.minimum"):
        SaturatedActivity(SingleHarmonicActivity(1, 0.5), lower, upper)


def test_a_multiharmonic_activity_pads_and_forms_agree():
    a = MultiharmonicActivity((0.2,), (0.0, 0.1))
    assert a.cos == (0.2, 0.0) and a.sin == (0.0, 0.1)
    b = MultiharmonicActivity.from_absolute(0.002, [0.0004], [0.0, 0.0002])
    assert b.reference == 0.002
    np.testing.assert_allclose(b.value(PSI), a.value(PSI), rtol=1e-15)
    c = MultiharmonicActivity.from_amplitude_phase([0.2, 0.1], [0.0, np.pi / 2])
    np.testing.assert_allclose(c.value(PSI), a.value(PSI), rtol=0, atol=1e-15)
    with pytest.raises(InputError, match="nonzero"):
        MultiharmonicActivity.from_absolute(0.0, [0.1], [])
    with pytest.raises(InputError, match="at least one"):
        MultiharmonicActivity((), ())
    with pytest.raises(InputError, match="equal length"):
        MultiharmonicActivity.from_amplitude_phase([0.1, 0.2], [0.0])


def test_a_constant_activity_is_constant():
    a = ConstantActivity(0.8)
    assert a.is_constant and not TABLE1.is_constant
    assert np.all(a.value(PSI) == 0.8) and np.all(a.slope(PSI) == 0.0)
    assert a.extremes() == ((0.0, 0.8), (0.0, 0.8))


@pytest.mark.parametrize(
    ("azimuth", "values", "message"),
    [
        ([0, 360], [0], "activity.azimuth_deg and activity.perturbation must be lists of equal length >= 2, "
                        "got 2 and 1 values."),
        ([0], [0], "activity.azimuth_deg and activity.perturbation must be lists of equal length >= 2, "
                   "got 1 and 1 values."),
        ([0, float("nan"), 360], [0, 0, 0], "activity.azimuth_deg and activity.perturbation must be finite numbers."),
        ([0, 90, 360], [0, float("inf"), 0], "activity.azimuth_deg and activity.perturbation must be finite numbers."),
        ([0, 200, 100, 360], [0, 0, 0, 0], "activity.azimuth_deg must be strictly increasing: 200 deg is followed "
                                           "by 100 deg."),
        ([0, 90, 360], [0.1, 0, 0.2], "activity.perturbation must be periodic: the first value 0.1 and the last "
                                      "value 0.2 (at 0 and 360 deg) must be equal."),
    ],
)
def test_control_points_are_checked_with_exact_messages(azimuth, values, message):
    with pytest.raises(InputError) as error:
        PiecewiseCubicActivity.from_degrees(azimuth, values)
    assert str(error.value) == message


def test_control_points_at_0_and_360_are_pinned_exactly():
    a = PiecewiseCubicActivity.from_degrees([1e-14, 180, 360 - 1e-11], [0.2, -0.1, 0.2])
    assert a.azimuth[0] == 0.0 and a.azimuth[-1] == 2 * np.pi
    assert a.value(0.0) == pytest.approx(1.2, abs=1e-15) and a.value(np.pi) == pytest.approx(0.9, abs=1e-15)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: SingleHarmonicActivity(2, float("nan")), "activity.amplitude must be finite"),
        (lambda: SingleHarmonicActivity(2, 0.2, float("inf")), r"activity.phase_deg must be finite \(in rad\)"),
        (lambda: MultiharmonicActivity((float("nan"),)), r"activity.cos\[0\] must be finite"),
        (lambda: MultiharmonicActivity((0.1,), (0.0, float("inf"))), r"activity.sin\[1\] must be finite"),
        (lambda: MultiharmonicActivity.from_absolute(float("nan"), [0.1], []), "activity.mean must be finite"),
        (lambda: SaturatedActivity(SingleHarmonicActivity(1, 0.5), float("nan")), "activity.minimum must be finite"),
        (lambda: SaturatedActivity(SingleHarmonicActivity(1, 0.5), 1.2, 1.1),
         r"^activity.minimum = 1.2 must be below activity.maximum = 1.1.$"),
    ],
)
def test_activity_numbers_are_checked_by_key(make, message):
    with pytest.raises(InputError, match=message):
        make()


def test_a_saturated_activity_keeps_the_inner_reference_and_kinks():
    inner = MultiharmonicActivity.from_absolute(0.002, [0.0012], [])
    a = SaturatedActivity(inner, 0.5)
    assert a.reference == 0.002
    # 1 + 0.6 cos psi = 0.5 at cos psi = -5/6: the clip starts and ends there; no upper bound
    expected = np.sort([np.arccos(-5 / 6), 2 * np.pi - np.arccos(-5 / 6)])
    np.testing.assert_allclose(a.kinks(), expected, rtol=0, atol=1e-12)
    piecewise = SaturatedActivity(TABLE1, 0.5)
    assert set(np.round(np.degrees(TABLE1.kinks()), 9)) <= set(np.round(np.degrees(piecewise.kinks()), 9))


def test_sampled_extremes_are_exact_to_1e_12():
    from scipy.optimize import minimize_scalar

    a = MultiharmonicActivity((0.3, 0.0, 0.12), (0.1, -0.25, 0.05))
    (psi_lo, lo), (psi_hi, hi) = a.extremes()
    for psi, value, sign in ((psi_lo, lo, 1.0), (psi_hi, hi, -1.0)):
        res = minimize_scalar(lambda p, s=sign: s * float(a.value(p)), bracket=(psi - 1e-3, psi + 1e-3),
                              method="brent", tol=1e-14)
        assert value == pytest.approx(float(a.value(res.x)), abs=1e-13)
        assert psi == pytest.approx(res.x % (2 * np.pi), abs=1e-6)
    assert a.extremes()[0][1] < a.value(0.0) < a.extremes()[1][1]


def test_equal_control_azimuths_name_the_repeated_one():
    with pytest.raises(InputError) as error:
        PiecewiseCubicActivity.from_degrees([0, 90, 90, 360], [0, 0.1, 0.2, 0])
    assert str(error.value) == "activity.azimuth_deg must be strictly increasing: 90 deg is followed by 90 deg."


def test_two_control_points_make_a_constant_piecewise_activity():
    a = PiecewiseCubicActivity.from_degrees([0, 360], [0.2, 0.2])
    np.testing.assert_allclose(a.value(PSI), 1.2, rtol=1e-15)
    assert a.kinks().size == 0
