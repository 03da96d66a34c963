"""Longer validation runs (``pytest -m slow``)."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.mcmc import LogDensityModel, ParameterSpace, RunOptions, sample
from hydrolab.mcmc.toy import BananaTarget, scaled_gaussian

pytestmark = pytest.mark.slow


def test_parallel_four_chains_scaled_gaussian(checker):
    t = scaled_gaussian(20)
    space = ParameterSpace(names=tuple(f"x{i}" for i in range(20)),
                           x0=t.draw(np.random.default_rng(1)))
    res = sample(LogDensityModel(t), space, sampler="am", n_draws=40000, n_tune=10000,
                 n_chains=4, seed=2, init_cov="laplace", run=RunOptions(workers=2, progress=False))
    # 4 x 40000 draws: ESS ~ 2000 per coordinate; R-hat of well-mixed chains ~ 1.00
    checker(res, t.mean, t.cov, min_ess=400.0, max_rhat=1.01)


def test_banana_strong_twist_am(checker):
    t = BananaTarget(8, 0.1)
    space = ParameterSpace(names=tuple(f"x{i}" for i in range(8)),
                           x0=t.draw(np.random.default_rng(3)))
    res = sample(LogDensityModel(t), space, sampler="am", n_draws=150000, n_tune=20000,
                 n_chains=4, seed=4, run=RunOptions(workers=2, progress=False))
    post = res.posterior
    # Untwisted coordinates: exact 5-MCSE moment checks.
    checker(res, t.mean, t.cov, min_ess=100.0, max_rhat=1.05, only=range(2, 8))
    # Twisted pair: the tails |y1| > 30 (probability 0.27 %) lie on a thin curved ridge that a
    # random-walk sampler practically never enters in 6e5 steps, so Var(y1) = 100 and
    # Var(y2) = 201 come out ~13 % and ~33 % low for AM, DRAM and fixed-proposal MH alike
    # (checked while writing this test). The bands below guard against anything worse.
    assert abs(post[..., 0].mean()) < 1.5 and abs(post[..., 1].mean()) < 2.0
    assert 0.75 * 100 < post[..., 0].var() < 1.05 * 100
    assert 0.55 * 201 < post[..., 1].var() < 1.05 * 201


def test_dask_executor():
    distributed = pytest.importorskip("distributed")
    t = scaled_gaussian(4)
    space = ParameterSpace(names=("a", "b", "c", "d"), x0=t.mean)
    kw = dict(n_draws=1000, n_tune=200, n_chains=2, seed=9)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        a = sample(LogDensityModel(t), space,
                   run=RunOptions(executor=client.get_executor(), progress=False), **kw)
    b = sample(LogDensityModel(t), space, run=RunOptions(workers=1, progress=False), **kw)
    np.testing.assert_array_equal(a.draws, b.draws)
