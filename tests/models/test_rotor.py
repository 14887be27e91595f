"""The blade-and-damper model against closed forms, the prescribed-motion damper, its energy
balance and the hub's sums (MODEL.md section 9)."""

import math

import numpy as np
import pytest

import semidamp as sd
from semidamp.analysis import Harmonics
from semidamp.models.rotor import hub_forces, hub_forces_of_blades, lag_mode, times_cos_sin

from ..conftest import assert_fused_kernel_matches

OMEGA = 2 * np.pi * 3.0
AREA = 0.0035
ARM = 0.25
#: A laminar restrictor (dp = R Q) and chambers so large that their change with the stroke,
#: (A_P y / V0)^2 ~ 1e-5, leaves a linear Maxwell element: spring 1/C in series with R.
RESISTANCE = 8.0e8
VOLUME = 0.01
LINEAR = {"valve": {"kind": "polynomial", "coefficient": RESISTANCE, "exponent": 1.0},
          "damper": {"chamber_volume": VOLUME},
          "rotor": {"structural_damping": 2000.0, "lag_moment": {"mean": 800.0, "cos": [40000.0, 3000.0],
                                                                 "sin": [15000.0, -2000.0]}},
          "solver": {"rtol": 1e-10, "tolerance": 1e-10}}


def maxwell_impedance(n):
    """F_n / y_n of the linear single-state damper: A^2 i n Omega / (1/R + i n Omega C)."""
    capacity = 1.39e-9 * VOLUME * VOLUME / (2 * VOLUME)
    return AREA**2 * 1j * n * OMEGA / (1.0 / RESISTANCE + 1j * n * OMEGA * capacity)


@pytest.fixture(scope="module")
def linear():
    with np.errstate(all="raise"):
        return sd.solve_rotor(LINEAR)


@pytest.fixture(scope="module")
def reference():
    """The reference rotor and Table 2 damper: its quadratic law makes the 3R and 5R shears
    that reach the hub at 4R; 40 harmonics leave a truncation far below the hub's loads."""
    with np.errstate(all="raise"):
        return sd.solve_rotor({"rotor": {}, "output": {"harmonics": 40}, "solver": {"rtol": 1e-10, "tolerance": 1e-10}})


def test_a_linear_damper_gives_the_closed_form_lag_harmonics(linear):
    expected = linear.rotor.linear_lag_response(maxwell_impedance, 3)
    h = linear.lag_angle
    computed = h.cos[:4] - 1j * h.sin[:4]
    assert abs(expected[1]) > 0.02  # a real stroke: about 7 mm at the damper
    np.testing.assert_allclose(computed, expected, rtol=0, atol=2e-5 * abs(expected[1]))
    assert abs(computed[3]) < 1e-4 * abs(expected[1])  # no 3R moment, a linear system: no 3R motion


def test_the_floquet_damping_of_a_linear_damper_is_the_constant_coefficient_one(linear):
    rotor = linear.rotor
    capacity = 1.39e-9 * VOLUME / 2
    inertia = rotor.blade_inertia
    # x = [dp, zeta, zeta_t]: dp_t = (A d_a zeta_t - dp / R) / C, I zeta_tt = -C_s zeta_t - K zeta - d_a A dp
    matrix = np.array([[-1 / (RESISTANCE * capacity), 0.0, AREA * ARM / capacity],
                       [0.0, 0.0, 1.0],
                       [-ARM * AREA / inertia, -rotor.total_stiffness / inertia,
                        -rotor.structural_damping / inertia]])
    eigenvalues = np.linalg.eigvals(matrix)
    s = eigenvalues[np.argmax(eigenvalues.imag)]
    mode = linear.lag_mode
    assert mode.stable
    assert mode.damping_ratio == pytest.approx(-s.real / abs(s), rel=1e-4)
    assert mode.frequency_per_rev == pytest.approx(s.imag / OMEGA, rel=1e-5)
    assert abs(mode.multiplier) == pytest.approx(math.exp(s.real * 2 * np.pi / OMEGA), rel=1e-6)


def test_a_very_heavy_blade_moves_the_damper_as_a_prescribed_motion():
    # I_b x 100 and M x 100: the blade's inertia dominates, its motion is a pure 1R of about
    # the same stroke (the damper's back-reaction is 6e-5 of it), so the damper's loads are
    # those of the harmonic excitation with that amplitude
    heavy = sd.solve_rotor({"rotor": {"blade_inertia": 5565.0e2, "lag_moment": {"cos": [-6.5e6]}},
                            "solver": {"rtol": 1e-10, "tolerance": 1e-10}})
    amplitude = ARM * heavy.lag_angle.amplitude[1]
    assert 0.005 < amplitude < 0.02
    assert heavy.lag_angle.amplitude[2] < 1e-4 * heavy.lag_angle.amplitude[1]
    prescribed = sd.solve({"excitation": {"amplitude": float(amplitude)}, "solver": {"rtol": 1e-10}})
    assert heavy.damper.peak_force == pytest.approx(prescribed.peak_force, rel=1e-4)
    assert heavy.damper.work_per_cycle == pytest.approx(prescribed.work_per_cycle, rel=1e-4)
    for k in (1, 3, 5):
        assert heavy.damper.harmonics.amplitude[k] == pytest.approx(prescribed.harmonics.amplitude[k],
                                                                    rel=2e-4, abs=1e-4 * prescribed.peak_force)


@pytest.mark.parametrize("extra", [{}, {"rotor.flap": {"mean": 0.05, "cos": [0.02], "sin": [-0.03]}},
                                   {"damper": {"model": "two-chamber"}, "fluid": {"air_fraction": 0.002}}],
                         ids=["plain", "coriolis", "two-chamber"])
def test_the_aerodynamic_work_is_the_damper_s_plus_the_structural_dissipation(extra):
    case = {"rotor": {"structural_damping": 3000.0}, "solver": {"rtol": 1e-10, "tolerance": 1e-10}}
    case.update(extra)
    result = sd.solve_rotor(case)
    energy = result.energy
    assert energy["damper"] > 100.0 and energy["structural"] > 10.0
    if "rotor.flap" in extra:
        assert abs(energy["coriolis"]) > 1.0
    assert energy["relative_residual"] < 1e-7
    # W_PC is the damper's loop: the same number its own summary gives
    assert energy["damper"] == pytest.approx(result.damper.work_per_cycle, rel=1e-12)


def test_the_hub_sum_of_identical_blades_equals_the_harmonic_formula_and_filters(reference):
    blades = 4
    x, r = reference.shear_lag, reference.shear_radial
    psi = np.linspace(0, 2 * np.pi, 97)
    h_direct = np.zeros_like(psi)
    y_direct = np.zeros_like(psi)
    for m in range(blades):
        psi_m = psi + 2 * np.pi * m / blades
        h_direct += x.synthesize(psi_m) * np.sin(psi_m) + r.synthesize(psi_m) * np.cos(psi_m)
        y_direct += r.synthesize(psi_m) * np.sin(psi_m) - x.synthesize(psi_m) * np.cos(psi_m)
    forces = hub_forces(x, r, blades, complete_only=False)  # every order the truncated series make
    assert [f["order"] for f in forces] == list(range(0, 42, 4))
    assert [f["order"] for f in hub_forces(x, r, blades)] == list(range(0, 40, 4))
    h_formula = sum(f["H_cos"] * np.cos(f["order"] * psi) + f["H_sin"] * np.sin(f["order"] * psi) for f in forces)
    y_formula = sum(f["Y_cos"] * np.cos(f["order"] * psi) + f["Y_sin"] * np.sin(f["order"] * psi) for f in forces)
    largest = max(np.max(np.abs(r.synthesize(psi))), np.max(np.abs(x.synthesize(psi))))
    np.testing.assert_allclose(h_formula, h_direct, rtol=0, atol=1e-12 * largest)
    np.testing.assert_allclose(y_formula, y_direct, rtol=0, atol=1e-12 * largest)
    # the constant radial pull of the blades cancels at the hub; the 4R force is what remains
    assert abs(forces[0]["amplitude"]) < 1e-9 * largest
    assert forces[1]["amplitude"] > 100.0


def test_the_hub_sum_of_the_time_histories_matches_to_the_truncation(reference):
    grid = np.linspace(0, 2 * np.pi, 361)
    outputs = [reference.solution.outputs(np.mod(grid + 2 * np.pi * m / 4, 2 * np.pi)) for m in range(4)]
    h = sum(o["shear_lag"] * np.sin(grid + 2 * np.pi * m / 4) + o["shear_radial"] * np.cos(grid + 2 * np.pi * m / 4)
            for m, o in enumerate(outputs))
    forces = hub_forces(reference.shear_lag, reference.shear_radial, 4)
    formula = sum(f["H_cos"] * np.cos(f["order"] * grid) + f["H_sin"] * np.sin(f["order"] * grid) for f in forces)
    # what 40 harmonics leave out of the damper's force (its harmonics fall as k^-2.5): 3e-5 of 4R
    np.testing.assert_allclose(formula, h, rtol=0, atol=1e-4 * forces[1]["amplitude"])


def test_one_dissimilar_blade_makes_1r_appear(reference):
    same = [(reference.shear_lag, reference.shear_radial)] * 4
    identical = hub_forces_of_blades(same)
    by_order = {f["order"]: f for f in identical}
    formula = {f["order"]: f for f in hub_forces(reference.shear_lag, reference.shear_radial, 4)}
    for k in range(len(identical)):
        if k % 4:
            assert by_order[k]["amplitude"] < 1e-9 * formula[4]["amplitude"]
        else:
            assert by_order[k]["H_cos"] == pytest.approx(formula[k]["H_cos"], abs=1e-9 * formula[4]["amplitude"])
            assert by_order[k]["Y_sin"] == pytest.approx(formula[k]["Y_sin"], abs=1e-9 * formula[4]["amplitude"])
    # one blade's damper with a valve 20 % wider
    softer = sd.solve_rotor({"rotor": {}, "valve": {"width": 0.006}, "output": {"harmonics": 40}})
    mixed = hub_forces_of_blades([(softer.shear_lag, softer.shear_radial)] + same[1:])
    assert mixed[1]["amplitude"] > 10.0


def test_times_cos_sin_is_the_product_of_series():
    h = Harmonics(np.arange(4), np.array([2.0, 0.5, -1.0, 0.25]), np.array([0.0, 1.5, 0.3, -0.7]))
    psi = np.linspace(0, 2 * np.pi, 50)
    c, s = times_cos_sin(h)
    np.testing.assert_allclose(c.synthesize(psi), h.synthesize(psi) * np.cos(psi), atol=1e-14)
    np.testing.assert_allclose(s.synthesize(psi), h.synthesize(psi) * np.sin(psi), atol=1e-14)


def test_an_undamped_or_growing_lag_mode_is_reported_as_unstable():
    rotor = sd.Rotor()
    period = 2 * np.pi / rotor.omega
    for growth, stable in ((-0.5, True), (0.0, False), (0.2, False)):
        s = complex(growth, rotor.lag_frequency * rotor.omega)
        lam = np.exp(s * period)
        # a 3-state map: a fast damper mode and the lag pair in (zeta, zeta')
        rotation = np.array([[lam.real, -lam.imag], [lam.imag, lam.real]])
        monodromy = np.zeros((3, 3))
        monodromy[0, 0] = 1e-3
        monodromy[1:, 1:] = rotation
        mode = lag_mode(monodromy, 1, np.ones(3), rotor)
        assert mode.stable is stable
        assert mode.frequency_per_rev == pytest.approx(rotor.lag_frequency, rel=1e-9)
        assert mode.damping_ratio == pytest.approx(-growth / abs(s), abs=1e-12)


def test_the_soft_inplane_rotor_has_its_lag_frequency():
    soft = sd.Rotor(lag_stiffness=0.71e6)
    assert soft.lag_frequency == pytest.approx(0.65, abs=0.01)
    assert sd.Rotor().lag_frequency == pytest.approx(0.253, abs=0.001)
    result = sd.solve_rotor({"rotor": {"variant": "soft-inplane"}, "solver": {"rtol": 1e-8, "tolerance": 1e-8}})
    assert result.rotor.lag_stiffness == 0.71e6
    assert result.lag_mode.stable and result.lag_mode.frequency_per_rev == pytest.approx(0.65, abs=0.05)
    with pytest.raises(sd.InputError, match="rotor.variant = 'soft' is unknown"):
        sd.solve_rotor({"rotor": {"variant": "soft"}})


@pytest.mark.parametrize(
    ("mapping", "message"),
    [
        ({"rotor": {"blades": 1}}, r"rotor.blades = 1 is outside the allowed range \[2, 12\]"),
        ({"rotor": {"blade_inertia": 0.0}}, r"rotor.blade_inertia = 0 kg m\^2 is outside"),
        ({"rotor": {"blade_mass": -1.0}}, "rotor.blade_mass"),
        ({"rotor": {"damper_arm": 0.0}}, "rotor.damper_arm"),
        ({"rotor": {"blade_first_moment": 2000.0}}, r"S_b\^2 <= M_b I_b"),
        ({"rotor": {"hinge_offset": 0.0}}, "the lag mode has no stiffness"),
        ({"rotor": {"lag_moment": {"cos": [3.0e6]}}}, "strokes the damper past a chamber"),
        ({"rotor": {}, "excitation": {"amplitude": 0.01}}, r"remove the \[excitation\] table"),
        ({"rotor": {"lag_momnt": {"cos": [1.0]}}}, "did you mean 'lag_moment'"),
        ({"rotor": {"lag_moment": {"cos": ["big"]}}}, r"rotor.lag_moment.cos\[0\]"),
        ({"rotor": {}, "replenishment": {"pressure": 1e6}}, r"check valves need damper.model = 'two-chamber'"),
    ],
)
def test_bad_rotor_input_names_the_key(mapping, message):
    with pytest.raises(sd.InputError, match=message):
        sd.solve_rotor(mapping)


def test_a_rotor_case_is_refused_by_the_prescribed_motion_solver():
    with pytest.raises(sd.InputError, match="solve_rotor"):
        sd.solve({"rotor": {}})
    with pytest.raises(sd.InputError, match=r"has no \[rotor\] table"):
        sd.solve_rotor({})


def test_a_dissimilar_blade_from_the_case_file_shows_1r_at_the_hub(reference):
    case = {"rotor": {"blade": [{"index": 2, "valve": {"width": 0.006}}]}, "output": {"harmonics": 40},
            "solver": {"rtol": 1e-10, "tolerance": 1e-10}}
    result = sd.solve_rotor(case)
    by_order = {f["order"]: f for f in result.hub_forces}
    assert by_order[1]["amplitude"] > 10.0 and by_order[2]["amplitude"] > 10.0
    blade = result.dissimilar[2]
    assert blade.damper.peak_force < result.damper.peak_force  # a wider valve, a lower load
    # the same sum by hand: blade 2 solved on its own, the others the reference
    alone = sd.solve_rotor({"rotor": {}, "valve": {"width": 0.006}, "output": {"harmonics": 40},
                            "solver": {"rtol": 1e-10, "tolerance": 1e-10}})
    same = (reference.shear_lag, reference.shear_radial)
    by_hand = hub_forces_of_blades([same, (alone.shear_lag, alone.shear_radial), same, same])
    for f, g in zip(result.hub_forces, by_hand, strict=True):
        assert f["amplitude"] == pytest.approx(g["amplitude"], rel=1e-8, abs=1e-6)
    assert result.to_dict()["dissimilar_blades"][0]["index"] == 2
    with pytest.raises(sd.InputError, match=r"rotor.blade\[0\] \(blade 1\): valve.width = -1 m is outside"):
        sd.solve_rotor({"rotor": {"blade": [{"index": 1, "valve": {"width": -1.0}}]}})
    with pytest.raises(sd.InputError, match="beyond rotor.blades = 4"):
        sd.solve_rotor({"rotor": {"blade": [{"index": 5}]}})


def test_an_incompressible_linear_damper_gives_the_viscous_closed_form_and_its_damping():
    # F_D = A_P^2 R y_P,t: zeta_n = M_n / (I Omega^2 (nu^2 - n^2) + i n Omega (C_s + d_a^2 c)), c = A_P^2 R;
    # the lag mode is that of I zeta_tt + (C_s + d_a^2 c) zeta_t + K zeta = 0
    case = dict(LINEAR, fluid={"compressibility": 0.0})
    case.pop("damper")
    result = sd.solve_rotor(case)
    c = AREA**2 * RESISTANCE
    rotor = result.rotor
    expected = rotor.linear_lag_response(lambda n: 1j * n * OMEGA * c, 3)
    h = result.lag_angle
    np.testing.assert_allclose(h.cos[:4] - 1j * h.sin[:4], expected, rtol=0, atol=1e-8 * abs(expected[1]))
    damping = rotor.structural_damping + ARM**2 * c
    ratio = damping / (2 * math.sqrt(rotor.total_stiffness * rotor.blade_inertia))
    assert result.lag_mode.damping_ratio == pytest.approx(ratio, rel=1e-7)
    assert result.lag_mode.frequency_per_rev == pytest.approx(rotor.lag_frequency * math.sqrt(1 - ratio**2), rel=1e-7)
    assert result.energy["relative_residual"] < 1e-8
    assert result.solution.report.method == "shooting"  # the memoryless damper's SciPy path
    with pytest.raises(sd.InputError, match="memoryless damper"):
        sd.solve_rotor({"rotor": {}, "fluid": {"compressibility": 0.0}, "friction": {"coulomb": 10.0}})


def test_the_quadratic_damper_tends_to_its_incompressible_limit_on_the_blade():
    stiff_fluid = sd.solve_rotor({"rotor": {}, "fluid": {"bulk_modulus": 1e11}, "damper": {"chamber_volume": 1e-4},
                                  "solver": {"rtol": 1e-10, "tolerance": 1e-10}})
    memoryless = sd.solve_rotor({"rotor": {}, "fluid": {"compressibility": 0.0},
                                 "solver": {"rtol": 1e-10, "tolerance": 1e-10}})
    assert stiff_fluid.damper.peak_force == pytest.approx(memoryless.damper.peak_force, rel=2e-3)
    assert stiff_fluid.lag_mode.damping_ratio == pytest.approx(memoryless.lag_mode.damping_ratio, rel=2e-2)


@pytest.mark.parametrize("extra", [{}, {"damper": {"model": "two-chamber"}, "fluid": {"air_fraction": 0.002},
                                        "rotor": {"flap": {"mean": 0.05, "cos": [0.02]}}}])
def test_the_rotor_s_fused_kernel_is_its_rhs_and_signals(extra):
    from semidamp.models import rotor_kernel as rk

    system = sd.load_case({"rotor": {}} | extra).model().compiled()
    rng = np.random.default_rng(3)
    for psi in np.linspace(0.1, 6.2, 9):
        x = np.asarray(system.initial_state) + 0.3 * system.state_scale * rng.standard_normal(system.n_states)
        assert_fused_kernel_matches(rk, system, float(psi), x, np.asarray(system.initial_mode).copy())


@pytest.mark.parametrize("extra", [{}, {"friction": {"coulomb": 300.0, "viscous": 800.0}},
                                   {"damper": {"model": "two-chamber"}, "fluid": {"air_fraction": 0.01},
                                    "friction": {"coulomb": 300.0, "viscous": 800.0}},
                                   {"damper": {"model": "two-chamber"}, "actuator": {"kind": "second-order",
                                                                                      "natural_frequency": 40.0}}],
                         ids=["single-state", "friction", "two chambers, air, friction", "two chambers, actuator"])
def test_the_rotor_s_jacobian_is_the_derivative_of_its_rhs(extra):
    """The blade-and-damper Jacobian against central differences of its right-hand side, in
    the states' scales (the damper's columns through the piston's motion and the friction's
    slope included)."""
    import math

    from semidamp.models import rotor_kernel as rk

    system = sd.load_case({"rotor": {}} | extra).model().compiled()
    n, scale, p = system.n_states, np.asarray(system.state_scale), system.params
    rng = np.random.default_rng(5)
    worst = 0.0
    for psi in np.linspace(0.1, 6.2, 7):
        c, s = math.cos(psi), math.sin(psi)
        x = np.asarray(system.initial_state) + 0.2 * scale * rng.standard_normal(n)
        if abs(x[0] - x[1] if system.state_names[1] == "pressure_2" else x[0]) < 1e4:
            continue  # next to the sqrt corner the differences are off by about (h / dp)^2
        mode = np.asarray(system.initial_mode).copy()
        analytic = np.zeros((n, n))
        rk.jacobian(psi, c, s, x, mode, p, analytic)
        numeric = np.zeros((n, n))
        up, down = np.zeros(n), np.zeros(n)
        for j in range(n):
            h = 1e-6 * scale[j]
            shifted = x.copy()
            shifted[j] += h
            rk.rhs(psi, c, s, shifted, mode, p, up)
            shifted[j] -= 2 * h
            rk.rhs(psi, c, s, shifted, mode, p, down)
            numeric[:, j] = (up - down) / (2 * h)
        a = analytic * scale[None, :] / scale[:, None]
        b = numeric * scale[None, :] / scale[:, None]
        worst = max(worst, float(np.max(np.abs(a - b)) / np.max(np.abs(b))))
    assert worst < 1e-6


@pytest.mark.parametrize("extra", [{"damper": {"model": "two-chamber", "charge_pressure": 1e6}},
                                   {"damper": {"model": "two-chamber", "charge_pressure": 2e6},
                                    "fluid": {"air_fraction": 0.005}}], ids=["liquid", "air"])
def test_check_valves_on_a_blade_fill_the_chambers_until_the_blade_s_own_orbit_just_cracks_them(extra):
    """The mass the orbit keeps is the charge whose orbit with the valves shut has its lowest
    pressure where they crack. Found from the damper's own orbit on the blade's guessed motion,
    it was 10 kPa low (a different stroke): the valves then passed fluid on the orbit, and no
    periodic orbit kept that mass (the liquid case did not converge)."""
    case = {"rotor": {}, "replenishment": {"pressure": 1e6, "crack_pressure": 2e4, "area": 2e-5}, **extra}
    result = sd.solve_rotor(case)
    s = result.damper
    assert s.chamber_pressure_min == pytest.approx(1e6 - 2e4, rel=1e-8)
    flow = result.solution.grid(721)["flow_check"]
    assert np.max(np.abs(flow)) < 1e-9 * np.max(np.abs(result.solution.grid(721)["flow_piston"]))
    assert s.energy["relative_residual"] < 1e-8
