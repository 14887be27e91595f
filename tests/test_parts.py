"""The real damper's parts: dynamic relief poppets, valve actuators, seal friction, and
the errors their bad values give."""

import math

import numpy as np
import pytest

import semidamp as sd

T1 = {"kind": "piecewise", "azimuth_deg": [0, 45, 75, 105, 135, 360], "perturbation": [0, 0, -0.75, -0.75, 0, 0]}
RELIEF = {"model": "dynamic", "max_area": 2e-5, "crack_pressure": 3e6, "full_open_pressure": 4e6, "mass": 0.003,
          "seat_diameter": 0.005, "damping_ratio": 1.0}
STATIC = {"max_area": 2e-5, "crack_pressure": 3e6, "full_open_pressure": 4e6}


def harmonic_of(values, k):
    """(amplitude, phase) of order k of samples on a uniform grid over [0, 2 pi)."""
    n = values.size
    psi = 2 * np.pi * np.arange(n) / n
    c = 2 * np.mean(values * np.cos(k * psi))
    s = 2 * np.mean(values * np.sin(k * psi))
    return np.hypot(c, s), np.arctan2(s, c)


# ----------------------------------------------------------------------------- relief poppets
def test_below_the_cracking_pressure_the_dynamic_relief_changes_nothing():
    closed = dict(RELIEF, crack_pressure=9e6, full_open_pressure=1e7)  # above the 4.7 MPa of the cycle
    a = sd.solve({"relief": closed}).summary
    b = sd.solve({}).summary
    assert a.relief_open_fraction == 0.0
    assert abs(a.peak_force - b.peak_force) < 1e-9 * b.peak_force
    assert np.max(np.abs(a.harmonics.cos - b.harmonics.cos)) < 1e-9 * b.peak_force


def test_slow_strokes_give_the_static_lift_as_the_frequency_ratio_vanishes():
    """Far below the poppet's natural frequency its lift follows the static one,
    x_max (dp - p_crack) / (p_full - p_crack). The gap is first order in omega / omega_v:
    the damper's lag c dx/dt / k = 2 zeta (omega / omega_v) x and the ringing started at lift-off
    (the mass alone would be second order)."""
    gaps, ratios = [], []
    for mass in (0.3, 0.075, 0.01875):  # omega_v doubles each time
        relief = dict(RELIEF, crack_pressure=1e5, full_open_pressure=2e6, mass=mass)
        result = sd.solve({"relief": relief, "excitation": {"frequency": 1.0}})
        poppet = result.solution.model.relief
        g = result.grid(2881)
        static = poppet.max_lift * np.clip((g["pressure_difference"] - poppet.crack_pressure)
                                           / (poppet.full_open_pressure - poppet.crack_pressure), 0, 1)
        gaps.append(np.max(np.abs(g["lift_a"] - static)) / np.max(static))
        ratios.append(1.0 / poppet.natural_frequency)
    order = np.polyfit(np.log(ratios), np.log(gaps), 1)[0]
    assert order == pytest.approx(1.0, abs=0.15), gaps
    assert np.all(np.array(gaps) < 4 * np.array(ratios))


def test_a_symmetric_relief_pair_gives_an_antisymmetric_force():
    result = sd.solve({"relief": RELIEF})
    h = result.summary.harmonics
    assert result.summary.relief_open_fraction > 0.2
    # F(psi + pi) = -F(psi): the even harmonics vanish
    assert np.max(h.amplitude[0::2]) < 1e-7 * result.summary.peak_force
    assert result.summary.peak_force < 0.8 * sd.solve({}).summary.peak_force  # it caps the force


def test_dynamic_and_static_relief_agree_as_the_poppet_gets_light():
    static = sd.solve({"relief": STATIC}).summary
    gaps = [abs(sd.solve({"relief": dict(RELIEF, mass=m)}).summary.work_per_cycle / static.work_per_cycle - 1)
            for m in (3e-3, 3e-4)]
    assert gaps[1] < gaps[0] and gaps[1] < 2e-3


def test_chattering_poppets_agree_with_an_independent_scipy_march():
    """Fig. 14's poppets (damping ratio 0.7, on two chambers) chatter about a hundred times a
    period; the compiled shooting and SciPy's DOP853 marched to its periodic state agree."""
    from semidamp.paper import real_damper_cases

    case = real_damper_cases()["relief-dynamic"]
    fast = sd.solve(dict(case, solver={"method": "compiled", "rtol": 1e-10}))
    march = sd.solve(dict(case, solver={"method": "marching", "integrator": "DOP853", "rtol": 1e-9}))
    assert fast.solution.report.events > 100
    for name in ("peak_force", "work_per_cycle"):
        assert getattr(fast.summary, name) == pytest.approx(getattr(march.summary, name), rel=1e-7)
    assert fast.summary.relief_open_fraction == pytest.approx(march.summary.relief_open_fraction, abs=1e-4)


def test_a_massless_poppet_is_the_static_valve():
    a = sd.solve({"relief": dict(RELIEF, mass=0.0)}).summary
    b = sd.solve({"relief": STATIC}).summary
    assert a.peak_force == b.peak_force and a.work_per_cycle == b.work_per_cycle


# ----------------------------------------------------------------------------- actuators
@pytest.mark.parametrize("actuator", [{"kind": "first-order", "bandwidth": 20.0},
                                      {"kind": "second-order", "natural_frequency": 25.0, "damping_ratio": 0.4}])
def test_actuator_small_signal_gain_and_phase(actuator):
    k, amplitude = 3, 0.01
    activity = {"kind": "harmonic", "order": k, "amplitude": amplitude, "phase_deg": 0.0}
    result = sd.solve({"activity": activity, "actuator": actuator})
    g = result.grid(4097)
    opening = g["opening"][:-1]
    gain, phase = harmonic_of(opening, k)
    gain /= amplitude
    r = k * 3.0 / actuator.get("bandwidth", actuator.get("natural_frequency"))
    if actuator["kind"] == "first-order":
        expected = 1 / (1 + 1j * r)
    else:
        expected = 1 / (1 - r**2 + 2j * actuator["damping_ratio"] * r)
    assert gain == pytest.approx(abs(expected), rel=1e-3)
    # u = 1 + a |H| cos(k psi + arg H): the harmonic convention's phase atan2(S, C) is -arg H
    assert phase == pytest.approx(-np.angle(expected), abs=2e-3)
    assert result.summary.actuator_saturated_fraction == 0.0


def test_a_binding_rate_limit_moves_the_valve_at_plus_and_minus_the_rate():
    rate = 8.0  # normalized opening per second: 0.75 of travel takes 94 ms, the ramps of Table 1 take 28 ms
    result = sd.solve({"activity": T1, "actuator": {"kind": "first-order", "bandwidth": 200.0, "rate_limit": rate}})
    g = result.grid(7201)
    slope = np.gradient(g["opening"], g["azimuth"]) * 2 * np.pi * 3.0  # per second
    assert np.max(slope) == pytest.approx(rate, rel=1e-3)
    assert np.min(slope) == pytest.approx(-rate, rel=1e-3)
    assert 0.05 < result.summary.actuator_saturated_fraction < 0.5


def test_a_second_order_actuator_leaves_its_rate_limit_without_chattering():
    """Leaving the rate limit puts a second-order actuator exactly on it (its rate held at the
    limit), where its entry switch read 0 and put it back at once: more than 10,000 mode changes
    a period, and no solution, on a 3R schedule that the limit binds most of the cycle."""
    rate = 5.0
    case = {"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.294, "phase_deg": 16.4},
            "actuator": {"kind": "second-order", "natural_frequency": 20.0, "damping_ratio": 0.7, "rate_limit": rate}}
    peaks = []
    for integrator in ("DOP853", "Radau"):
        result = sd.solve(dict(case, solver={"integrator": integrator}))
        assert result.solution.report.events <= 20
        g = result.grid(7201)
        slope = np.gradient(g["opening"], g["azimuth"]) * 2 * np.pi * 3.0  # per second
        assert np.max(slope) == pytest.approx(rate, rel=1e-3)
        assert np.min(slope) == pytest.approx(-rate, rel=1e-3)
        assert 0.5 < result.summary.actuator_saturated_fraction < 1.0
        peaks.append(result.summary.peak_force)
    assert peaks[0] == pytest.approx(peaks[1], rel=1e-7)


def test_a_fast_actuator_recovers_the_ideal_valve():
    ideal = sd.solve({"activity": T1}).summary
    gaps = []
    for bandwidth in (300.0, 3000.0):
        fast = sd.solve({"activity": T1, "actuator": {"kind": "first-order", "bandwidth": bandwidth}}).summary
        gaps.append(max(abs(fast.work_per_cycle / ideal.work_per_cycle - 1),
                        np.max(np.abs(fast.harmonics.amplitude - ideal.harmonics.amplitude)) / ideal.peak_force))
    assert gaps[1] < 1e-3
    assert 5 < gaps[0] / gaps[1] < 20  # the lag is first order in omega / omega_b


def test_actuator_stops_hold_the_valve_without_windup():
    activity = {"kind": "harmonic", "order": 1, "amplitude": 0.6, "saturate": True, "minimum": 0.2}
    result = sd.solve({"activity": activity,
                       "actuator": {"kind": "second-order", "natural_frequency": 40.0, "minimum": 0.6, "maximum": 1.4}})
    g = result.grid(2001)
    assert np.min(g["opening"]) >= 0.6 - 1e-12 and np.max(g["opening"]) <= 1.4 + 1e-12
    assert result.summary.actuator_saturated_fraction > 0.2


# ----------------------------------------------------------------------------- friction
def test_seal_friction_adds_to_the_force_and_to_the_work():
    plain = sd.solve({}).summary
    coulomb = 400.0
    s = sd.solve({"friction": {"coulomb": coulomb, "smoothing_velocity": 1e-4}}).summary
    # a nearly ideal Coulomb force over a stroke of 4 Y adds 4 Y F_c to the work per cycle
    assert s.work_per_cycle - plain.work_per_cycle == pytest.approx(4 * 0.01 * coulomb, rel=2e-3)
    assert s.energy["friction"] == pytest.approx(4 * 0.01 * coulomb, rel=2e-3)
    assert s.energy["relative_residual"] < 1e-8


# ----------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("mapping", "message"),
    [
        ({"damper": {"model": "two-chamber", "charge_pressure": 1e4}, "fluid": {"min_pressure": 2e4}},
         "charge_pressure = 10000 Pa must be above fluid.min_pressure = 20000 Pa"),
        ({"damper": {"model": "two-chamber"}, "fluid": {"air_fraction": -0.1}}, r"fluid.air_fraction = -0.1 .*range"),
        ({"damper": {"model": "two-chamber"}, "fluid": {"polytropic_index": 1.5}}, "fluid.polytropic_index = 1.5"),
        ({"relief": dict(RELIEF, full_open_pressure=2e6)}, "full_open_pressure = 2e[+]06 Pa must be greater"),
        ({"relief": dict(STATIC, full_open_pressure=2e6)}, "full_open_pressure = 2e[+]06 Pa must be greater"),
        ({"relief": dict(RELIEF, mass=-1.0)}, r"relief.mass = -1 kg is outside"),
        ({"actuator": {"kind": "first-order", "bandwidth": -3.0}}, r"actuator.bandwidth = -3 Hz is outside"),
        ({"actuator": {"kind": "first-order"}}, "needs actuator.bandwidth"),
        ({"activity": T1, "actuator": {"kind": "first-order", "bandwidth": 30, "minimum": 0.5}},
         "commands a normalized opening of 0.25 .* beyond actuator.minimum = 0.5; set activity.saturate"),
        ({"fluid": {"air_fraction": 0.01}}, "needs absolute chamber pressures"),
        ({"damper": {"model": "one-chamber"}}, "damper.model = 'one-chamber' is unknown"),
        ({"relief": {"model": "dynamic", "max_area": 2e-5, "crack_pressure": 3e6, "full_open_pressure": 4e6,
                     "mass": 0.003}}, "needs relief.seat_diameter"),
        ({"actuator": {"kind": "third-order", "bandwidth": 10}}, "actuator.kind = 'third-order' is unknown"),
        ({"replenishment": {"pressure": 5e5}}, "need damper.model = 'two-chamber'"),
        ({"valve": {"transition": "smooth"}}, "valve.transition = 'smooth' is unknown"),
    ],
)
def test_bad_values_of_the_parts_are_errors_naming_the_key(mapping, message):
    with pytest.raises(sd.InputError, match=message):
        sd.solve(mapping)


def test_the_parts_validate_themselves_in_python():
    with pytest.raises(sd.InputError, match="relief.mass"):
        sd.DynamicRelief(2e-5, 3e6, 4e6, -0.1, 0.005)
    with pytest.raises(sd.InputError, match="actuator.natural_frequency"):
        sd.Actuator("second-order", natural_frequency=0.0)
    with pytest.raises(sd.InputError, match="crack_pressure .* must be below replenishment.pressure"):
        sd.Replenishment(1e5, crack_pressure=2e5)
    relief = sd.DynamicRelief(2e-5, 3e6, 4e6, 0.003, 0.005)
    assert relief.preload == pytest.approx(relief.seat_area * 3e6)
    assert relief.stiffness * relief.max_lift == pytest.approx(relief.seat_area * 1e6)
    assert relief.natural_frequency == pytest.approx(math.sqrt(relief.stiffness / 0.003) / (2 * math.pi))
