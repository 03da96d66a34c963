"""A volume-preserving quadratic shear that straightens the narrow curved ridges of a posterior.

Why. A Gaussian fitted to the draws of a posterior whose narrowest directions are slightly
curved (a "banana": the valve's ``cs k`` product, the friction's ``kv + sigma1``) is far too
light across the ridge away from its centre; an independence proposal then sticks there
for long stretches, and a short run under-represents the tails. Measured on the benchmark
identification (12 physical + 12 initial-state parameters, against 24 000 draws of a long
AM run, with the shear fitted on two chains and tested on the other two): the tightest
whitened direction has kurtosis 3.2, and removing its quadratic dependence on the widest
directions leaves 0.1; the spread ``sd log(pi/q)`` falls from 1.84 to 0.85 and the
Pareto-k of ``pi/q`` from 5.7 to 1.2 (``m = 6``, ``p = 12``).

The map (``v`` the proposal coordinates, ``mu``/``C`` their mean and covariance):

1. whiten: ``y = (v - mu) W`` with ``W = E diag(lambda)^-1/2`` from ``C = E diag(lambda) E^T``,
   the columns ordered by increasing variance ``lambda``;
2. shear: for the ``m`` tightest coordinates ``y'_j = y_j - f_j(y_wide)``, ``f_j`` a quadratic
   polynomial (constant, linear and all products) in the ``p`` widest coordinates, fitted by
   ridge-regularised least squares to the draws; the other coordinates are unchanged.

Step 2 is triangular with a unit diagonal (each ``f_j`` depends only on coordinates it does
not change), so ``|det d y'/d v| = |det W|``: the density of ``v`` is that of ``y'`` times a
constant, and the inverse is explicit (``y_j = y'_j + f_j(y'_wide)``). A Gaussian in ``y'``
is then a "banana" distribution in ``v``, exactly evaluable (Haario et al. 1999 use the same
kind of twist to build their banana test target).

References
----------
H. Haario, E. Saksman, J. Tamminen, "Adaptive proposal distribution for random walk
Metropolis algorithm", Computational Statistics 14, 375-395, 1999.
"""

from __future__ import annotations

import numpy as np

#: draws needed per fitted coefficient before a shear is fitted (fewer: no shear)
ROWS_PER_COEF = 10


def n_features(p: int) -> int:
    """Coefficients of a quadratic in ``p`` variables: ``1 + p + p (p + 1) / 2``."""
    return 1 + p + p * (p + 1) // 2


def default_sizes(d: int) -> tuple[int, int]:
    """``(m, p)`` for dimension ``d``: the ``d // 4`` tightest directions sheared on the
    ``d // 2`` widest (measured best of the sizes tried on the benchmark problem, d = 24)."""
    m = d // 4
    p = min(d // 2, d - m)
    return m, p


class QuadraticShear:
    """Whitening followed by the quadratic shear of the ``m`` tightest coordinates.

    Parameters
    ----------
    mu, cov : ndarray (d,), (d, d)
        Mean and covariance used for the whitening.
    X : ndarray (n, d)
        Draws the shear is fitted to.
    m, p : int
        Sheared (tightest) and regressor (widest) coordinates, ``m + p <= d``.
    ridge : float
        Ridge penalty on the non-constant coefficients, relative to ``n`` (the whitened
        features have unit scale).

    Raises
    ------
    numpy.linalg.LinAlgError
        When the sheared draws' covariance is not positive definite.
    """

    def __init__(self, mu, cov, X, m: int, p: int, ridge: float = 1e-3):
        mu = np.asarray(mu, dtype=float)
        cov = 0.5 * (np.asarray(cov, dtype=float) + np.asarray(cov, dtype=float).T)
        d = mu.size
        if not (0 < m and 0 < p and m + p <= d):
            raise ValueError(f"need 0 < m, 0 < p and m + p <= d, got m={m}, p={p}, d={d}")
        lam, E = np.linalg.eigh(cov)
        lam = np.maximum(lam, lam.max() * 1e-14)
        self.mu = mu
        self.W = E / np.sqrt(lam)
        self.W_inv = (E * np.sqrt(lam)).T
        self.log_det = float(-0.5 * np.sum(np.log(lam)))
        self.m, self.p = int(m), int(p)
        Y = (np.asarray(X, dtype=float) - mu) @ self.W
        F = self.features(Y)
        pen = ridge * Y.shape[0] * np.eye(F.shape[1])
        pen[0, 0] = 0.0
        self.B = np.linalg.solve(F.T @ F + pen, F.T @ Y[:, :self.m])
        Yp = self.forward(Y, whitened=True)
        self.mean = Yp.mean(axis=0)
        self.cov = np.cov(Yp.T)
        # raises LinAlgError when the draws leave a sheared direction without spread
        # (e.g. too few distinct rows): the caller then keeps the plain Gaussian
        self.chol = np.linalg.cholesky(0.5 * (self.cov + self.cov.T))

    def features(self, Y):
        """Quadratic features of the ``p`` widest whitened coordinates of ``Y`` (n, d)."""
        Z = Y[:, -self.p:]
        iu, ju = np.triu_indices(self.p)
        return np.column_stack([np.ones(Y.shape[0]), Z, Z[:, iu] * Z[:, ju]])

    def forward(self, V, whitened=False):
        """``y'`` of the rows of ``V`` (``whitened``: ``V`` is already ``y``)."""
        Y = np.array(V, dtype=float, ndmin=2)
        if not whitened:
            Y = (Y - self.mu) @ self.W
        Y[:, :self.m] -= self.features(Y) @ self.B
        return Y

    def inverse(self, Yp):
        """``v`` of the rows of ``y'`` (n, d)."""
        Y = np.array(Yp, dtype=float, ndmin=2)
        Y[:, :self.m] += self.features(Y) @ self.B
        return self.mu + Y @ self.W_inv
