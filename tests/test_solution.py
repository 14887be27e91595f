"""Floquet multipliers of monodromy matrices (the 1 x 1 case without an eigensolver)."""

import numpy as np

from semidamp.solution import floquet_multipliers


def test_the_multiplier_of_a_single_state_is_its_monodromy():
    assert floquet_multipliers([[0.37]]) == ((0.37, 0.0),)
    assert floquet_multipliers([[-2.5]]) == ((-2.5, 0.0),)
    assert floquet_multipliers(None) == ()


def test_multipliers_of_a_matrix_are_its_eigenvalues_largest_first():
    rotation = 0.9 * np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
    pairs = floquet_multipliers(np.block([[rotation, np.zeros((2, 1))], [np.zeros((1, 2)), 0.2 * np.eye(1)]]))
    assert [abs(complex(*m)) for m in pairs] == sorted((abs(complex(*m)) for m in pairs), reverse=True)
    assert np.allclose(sorted(complex(*m).imag for m in pairs[:2]), [-0.9 * np.sin(0.3), 0.9 * np.sin(0.3)])
    assert pairs[2] == (0.2, 0.0)
