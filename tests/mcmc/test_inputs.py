"""Bad inputs give one clear, catchable error each."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.errors import ParameterError
from hydrolab.mcmc import (
    DRAMSettings,
    EmceeSettings,
    IMHSettings,
    LogDensityModel,
    ParameterSpace,
    RunOptions,
    SumOfSquaresModel,
    sample,
)
from hydrolab.mcmc.toy import ConstantSS, correlated_gaussian


def _ok_space():
    return ParameterSpace(names=("a", "b"), x0=[0.5, 0.5], lower=[0, 0], upper=[1, 1])


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"lower": [0, 2], "upper": [1, 1]}, "lower .* must be < upper"),
    ({"lower": [0, 1], "upper": [1, 1]}, "lower .* must be < upper"),
    ({"x0": [0.5, 3.0]}, "outside the open interval"),
    ({"x0": [0.5, np.nan]}, "x0 must be finite"),
    ({"x0": [0.5, 0.5, 0.5]}, r"x0 must have shape \(2,\)"),
    ({"lower": [0, 0, 0]}, r"lower must be a scalar or have shape \(2,\)"),
    ({"names": ("a", "a")}, "unique"),
    ({"transform": "bogus"}, "transform must be"),
    ({"lower": [-1, 0], "transform": "log"}, "needs lower >= 0"),
    ({"prior_sd": [0.0, 1.0]}, "prior_sd must be > 0"),
])
def test_bad_space(kwargs, match):
    args = {"names": ("a", "b"), "x0": [0.5, 0.5], "lower": [0, 0], "upper": [1, 1]}
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        ParameterSpace(**args)


def test_non_finite_log_density_at_x0():
    with pytest.raises(ParameterError, match="log-density at x0 is not finite"):
        sample(LogDensityModel(lambda x: -np.inf), _ok_space(), n_draws=10, n_chains=1,
               run=RunOptions(progress=False))


def test_wrong_ss_shape():
    model = SumOfSquaresModel(ConstantSS([1.0, 2.0, 3.0]), n_obs=(5, 5), sigma2=(1.0, 1.0))
    with pytest.raises(ParameterError, match=r"shape \(2,\)"):
        sample(model, _ok_space(), n_draws=10, n_chains=1, run=RunOptions(progress=False))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"n_obs": (5, 0), "sigma2": (1, 1)}, "n_obs must be positive integers"),
    ({"n_obs": (5, 5), "sigma2": (1, -1)}, "sigma2 must be finite and > 0"),
    ({"n_obs": (5, 5), "sigma2": (1, 1, 1)}, "one entry per channel"),
    ({"n_obs": (5, 5), "sigma2": (1, 1), "channel_names": ("x",)}, "channel_names"),
])
def test_bad_ss_model(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        SumOfSquaresModel(ConstantSS([1.0, 1.0]), **kwargs)


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"sampler": "hmc"}, "sampler must be one of"),
    ({"n_draws": 0}, "n_draws must be an integer >= 1"),
    ({"n_chains": 1.5}, "n_chains must be an integer"),
    ({"init_cov": np.eye(3)}, r"covariance must have shape \(2, 2\)"),
    ({"init_cov": -np.eye(2)}, "not positive definite"),
    ({"init_cov": "magic"}, "init_cov must be"),
    ({"initial_points": np.zeros((3, 2))}, r"initial_points must have shape \(1, 2\)"),
    ({"settings": DRAMSettings(method="am")}, "disagrees with settings.method"),
    ({"seed": -1}, "seed must be"),
    ({"settings": IMHSettings()}, "takes settings of type DRAMSettings"),
    ({"sampler": "emcee", "settings": DRAMSettings()}, "takes settings of type EmceeSettings"),
    ({"run": {"workers": 1}}, "run must be a RunOptions"),
])
def test_bad_sample_arguments(kwargs, match):
    t = correlated_gaussian(2, 0.5)
    args = {"n_draws": 10, "n_tune": 0, "n_chains": 1, "run": RunOptions(progress=False)}
    args.update(kwargs)
    with pytest.raises(ParameterError, match=match):
        sample(LogDensityModel(t), _ok_space(), **args)


def test_unpicklable_model_with_worker_processes():
    with pytest.raises(ParameterError, match="picklable by reference"):
        sample(LogDensityModel(lambda x: 0.0), _ok_space(), n_draws=10, n_chains=2,
               run=RunOptions(workers=2, progress=False))


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"method": "nuts"}, "method must be one of"),
    ({"method": "am", "n_try": 2}, "n_try must be 1"),
    ({"adapt_interval": 0}, "adapt_interval must be an integer >= 1"),
    ({"dr_scale": (5, -1)}, "dr_scale must be positive"),
    ({"burnin_scale": 1.0}, "burnin_scale must be > 1"),
])
def test_bad_settings(kwargs, match):
    with pytest.raises(ParameterError, match=match):
        DRAMSettings(**kwargs)


def test_bad_emcee_settings():
    with pytest.raises(ParameterError, match="n_walkers must be even"):
        EmceeSettings(n_walkers=9)
    with pytest.raises(ParameterError, match="moves must be"):
        EmceeSettings(moves="hop")
