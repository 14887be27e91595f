"""A model that is not a damper, written against the kernel interface as a new user would:
the forced Duffing oscillator, on the compiled path and on SciPy's, with the monodromy
matrix and Floquet multipliers in every report."""

import math

import numpy as np
import pytest

import semidamp as sd
from semidamp.models.kernels import CompiledSystem, Kernels, jacobian_kernel, rhs_kernel
from semidamp.solvers import Shooting, TimeMarching
from semidamp.solvers.compiled import CompiledShooting


@rhs_kernel
def duffing_rhs(psi, c, s, x, mode, p, f):
    # x'' + delta x' + alpha x + beta x^3 = gamma cos(psi), in psi
    f[0] = x[1]
    f[1] = -p[0] * x[1] - p[1] * x[0] - p[2] * x[0] ** 3 + p[3] * c


@rhs_kernel
def duffing_signals(psi, c, s, x, mode, p, out):
    out[0] = x[0]
    out[1] = p[0] * x[1] * x[1]  # the power of the damping term, per unit dpsi


@jacobian_kernel
def duffing_jacobian(psi, c, s, x, mode, p, jac):
    jac[0, 0] = 0.0
    jac[0, 1] = 1.0
    jac[1, 0] = -p[1] - 3.0 * p[2] * x[0] ** 2
    jac[1, 1] = -p[0]


PARAMS = np.array([0.3, 1.0, 0.2, 0.4])


def duffing(jacobian=True):
    system = CompiledSystem(
        kernels=Kernels(duffing_rhs, duffing_signals, duffing_jacobian if jacobian else None),
        params=PARAMS, state_names=("position", "rate"), state_scale=np.ones(2), initial_state=np.zeros(2),
        signal_names=("position", "dissipation"), signal_scale=np.ones(2), harmonic_signals=(0,),
        integral_signals=(1,), extreme_signals=(0,), has_jacobian=jacobian)
    return sd.KernelModel(system, frequency=1.0 / (2 * math.pi))


def scipy_periodic_orbit():
    """The orbit by marching with SciPy alone, from far away, at tight tolerance."""
    from scipy.integrate import solve_ivp

    def f(t, y):
        return [y[1], -PARAMS[0] * y[1] - PARAMS[1] * y[0] - PARAMS[2] * y[0] ** 3 + PARAMS[3] * math.cos(t)]

    y = np.zeros(2)
    for _ in range(300):
        y = solve_ivp(f, (0, 2 * math.pi), y, rtol=1e-13, atol=1e-14, method="DOP853").y[:, -1]
    return y


@pytest.mark.parametrize("jacobian", [True, False], ids=["analytic-jacobian", "differences"])
def test_duffing_on_the_compiled_path_agrees_with_scipy(jacobian):
    model = duffing(jacobian)
    reference = scipy_periodic_orbit()
    fast = CompiledShooting(rtol=1e-12).solve(model)
    assert np.allclose(fast.periodic_state, reference, rtol=0, atol=1e-11)
    slow = Shooting(rtol=1e-12).solve(model)
    assert np.allclose(slow.state(0.0), reference, rtol=0, atol=1e-11)
    # every report carries the monodromy matrix and its Floquet multipliers, and they agree
    for report in (fast.report, slow.report):
        assert report.monodromy is not None and len(report.floquet_multipliers) == 2
    a = np.sort_complex(np.array([complex(*m) for m in fast.report.floquet_multipliers]))
    b = np.sort_complex(np.array([complex(*m) for m in slow.report.floquet_multipliers]))
    assert np.allclose(a, b, atol=1e-6)
    # a damped oscillator's orbit is stable, and Liouville's formula fixes the multipliers' product
    assert np.all(np.abs(a) < 1) and abs(np.prod(a) - math.exp(-PARAMS[0] * 2 * math.pi)) < 1e-8


def test_a_non_damper_model_has_a_summary_without_damper_fields_and_takes_an_initial_state():
    model = duffing()
    solution = CompiledShooting(rtol=1e-10).solve(model, x0=np.array([0.5, 0.0]))
    summary = solution.summary()
    assert isinstance(summary, sd.SignalSummary)
    h = summary.harmonics["position"]
    grid = solution.grid(2049)
    assert h.synthesize(grid["azimuth"][:5]) == pytest.approx(grid["position"][:5], abs=1e-3)
    assert summary.integrals["dissipation"] > 0
    psi_min, low, psi_max, high = summary.extremes["position"]
    near = solution.outputs(psi_max + np.linspace(-1e-3, 1e-3, 201))["position"]
    assert high >= np.max(near) - 1e-11 and high - np.max(near) < 1e-9  # the maximum, not a sample of it
    assert low == pytest.approx(np.min(grid["position"]), abs=1e-5)
    marching = TimeMarching(rtol=1e-10, tolerance=1e-10).solve(model, x0=np.array([0.5, 0.0]))
    assert np.allclose(marching.state(0.0), solution.periodic_state, atol=1e-8)
    with pytest.raises(sd.InputError, match="x0 must have 2 values"):
        CompiledShooting().solve(model, x0=np.zeros(3))


def test_the_compiled_system_checks_its_layout():
    with pytest.raises(sd.InputError, match="state_scale must have 2 values"):
        CompiledSystem(Kernels(duffing_rhs, duffing_signals), PARAMS, ("a", "b"), np.ones(3), np.zeros(2), ("x",),
                       np.ones(1))
    with pytest.raises(sd.InputError, match="signal index 4"):
        CompiledSystem(Kernels(duffing_rhs, duffing_signals), PARAMS, ("a", "b"), np.ones(2), np.zeros(2), ("x",),
                       np.ones(1), harmonic_signals=(4,))


def test_numpy_s_fortran_wrapper_generator_loads_on_first_use_not_at_start_up():
    """SciPy, imported when Numba loads its first cached function, copies NumPy's namespace:
    numpy.f2py is imported then unless deferred (0.07-0.1 s of a warm `semidamp solve`)."""
    import subprocess
    import sys

    script = ("import sys, semidamp.models.kernels, scipy.linalg\n"
              "assert 'numpy.f2py.crackfortran' not in sys.modules, 'f2py was loaded at start-up'\n"
              "import numpy\n"
              "assert callable(numpy.f2py.run_main)\n"  # first use: loaded now
              "assert 'numpy.f2py.crackfortran' in sys.modules\n"
              "from numpy.f2py import crackfortran\n")
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
