"""Rank-normalised split R-hat and bulk ESS in plain numpy (fast enough to run inside a sampler).

The same estimators as :func:`arviz.rhat` (``method="rank"``) and :func:`arviz.ess`
(``method="bulk"``), computed per parameter without building an xarray dataset: the
convergence checks of the ``imh`` sampler run every few generations, where arviz's per-call
overhead (and, with numba present, its first-call compilation) cost more than the sampling.
``tests/mcmc/test_diagnostics.py`` checks agreement with arviz to rounding.

References
----------
A. Vehtari, A. Gelman, D. Simpson, B. Carpenter, P.-C. Bürkner, "Rank-normalization, folding,
and localization: an improved R-hat for assessing convergence of MCMC", Bayesian Analysis
16(2), 667-718, 2021 (split chains, rank normalisation, folding; Geyer's initial monotone
sequence for the ESS).
C. J. Geyer, "Practical Markov chain Monte Carlo", Statistical Science 7(4), 1992.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.fft import next_fast_len
from scipy.special import ndtri
from scipy.stats import rankdata


def _split(a):
    half = a.shape[1] // 2
    return np.vstack([a[:, :half], a[:, a.shape[1] - half:]])


def _z(a):
    r = rankdata(a, method="average", axis=None).reshape(a.shape)
    return ndtri((r - 0.375) / (a.size + 0.25))


def _rhat(a):
    n = a.shape[1]
    between = n * np.var(a.mean(axis=1), ddof=1)
    within = np.mean(np.var(a, axis=1, ddof=1))
    return math.sqrt((between / within + n - 1) / n)


def _ess(a):
    n_chain, n = a.shape
    if np.max(a) - np.min(a) < np.finfo(float).resolution:
        return float(a.size)
    m = next_fast_len(2 * n)
    c = a - a.mean(axis=1, keepdims=True)
    f = np.fft.rfft(c, n=m, axis=1)
    f *= np.conjugate(f)
    acov = np.fft.irfft(f, n=m, axis=1)[:, :n] / n
    mean_acov = acov.mean(axis=0)
    mean_var = mean_acov[0] * n / (n - 1.0)
    var_plus = mean_var * (n - 1.0) / n
    if n_chain > 1:
        var_plus += np.var(a.mean(axis=1), ddof=1)
    rho = np.zeros(n)
    even = 1.0
    rho[0] = even
    odd = 1.0 - (mean_var - mean_acov[1]) / var_plus
    rho[1] = odd
    t = 1
    while t < n - 3 and even + odd > 0.0:
        even = 1.0 - (mean_var - mean_acov[t + 1]) / var_plus
        odd = 1.0 - (mean_var - mean_acov[t + 2]) / var_plus
        if even + odd >= 0:
            rho[t + 1] = even
            rho[t + 2] = odd
        t += 2
    max_t = t - 2
    if even > 0:
        rho[max_t + 1] = even
    t = 1
    while t <= max_t - 2:
        if rho[t + 1] + rho[t + 2] > rho[t - 1] + rho[t]:
            rho[t + 1] = (rho[t - 1] + rho[t]) / 2.0
            rho[t + 2] = rho[t + 1]
        t += 2
    total = n_chain * n
    tau = -1.0 + 2.0 * np.sum(rho[:max_t + 1]) + np.sum(rho[max_t + 1:max_t + 2])
    tau = max(tau, 1 / math.log10(total))
    return float("nan") if np.isnan(rho).any() else total / tau


def rhat_rank(draws) -> float:
    """Rank-normalised split R-hat of one parameter's ``draws`` (n_chains >= 2, n_draws)."""
    s = _split(np.asarray(draws, dtype=float))
    return max(_rhat(_z(s)), _rhat(_z(np.abs(s - np.median(s)))))


def ess_bulk(draws) -> float:
    """Bulk effective sample size of one parameter's ``draws`` (n_chains, n_draws)."""
    return _ess(_z(_split(np.asarray(draws, dtype=float))))


def diagnostics(draws):
    """Max R-hat and min bulk ESS over the parameters of ``draws`` ``(n_chains, n, d)``, and
    both per parameter."""
    draws = np.asarray(draws, dtype=float)
    r = np.array([rhat_rank(draws[..., j]) for j in range(draws.shape[-1])])
    e = np.array([ess_bulk(draws[..., j]) for j in range(draws.shape[-1])])
    return float(np.max(r)), float(np.min(e)), r, e
