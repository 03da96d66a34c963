"""Result objects, arviz/netCDF I/O, transforms, Laplace initialisation, the emcee backend."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats

from hydrolab.mcmc import (
    EmceeSettings,
    LogDensityModel,
    MCMCResult,
    ParameterSpace,
    Posterior,
    RunOptions,
    SumOfSquaresModel,
    laplace_from_residuals,
    sample,
)
from hydrolab.mcmc.toy import LinearRegressionResiduals, LinearRegressionSS, correlated_gaussian


class GammaLogPdf:
    """Gamma(shape, scale) log-density on the natural scale (tiny magnitudes)."""

    def __init__(self, shape, scale):
        self.shape, self.scale = shape, scale

    def __call__(self, theta):
        x = theta[0]
        return (self.shape - 1) * np.log(x / self.scale) - x / self.scale


@pytest.mark.parametrize("transform", ["log", "scale"])
def test_transforms_sample_the_natural_scale_density(transform):
    """A Gamma(3, 2e-13) sampled in log or scaled coordinates: the log-Jacobian must be in the
    target (without it, log sampling would give Gamma(2, .) with mean 4e-13 instead of 6e-13)."""
    g = GammaLogPdf(3.0, 2e-13)
    space = ParameterSpace(names=("cs",), x0=[5e-13], lower=[0.0], transform=transform)
    res = sample(LogDensityModel(g), space, sampler="am", n_draws=20000, n_tune=2000,
                 n_chains=2, seed=21, run=RunOptions(workers=1, progress=False))
    x = res.posterior.ravel()
    ess = res.ess()["cs"]
    mean, sd = 6e-13, np.sqrt(3.0) * 2e-13
    # 5 MCSE band on the mean; a missing Jacobian is ~ 2e-13 = many MCSE off
    assert abs(x.mean() - mean) < 5 * sd / np.sqrt(ess)
    thin = x[:: max(1, int(x.size / ess))]
    assert stats.kstest(thin, stats.gamma(3.0, scale=2e-13).cdf).pvalue > 1e-3


def _regression():
    rng = np.random.default_rng(4)
    X = np.column_stack([np.ones(60), np.linspace(-1, 1, 60)])
    ys = [X @ [1.0, 2.0] + rng.normal(0, 0.2, 60), X @ [1.0, 2.0] + rng.normal(0, 0.5, 60)]
    return LinearRegressionSS(X, ys)


def test_laplace_from_residuals_matches_weighted_least_squares():
    reg = _regression()
    space = ParameterSpace(names=("a", "b"), x0=[0.5, 1.5])
    lap = laplace_from_residuals(LinearRegressionResiduals(reg), space)
    assert lap.success and lap.n_evals > 0
    # exact GLS covariance with the estimated variances
    X = reg.X
    info = sum(X.T @ X / s2 for s2 in lap.sigma2)
    np.testing.assert_allclose(lap.cov_natural, np.linalg.inv(info), rtol=1e-4, atol=1e-10)
    np.testing.assert_allclose(lap.sigma2, [0.04, 0.25], rtol=0.35)  # 60 residuals each


def test_ss_model_run_and_netcdf_round_trip(tmp_path):
    reg = _regression()
    model = SumOfSquaresModel(reg, n_obs=(60, 60), sigma2=(0.05, 0.2),
                              channel_names=("xp", "p1"))
    space = ParameterSpace(names=("a", "b"), x0=[0.9, 2.1])
    res = sample(model, space, sampler="dram", n_draws=3000, n_tune=1000, n_chains=2, seed=8,
                 residuals=LinearRegressionResiduals(reg),
                 run=RunOptions(workers=1, progress=False))
    assert res.init_evals > 0 and res.total_evals > res.init_evals
    assert res.sigma2.shape == (2, 4000, 2)
    assert abs(np.mean(res.sigma2[:, 1000:, 0]) - 0.04) < 0.02
    text = res.summary()
    for word in ("a", "b", "sigma2[xp]", "r_hat", "ess/1k_ev", "acceptance per stage"):
        assert word in text
    idata = res.to_inference_data()
    assert set(idata.posterior.data_vars) == {"a", "b", "sigma2"}
    assert {"lp", "accepted", "dr_stage", "n_evals"} <= set(idata.sample_stats.data_vars)
    assert idata.posterior.sizes["draw"] == 3000 and idata.posterior.sizes["chain"] == 2
    path = tmp_path / "post.nc"
    res.save(path)
    back = MCMCResult.load(path)
    for name in ("draws", "lp", "dr_stage", "evals", "sigma2", "ss", "n_accept", "n_evals"):
        np.testing.assert_array_equal(getattr(back, name), getattr(res, name), err_msg=name)
    assert back.names == res.names and back.channel_names == ("xp", "p1")
    assert back.total_evals == res.total_evals


def test_eval_count_is_exact():
    calls = []

    def f(x):
        calls.append(1)
        return -0.5 * float(x @ x)

    space = ParameterSpace(names=("a", "b"), x0=[0.1, 0.1], lower=[-1, -1], upper=[1, 1])
    res = sample(LogDensityModel(f), space, sampler="dram", n_draws=2000, n_tune=0,
                 n_chains=1, seed=2, init_cov=np.eye(2), run=RunOptions(progress=False))
    # out-of-bounds proposals are rejected without a call; every call is counted
    assert res.total_evals == len(calls) == int(res.evals.sum()) + res.init_evals
    assert res.total_evals < 2 * 2000


@pytest.mark.parametrize("moves", ["stretch", "de"])
def test_emcee_backend(moves, checker):
    t = correlated_gaussian(3, 0.6)
    space = ParameterSpace(names=("a", "b", "c"), x0=[0.1, 0.2, -0.1])
    res = sample(LogDensityModel(t), space, sampler="emcee", n_draws=3000, n_tune=500,
                 seed=3, settings=EmceeSettings(moves=moves), run=RunOptions(progress=False))
    assert not res.chains_independent and res.n_chains == 8
    checker(res, t.mean, t.cov, max_rhat=1.1)


def test_emcee_ss_model_draws_sigma2():
    reg = _regression()
    model = SumOfSquaresModel(reg, n_obs=(60, 60), sigma2=(0.05, 0.2))
    space = ParameterSpace(names=("a", "b"), x0=[0.9, 2.1])
    res = sample(model, space, sampler="emcee", n_draws=1500, n_tune=300, seed=3,
                 run=RunOptions(progress=False))
    assert abs(np.mean(res.sigma2[:, 300:, 1]) - 0.25) < 0.12


def test_posterior_log_prob_adds_jacobian_and_prior():
    space = ParameterSpace(names=("k",), x0=[2.0], lower=[0.0], transform="log",
                           prior_mean=[2.0], prior_sd=[0.5])
    post = Posterior(LogDensityModel(lambda th: 0.0), space)
    u = np.log(np.array([3.0]) / 2.0)
    expect = -0.5 * ((3.0 - 2.0) / 0.5) ** 2 + np.log(3.0)
    assert post.log_prob(u) == pytest.approx(expect)


def test_progress_bars_run(capsys):
    t = correlated_gaussian(2, 0.5)
    space = ParameterSpace(names=("a", "b"), x0=[0.1, 0.2])
    res = sample(LogDensityModel(t), space, n_draws=600, n_tune=0, n_chains=2, seed=1,
                 run=RunOptions(workers=1, progress=True))
    assert res.draws.shape == (2, 600, 2)
    assert "chain 1" in capsys.readouterr().err
