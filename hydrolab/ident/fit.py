"""Least-squares fit with batched finite-difference Jacobians, Laplace covariance, chain starts.

The fit is the usual start of an mcmcstat run (docs/model.md §3.2, §3.4): minimise the
channel-weighted
sum of squares, estimate the error variances from the residuals, and use ``(J^T W J)^-1`` as
the initial proposal covariance (it is handed to :func:`hydrolab.mcmc.sample` as a
:class:`~hydrolab.mcmc.LaplaceInit`). Each Jacobian is one call of the batch simulator with
``d + 1`` parameter sets, so it runs in parallel over sets.

References
----------
M. Laine, mcmcstat tutorial examples (LS fit, ``qcov = mse * inv(J'J)``).
H. Haario, M. Laine, A. Mira, E. Saksman (2006), DRAM, section 4.
J. Nocedal, S. Wright, *Numerical Optimization*, 2nd ed., §8.1 (forward differences).
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from hydrolab.errors import ParameterError
from hydrolab.ident.likelihood import HydraulicLikelihood
from hydrolab.mcmc import LaplaceInit, ParameterSpace


def _pd_inverse(fisher):
    fisher = 0.5 * (fisher + fisher.T)
    if not np.all(np.isfinite(fisher)):
        return None
    w, v = np.linalg.eigh(fisher)
    if w[0] <= w[-1] * 1e-15 or w[0] <= 0:
        return None
    return (v / w) @ v.T


class _Problem:
    """Weighted residuals and their batched Jacobian in internal coordinates."""

    def __init__(self, lik: HydraulicLikelihood, space: ParameterSpace, step: float):
        self.lik = lik
        self.space = space
        self.step = step
        sizes = [n for n in lik.n_obs]
        self.sizes = np.array(sizes)
        self.w = np.ones(len(sizes))
        self.pmask = np.isfinite(space.prior_sd)
        self.big = None

    def weights(self, sigma2):
        self.w = 1.0 / np.sqrt(np.asarray(sigma2, dtype=float))

    def _prior(self, theta):
        sp = self.space
        return (theta[self.pmask] - sp.prior_mean[self.pmask]) / sp.prior_sd[self.pmask]

    def _weighted(self, R):
        return R * np.repeat(self.w, self.sizes)[None, :]

    def fun(self, u):
        theta = self.space.to_natural(u)
        parts = self.lik.residuals(theta)
        if parts is None:
            return self.big.copy()
        r = np.concatenate([p * w for p, w in zip(parts, self.w, strict=True)])
        return np.concatenate([r, self._prior(theta)])

    def jac(self, u):
        d = u.size
        h = self.step * np.maximum(1.0, np.abs(u))
        U = np.repeat(u[None, :], d + 1, axis=0)
        U[1:] += np.diag(h)
        thetas = self.space.to_natural(U)
        R, ok = self.lik.residuals_batch(thetas)
        R = self._weighted(R)
        if not ok[0]:
            return np.zeros((R.shape[1] + int(self.pmask.sum()), d))
        J = np.where(ok[1:, None], (R[1:] - R[0]) / h[:, None], 0.0).T
        jd = self.space.jacobian_diag(u)
        Jp = np.zeros((int(self.pmask.sum()), d))
        idx = np.flatnonzero(self.pmask)
        Jp[np.arange(idx.size), idx] = jd[idx] / self.space.prior_sd[idx]
        return np.vstack([J, Jp])


def least_squares_fit(lik: HydraulicLikelihood, space: ParameterSpace, *, rounds: int = 2,
                      max_nfev: int | None = None, step: float = 1e-7) -> LaplaceInit:
    """Weighted least-squares fit and Laplace covariance of the identification problem.

    Round 1 weights each channel by the variance of its residuals at the start, round 2 (and
    further) by those at the previous optimum (iteratively reweighted, so that metres and
    pascals are comparable). Gaussian priors enter as extra residuals ``(theta - mu)/sd``.

    Parameters
    ----------
    lik : HydraulicLikelihood
    space : ParameterSpace
        Start, bounds (respected), transforms and priors; the fit runs in its internal
        coordinates.
    rounds : int, default 2
    max_nfev : int, optional
        Per round, passed to :func:`scipy.optimize.least_squares` (default ``50 d``).
    step : float, default 1e-7
        Relative forward-difference step in internal coordinates.

    Returns
    -------
    LaplaceInit
        ``theta`` the optimum, ``cov`` the internal-coordinate covariance ``(J^T W J)^-1``,
        ``sigma2`` the per-channel error variances ``SS_c / (N_c - d N_c / N)``, ``n_evals``
        every simulated parameter set (one evaluation = all experiments once).

    Raises
    ------
    ParameterError
        If the simulation fails at the start.
    """
    if rounds < 1:
        raise ParameterError(f"rounds must be >= 1, got {rounds}")
    before = lik.stats()["n_calls"]
    prob = _Problem(lik, space, step)
    d = space.dim
    u = np.array(space.u0, dtype=float)
    parts = lik.residuals(space.to_natural(u))
    if parts is None:
        raise ParameterError("the simulation diverges at the start of the fit; check the "
                             "start values, the fixed parameters and the logs")
    n = prob.sizes
    s2 = np.array([p @ p for p in parts]) / n
    s2 = np.maximum(s2, np.finfo(float).tiny)
    fit = None
    for _ in range(rounds):
        prob.weights(s2)
        r0 = prob.fun(u)
        prob.big = np.full_like(r0, 1e3 * (np.abs(r0).max() + 1.0))
        lo = np.where(np.isfinite(space.u_lower), space.u_lower, -np.inf)
        hi = np.where(np.isfinite(space.u_upper), space.u_upper, np.inf)
        u = np.clip(u, lo, hi)
        fit = least_squares(prob.fun, u, jac=prob.jac, bounds=(lo, hi), x_scale="jac",
                            method="trf", max_nfev=max_nfev or 50 * d)
        u = fit.x
        parts = lik.residuals(space.to_natural(u))
        ss = np.array([p @ p for p in parts])
        dof = np.maximum(n - d * n / n.sum(), 1.0)
        s2 = np.maximum(ss / dof, np.finfo(float).tiny)
    prob.weights(s2)
    J = prob.jac(u)
    # the uniform prior's own precision, 12 / width^2 per bounded coordinate (the variance of
    # a uniform is width^2 / 12): keeps the covariance finite along directions the data do
    # not determine (e.g. cs and k when the spool signal is not observed)
    width = space.u_upper - space.u_lower
    box = np.where(np.isfinite(width), 12.0 / np.where(np.isfinite(width), width, 1.0) ** 2,
                   0.0)
    cov = _pd_inverse(J.T @ J + np.diag(box))
    ok, msg = True, f"least_squares ({rounds} rounds): {fit.message}"
    if cov is None:
        from hydrolab.mcmc import diagonal_cov

        cov = diagonal_cov(space)
        ok, msg = False, msg + "; J^T W J is singular, fell back to the 5 % diagonal"
    theta = space.to_natural(u)
    return LaplaceInit(theta=theta, cov=cov, cov_natural=space.cov_to_natural(cov, at=u),
                       sigma2=s2, n_evals=lik.stats()["n_calls"] - before, success=ok,
                       message=msg)


def chain_starts(lik: HydraulicLikelihood, space: ParameterSpace, lap: LaplaceInit,
                 n_chains: int, seed, spread: float = 2.0):
    """Over-dispersed chain starts ``u_hat + spread * L z`` (``L L^T`` the Laplace covariance).

    Over-dispersed starts make R-hat a real check (Gelman & Rubin 1992). Each candidate must be
    inside the bounds with a finite likelihood; at most 100 tries per chain, then the optimum.

    Parameters
    ----------
    lik, space, lap
    n_chains : int
    seed : numpy.random.SeedSequence or int
    spread : float, default 2
        Multiple of the Laplace standard deviations (0: every chain starts at the optimum).

    Returns
    -------
    starts : ndarray (n_chains, d), natural scale
    n_evals : int
        Likelihood calls spent.

    References
    ----------
    A. Gelman, D. B. Rubin, "Inference from iterative simulation using multiple sequences",
    Statistical Science 7, 1992.
    """
    rng = np.random.Generator(np.random.PCG64(seed))
    u_hat = space.to_internal(lap.theta)
    low = np.linalg.cholesky(0.5 * (lap.cov + lap.cov.T))
    starts = np.empty((n_chains, space.dim))
    calls = 0
    for k in range(n_chains):
        starts[k] = lap.theta
        if spread <= 0:
            continue
        for _ in range(100):
            u = u_hat + spread * (low @ rng.standard_normal(space.dim))
            if not (np.all(u > space.u_lower) and np.all(u < space.u_upper)):
                continue
            theta = space.to_natural(u)
            calls += 1
            if np.all(np.isfinite(lik(theta))):
                starts[k] = theta
                break
    return starts, calls
