"""Prior scales estimated from the session: Bayesian linear regression with its hyperparameters
marginalised on a grid (the ``gauge-gain+element`` drift model of
:mod:`~hydrolab.calibration.drift`).

The weighted re-calibration equations are ``y = X·θ + e``, ``e ~ N(0, I)``. The unknowns fall
into groups (the six gauge gains; the 36 element residuals) whose prior is ``N(0, s_g²)`` with
one *unknown* scale ``s_g`` per group; some columns (load offsets) carry a fixed prior variance.
How large the drift is, is therefore not stated by the user but inferred from the session:
for every point of a grid of scales the evidence (marginal likelihood)

    log p(y | s) = −½·(yᵀy − yᵀX·A⁻¹·Xᵀy) − ½·log det A − ½·Σ log λ_k,   A = XᵀX + Λ⁻¹

is computed in parameter space (Λ = diag λ), and the scales are integrated out under a
log-uniform hyperprior on the grid: the posterior of θ is the evidence-weighted mixture of the
Gaussian posteriors ``N(A⁻¹Xᵀy, A⁻¹)``, whose mean and covariance (mixture covariance, so the
uncertainty of the scales widens it) are returned, and the model's evidence is the grid
average of ``p(y | s)``. This is MacKay's evidence framework with the hyperparameters
integrated rather than maximised. [INFERRED: the thesis gives no drift prior; the grid ranges
are ours: gauge gains 0.1–10 %, element residuals 0.01–10 %.]

References
----------
MacKay, "Bayesian interpolation", Neural Computation 4 (1992) 415–447; Gelman et al.,
*Bayesian Data Analysis* (2013) §5 (hierarchical models), §14.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hydrolab.errors import ParameterError

__all__ = ["ScalePosterior", "marginalise_scales", "GAIN_GRID_PCT", "ELEMENT_GRID_PCT",
           "OFFSET_GRID_PCT_FS"]

#: Grid of the gauge-gain drift scale (%), log-spaced [INFERRED].
GAIN_GRID_PCT = np.geomspace(0.1, 10.0, 9)
#: Grid of the element-residual drift scale (%), log-spaced [INFERRED].
ELEMENT_GRID_PCT = np.geomspace(0.01, 10.0, 10)
#: Grid of the scale of the load offsets a gauge-zero shift after the tare leaves (% FS),
#: log-spaced [INFERRED: 0.01 % FS is no shift; a 20 mV shift of every gauge of the corpus's
#: sensors gives 0.15–0.45 % FS per axis; 3 % FS is a gross one].
OFFSET_GRID_PCT_FS = np.geomspace(0.01, 3.0, 8)


@dataclasses.dataclass(frozen=True)
class ScalePosterior:
    """Posterior of a linear model whose prior scales were integrated out.

    Attributes
    ----------
    mean : numpy.ndarray, shape (q,)
    cov : numpy.ndarray, shape (q, q)
        Mixture covariance over the scale grid.
    log_evidence : float
        Log of the grid-averaged marginal likelihood (same constant as
        :func:`~hydrolab.calibration.drift.log_evidence`).
    scales_pct : dict
        Group name -> posterior mean of the scale (%, geometric mean over the grid weights).
    map_scales_pct : dict
        Group name -> scale (%) of the grid point with the largest evidence.
    """

    mean: np.ndarray
    cov: np.ndarray
    log_evidence: float
    scales_pct: dict
    map_scales_pct: dict


def marginalise_scales(X, y, groups: dict, fixed_var=None) -> ScalePosterior:
    """Integrate the group prior scales out on their grids (module docstring).

    Parameters
    ----------
    X : array_like, shape (N, q)
        Weighted design.
    y : array_like, shape (N,)
        Weighted response.
    groups : dict
        Group name -> (column indices, grid of scales in %). Every column not in a group must
        have a ``fixed_var``.
    fixed_var : array_like, shape (q,), optional
        Prior variance of the columns outside the groups (NaN inside them).
    """
    X = np.asarray(X, float)
    y = np.asarray(y, float)
    q = X.shape[1]
    base = np.full(q, np.nan) if fixed_var is None else np.array(fixed_var, float)
    names = list(groups)
    for nm in names:
        base[np.asarray(groups[nm][0])] = np.nan
    fixed = ~np.isnan(base)
    covered = fixed.copy()
    for nm in names:
        covered[np.asarray(groups[nm][0])] = True
    if not covered.all() or np.any(base[fixed] <= 0):
        raise ParameterError("every column needs a group or a positive fixed prior variance")
    G = X.T @ X
    b = X.T @ y
    yy = float(y @ y)
    mesh = np.meshgrid(*[np.asarray(groups[nm][1], float) for nm in names], indexing="ij")
    pts = np.column_stack([m.ravel() for m in mesh])            # (K, n_groups), %
    lam = np.tile(base, (len(pts), 1))                          # (K, q) prior variances
    for g, nm in enumerate(names):
        lam[:, np.asarray(groups[nm][0])] = (pts[:, g:g + 1] / 100.0) ** 2
    A = G[None, :, :] + np.einsum("kq,qr->kqr", 1.0 / lam, np.eye(q))
    L = np.linalg.cholesky(A)                                    # batched over the grid
    mus = np.linalg.solve(A, np.broadcast_to(b, (len(pts), q))[..., None])[..., 0]
    logdet = 2 * np.sum(np.log(np.diagonal(L, axis1=1, axis2=2)), axis=1)
    lev = -0.5 * (yy - mus @ b) - 0.5 * logdet - 0.5 * np.sum(np.log(lam), axis=1)
    top = lev.max()
    w = np.exp(lev - top)
    w /= w.sum()
    # grid points outside the top 1 − 1e-6 of the posterior mass are skipped
    order = np.argsort(w)[::-1]
    n_keep = int(np.searchsorted(np.cumsum(w[order]), 1 - 1e-6) + 1)
    keep = order[:min(n_keep, len(w))]
    wk = w[keep] / w[keep].sum()
    covs = np.linalg.inv(A[keep])
    mean = wk @ mus[keep]
    d = mus[keep] - mean
    cov = np.einsum("k,kij->ij", wk, covs) + (d * wk[:, None]).T @ d
    logz = float(top + np.log(np.mean(np.exp(lev - top))))
    scales = {nm: float(np.exp(w @ np.log(pts[:, g]))) for g, nm in enumerate(names)}
    best = pts[int(np.argmax(lev))]
    return ScalePosterior(mean=mean, cov=0.5 * (cov + cov.T), log_evidence=logz,
                          scales_pct=scales,
                          map_scales_pct={nm: float(best[g]) for g, nm in enumerate(names)})
