"""fit_quadratic: exact on quadratic data, curvature, Newton step, errors (docs/model.md §8.3)."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.errors import ParameterError
from hydrolab.optim import fit_quadratic, minimize
from tests.optim.problems import SPHERE_BOX, shifted_sphere


def _quadratic(n, rng):
    A = rng.standard_normal((n, n))
    D = A @ A.T + n * np.eye(n)
    x_star = rng.uniform(-3, 3, n)
    a_star = 1.7
    C = -D @ x_star
    a = a_star + 0.5 * x_star @ D @ x_star
    return a, C, D, x_star, a_star


@pytest.mark.parametrize("n", [1, 2, 4])
def test_exact_on_a_quadratic(n):
    rng = np.random.default_rng(n)
    a, C, D, x_star, f_star = _quadratic(n, rng)
    X = rng.uniform(-5, 5, (40, n)) * np.array([50.0, 0.2, 1.0, 1e3])[:n]  # very unequal scales
    J = a + X @ C + 0.5 * np.einsum("ij,jk,ik->i", X, D, X)
    fit = fit_quadratic(X, J)
    assert np.allclose(fit.D, D, rtol=1e-6) and np.allclose(fit.C, C, rtol=1e-6, atol=1e-6)
    assert np.isclose(fit.a, a, rtol=1e-8)
    assert np.allclose(fit.x_star, x_star, atol=1e-6) and np.isclose(fit.f_star, f_star)
    assert fit.positive_definite and fit.rms_residual < 1e-6 * np.std(J)
    assert np.allclose(fit.newton_step(X[0]), x_star, atol=1e-6)
    assert np.allclose(fit(X), J, rtol=1e-8)


def test_saddle_is_not_positive_definite():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (30, 2))
    fit = fit_quadratic(X, X[:, 0] ** 2 - X[:, 1] ** 2)
    assert not fit.positive_definite and np.allclose(fit.eigenvalues, [-2.0, 2.0])


def test_on_an_optimiser_history():
    res = minimize(shifted_sphere, SPHERE_BOX, "pso", max_evals=400, seed=1)
    fit = fit_quadratic(res.history.X, res.history.J, n_best=50)
    assert np.allclose(fit.x_star, [3.0, -2.0], atol=1e-6)
    assert np.allclose(fit.D, 2 * np.eye(2), atol=1e-6)


def test_errors():
    with pytest.raises(ParameterError, match="at least 6 finite points"):
        fit_quadratic(np.zeros((5, 2)), np.zeros(5))
    with pytest.raises(ParameterError, match="J must have shape \\(6,\\)"):
        fit_quadratic(np.zeros((6, 2)), np.zeros(5))
    with pytest.raises(ParameterError, match="design rank"):
        fit_quadratic(np.zeros((10, 2)), np.zeros(10))
    with pytest.raises(ParameterError, match="n_best"):
        fit_quadratic(np.zeros((10, 2)), np.zeros(10), n_best=0)
