"""AM and DRAM on targets with known moments (docs/model.md §14: AM covariance within 10 %)."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.mcmc import DRAMSettings, LogDensityModel, ParameterSpace, RunOptions, sample
from hydrolab.mcmc.toy import BananaTarget, GaussianTarget, correlated_gaussian, scaled_gaussian


def _space(target, rng):
    return ParameterSpace(names=tuple(f"x{i}" for i in range(target.dim)), x0=target.draw(rng))


@pytest.mark.parametrize("sampler", ["am", "dram"])
def test_correlated_gaussian_8d(sampler, checker):
    t = correlated_gaussian(8, 0.9)
    res = sample(LogDensityModel(t), _space(t, np.random.default_rng(1)), sampler=sampler,
                 n_draws=10000, n_tune=3000, n_chains=2, seed=2,
                 run=RunOptions(workers=1, progress=False))
    # covariance entries: ESS ~ 1000+ per chain pair gives SE ~ 0.05 for |rho| ~ 0.9 entries
    checker(res, t.mean, t.cov, check_cov=True, cov_tol=0.25)


@pytest.mark.parametrize("b", [0.03, 0.1])
def test_banana_8d(b, checker):
    t = BananaTarget(8, b)
    res = sample(LogDensityModel(t), _space(t, np.random.default_rng(3)), sampler="dram",
                 n_draws=30000, n_tune=5000, n_chains=2, seed=4,
                 run=RunOptions(workers=1, progress=False))
    # The twist makes a random walk mix slowly along the curved ridge (for b = 0.1 the ESS of
    # y1 is only ~1 per 1000 iterations): bands use the run's own MCSE, and the ESS floor and
    # R-hat ceiling are loosened accordingly (still a 5-MCSE test of every mean and variance).
    checker(res, t.mean, t.cov, min_ess=40.0 if b < 0.05 else 20.0, max_rhat=1.1)


@pytest.mark.parametrize("sampler", ["am", "dram"])
def test_scaled_gaussian_20d_laplace(sampler, checker):
    t = scaled_gaussian(20)
    res = sample(LogDensityModel(t), _space(t, np.random.default_rng(5)), sampler=sampler,
                 n_draws=15000, n_tune=3000, n_chains=2, seed=6, init_cov="laplace",
                 run=RunOptions(workers=1, progress=False))
    assert res.init_evals > 0  # the Laplace fit is paid for in evaluations
    checker(res, t.mean, t.cov)


def test_am_covariance_2d_within_10_percent():
    cov = np.array([[1.0, 0.8 * 2.0], [0.8 * 2.0, 4.0]])
    t = GaussianTarget([1.0, -1.0], cov)
    space = ParameterSpace(names=("a", "b"), x0=[1.2, -0.5])
    res = sample(LogDensityModel(t), space, sampler="am", n_draws=30000, n_tune=0, n_chains=1,
                 seed=7, run=RunOptions(progress=False))
    # the final proposal covariance is (2.4^2/d) times the chain covariance (Haario 2001)
    adapted = res.proposal_cov[0] / (2.4**2 / 2)
    # 30000 AM draws, ESS ~ 5000: SE of a covariance entry ~ 2 %; 10 % is docs/model.md §14's band
    rel = np.abs(adapted - cov) / np.sqrt(np.outer(np.diag(cov), np.diag(cov)))
    assert np.max(rel) < 0.10, adapted


def test_burnin_scaling_grows_a_tiny_proposal():
    t = GaussianTarget([0.0, 0.0], np.eye(2))
    space = ParameterSpace(names=("a", "b"), x0=[0.1, 0.1])
    settings = DRAMSettings(method="am", burnin_time=1000)
    res = sample(LogDensityModel(t), space, sampler="am", settings=settings, n_draws=2000,
                 n_tune=1000, n_chains=1, seed=8, init_cov=np.eye(2) * 1e-10,
                 run=RunOptions(progress=False))
    # acceptance > 95 % with a 1e-5 step: scaled up by 10 per adaptation point until useful
    assert res.posterior[0, :, 0].std() > 0.5
