"""Least-squares quadratic model of evaluated (x, J) pairs (docs/model.md §8.3).

``f(X) ~ a + C^T X + 1/2 X^T D X`` with ``D`` symmetric; the stationary point is
``X* = -D^{-1} C``, a minimum when ``D`` is positive definite. Used to estimate the optimum and
its curvature from an optimiser's history for convergence plots (thesis notation ``f(X)``, ``C``,
``D``, ``[J]``; Newton's step from any point of an exact quadratic lands on ``X*``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolab.errors import ParameterError


@dataclass(frozen=True, eq=False)
class QuadraticFit:
    """A fitted quadratic model.

    Attributes
    ----------
    a : float
        Constant term.
    C : ndarray, shape (n,)
        Linear term (the gradient at ``X = 0``).
    D : ndarray, shape (n, n)
        Symmetric matrix of second derivatives (the Hessian of the model).
    x_star : ndarray, shape (n,)
        Stationary point ``-D^{-1} C`` (NaN if ``D`` is singular).
    f_star : float
        Model value at ``x_star`` (NaN if ``D`` is singular).
    eigenvalues : ndarray, shape (n,)
        Eigenvalues of ``D``, ascending (the principal curvatures).
    positive_definite : bool
        ``True`` if every eigenvalue is > 0 (``x_star`` is a minimum).
    rms_residual : float
        Root-mean-square residual of the fit (0 for exact quadratic data).
    n_points : int
        Number of (finite) points used.
    """

    a: float
    C: np.ndarray
    D: np.ndarray
    x_star: np.ndarray
    f_star: float
    eigenvalues: np.ndarray
    positive_definite: bool
    rms_residual: float
    n_points: int

    def __call__(self, X) -> np.ndarray:
        """Model value at the rows of ``X`` (shape (m, n) or (n,))."""
        X = np.atleast_2d(np.asarray(X, dtype=float))
        return self.a + X @ self.C + 0.5 * np.einsum("ij,jk,ik->i", X, self.D, X)

    def newton_step(self, x) -> np.ndarray:
        """``x - D^{-1} grad f(x)``: the Newton iterate from ``x`` (equals ``x_star``)."""
        x = np.asarray(x, dtype=float)
        return x - np.linalg.solve(self.D, self.C + self.D @ x)


def _design(Z):
    m, n = Z.shape
    iu, ju = np.triu_indices(n)
    # coefficient of z_i z_j: D_ij (i != j, appears twice in 1/2 z^T D z) or D_ii / 2
    return np.hstack([np.ones((m, 1)), Z, Z[:, iu] * Z[:, ju]]), iu, ju


def fit_quadratic(X, J, *, n_best=None) -> QuadraticFit:
    """Fit ``f(X) = a + C^T X + 1/2 X^T D X`` by least squares to evaluated pairs.

    Parameters
    ----------
    X : array_like, shape (m, n)
        Evaluated points (e.g. ``result.history.X``).
    J : array_like, shape (m,)
        Their costs; non-finite values are dropped.
    n_best : int, optional
        Use only the ``n_best`` lowest-cost points (a local model around the optimum).

    Returns
    -------
    QuadraticFit

    Raises
    ------
    ParameterError
        If the shapes disagree, or fewer than ``1 + n + n(n+1)/2`` usable points remain, or the
        points do not determine a quadratic (rank-deficient design).

    Notes
    -----
    Coordinates are centred and scaled before the fit and the coefficients mapped back, so the
    fit is well conditioned for boxes of very different widths (e.g. Kp ~ 50, Kd ~ 0.2).

    References
    ----------
    docs/model.md §8.3; thesis notation list (``f(X)``, ``C``, ``D``, ``[J_i]``).
    """
    X = np.asarray(X, dtype=float)
    J = np.asarray(J, dtype=float)
    if X.ndim != 2:
        raise ParameterError(f"X must have shape (m, n), got shape {X.shape}")
    if J.shape != (X.shape[0],):
        raise ParameterError(f"J must have shape ({X.shape[0]},) to match X, got {J.shape}")
    keep = np.isfinite(J) & np.all(np.isfinite(X), axis=1)
    X, J = X[keep], J[keep]
    if n_best is not None:
        if isinstance(n_best, bool) or not isinstance(n_best, (int, np.integer)) or n_best < 1:
            raise ParameterError(f"n_best must be a positive int or None, got {n_best!r}")
        order = np.argsort(J, kind="stable")[:n_best]
        X, J = X[order], J[order]
    m, n = X.shape
    p = 1 + n + n * (n + 1) // 2
    if m < p:
        raise ParameterError(
            f"fit_quadratic needs at least {p} finite points in {n} dimensions, got {m}"
        )
    mu = X.mean(axis=0)
    s = X.std(axis=0)
    s = np.where(s > 0, s, 1.0)
    Z = (X - mu) / s
    A, iu, ju = _design(Z)
    coef, _res, rank, _sv = np.linalg.lstsq(A, J, rcond=None)
    if rank < p:
        raise ParameterError(
            f"the {m} points do not determine a quadratic in {n} dimensions "
            f"(design rank {rank} < {p}); spread the points or use more of them"
        )
    rms = float(np.sqrt(np.mean((A @ coef - J) ** 2)))
    a_z, c_z, q = coef[0], coef[1 : 1 + n], coef[1 + n :]
    Dz = np.zeros((n, n))
    Dz[iu, ju] = q
    Dz = Dz + Dz.T  # off-diagonal: D_ij = q_ij; diagonal: D_ii = 2 q_ii
    # back to x: z = (x - mu)/s  ->  D = S^-1 Dz S^-1, C = S^-1 c_z - D mu, a = ...
    Sinv = 1.0 / s
    D = Dz * Sinv[:, None] * Sinv[None, :]
    C = c_z * Sinv - D @ mu
    a = float(a_z - c_z @ (mu * Sinv) + 0.5 * mu @ D @ mu)
    eig = np.linalg.eigvalsh(D)
    try:
        x_star = -np.linalg.solve(D, C)
        f_star = float(a + C @ x_star + 0.5 * x_star @ D @ x_star)
    except np.linalg.LinAlgError:
        x_star = np.full(n, np.nan)
        f_star = float("nan")
    return QuadraticFit(
        a=a, C=C, D=D, x_star=x_star, f_star=f_star, eigenvalues=eig,
        positive_definite=bool(np.all(eig > 0)), rms_residual=rms, n_points=m,
    )
