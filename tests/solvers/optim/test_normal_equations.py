"""The normal equations' linear algebra (solvers/normal_equations.py): the 6 x 6 L D L^T."""

import numpy as np

from vlcpose.solvers.optim import normal_equations


def test_ldlt_inverse_matches_numpy_and_refuses_a_singular_matrix():
    rng = np.random.default_rng(51)
    for _ in range(20):
        a = rng.normal(size=(8, 6))
        matrix = a.T @ a
        out = np.empty((6, 6))
        assert normal_equations.inverse_normal(matrix, 2.5, out)
        np.testing.assert_allclose(out, 2.5 * np.linalg.inv(matrix), rtol=1e-9, atol=1e-12)
    rank_deficient = np.outer(np.arange(6.0), np.arange(6.0))
    refused = np.zeros((6, 6))
    assert not normal_equations.inverse_normal(rank_deficient, 1.0, refused) and np.isnan(refused).all()
