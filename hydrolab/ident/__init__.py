"""Bayesian identification of the servo parameters from experiment logs (docs/model.md §3, issue 3).

Typical use::

    from hydrolab.ident import IdentConfig, identify, summary

    cfg = IdentConfig(free="cs,k,zeta,wn", n_chains=4, n_draws=5000, n_tune=5000)
    idata = identify(["data/fig2_case1.csv", "data/fig2_case2.csv"], cfg, seed=1,
                     out="post.nc")
    print(summary(idata))

Modules: :mod:`~hydrolab.ident.priors` (free parameters, bounds, Gaussian terms, TOML),
:mod:`~hydrolab.ident.experiment` (a log prepared for the likelihood),
:mod:`~hydrolab.ident.likelihood` (sums of squares per channel, divergences as ``inf``),
:mod:`~hydrolab.ident.fit` (least squares with batched Jacobians, Laplace covariance),
:mod:`~hydrolab.ident.identify` (the pipeline, InferenceData, netCDF),
:mod:`~hydrolab.ident.summary` (tables, correlations), :mod:`~hydrolab.ident.reuse`
(a stored posterior of the same data and settings), :mod:`~hydrolab.ident.checks`
(posterior-predictive residual check), :mod:`~hydrolab.ident.study`
(N datasets x M chains on any executor, Dask included), :mod:`~hydrolab.ident.executors`.

References
----------
H. Haario, E. Saksman, J. Tamminen (2001), Bernoulli 7(2). H. Haario, M. Laine, A. Mira,
E. Saksman (2006), Statistics and Computing 16. M. Laine, mcmcstat toolbox.
"""

from hydrolab.ident.checks import predictive_check, residual_check
from hydrolab.ident.executors import RunOptions
from hydrolab.ident.experiment import CHANNELS, ObservedExperiment
from hydrolab.ident.fit import chain_starts, least_squares_fit
from hydrolab.ident.identify import (
    IdentConfig,
    ModelMisfitWarning,
    build_space,
    identify,
    load,
    save,
)
from hydrolab.ident.likelihood import HydraulicLikelihood, x0_names
from hydrolab.ident.priors import TABLE2_PRINTED, PriorSet, load_priors, make_priors
from hydrolab.ident.reuse import posterior_mismatch, reusable_posterior
from hydrolab.ident.summary import (
    correlations,
    free_names,
    interval_contains,
    markdown_table,
    provenance,
    summary,
    summary_rows,
    weakly_determined,
)

__all__ = [
    "CHANNELS", "HydraulicLikelihood", "IdentConfig", "ModelMisfitWarning",
    "ObservedExperiment", "PriorSet", "RunOptions",
    "TABLE2_PRINTED", "build_space", "chain_starts", "correlations", "free_names", "identify",
    "interval_contains", "least_squares_fit", "load", "load_priors", "make_priors",
    "markdown_table", "posterior_mismatch", "predictive_check", "provenance", "residual_check",
    "reusable_posterior", "save", "summary",
    "summary_rows", "weakly_determined",
    "x0_names",
]
