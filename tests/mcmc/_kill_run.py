"""Run by test_checkpoint.py in a subprocess that is SIGKILLed mid-run."""

import sys
import time

import numpy as np

from hydrolab.mcmc import DRAMSettings, ParameterSpace, SumOfSquaresModel, sample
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
                  n_draws=3000, n_tune=1000, n_chains=2, seed=123, workers=1,
                  checkpoint_dir=directory, checkpoint_interval=0.0, resume=resume,
                  progress=False)


if __name__ == "__main__":
    run(sys.argv[1], slow=True, resume=False)
