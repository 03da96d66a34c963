"""Run by test_checkpoint.py in a subprocess that is SIGKILLed mid-run."""

import sys
import time

import numpy as np

from hydrolab.mcmc import (
    DRAMSettings,
    IMHSettings,
    LaplaceInit,
    ParameterSpace,
    RunOptions,
    SumOfSquaresModel,
    sample,
)
from hydrolab.mcmc.toy import LinearRegressionSS


class SlowSS:
    def __init__(self, inner):
        self.inner = inner

    def __call__(self, theta):
        time.sleep(2e-4)
        return self.inner(theta)


def problem(slow):
    rng = np.random.default_rng(0)
    X = np.column_stack([np.ones(40), np.linspace(0, 1, 40)])
    truth = np.array([2.0, 0.5])
    ys = [X @ truth + rng.normal(0, 0.1, 40), X @ truth + rng.normal(0, 0.3, 40)]
    inner = LinearRegressionSS(X, ys)
    model = SumOfSquaresModel(SlowSS(inner) if slow else inner, n_obs=(40, 40),
                              sigma2=(0.02, 0.05), channel_names=("a", "b"))
    space = ParameterSpace(names=("c", "k"), x0=[1.8, 0.6], lower=[0.0, 0.0],
                           upper=[10.0, 5.0], transform=("scale", "log"))
    return model, space


def run(directory, slow, resume):
    model, space = problem(slow)
    return sample(model, space, sampler="dram", settings=DRAMSettings(adapt_interval=50),
                  n_draws=3000, n_tune=1000, n_chains=2, seed=123,
                  run=RunOptions(workers=1, checkpoint_dir=directory, checkpoint_interval=0.0,
                                 resume=resume, progress=False))


class SlowBatch:
    """A batch function (row by row), slowed down so that a kill lands mid-run."""

    def __init__(self, inner, slow):
        self.inner, self.slow = inner, slow

    def __call__(self, thetas):
        if self.slow:
            time.sleep(5e-3)
        return np.array([self.inner(t) for t in thetas])


def run_imh(directory, slow, resume):
    model, space = problem(False)
    model = SumOfSquaresModel(model.ss, n_obs=model.n_obs, sigma2=model.sigma2,
                              channel_names=model.channel_names,
                              ss_batch=SlowBatch(model.ss, slow))
    cov = np.diag([0.03, 0.1]) ** 2
    lap = LaplaceInit(theta=np.array([2.0, 0.5]), cov=cov, cov_natural=cov, sigma2=None,
                      n_evals=0, success=True, message="t")
    return sample(model, space, sampler="imh", n_draws=1500, n_tune=33, n_chains=2, seed=7,
                  init_cov=lap,
                  settings=IMHSettings(lanes=16, check_every=16, stop_on_convergence=False),
                  run=RunOptions(checkpoint_dir=directory, checkpoint_interval=0.0,
                                 resume=resume, progress=False))


if __name__ == "__main__":
    if len(sys.argv) > 2 and sys.argv[2] == "imh":
        run_imh(sys.argv[1], slow=True, resume=False)
    else:
        run(sys.argv[1], slow=True, resume=False)
