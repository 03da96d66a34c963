"""The numpy R-hat / bulk ESS used inside the imh sampler against arviz (the reference)."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from hydrolab.mcmc.diagnostics import diagnostics, ess_bulk, rhat_rank


@pytest.mark.parametrize("n_chains, n, phi, shift", [(4, 1001, 0.6, 0.0), (2, 300, 0.95, 0.5),
                                                     (8, 64, 0.0, 0.0)])
def test_matches_arviz(n_chains, n, phi, shift):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz as az
    rng = np.random.default_rng(3)
    e = rng.standard_normal((n_chains, n))
    x = e.copy()
    for t in range(1, n):  # AR(1) chains, one of them shifted (a non-converged run)
        x[:, t] = phi * x[:, t - 1] + e[:, t]
    x[0] += shift
    x = np.round(x, 2)  # ties exercise the average ranks
    assert rhat_rank(x) == pytest.approx(float(az.rhat(x, method="rank")), rel=1e-12)
    assert ess_bulk(x) == pytest.approx(float(az.ess(x, method="bulk")), rel=1e-10)
    mr, me, r, es = diagnostics(np.stack([x, -x], axis=-1))
    assert mr == pytest.approx(max(r)) and me == pytest.approx(min(es))
