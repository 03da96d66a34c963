"""Generic MCMC engine: adaptive Metropolis and DRAM (mcmcstat semantics), the batched
independence sampler ``imh`` (:mod:`hydrolab.mcmc.imh`), emcee backend.

The engine sees only a log-density or a sum-of-squares function of a parameter vector; it knows
nothing of the plant (DESIGN.md layer 2). Typical use::

    from hydrolab.mcmc import ParameterSpace, RunOptions, SumOfSquaresModel, sample

    space = ParameterSpace(names=("k", "cs"), x0=[1e3, 2e-13], lower=[0, 0],
                           upper=[1e5, 1e-11], transform=("scale", "log"))
    model = SumOfSquaresModel(ss=my_ss, n_obs=(5000, 5000), sigma2=(1e-8, 1e8),
                              channel_names=("xp", "p1"))
    result = sample(model, space, n_draws=5000, n_tune=5000, n_chains=4, seed=1,
                    residuals=my_residuals, run=RunOptions(checkpoint_dir="run1"))
    print(result.summary())
    idata = result.to_inference_data()

``my_ss`` and ``my_residuals`` must be module-level functions (or module-level class
instances) when chains run in worker processes.

Contract for workflow packages (``hydrolab.ident``):

* ``ParameterSpace`` — natural-scale ``x0``, hard ``lower``/``upper`` (uniform prior; out of
  bounds is rejected without a model call), Gaussian ``prior_mean``/``prior_sd``, and
  ``transform`` per parameter (``"log"`` for 1e-13 leakages, ``"scale"`` for the rest; the
  log-Jacobian is added to the target automatically).
* ``SumOfSquaresModel(ss, n_obs, sigma2, update_sigma=True, n0=1, s20=None, channel_names)``
  — ``ss(theta) -> (n_channels,)``; return ``inf``/``nan`` for a diverged simulation (counted
  as an evaluation, rejected). ``LogDensityModel(log_density)`` for anything else.
* ``laplace_from_residuals(residuals, space)`` — LS fit; its ``theta`` is a good ``x0``, its
  ``sigma2`` a good ``SumOfSquaresModel.sigma2``; pass the result as ``init_cov=``, or pass
  ``residuals=`` to :func:`sample` and it is done there (calls counted in ``init_evals``).
* :func:`sample` returns an :class:`MCMCResult`; ``to_inference_data()`` gives the arviz
  groups ``posterior`` (parameter names + ``sigma2[channel]``), ``sample_stats`` (``lp``,
  ``accepted``, ``dr_stage``, ``n_evals``, ``ss``) and warm-up groups; provenance is in
  ``posterior.attrs``. A workflow adds ``observed_data``/``posterior_predictive`` itself.
* ``run=RunOptions(checkpoint_dir=..., resume=True)`` continues a killed run
  bit-identically; a checkpoint of a different run (other data description, seed,
  settings) is refused. Each chain keeps its previous checkpoint generation too: a damaged
  file on resume is reported (a :class:`~hydrolab.errors.CheckpointWarning` naming the chain
  and the file) and replaced by the previous generation, or that chain restarts from its
  seed; the draws stay the same.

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
from hydrolab.mcmc.settings import DRAMSettings, EmceeSettings, IMHSettings, RunOptions
from hydrolab.mcmc.space import ParameterSpace

load_result = MCMCResult.load

__all__ = [
    "DRAMSettings", "EmceeSettings", "IMHSettings", "LaplaceInit", "LogDensityModel", "MCMCResult",
    "ParameterSpace", "Posterior", "RunOptions", "SumOfSquaresModel", "alpha1", "alpha2",
    "alpha_recursive", "diagonal_cov", "laplace_from_log_density", "laplace_from_residuals",
    "load_result", "sample", "seed_sequence",
]
