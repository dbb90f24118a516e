"""The reference's scalar right-hand side is the numpy one of cr3bp.py, component for component."""
import numpy as np

from workers import cr3bp, reference


def test_scalar_rhs_equals_numpy_rhs(rng):
    for mu in (2.5286353572e-05, 0.01215058560962404):
        for _ in range(50):
            y = rng.normal(size=14)
            y[6] = 0.3 + abs(y[6])
            for sigma in (0.0, 1.0):
                a = cr3bp.optimal_rhs(y, mu, 0.1, 5.0, sigma)
                b = reference.optimal_rhs_1d(y, mu, 0.1, 5.0, sigma)
                np.testing.assert_allclose(b, a, rtol=1e-13, atol=1e-13)
