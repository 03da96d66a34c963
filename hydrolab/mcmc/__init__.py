"""Generic MCMC engine: adaptive Metropolis and DRAM (mcmcstat semantics), emcee backend.

The engine sees only a log-density or a sum-of-squares function of a parameter vector; it knows
nothing of the plant (DESIGN.md layer 2). Typical use::

    from hydrolab.mcmc import ParameterSpace, SumOfSquaresModel, sample

    space = ParameterSpace(names=("k", "cs"), x0=[1e3, 2e-13], lower=[0, 0],
                           upper=[1e5, 1e-11], transform=("scale", "log"))
    model = SumOfSquaresModel(ss=my_ss, n_obs=(5000, 5000), sigma2=(1e-8, 1e8),
                              channel_names=("xp", "p1"))
    result = sample(model, space, n_draws=5000, n_tune=5000, n_chains=4, seed=1,
                    residuals=my_residuals, checkpoint_dir="run1")
    print(result.summary())
    idata = result.to_inference_data()

``my_ss`` and ``my_residuals`` must be module-level functions (or module-level class
instances) when chains run in worker processes.

References
----------
H. Haario, E. Saksman, J. Tamminen, "An adaptive Metropolis algorithm", Bernoulli 7(2), 2001.
H. Haario, M. Laine, A. Mira, E. Saksman, "DRAM: Efficient adaptive MCMC", Statistics and
Computing 16, 2006.
M. Laine, mcmcstat MATLAB toolbox (``mcmcrun.m``, ``covupd.m``).
"""

from hydrolab.mcmc.delayed_rejection import alpha1, alpha2, alpha_recursive
from hydrolab.mcmc.initial_cov import (
    LaplaceInit,
    diagonal_cov,
    laplace_from_log_density,
    laplace_from_residuals,
)
from hydrolab.mcmc.models import LogDensityModel, SumOfSquaresModel
from hydrolab.mcmc.posterior import Posterior
from hydrolab.mcmc.result import MCMCResult
from hydrolab.mcmc.run import sample, seed_sequence
from hydrolab.mcmc.settings import DRAMSettings, EmceeSettings
from hydrolab.mcmc.space import ParameterSpace

load_result = MCMCResult.load

__all__ = [
    "DRAMSettings", "EmceeSettings", "LaplaceInit", "LogDensityModel", "MCMCResult",
    "ParameterSpace", "Posterior", "SumOfSquaresModel", "alpha1", "alpha2", "alpha_recursive",
    "diagonal_cov", "laplace_from_log_density", "laplace_from_residuals", "load_result",
    "sample", "seed_sequence",
]
