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
