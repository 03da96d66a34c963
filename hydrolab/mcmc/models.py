"""Targets the samplers accept: a log-density, or a sum-of-squares model with error variances.

Both wrap a user callable of the *natural-scale* parameter vector. When chains run in worker
processes (``n_chains > 1``) the callable is pickled **by reference**: it must be a module-level
function or an instance of a module-level class (a ``functools.partial`` of those works too);
lambdas and closures only work with ``workers=1``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from hydrolab.errors import ParameterError


@dataclass(frozen=True, eq=False)
class LogDensityModel:
    """A target given by its log-density on the natural scale.

    Parameters
    ----------
    log_density : callable
        ``log_density(theta) -> float`` for a 1-D float array ``theta`` (natural scale), up to
        an additive constant. ``-inf`` (or NaN, counted as a failure) rejects the point. The
        Gaussian priors and bounds of the :class:`~hydrolab.mcmc.space.ParameterSpace` are
        added by the sampler; do not repeat them here.
    """

    log_density: Callable

    def __post_init__(self):
        if not callable(self.log_density):
            raise ParameterError(
                f"log_density must be callable, got {type(self.log_density).__name__}"
            )

    @property
    def n_channels(self) -> int:
        """0: a log-density has no error-variance channels."""
        return 0


@dataclass(frozen=True, eq=False)
class SumOfSquaresModel:
    """Gaussian error model with one variance per observed channel (docs/model.md §3.2).

    ``-2 log L(theta | sigma2) = sum_c SS_c(theta) / sigma2_c`` (+ constants), with
    ``SS_c(theta) = sum_k (y_kc - yhat_kc(theta))^2``.

    Parameters
    ----------
    ss : callable
        ``ss(theta) -> array (n_channels,)`` of per-channel sums of squares (natural-scale
        ``theta``). A non-finite entry (e.g. a diverged simulation) rejects the point.
    n_obs : sequence of int
        ``N_c``, the number of observations behind each channel's sum of squares.
    sigma2 : sequence of float
        Error variances: fixed values when ``update_sigma`` is False, else the starting value
        and, unless ``s20`` is given, the prior scale ``S0_c^2`` (mcmcstat default).
    update_sigma : bool, default True
        Gibbs-sample ``sigma2_c ~ IG((N0 + N_c)/2, (N0 S0_c^2 + SS_c)/2)`` after every
        iteration (mcmcstat ``updatesigma = 1``).
    n0 : float or sequence, default 1.0
        Prior accuracy ``N0`` (pseudo-observations) of the inverse-gamma prior.
    s20 : sequence of float, optional
        Prior scale ``S0_c^2``; default ``sigma2``.
    channel_names : sequence of str, optional
        Names of the channels (e.g. ``("xp", "p1", "p2")``); default ``ch0, ch1, ...``.
    ss_batch : callable, optional
        ``ss_batch(thetas (n, d)) -> (n, n_channels)``: the sums of squares of many parameter
        vectors in one call (e.g. a vectorised batch simulator); each row must equal
        ``ss(theta)``. Used by the batched independence sampler (``sampler="imh"``); without
        it that sampler calls ``ss`` row by row.

    Raises
    ------
    ParameterError
        On mismatched lengths, non-positive ``n_obs``/``sigma2``/``s20`` or negative ``n0``.

    References
    ----------
    M. Laine, mcmcstat ``mcmcrun.m`` (``model.ssfun``, ``model.sigma2``, ``model.N``,
    ``model.N0``, ``model.S20``, ``options.updatesigma``).
    A. Gelman et al., *Bayesian Data Analysis*, conjugate inverse-gamma variance update.
    """

    ss: Callable
    n_obs: tuple
    sigma2: tuple
    update_sigma: bool = True
    n0: object = 1.0
    s20: tuple | None = None
    channel_names: tuple | None = None
    ss_batch: Callable | None = None
    _arrays: dict = field(init=False, repr=False)

    def __post_init__(self):
        if not callable(self.ss):
            raise ParameterError(f"ss must be callable, got {type(self.ss).__name__}")
        if self.ss_batch is not None and not callable(self.ss_batch):
            raise ParameterError(f"ss_batch must be callable, got "
                                 f"{type(self.ss_batch).__name__}")
        n_obs = np.atleast_1d(np.asarray(self.n_obs, dtype=float))
        ny = n_obs.size
        if n_obs.ndim != 1 or ny == 0 or np.any(n_obs <= 0) or np.any(n_obs != np.round(n_obs)):
            raise ParameterError(f"n_obs must be positive integers, got {self.n_obs!r}")

        def vec(name, value):
            arr = np.atleast_1d(np.asarray(value, dtype=float))
            if arr.size == 1:
                arr = np.full(ny, float(arr[0]))
            if arr.shape != (ny,):
                raise ParameterError(
                    f"{name} must have one entry per channel ({ny}), got shape {arr.shape}"
                )
            return arr

        sigma2 = vec("sigma2", self.sigma2)
        if np.any(~np.isfinite(sigma2) | (sigma2 <= 0)):
            raise ParameterError(f"sigma2 must be finite and > 0, got {sigma2.tolist()}")
        n0 = vec("n0", self.n0)
        if np.any(~np.isfinite(n0) | (n0 < 0)):
            raise ParameterError(f"n0 must be finite and >= 0, got {n0.tolist()}")
        s20 = sigma2.copy() if self.s20 is None else vec("s20", self.s20)
        if np.any(~np.isfinite(s20) | (s20 <= 0)):
            raise ParameterError(f"s20 must be finite and > 0, got {s20.tolist()}")
        names = (
            tuple(f"ch{i}" for i in range(ny)) if self.channel_names is None
            else tuple(self.channel_names)
        )
        if len(names) != ny or len(set(names)) != ny:
            raise ParameterError(f"channel_names must be {ny} unique names, got {names!r}")
        set_ = object.__setattr__
        set_(self, "n_obs", tuple(int(v) for v in n_obs))
        set_(self, "sigma2", tuple(float(v) for v in sigma2))
        set_(self, "n0", tuple(float(v) for v in n0))
        set_(self, "s20", tuple(float(v) for v in s20))
        set_(self, "channel_names", names)
        set_(self, "update_sigma", bool(self.update_sigma))
        set_(self, "_arrays", {
            "n_obs": n_obs, "sigma2": sigma2, "n0": n0, "s20": s20,
            # Gibbs shape (N0 + N)/2 and the prior part of the rate, N0 * S0^2
            "shape": 0.5 * (n0 + n_obs), "n0s20": n0 * s20,
        })

    @property
    def n_channels(self) -> int:
        """Number of observed channels (error variances)."""
        return len(self.n_obs)

    def arrays(self) -> dict:
        """Float arrays ``n_obs, sigma2, n0, s20, shape, n0s20`` (read-only use)."""
        return self._arrays

    def marginal_log_likelihood(self, ss) -> float:
        """``log p(y | theta)`` with every ``sigma2_c`` integrated out against its IG prior.

        ``-sum_c (N0_c + N_c)/2 * log(N0_c S0_c^2 + SS_c)`` + const; used by the emcee backend,
        which cannot Gibbs-sample.
        """
        a = self._arrays
        return float(-np.sum(a["shape"] * np.log(a["n0s20"] + np.asarray(ss))))
