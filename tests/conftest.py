"""Shared cases; numerics are strict: NumPy floating-point errors raise."""

import numpy as np
import pytest

import semidamp as sd

TABLE1 = {"kind": "piecewise", "azimuth_deg": [0, 45, 75, 105, 135, 360],
          "perturbation": [0, 0, -0.75, -0.75, 0, 0]}
HARMONIC_3R = {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": 90}

#: The paper's cases both solvers must agree on (MODEL.md section 6).
PAPER_CASES = {
    "table2-passive": {},
    "table1-perturbed": {"activity": TABLE1},
    "eq30-3R-90deg": {"activity": HARMONIC_3R},
    "orifice-50beta0": {"valve": {"kind": "orifice", "diameter": 0.0035},
                        "fluid": {"compressibility": 50 * 1.39e-9}},
}


@pytest.fixture(autouse=True)
def strict_numpy():
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        yield


@pytest.fixture(scope="session")
def paper_results():
    """Each paper case solved by both solvers (computed once for the session)."""
    out = {}
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        for name, mapping in PAPER_CASES.items():
            out[name] = {
                method: sd.solve(dict(mapping, solver={"method": method}))
                for method in ("shooting", "marching")
            }
    return out


def assert_fused_kernel_matches(kernels, system, psi, x, mode):
    """A model's rhs_signals gives exactly its rhs in out[:n] and its signals in out[n:]."""
    import math

    n, n_sig = system.n_states, len(system.signal_names)
    c, s = math.cos(psi), math.sin(psi)
    f, sig, both = np.zeros(n), np.zeros(n_sig), np.full(n + n_sig, np.nan)
    kernels.rhs(psi, c, s, x, mode, system.params, f)
    kernels.signals(psi, c, s, x, mode, system.params, sig)
    kernels.rhs_signals(psi, c, s, x, mode, system.params, both)
    np.testing.assert_array_equal(both[:n], f)
    np.testing.assert_array_equal(both[n:], sig)
