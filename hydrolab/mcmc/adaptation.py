"""Covariance adaptation of AM/DRAM: mcmcstat's ``covupd`` recursion and the Cholesky step."""

from __future__ import annotations

import numpy as np


def covariance_update(rows, mean, cov, weight):
    """Merge a block of chain rows into the running mean and covariance.

    With unit weights the recursion of mcmcstat's ``covupd.m``,
    ``xbar' = xbar + w/(w+W) (x - xbar)``,
    ``C' = (W-1)/(w+W-1) C + w W/((w+W-1)(w+W)) (x - xbar)^T (x - xbar)``,
    applied row by row is exactly the unbiased sample covariance of every row seen so far; it is
    computed here for the whole block at once (Chan, Golub & LeVeque's pairwise merge), which
    equals the row-by-row recursion up to rounding.

    Parameters
    ----------
    rows : ndarray, shape (n, d)
        The chain rows since the last update.
    mean, cov : ndarray or None
        Running mean ``(d,)`` and covariance ``(d, d)``; ``None`` before the first update.
    weight : float
        Accumulated weight ``W`` (rows seen so far); 0 before the first update.

    Returns
    -------
    mean, cov, weight
        The updated statistics (the inputs are not modified).

    References
    ----------
    M. Laine, mcmcstat ``covupd.m``. T. F. Chan, G. H. Golub, R. J. LeVeque, "Algorithms for
    computing the sample variance", The American Statistician 37(3), 1983.
    """
    rows = np.asarray(rows, dtype=float)
    n = rows.shape[0]
    if n == 0:
        return mean, cov, weight
    bmean = rows.mean(axis=0)
    dev = rows - bmean
    bm2 = dev.T @ dev
    if mean is None or weight <= 0:
        c = bm2 / (n - 1) if n > 1 else np.zeros_like(bm2)
        return bmean, c, float(n)
    total = weight + n
    delta = bmean - mean
    new_mean = mean + delta * (n / total)
    m2 = (weight - 1.0) * cov + bm2 + np.outer(delta, delta) * (weight * n / total)
    return new_mean, m2 / (total - 1.0), float(total)


def scaled_cholesky(cov, scale, adjust):
    """Upper Cholesky factor of ``cov`` times ``scale``, regularised as mcmcstat does.

    Returns ``chol(cov) * scale``; if ``cov`` is not positive definite, ``chol(cov + adjust I)
    * scale``; if that fails too, ``None`` (the caller keeps its old factor).
    """
    for extra in (0.0, adjust):
        c = cov if extra == 0.0 else cov + extra * np.eye(cov.shape[0])
        try:
            low = np.linalg.cholesky(c)
        except np.linalg.LinAlgError:
            continue
        if np.all(np.isfinite(low)):
            return np.ascontiguousarray(low.T) * scale
    return None
