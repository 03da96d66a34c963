"""emcee over the same log-posterior, for comparison (``sample(..., sampler="emcee")``).

The ensemble moves in the same internal coordinates, with the same bounds, Gaussian priors
and log-Jacobian. emcee cannot Gibbs-sample error variances, so for a sum-of-squares model
with ``update_sigma`` the variances are integrated out analytically
(:meth:`SumOfSquaresModel.marginal_log_likelihood`) and afterwards drawn exactly from
``sigma2_c | theta ~ IG((N0 + N_c)/2, (N0 S0_c^2 + SS_c(theta))/2)`` at every stored draw, which
gives draws of the same joint posterior. The walkers are *not* independent chains; the result
says so (``chains_independent = False``).

References
----------
D. Foreman-Mackey, D. W. Hogg, D. Lang, J. Goodman, "emcee: The MCMC Hammer", PASP 125, 2013.
J. Goodman, J. Weare, "Ensemble samplers with affine invariance", CAMCoS 5, 2010.
C. J. F. ter Braak, "A Markov chain Monte Carlo version of the genetic algorithm differential
evolution", Statistics and Computing 16, 2006.
"""

from __future__ import annotations

import time

import numpy as np

from hydrolab.errors import ParameterError
from hydrolab.mcmc.initial_cov import resolve_initial_cov
from hydrolab.mcmc.posterior import Posterior
from hydrolab.mcmc.result import MCMCResult
from hydrolab.mcmc.settings import EmceeSettings


class EmceeLogProb:
    """Picklable log-posterior for emcee: returns ``(lp, ss)`` (``ss`` as an emcee blob)."""

    def __init__(self, post: Posterior):
        self.post = post
        self.marginal = post.is_ss and post.model.update_sigma
        self.ny = max(post.n_channels, 1)

    def __call__(self, u):
        post = self.post
        if not post.space.in_bounds_internal(u):
            return -np.inf, np.full(self.ny, np.nan)
        rest, ss = post.evaluate(np.asarray(u, dtype=float))
        if not rest > -np.inf:
            return -np.inf, np.full(self.ny, np.nan)
        if not post.is_ss:
            return rest, np.zeros(1)
        if self.marginal:
            return rest + post.model.marginal_log_likelihood(ss), ss
        s2 = post.model.arrays()["sigma2"]
        return rest - 0.5 * float(np.dot(ss, 1.0 / s2)), ss


def _moves(name):
    import emcee

    if name == "stretch":
        return emcee.moves.StretchMove()
    if name == "de":
        return emcee.moves.DEMove()
    return [(emcee.moves.DEMove(), 0.8), (emcee.moves.DESnookerMove(), 0.2)]


def sample_emcee(post: Posterior, *, n_draws, n_tune, seed, settings: EmceeSettings,
                 init_cov=None, residuals=None, progress=True) -> MCMCResult:
    """Run one emcee ensemble; see the module docstring. ``seed`` is a SeedSequence."""
    import emcee

    space = post.space
    d = space.dim
    post.check_start(space.u0)
    cov, init_evals, init_desc = resolve_initial_cov(init_cov, residuals, post)
    n_walkers = settings.walkers_for(d)
    rng = np.random.Generator(np.random.PCG64(seed.spawn(1)[0]))
    low = np.linalg.cholesky(0.5 * (cov + cov.T))
    logp = EmceeLogProb(post)
    p0 = np.empty((n_walkers, d))
    for w in range(n_walkers):
        for _ in range(1000):
            cand = space.u0 + settings.init_spread * (low @ rng.standard_normal(d))
            if np.isfinite(logp(cand)[0]):
                p0[w] = cand
                break
        else:
            raise ParameterError("could not place the emcee walkers around x0 with finite "
                                 "log-density; reduce init_spread")
    n_total = int(n_tune) + int(n_draws)
    sampler = emcee.EnsembleSampler(n_walkers, d, logp, moves=_moves(settings.moves),
                                    blobs_dtype=[("ss", float, (logp.ny,))])
    sampler.random_state = np.random.RandomState(int(seed.generate_state(1)[0])).get_state()
    t0 = time.perf_counter()
    sampler.run_mcmc(p0, n_total, progress=progress)
    elapsed = time.perf_counter() - t0
    chain = np.swapaxes(sampler.get_chain(), 0, 1)  # (walkers, steps, d)
    lp = sampler.get_log_prob().T
    prev = np.concatenate([p0[:, None, :], chain[:, :-1]], axis=1)
    accepted = np.any(chain != prev, axis=-1)
    calls = post.n_calls - init_evals  # start check, walker placement and the run
    per = np.full(n_walkers, calls // n_walkers)
    per[0] += calls - per.sum()
    sigma2 = ss = None
    channels = ()
    if post.is_ss:
        ss = np.swapaxes(sampler.get_blobs()["ss"], 0, 1)
        arr = post.model.arrays()
        if post.model.update_sigma:
            g = rng.standard_gamma(arr["shape"], size=ss.shape)
            sigma2 = (arr["n0s20"] + ss) / (2.0 * g)
        else:
            sigma2 = np.broadcast_to(arr["sigma2"], ss.shape).copy()
        channels = post.model.channel_names
    return MCMCResult(
        names=space.names, draws=space.to_natural(chain), n_tune=int(n_tune), lp=lp,
        dr_stage=accepted.astype(np.int8), evals=np.ones(lp.shape, dtype=np.int16),
        sigma2=sigma2, ss=ss,
        n_accept=accepted.sum(axis=1, keepdims=True), n_evals=per, init_evals=int(init_evals),
        proposal_cov=np.broadcast_to(np.cov(chain[:, n_tune:].reshape(-1, d).T).reshape(d, d),
                                     (n_walkers, d, d)).copy(),
        elapsed=np.full(n_walkers, elapsed), sampler="emcee", chains_independent=False,
        info={"settings": settings.to_dict(), "space": space.to_dict(),
              "seed_entropy": str(seed.entropy), "init_cov": init_desc,
              "acceptance_fraction": float(np.mean(sampler.acceptance_fraction))},
        channel_names=channels,
    )
