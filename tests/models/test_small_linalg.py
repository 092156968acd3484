"""The kernels' dense solves against numpy, and a singular system reported rather than raised."""
from __future__ import annotations

import numpy as np

from models.small_linalg import lu_factor, lu_solve, solve_small


def test_solve_small_and_lu_match_numpy_on_random_systems():
    rng = np.random.default_rng(3)
    for n in (3, 6, 30):
        A = rng.normal(size=(n, n)) + n * np.eye(n) * rng.choice([-1.0, 1.0])
        b = rng.normal(size=n)
        want = np.linalg.solve(A, b)
        x = b.copy()
        assert solve_small(A.copy(), x, n)
        np.testing.assert_allclose(x, want, rtol=1e-10, atol=1e-12)
        F = np.zeros((n + 1, n))
        F[:n] = A
        y = b.copy()
        assert lu_factor(F, n, n)
        lu_solve(F, n, n, y)
        np.testing.assert_allclose(y, want, rtol=1e-10, atol=1e-12)


def test_a_singular_or_non_finite_system_returns_false():
    A = np.array([[1.0, 2.0], [2.0, 4.0]])
    assert not solve_small(A.copy(), np.ones(2), 2)
    assert not solve_small(np.array([[np.nan, 0.0], [0.0, 1.0]]), np.ones(2), 2)
    F = np.zeros((3, 2))
    F[:2] = A
    assert not lu_factor(F, 2, 2)
