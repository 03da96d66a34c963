"""The log-posterior in internal coordinates: model + bounds + priors + transform Jacobian.

One evaluation returns ``(rest, ss)``: ``rest = log-density (or 0 for sum-of-squares models)
+ Gaussian prior + log-Jacobian`` and ``ss`` the per-channel sums of squares (``None`` for a
log-density). The log-posterior given the error variances is
``lp = rest - 0.5 * sum_c ss_c / sigma2_c``; splitting it lets the Gibbs step change
``sigma2`` without calling the model again.
"""

from __future__ import annotations

import math

import numpy as np

from hydrolab.errors import ParameterError
from hydrolab.mcmc.models import LogDensityModel, SumOfSquaresModel
from hydrolab.mcmc.space import ParameterSpace

NEG_INF = -math.inf


class Posterior:
    """Evaluate the target of ``model`` over ``space`` in internal coordinates.

    Parameters
    ----------
    model : LogDensityModel or SumOfSquaresModel
    space : ParameterSpace

    Notes
    -----
    :meth:`evaluate` does **not** check bounds (the sampler does, before calling it, so that an
    out-of-bounds proposal costs no model call). :meth:`log_prob` does, and is what the emcee
    backend and the Laplace initialisation use. ``n_calls`` counts model calls.
    """

    def __init__(self, model, space: ParameterSpace):
        if not isinstance(model, (LogDensityModel, SumOfSquaresModel)):
            raise ParameterError(
                "model must be a LogDensityModel or a SumOfSquaresModel, "
                f"got {type(model).__name__}"
            )
        if not isinstance(space, ParameterSpace):
            raise ParameterError(f"space must be a ParameterSpace, got {type(space).__name__}")
        self.model = model
        self.space = space
        self.is_ss = isinstance(model, SumOfSquaresModel)
        self.n_channels = model.n_channels
        self.n_calls = 0
        kinds = space.kinds
        self._lin = np.array([space.scale[i] if k == "scale" else 1.0 for i, k in enumerate(kinds)])
        self._log_idx = np.array([i for i, k in enumerate(kinds) if k == "log"], dtype=np.intp)
        self._log_scale = space.scale[self._log_idx].copy()
        self._log_const = float(np.sum(np.log(self._log_scale)))
        self._identity = space.is_identity
        self._linear_only = self._log_idx.size == 0
        self._priors = space.has_priors
        self._pmask = np.isfinite(space.prior_sd)
        self._pmu = space.prior_mean[self._pmask].copy()
        self._psd = space.prior_sd[self._pmask].copy()
        self._fn = model.ss if self.is_ss else model.log_density
        self.evaluate = self._build()

    def natural(self, u):
        """Natural-scale parameters of internal ``u`` (a new array)."""
        if self._identity:
            return np.array(u, dtype=float)
        theta = u * self._lin
        if not self._linear_only:
            idx = self._log_idx
            theta[idx] = self._log_scale * np.exp(u[idx])
        return theta

    def _build(self):
        fn = self._fn
        natural = self.natural
        identity = self._identity
        linear_only = self._linear_only
        log_idx = self._log_idx
        log_const = self._log_const
        priors = self._priors
        pmask, pmu, psd = self._pmask, self._pmu, self._psd
        is_ss = self.is_ss
        inf = math.inf

        def extra(u, theta):
            r = 0.0
            if not linear_only:
                r += float(u[log_idx].sum()) + log_const
            if priors:
                z = (theta[pmask] - pmu) / psd
                r -= 0.5 * float(z @ z)
            return r

        if is_ss:
            def evaluate(u):
                theta = u if identity else natural(u)
                ss = np.asarray(fn(theta), dtype=float)
                total = ss.sum()
                if not total < inf:  # NaN or inf: a diverged model
                    return NEG_INF, ss
                return (extra(u, theta) if (priors or not linear_only) else 0.0), ss
        elif identity and not priors:
            def evaluate(u):
                v = float(fn(u))
                return (v if v == v else NEG_INF), None
        else:
            def evaluate(u):
                theta = natural(u)
                v = float(fn(theta))
                if not v > NEG_INF:  # NaN or -inf
                    return NEG_INF, None
                return v + extra(u, theta), None

        def counted(u):
            self.n_calls += 1
            return evaluate(u)

        self._extra = extra
        return counted

    def evaluate_batch(self, U):
        """:meth:`evaluate` of many internal points at once (sum-of-squares models).

        Rows outside the bounds are not evaluated (``rest = -inf``, ``ss = inf``, not
        counted); the others go through the model's ``ss_batch`` in one call (or ``ss`` row by
        row when it has none) and are counted.

        Parameters
        ----------
        U : ndarray (n, d)

        Returns
        -------
        rest : ndarray (n,)
        ss : ndarray (n, n_channels)
        evaluated : ndarray of bool (n,)
        """
        if not self.is_ss:
            raise ParameterError("evaluate_batch needs a SumOfSquaresModel")
        U = np.atleast_2d(np.asarray(U, dtype=float))
        n = U.shape[0]
        sp = self.space
        ok = np.all((U >= sp.u_lower) & (U <= sp.u_upper), axis=1)
        rest = np.full(n, NEG_INF)
        ss = np.full((n, self.n_channels), math.inf)
        idx = np.flatnonzero(ok)
        if idx.size:
            thetas = np.array([self.natural(u) for u in U[idx]])
            fn = self.model.ss_batch
            if fn is None:
                out = np.array([np.asarray(self._fn(t), dtype=float) for t in thetas])
            else:
                out = np.asarray(fn(thetas), dtype=float)
            if out.shape != (idx.size, self.n_channels):
                raise ParameterError(f"ss_batch must return shape ({idx.size}, "
                                     f"{self.n_channels}), got {out.shape}")
            self.n_calls += int(idx.size)
            for k, i in enumerate(idx):
                row = out[k]
                ss[i] = row
                if row.sum() < math.inf:
                    rest[i] = (self._extra(U[i], thetas[k])
                               if (self._priors or not self._linear_only) else 0.0)
        return rest, ss, ok

    def check_start(self, u0):
        """Evaluate at the start; raise ParameterError if it is unusable.

        Returns
        -------
        rest, ss
        """
        rest, ss = self.evaluate(np.array(u0, dtype=float))
        if self.is_ss:
            if ss.shape != (self.n_channels,):
                raise ParameterError(
                    f"ss(theta) must return an array of shape ({self.n_channels},) (one sum of "
                    f"squares per channel), got shape {ss.shape}"
                )
            if not np.all(np.isfinite(ss)) or np.any(ss < 0):
                raise ParameterError(
                    f"ss(x0) must be finite and >= 0, got {ss.tolist()}"
                )
        if not math.isfinite(rest):
            raise ParameterError(f"the log-density at x0 is not finite ({rest!r}); choose "
                                 "another x0 or check the model")
        return rest, ss

    def log_prob(self, u, sigma2=None, marginal=False) -> float:
        """Full log-posterior at internal ``u`` with bounds (``-inf`` outside).

        Parameters
        ----------
        u : array_like
        sigma2 : array_like, optional
            Error variances for a sum-of-squares model; default the model's ``sigma2``.
        marginal : bool
            For a sum-of-squares model, integrate the variances out against their
            inverse-gamma prior instead (emcee backend).
        """
        u = np.asarray(u, dtype=float)
        if not self.space.in_bounds_internal(u):
            return NEG_INF
        rest, ss = self.evaluate(u)
        if not rest > NEG_INF:
            return NEG_INF
        if not self.is_ss:
            return rest
        if marginal:
            return rest + self.model.marginal_log_likelihood(ss)
        s2 = self.model.arrays()["sigma2"] if sigma2 is None else np.asarray(sigma2)
        return rest - 0.5 * float(np.dot(ss, 1.0 / s2))
