"""The batched independence sampler (``sampler="imh"``): exactness on a closed-form posterior
from a deliberately wrong start proposal, batch use, stop on convergence, the cap, seeds and
bit-identical resume after an interruption and after SIGKILL."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from hydrolab.errors import CheckpointWarning, ParameterError
from hydrolab.mcmc import (
    IMHSettings,
    LaplaceInit,
    ParameterSpace,
    RunOptions,
    SumOfSquaresModel,
    sample,
)
from hydrolab.mcmc.toy import LinearRegressionSS

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import _kill_run  # noqa: E402
from _resume import RUN_ARRAYS, CrashAfter, same_run  # noqa: E402


class BatchSS:
    """Row-by-row batch of a sum-of-squares callable, counting batch calls."""

    def __init__(self, inner):
        self.inner = inner
        self.calls = 0

    def __call__(self, thetas):
        self.calls += 1
        return np.array([self.inner(t) for t in thetas])


def _problem():
    rng = np.random.default_rng(2)
    X = np.column_stack([np.ones(60), np.linspace(-1, 1, 60), np.linspace(-1, 1, 60) ** 2])
    truth = np.array([1.0, -0.5, 0.3])
    s2 = (0.04, 0.25)
    ys = [X @ truth + rng.normal(0, np.sqrt(v), 60) for v in s2]
    inner = LinearRegressionSS(X, ys)
    # closed form: flat prior, fixed variances -> N(theta_hat, (sum_c X^T X / s2_c)^-1)
    prec = sum(X.T @ X / v for v in s2)
    cov = np.linalg.inv(prec)
    mean = cov @ sum(X.T @ y / v for y, v in zip(ys, s2, strict=True))
    return inner, s2, mean, cov


def _run(seed=4, n_draws=4000, settings=None, **kw):
    inner, s2, mean, cov = _problem()
    batch = BatchSS(inner)
    model = SumOfSquaresModel(inner, n_obs=(60, 60), sigma2=s2, update_sigma=False,
                              channel_names=("a", "b"), ss_batch=batch)
    space = ParameterSpace(names=("c0", "c1", "c2"), x0=mean, lower=[-10] * 3,
                           upper=[10] * 3, transform=("scale",) * 3, scale=[1.0] * 3)
    # a wrong start: mean off by 0.7 sd in each coordinate, covariance 1.7x too wide
    sd = np.sqrt(np.diag(cov))
    lap = LaplaceInit(theta=mean + 0.7 * sd, cov=1.7 * cov, cov_natural=1.7 * cov, sigma2=None,
                      n_evals=0, success=True, message="test")
    starts = mean + 2 * sd * np.array([[1, -1, 1], [-1, 1, -1], [1, 1, -1], [-1, -1, 1]])
    res = sample(model, space, sampler="imh", n_draws=n_draws, n_tune=65, n_chains=4,
                 seed=seed, init_cov=lap, initial_points=starts,
                 settings=settings or IMHSettings(ess_target=2000),
                 run=RunOptions(progress=False), **kw)
    return res, mean, cov, batch


def test_exact_posterior_from_a_wrong_proposal():
    res, mean, cov, batch = _run()
    assert res.success and "converged after" in res.message
    x = res.posterior.reshape(-1, 3)
    ess = np.array(list(res.ess().values()))
    sd = np.sqrt(np.diag(cov))
    # posterior mean within 4 Monte-Carlo standard errors (sd / sqrt(ESS))
    assert np.all(np.abs(x.mean(0) - mean) < 4 * sd / np.sqrt(ess))
    # sd within 4 of its standard errors (~ sd / sqrt(2 ESS))
    assert np.all(np.abs(x.std(0) / sd - 1) < 4 / np.sqrt(2 * ess))
    corr = np.corrcoef(x.T)
    ref = cov / np.outer(sd, sd)
    assert np.max(np.abs(corr - ref)) < 0.06  # ~4 standard errors of r at ESS >= 2000
    # every generation is one batch call of 32 proposals (4 chains x 8)
    assert res.info["per_generation"] == 8
    rows = res.draws.shape[1] - 1
    assert batch.calls == rows // 8 + 1  # + the start batch
    # ESS per evaluation far above a random walk's ~0.3/d: independence proposals
    assert min(res.ess_per_1000_evals().values()) > 100


def test_seed_determinism_and_cap():
    a, *_ = _run(seed=9, n_draws=600)
    b, *_ = _run(seed=9, n_draws=600)
    c, *_ = _run(seed=10, n_draws=600)
    assert np.array_equal(a.draws, b.draws) and np.array_equal(a.lp, b.lp)
    assert not np.array_equal(a.draws, c.draws)
    cap, *_ = _run(seed=9, n_draws=136, settings=IMHSettings(ess_target=1e6))
    assert not cap.success and cap.message.startswith("NOT CONVERGED")
    assert cap.posterior.shape[1] == 136


def same_imh(a, b):
    """Bit-for-bit equality of two IMH runs (the arrays this file compared before, without
    proposal_cov)."""
    same_run(a, b, RUN_ARRAYS[:-1])


def _gibbs(batch, directory=None, resume=False):
    inner, s2, mean, cov = _problem()
    model = SumOfSquaresModel(inner, n_obs=(60, 60), sigma2=s2, update_sigma=True,
                              channel_names=("a", "b"), ss_batch=batch)
    space = ParameterSpace(names=("c0", "c1", "c2"), x0=mean, lower=[-10] * 3,
                           upper=[10] * 3)
    lap = LaplaceInit(theta=mean, cov=cov, cov_natural=cov, sigma2=None, n_evals=0,
                      success=True, message="t")
    return sample(model, space, sampler="imh", n_draws=3000, n_tune=33, n_chains=2, seed=1,
                  init_cov=lap, settings=IMHSettings(lanes=16, check_every=32, ess_target=1500),
                  run=RunOptions(progress=False, checkpoint_dir=directory,
                                 checkpoint_interval=0.0, resume=resume))


def test_interruption_and_resume_bit_identical(tmp_path):
    inner = _problem()[0]
    ref = _gibbs(BatchSS(inner))
    assert ref.success
    n_gen = (ref.draws.shape[1] - 1) // 8
    assert n_gen > 16  # so that the crash below is mid-run, after some checkpoints
    with pytest.raises(KeyboardInterrupt):
        _gibbs(CrashAfter(inner, n_gen // 2, batch=True), tmp_path)
    meta = json.loads(str(np.load(tmp_path / "run.npz")["meta"][()]))
    assert 1 < meta["i"] and not meta["done"]
    with pytest.raises(ParameterError, match="resume=True"):
        _gibbs(BatchSS(inner), tmp_path)
    # a damaged latest generation: the previous one is used (reported), same draws
    run = tmp_path / "run.npz"
    run.write_bytes(run.read_bytes()[: run.stat().st_size // 2])
    with pytest.warns(CheckpointWarning, match="previous checkpoint generation"):
        same_imh(_gibbs(BatchSS(inner), tmp_path, resume=True), ref)


def test_sigkill_and_resume_is_bit_identical(tmp_path, sigkill_midway, checkpoint_meta):
    ck = tmp_path / "ck"
    ref = _kill_run.run_imh(None, slow=False, resume=False)

    def ready():
        meta = checkpoint_meta(ck / "run.npz")
        return meta is not None and meta["i"] > 200

    sigkill_midway([sys.executable, HERE / "_kill_run.py", ck, "imh"], ready, path=[HERE])
    assert not checkpoint_meta(ck / "run.npz")["done"]
    same_imh(_kill_run.run_imh(ck, slow=False, resume=True), ref)
