"""Initial proposal covariance: mcmcstat's diagonal, or a Laplace approximation.

Three ways, all returning a covariance in *internal* coordinates:

* :func:`diagonal_cov` — mcmcstat's default: the prior variance where a Gaussian prior is
  given, else ``(5 % of |x0|)^2`` (1 where ``x0 = 0``) on the natural scale, mapped inside.
* :func:`laplace_from_residuals` — a least-squares fit (:func:`scipy.optimize.least_squares`)
  and the Gauss-Newton Laplace approximation ``(J^T W J)^-1`` at the optimum, ``W`` the inverse
  error variances estimated from the residuals per channel (the usual mcmcstat workflow: fit,
  then start MCMC from the fit with ``qcov = mse * inv(J'J)``).
* :func:`laplace_from_log_density` — for a plain log-density: per-coordinate curvature scales
  found by a short step search, a bounded quasi-Newton optimisation on those scales, and a
  finite-difference Hessian at the optimum.

Every model call is counted (``n_evals``) so that ESS per evaluation stays honest.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares, minimize

from hydrolab.errors import ParameterError
from hydrolab.mcmc.posterior import Posterior
from hydrolab.mcmc.space import ParameterSpace


@dataclass(frozen=True, eq=False)
class LaplaceInit:
    """Result of a Laplace initialisation.

    Attributes
    ----------
    theta : ndarray (d,)
        The optimum on the natural scale (a good start for the chains).
    cov : ndarray (d, d)
        Proposal covariance in internal coordinates (what the samplers use).
    cov_natural : ndarray (d, d)
        The same, linearised to the natural scale at the optimum.
    sigma2 : ndarray or None
        Per-channel error variances ``SS_c / (N_c - p N_c / N)`` (residual fits only).
    n_evals : int
        Model calls spent.
    success : bool
        False when the fallback (mcmcstat's diagonal) was used.
    message : str
    """

    theta: np.ndarray
    cov: np.ndarray
    cov_natural: np.ndarray
    sigma2: np.ndarray | None
    n_evals: int
    success: bool
    message: str


def diagonal_cov(space: ParameterSpace) -> np.ndarray:
    """mcmcstat's default proposal covariance, in internal coordinates.

    References
    ----------
    M. Laine, mcmcstat ``mcmcrun.m``: ``qcov = thetasig.^2``, else ``(0.05 |x0|)^2``, 1 at 0.
    """
    var = np.where(np.isfinite(space.prior_sd), space.prior_sd**2, (0.05 * np.abs(space.x0)) ** 2)
    var = np.where(var == 0.0, 1.0, var)
    cov = space.cov_to_internal(np.diag(var))
    # x0 = 0 with a scale/log transform: "std 1" is meant on the sampled scale
    zero = space.x0 == 0.0
    cov[zero, :] = 0.0
    cov[:, zero] = 0.0
    cov[zero, zero] = 1.0
    return cov


def _pd_inverse(fisher):
    """Inverse of a symmetric information matrix, or None if it is not positive definite."""
    fisher = 0.5 * (fisher + fisher.T)
    if not np.all(np.isfinite(fisher)):
        return None
    w, v = np.linalg.eigh(fisher)
    if w[0] <= w[-1] * 1e-14 or w[0] <= 0:
        return None
    return (v / w) @ v.T


def laplace_from_residuals(residuals, space: ParameterSpace, *, sigma2=None, max_nfev=None,
                           prior=True) -> LaplaceInit:
    """Least-squares fit and Laplace (Gauss-Newton) proposal covariance.

    Parameters
    ----------
    residuals : callable
        ``residuals(theta)`` (natural scale) returning a 1-D array, or a sequence of 1-D arrays
        (one per channel, e.g. ``[xp - xp_hat, p1 - p1_hat]``), weighted by
        ``1/sigma_c`` internally.
    space : ParameterSpace
        Start, bounds (respected by the fit), transforms, priors.
    sigma2 : array_like, optional
        Known error variance(s) per channel; default estimated from the residuals at the fit.
    max_nfev : int, optional
        Passed to :func:`scipy.optimize.least_squares` (default ``100 d``).
    prior : bool, default True
        Add the Gaussian priors' precision to ``J^T W J``.

    Returns
    -------
    LaplaceInit
        On a singular ``J^T W J`` the covariance falls back to :func:`diagonal_cov` and
        ``success`` is False.

    References
    ----------
    M. Laine, mcmcstat tutorial examples (``qcov = mse * inv(J'*J)`` from the LS fit).
    H. Haario, M. Laine, A. Mira, E. Saksman (2006), DRAM, section 4 (initial proposal from
    the Jacobian at the LS fit).
    """
    d = space.dim
    count = [0]
    sizes = [None]
    weights = [None]

    def stacked(theta):
        count[0] += 1
        out = residuals(theta)
        if isinstance(out, (list, tuple)):
            parts = [np.asarray(p, dtype=float).ravel() for p in out]
        else:
            parts = [np.asarray(out, dtype=float).ravel()]
        if sizes[0] is None:
            sizes[0] = [p.size for p in parts]
        r = np.concatenate(parts)
        if weights[0] is not None:
            r = r * weights[0]
        return r

    def fun(u):
        r = stacked(space.to_natural(u))
        return np.where(np.isfinite(r), r, 1e150)

    u0 = np.array(space.u0, dtype=float)
    r0 = fun(u0)
    if not np.all(np.isfinite(r0)) or np.any(np.abs(r0) >= 1e150):
        raise ParameterError("residuals(x0) must be finite")
    n_ch = len(sizes[0])
    if sigma2 is not None:
        s2 = np.broadcast_to(np.asarray(sigma2, dtype=float), (n_ch,)).copy()
        if np.any(~np.isfinite(s2) | (s2 <= 0)):
            raise ParameterError(f"sigma2 must be > 0, got {s2.tolist()}")
        weights[0] = np.repeat(1.0 / np.sqrt(s2), sizes[0])
    lo = np.where(np.isfinite(space.u_lower), space.u_lower, -np.inf)
    hi = np.where(np.isfinite(space.u_upper), space.u_upper, np.inf)
    fit = least_squares(fun, u0, bounds=(lo, hi), x_scale="jac",
                        max_nfev=max_nfev or 100 * d)
    u_hat = fit.x
    jac = fit.jac
    res = fit.fun
    n = np.asarray(sizes[0])
    if sigma2 is None:
        bounds_idx = np.cumsum(np.r_[0, n])
        ss = np.array([np.sum(res[a:b] ** 2) for a, b in zip(bounds_idx[:-1], bounds_idx[1:],
                                                              strict=True)])
        dof = np.maximum(n - d * n / n.sum(), 1.0)
        s2 = np.maximum(ss / dof, np.finfo(float).tiny)
        w = np.repeat(1.0 / np.sqrt(s2), n)
        jac = jac * w[:, None]
    fisher = jac.T @ jac
    if prior and space.has_priors:
        jd = space.jacobian_diag(u_hat)
        sd = space.prior_sd
        fisher = fisher + np.diag(np.where(np.isfinite(sd), (jd / sd) ** 2, 0.0))
    cov = _pd_inverse(fisher)
    theta = space.to_natural(u_hat)
    if cov is None:
        cov = diagonal_cov(space)
        ok, msg = False, "J^T W J is singular; fell back to the 5 % diagonal"
    else:
        ok, msg = True, f"least_squares: {fit.message}"
    return LaplaceInit(theta, cov, space.cov_to_natural(cov, at=u_hat), s2, count[0], ok, msg)


def laplace_from_log_density(post: Posterior, *, optimize=True, max_iter=200) -> LaplaceInit:
    """Laplace approximation of a log-density target in internal coordinates.

    1. Curvature scales ``h_i``: from the initial diagonal standard deviation, step along each
       axis until ``lp(u0) - mean(lp(u0 +- h e_i))`` is between 0.05 and 2 (i.e. ``h`` within
       a small factor of the conditional standard deviation), at most 12 tries per axis.
    2. Optionally maximise ``lp`` with L-BFGS-B in coordinates scaled by ``h``.
    3. Hessian at the optimum by forward finite differences with step ``h/2``;
       ``cov = (-H)^-1``. Falls back to ``diag(h^2 / (2 delta))`` if ``-H`` is not positive
       definite, and to :func:`diagonal_cov` if even that fails.

    Parameters
    ----------
    post : Posterior
        The target (its Gaussian priors, bounds and Jacobian included). A sum-of-squares model
        is evaluated at its initial ``sigma2``.
    optimize : bool, default True
    max_iter : int, default 200
        Iteration cap of the optimiser.

    Returns
    -------
    LaplaceInit
    """
    space = post.space
    d = space.dim
    start = post.n_calls

    def f(u):
        return post.log_prob(u)

    u0 = np.array(space.u0, dtype=float)
    f0 = f(u0)
    if not math.isfinite(f0):
        raise ParameterError("the log-density at x0 is not finite")
    h = np.sqrt(np.diag(diagonal_cov(space)))
    delta = np.full(d, np.nan)
    for i in range(d):
        for _ in range(12):
            e = np.zeros(d)
            e[i] = h[i]
            fp, fm = f(u0 + e), f(u0 - e)
            dl = f0 - 0.5 * (fp + fm)
            if not math.isfinite(dl) or dl > 2.0:
                h[i] /= 4.0
            elif dl < 0.05:
                h[i] *= 4.0 if dl <= 0.0 else min(4.0, math.sqrt(0.5 / dl))
            else:
                delta[i] = dl
                break
    sd_diag = np.where(np.isfinite(delta), h / np.sqrt(2.0 * np.where(np.isfinite(delta),
                                                                        delta, 1.0)), h)
    u_hat = u0
    msg = "no optimisation"
    if optimize:
        def negf(v):
            val = f(u0 + v * sd_diag)
            return -val if math.isfinite(val) else 1e300

        lo = (space.u_lower - u0) / sd_diag
        hi = (space.u_upper - u0) / sd_diag
        bnds = [(a if np.isfinite(a) else None, b if np.isfinite(b) else None)
                for a, b in zip(lo, hi, strict=True)]
        opt = minimize(negf, np.zeros(d), method="L-BFGS-B", bounds=bnds,
                       options={"maxiter": max_iter})
        if np.isfinite(opt.fun) and -opt.fun >= f0:
            u_hat = u0 + opt.x * sd_diag
        msg = f"L-BFGS-B: {opt.message}"
    # forward-difference Hessian in scaled coordinates v (u = u_hat + v * sd_diag)
    step = 0.5
    fc = f(u_hat)
    fi = np.empty(d)
    fmi = np.empty(d)
    for i in range(d):
        e = np.zeros(d)
        e[i] = step * sd_diag[i]
        fi[i] = f(u_hat + e)
        fmi[i] = f(u_hat - e)
    hess = np.empty((d, d))
    for i in range(d):
        hess[i, i] = (fi[i] + fmi[i] - 2.0 * fc) / step**2
        for j in range(i):
            e = np.zeros(d)
            e[i] = step * sd_diag[i]
            e[j] = step * sd_diag[j]
            hess[i, j] = hess[j, i] = (f(u_hat + e) - fi[i] - fi[j] + fc) / step**2
    cov_v = _pd_inverse(-hess)
    ok = True
    if cov_v is None:
        cov = np.diag(sd_diag**2)
        ok = False
        msg += "; Hessian not negative definite, used the axis curvature scales"
        if not np.all(np.isfinite(cov)):
            cov = diagonal_cov(space)
            msg += "; fell back to the 5 % diagonal"
    else:
        cov = cov_v * np.outer(sd_diag, sd_diag)
    return LaplaceInit(space.to_natural(u_hat), cov, space.cov_to_natural(cov, at=u_hat), None,
                       post.n_calls - start, ok, msg)


def resolve_initial_cov(init_cov, residuals, post: Posterior):
    """Interpret the ``init_cov`` argument of :func:`~hydrolab.mcmc.run.sample`.

    Returns
    -------
    cov : ndarray (d, d)
        Internal-coordinate covariance.
    n_evals : int
        Model calls spent.
    description : str
    """
    space = post.space
    if isinstance(init_cov, LaplaceInit):
        return np.asarray(init_cov.cov, dtype=float), 0, "laplace(given)"
    if init_cov is None:
        init_cov = "laplace" if residuals is not None else "diag"
    if isinstance(init_cov, str):
        if init_cov == "diag":
            return diagonal_cov(space), 0, "diag"
        if init_cov == "laplace":
            if residuals is not None:
                lap = laplace_from_residuals(residuals, space)
            else:
                lap = laplace_from_log_density(post)
            return lap.cov, lap.n_evals, f"laplace: {lap.message}"
        raise ParameterError(
                f"init_cov must be 'diag', 'laplace', a LaplaceInit or a "
                             f"covariance matrix, got {init_cov!r}")
    return space.cov_to_internal(init_cov), 0, "given"
