import numpy as np
import pytest

import semidamp as sd
from semidamp.studies import sensitivity
from semidamp.studies.sensitivity import outputs_of

OMEGA = 2 * np.pi * 3.0


def central(mapping, key, index, h):
    def at(v):
        m = {"activity": dict(mapping["activity"])}
        if index is None:
            m["activity"][key] = v
        else:
            values = list(m["activity"][key])
            values[index - 1 if key in ("cos", "sin") else index] = v
            m["activity"][key] = values
        m.update({k: v for k, v in mapping.items() if k != "activity"})
        return outputs_of(sd.load_case(m))
    offset = 1 if key in ("cos", "sin") else 0
    base = mapping["activity"][key] if index is None else mapping["activity"][key][index - offset]
    return (at(base + h) - at(base - h)) / (2 * h)


@pytest.mark.parametrize(("mapping", "name", "key", "index", "h"), [
    ({"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": 90.0}}, "amplitude",
     "amplitude", None, 1e-4),
    ({"activity": {"kind": "harmonic", "order": 3, "amplitude": 0.25, "phase_deg": 90.0}}, "phase_deg",
     "phase_deg", None, 1e-3),
    ({"activity": {"kind": "multiharmonic", "cos": [0.0, 0.1], "sin": [0.05, 0.0, 0.1]}}, "sin[3]", "sin", 3, 1e-4),
    ({"activity": {"kind": "piecewise", "azimuth_deg": [0, 45, 75, 105, 135, 360],
                   "perturbation": [0, 0, -0.75, -0.75, 0, 0]}}, "perturbation[2]", "perturbation", 2, 1e-4),
])
def test_jacobian_agrees_with_central_differences(mapping, name, key, index, h):
    s = sensitivity(mapping, [name])
    reference = central(mapping, key, index, h)
    scale = np.max(np.abs(reference[:-2]))  # harmonics: relative to the largest entry
    assert np.max(np.abs(s.matrix[:-2, 0] - reference[:-2])) < 1e-6 * scale
    assert s.matrix[-2, 0] == pytest.approx(reference[-2], rel=1e-6, abs=1e-9 * abs(s.values[-2]))
    assert s.matrix[-1, 0] == pytest.approx(reference[-1], rel=1e-5)


def test_incompressible_t_matrix_has_a_closed_form():
    # beta0 = 0: F = c_D v|v| / p_bar^2, so dF/d(cos_k) at p_bar = 1 is -2 c_D v|v| cos(k psi),
    # and v|v| = V^2 sum_n a_n cos(n psi), a_n = 8 sin(n pi/2)/(pi n (4 - n^2)) for odd n.
    mapping = {"fluid": {"compressibility": 0.0}, "activity": {"kind": "multiharmonic", "cos": [0.0, 0.0]}}
    s = sensitivity(mapping, ["cos[2]"])  # the coefficient of cos(2 psi)
    c_d = 820 * 0.0035**3 / (2 * (0.65 * 0.005 * 0.0019) ** 2)
    amp = c_d * (OMEGA * 0.01) ** 2
    a = {n: 8 * np.sin(n * np.pi / 2) / (np.pi * n * (4.0 - n * n)) for n in (1, 3, 5, 7, 9, 11)}
    # cos(n psi) cos(2 psi) = [cos((n-2) psi) + cos((n+2) psi)] / 2
    expected = np.zeros(9)
    for n, an in a.items():
        for m in (abs(n - 2), n + 2):
            if m <= 8:
                expected[m] += -2 * amp * an / 2
    assert np.allclose(s.matrix[:9, 0], expected, atol=1e-6 * amp)
    assert s.t_matrix.shape == (16, 1)


def test_bad_parameters_are_input_errors():
    with pytest.raises(sd.InputError, match="allowed: amplitude, phase_deg"):
        sensitivity({"activity": {"kind": "harmonic", "order": 2, "amplitude": 0.1}}, ["cos[1]"])
    with pytest.raises(sd.InputError, match="no parameters"):
        sensitivity({}, ["amplitude"])
    with pytest.raises(sd.InputError, match="interior control points"):
        sensitivity({"activity": {"kind": "piecewise", "azimuth_deg": [0, 90, 360], "perturbation": [0, 0.1, 0]}},
                    ["perturbation[0]"])
