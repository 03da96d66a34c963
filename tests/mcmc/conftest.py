"""Shared fixtures and the known-target checker of the MCMC tests."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest

FAST = os.environ.get("HYDROLAB_FAST", "0") == "1"


def _az():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz

    return arviz


def check_moments(result, mean, cov, *, k=5.0, min_ess=100.0, max_rhat=1.05, check_cov=False,
                  cov_tol=None, only=None):
    """Compare a run's kept draws with exact moments (emcee's ``_test_normal`` idea).

    Tolerances: each mean must be within ``k`` Monte-Carlo standard errors
    (``sd / sqrt(ESS_bulk)``), each variance within ``k`` MCSE of the variance estimate
    (``sd((x - m)^2) / sqrt(ESS((x - m)^2))``); k = 5 makes a false alarm over ~100 checks
    with fixed seeds essentially impossible (two-sided 5-sigma, p ~ 6e-7 each) while a wrong
    stationary distribution (e.g. a missing Jacobian or a wrong DR ratio) shifts moments by
    many MCSE. ``min_ess`` keeps the MCSE itself trustworthy; rank R-hat <= 1.05 guards the
    chains' agreement.
    """
    az = _az()
    post = result.posterior
    d = post.shape[-1]
    rhat = result.rhat()
    ess = result.ess("bulk")
    for i, name in enumerate(result.names):
        if only is not None and i not in only:
            continue
        x = post[..., i]
        assert rhat[name] <= max_rhat, (name, rhat[name])
        assert ess[name] >= min_ess, (name, ess[name])
        sd = np.sqrt(cov[i, i])
        mcse = sd / np.sqrt(ess[name])
        assert abs(x.mean() - mean[i]) <= k * mcse, (name, x.mean(), mean[i], mcse)
        sq = (x - mean[i]) ** 2
        ess_sq = float(az.ess(sq))
        mcse_v = sq.std() / np.sqrt(max(ess_sq, 1.0))
        assert abs(sq.mean() - cov[i, i]) <= k * mcse_v, (name, sq.mean(), cov[i, i], mcse_v)
    if check_cov:
        emp = np.cov(post.reshape(-1, d).T)
        assert np.max(np.abs(emp - cov)) <= cov_tol, np.max(np.abs(emp - cov))


@pytest.fixture
def checker():
    return check_moments
