"""The sampled parameter space: names, start, hard bounds, Gaussian priors and transforms.

The samplers move in an *internal* coordinate ``u`` and report draws on the *natural* scale
``theta``. Per parameter the map is one of

* ``"none"``  — ``theta = u``;
* ``"scale"`` — ``theta = scale * u`` (linear: the Jacobian is a constant and drops out);
* ``"log"``   — ``theta = scale * exp(u)`` (for positive quantities spanning decades, e.g. a
  1e-13 m^3/(s Pa) leakage next to a 1e3 N friction). The density of ``u`` then carries the
  log-Jacobian ``log|d theta/d u| = log(theta)``, added to the target so that the draws of
  ``theta`` follow the posterior defined on the natural scale (docs/model.md §3.2, last item).

Bounds and Gaussian priors are always stated on the natural scale.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hydrolab.errors import ParameterError

TRANSFORMS = ("none", "scale", "log", "auto")
#: ``"auto"`` samples a positive parameter on the log scale when ``upper / lower`` is at least
#: this (the bounds span three decades or more), on the linear ``"scale"`` otherwise.
AUTO_LOG_SPAN = 1e3


def _vector(name, value, d, default):
    if value is None:
        return np.full(d, default, dtype=float)
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(d, float(arr))
    if arr.shape != (d,):
        raise ParameterError(f"{name} must be a scalar or have shape ({d},), got shape {arr.shape}")
    return arr.copy()


def _frozen(arr):
    arr = np.array(arr, copy=True)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ParameterSpace:
    """Sampled parameters: names, start, bounds, priors and the sampling transform.

    Parameters
    ----------
    names : sequence of str
        Unique parameter names (they become the variable names of the posterior).
    x0 : array_like, shape (d,)
        Start on the natural scale; must lie strictly inside the bounds.
    lower, upper : array_like, optional
        Hard bounds on the natural scale (uniform prior; a proposal outside them is rejected
        without calling the model). Scalars broadcast; default unbounded.
    transform : str or sequence of str, optional
        ``"none"`` (default), ``"scale"``, ``"log"`` or ``"auto"`` per parameter. ``"auto"``
        means ``"log"`` when the parameter is positive and its bounds span decades
        (``lower >= 0``, ``x0 > 0`` and ``upper >= AUTO_LOG_SPAN * lower``, which includes
        ``lower = 0`` and ``upper = inf``), otherwise ``"scale"``. Both handle magnitudes
        (a 1e-13 leakage next to a 1e3 N friction moves in relative steps either way); they
        differ in the posterior's *shape*: a parameter that enters the model linearly and is
        identified to tens of per cent has a straight ridge on the natural scale that the log
        bends (measured on the hydraulic identification: Fc regressed on the other parameters
        leaves 0.066 of its sd on the natural scale and 0.136 on the log scale, and the
        adaptive proposal, being Gaussian, mixed Fc ~8x slower per evaluation along the bent
        ridge).
    scale : array_like, optional
        Magnitude used by ``"scale"`` and ``"log"``; default ``|x0|`` (1 where ``x0 == 0``).
    prior_mean, prior_sd : array_like, optional
        Independent Gaussian priors ``N(mean, sd^2)`` on the natural scale; ``sd = inf``
        (default) means no Gaussian term (flat within the bounds). mcmcstat's default prior.

    Raises
    ------
    ParameterError
        On wrong shapes, duplicate names, ``lower >= upper``, ``x0`` outside the bounds, a
        non-positive scale or prior sd, or a log transform of a parameter that may be <= 0.

    References
    ----------
    M. Laine, mcmcstat toolbox, ``mcmcrun.m`` (parameter structure ``{name, x0, min, max, mu,
    sig}``).
    """

    names: tuple
    x0: np.ndarray
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    transform: object = "none"
    scale: np.ndarray | None = None
    prior_mean: np.ndarray | None = None
    prior_sd: np.ndarray | None = None
    # derived, internal coordinates
    kinds: tuple = field(init=False)
    u0: np.ndarray = field(init=False)
    u_lower: np.ndarray = field(init=False)
    u_upper: np.ndarray = field(init=False)

    def __post_init__(self):
        names = (self.names,) if isinstance(self.names, str) else tuple(self.names)
        if not names or not all(isinstance(n, str) and n for n in names):
            raise ParameterError(f"names must be a non-empty sequence of strings, got {names!r}")
        if len(set(names)) != len(names):
            raise ParameterError(f"names must be unique, got {names!r}")
        d = len(names)
        x0 = np.asarray(self.x0, dtype=float)
        if x0.shape != (d,):
            raise ParameterError(f"x0 must have shape ({d},) to match names, got {x0.shape}")
        if not np.all(np.isfinite(x0)):
            raise ParameterError(f"x0 must be finite, got {x0.tolist()}")
        lo = _vector("lower", self.lower, d, -np.inf)
        hi = _vector("upper", self.upper, d, np.inf)
        if np.any(np.isnan(lo)) or np.any(np.isnan(hi)):
            raise ParameterError("bounds must not be NaN")
        bad = np.flatnonzero(lo >= hi)
        if bad.size:
            i = bad[0]
            raise ParameterError(
                f"bounds of {names[i]!r}: lower ({lo[i]:g}) must be < upper ({hi[i]:g})"
            )
        bad = np.flatnonzero((x0 <= lo) | (x0 >= hi))
        if bad.size:
            i = bad[0]
            raise ParameterError(
                f"x0 of {names[i]!r} = {x0[i]:g} is outside the open interval "
                f"({lo[i]:g}, {hi[i]:g})"
            )
        default_scale = np.where(x0 == 0.0, 1.0, np.abs(x0))
        scale = _vector("scale", self.scale, d, np.nan)
        scale = np.where(np.isnan(scale), default_scale, scale)
        if np.any(~np.isfinite(scale) | (scale <= 0)):
            raise ParameterError(f"scale must be finite and > 0, got {scale.tolist()}")
        tr = self.transform
        tr = (tr,) * d if isinstance(tr, str) else tuple(tr)
        if len(tr) != d or any(t not in TRANSFORMS for t in tr):
            raise ParameterError(
                f"transform must be one of {TRANSFORMS} or a sequence of {d} of them, got {tr!r}"
            )
        kinds = []
        for i, t in enumerate(tr):
            if t == "auto":
                t = "log" if (lo[i] >= 0 and x0[i] > 0 and hi[i] >= AUTO_LOG_SPAN * lo[i]) \
                    else "scale"
            if t == "log" and lo[i] < 0:
                raise ParameterError(
                    f"transform 'log' of {names[i]!r} needs lower >= 0, got lower = {lo[i]:g}"
                )
            kinds.append(t)
        mu = _vector("prior_mean", self.prior_mean, d, 0.0)
        sd = _vector("prior_sd", self.prior_sd, d, np.inf)
        if np.any(np.isnan(sd) | (sd <= 0)):
            raise ParameterError(f"prior_sd must be > 0 (inf for none), got {sd.tolist()}")
        if np.any(~np.isfinite(mu) & np.isfinite(sd)):
            raise ParameterError("prior_mean must be finite where prior_sd is finite")
        kinds = tuple(kinds)
        set_ = object.__setattr__
        set_(self, "names", names)
        set_(self, "x0", _frozen(x0))
        set_(self, "lower", _frozen(lo))
        set_(self, "upper", _frozen(hi))
        set_(self, "transform", kinds)
        set_(self, "scale", _frozen(scale))
        set_(self, "prior_mean", _frozen(mu))
        set_(self, "prior_sd", _frozen(sd))
        set_(self, "kinds", kinds)
        with np.errstate(divide="ignore"):
            ulo = np.array([self._to_u_scalar(i, v) for i, v in enumerate(lo)])
            uhi = np.array([self._to_u_scalar(i, v) for i, v in enumerate(hi)])
        set_(self, "u_lower", _frozen(ulo))
        set_(self, "u_upper", _frozen(uhi))
        set_(self, "u0", _frozen(self.to_internal(x0)))

    # ------------------------------------------------------------------ maps
    @property
    def dim(self) -> int:
        """Number of sampled parameters ``d``."""
        return len(self.names)

    @property
    def log_mask(self) -> np.ndarray:
        """Boolean mask of the log-transformed parameters."""
        return np.array([k == "log" for k in self.kinds])

    @property
    def is_identity(self) -> bool:
        """True when every parameter is sampled on its natural scale."""
        return all(k == "none" for k in self.kinds)

    @property
    def has_priors(self) -> bool:
        """True when at least one Gaussian prior term is present."""
        return bool(np.any(np.isfinite(self.prior_sd)))

    @property
    def is_bounded(self) -> bool:
        """True when at least one internal bound is finite."""
        return bool(np.any(np.isfinite(self.u_lower)) or np.any(np.isfinite(self.u_upper)))

    def _to_u_scalar(self, i, v):
        k = self.kinds[i]
        if k == "none":
            return v
        if k == "scale":
            return v / self.scale[i]
        if v <= 0:
            return -np.inf
        return math.log(v / self.scale[i]) if np.isfinite(v) else np.inf

    def to_internal(self, theta):
        """Map natural-scale values (``(..., d)``) to internal coordinates."""
        theta = np.asarray(theta, dtype=float)
        u = theta.copy()
        for i, k in enumerate(self.kinds):
            if k == "scale":
                u[..., i] = theta[..., i] / self.scale[i]
            elif k == "log":
                with np.errstate(divide="ignore", invalid="ignore"):
                    u[..., i] = np.log(theta[..., i] / self.scale[i])
        return u

    def to_natural(self, u):
        """Map internal coordinates (``(..., d)``) to natural-scale values."""
        u = np.asarray(u, dtype=float)
        theta = u.copy()
        for i, k in enumerate(self.kinds):
            if k == "scale":
                theta[..., i] = u[..., i] * self.scale[i]
            elif k == "log":
                theta[..., i] = self.scale[i] * np.exp(u[..., i])
        return theta

    def jacobian_diag(self, u):
        """``d theta_i / d u_i`` at ``u`` (the map is diagonal)."""
        u = np.asarray(u, dtype=float)
        jac = np.ones_like(u)
        for i, k in enumerate(self.kinds):
            if k == "scale":
                jac[..., i] = self.scale[i]
            elif k == "log":
                jac[..., i] = self.scale[i] * np.exp(u[..., i])
        return jac

    def log_jacobian(self, u) -> float:
        """``sum_i log|d theta_i/d u_i|`` up to a constant: ``sum of u_i`` over log parameters."""
        mask = self.log_mask
        return float(np.sum(np.asarray(u)[mask])) if mask.any() else 0.0

    def log_prior(self, theta) -> float:
        """Gaussian prior ``-0.5 * sum(((theta - mu)/sd)^2)`` (no bound check)."""
        if not self.has_priors:
            return 0.0
        z = (np.asarray(theta) - self.prior_mean) / self.prior_sd
        return -0.5 * float(np.dot(z, z))

    def in_bounds_internal(self, u) -> bool:
        """True if ``u`` lies within the closed internal bounds."""
        u = np.asarray(u)
        return bool(np.all(u >= self.u_lower) and np.all(u <= self.u_upper))

    def cov_to_internal(self, cov, at=None):
        """Linearise a natural-scale covariance into internal coordinates at ``at`` (default x0)."""
        cov = np.asarray(cov, dtype=float)
        d = self.dim
        if cov.ndim == 1:
            cov = np.diag(cov)
        if cov.shape != (d, d):
            raise ParameterError(f"covariance must have shape ({d}, {d}), got {cov.shape}")
        u = self.u0 if at is None else self.to_internal(at)
        jinv = 1.0 / self.jacobian_diag(u)
        return cov * np.outer(jinv, jinv)

    def cov_to_natural(self, cov_u, at=None):
        """Linearise an internal covariance to the natural scale at internal ``at`` (default u0)."""
        u = self.u0 if at is None else np.asarray(at, dtype=float)
        jac = self.jacobian_diag(u)
        return np.asarray(cov_u) * np.outer(jac, jac)

    def to_dict(self) -> dict:
        """JSON-ready description (used in checkpoint fingerprints and netCDF attributes)."""

        def lst(a):
            return [float(v) if np.isfinite(v) else str(float(v)) for v in a]

        return {
            "names": list(self.names), "x0": lst(self.x0), "lower": lst(self.lower),
            "upper": lst(self.upper), "transform": list(self.kinds), "scale": lst(self.scale),
            "prior_mean": lst(self.prior_mean), "prior_sd": lst(self.prior_sd),
        }
