"""Error variances of a sum-of-squares model: the conjugate inverse-gamma Gibbs draw."""

from __future__ import annotations

import numpy as np
from scipy import stats

from hydrolab.mcmc import ParameterSpace, RunOptions, SumOfSquaresModel, sample
from hydrolab.mcmc.toy import ConstantSS


def test_sigma2_draws_follow_inverse_gamma():
    ss = np.array([40.0, 2.5])
    model = SumOfSquaresModel(ConstantSS(ss), n_obs=(50, 10), sigma2=(1.0, 0.2), n0=1.0,
                              channel_names=("p1", "xp"))
    space = ParameterSpace(names=("a",), x0=[0.0])
    res = sample(model, space, sampler="mh", n_draws=3000, n_tune=1, n_chains=1, seed=9,
                 run=RunOptions(progress=False))
    s2 = res.sigma2[0, 1:]
    for c in range(2):
        # SS does not depend on theta, so the draws are iid IG((N0+N)/2, (N0 S0^2 + SS)/2)
        a = (1.0 + model.n_obs[c]) / 2
        scale = (1.0 * model.s20[c] + ss[c]) / 2
        p = stats.kstest(s2[:, c], stats.invgamma(a, scale=scale).cdf).pvalue
        assert p > 1e-3, (c, p)  # fixed seed; a wrong shape or rate gives p < 1e-20


def test_fixed_sigma2_is_not_updated():
    model = SumOfSquaresModel(ConstantSS([1.0]), n_obs=(5,), sigma2=(0.3,), update_sigma=False)
    res = sample(model, ParameterSpace(names=("a",), x0=[0.0]), sampler="mh", n_draws=50,
                 n_tune=0, n_chains=1, seed=1, run=RunOptions(progress=False))
    assert np.all(res.sigma2 == 0.3)
