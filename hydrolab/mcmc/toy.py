"""Known targets with closed-form moments, for tests, benchmarks and examples.

Each target is a module-level callable class (picklable by reference, so usable with worker
processes) returning the log-density up to a constant, with its exact ``mean`` and ``cov``.

References
----------
H. Haario, E. Saksman, J. Tamminen, "Adaptive proposal distribution for random walk
Metropolis algorithm", Computational Statistics 14, 1999 (the twisted "banana" Gaussian).
"""

from __future__ import annotations

import numpy as np

from hydrolab.errors import ParameterError


class GaussianTarget:
    """Multivariate normal ``N(mean, cov)``.

    Parameters
    ----------
    mean : array_like (d,)
    cov : array_like (d, d)
    """

    def __init__(self, mean, cov):
        self.mean = np.array(mean, dtype=float)
        self.cov = np.array(cov, dtype=float)
        d = self.mean.size
        if self.cov.shape != (d, d):
            raise ParameterError(f"cov must be ({d}, {d}), got {self.cov.shape}")
        self.precision = np.linalg.inv(self.cov)
        self.chol = np.linalg.cholesky(self.cov)

    @property
    def dim(self) -> int:
        """Dimension."""
        return self.mean.size

    def __call__(self, x):
        r = x - self.mean
        return -0.5 * float(r @ (self.precision @ r))

    def draw(self, rng, n=None):
        """Exact draws (for starting points)."""
        z = rng.standard_normal(self.dim if n is None else (n, self.dim))
        return self.mean + z @ self.chol.T


class BananaTarget:
    """Haario's twisted Gaussian in ``d`` dimensions with twist ``b``.

    ``x ~ N(0, diag(100, 1, ..., 1))``, ``y = (x1, x2 - b x1^2 + 100 b, x3, ...)``; the density
    of ``y`` is ``log pi(y) = -0.5 (y1^2/100 + (y2 + b y1^2 - 100 b)^2 + sum_{k>2} y_k^2)``.
    Exact moments: ``E y = 0``, ``Var y1 = 100``, ``Var y2 = 1 + 2 * 100^2 * b^2``, other
    variances 1, all covariances 0 (``Cov(y1, y2) = -b E x1^3 = 0``).
    """

    def __init__(self, d=8, b=0.03):
        if d < 2:
            raise ParameterError(f"d must be >= 2, got {d}")
        self.d = int(d)
        self.b = float(b)
        self.mean = np.zeros(self.d)
        var = np.ones(self.d)
        var[0] = 100.0
        var[1] = 1.0 + 2.0 * 100.0**2 * self.b**2
        self.cov = np.diag(var)

    @property
    def dim(self) -> int:
        """Dimension."""
        return self.d

    def __call__(self, y):
        y0 = y[0]
        t = y[1] + self.b * (y0 * y0 - 100.0)
        r = y[2:]
        return -0.5 * (y0 * y0 / 100.0 + t * t + float(r @ r))

    def draw(self, rng, n=None):
        """Exact draws."""
        shape = (self.d,) if n is None else (n, self.d)
        x = rng.standard_normal(shape)
        x[..., 0] *= 10.0
        x[..., 1] -= self.b * (x[..., 0] ** 2 - 100.0)
        return x


def correlated_gaussian(d=8, rho=0.9) -> GaussianTarget:
    """Zero-mean Gaussian with AR(1) correlation ``rho^|i-j|`` and unit variances."""
    idx = np.arange(d)
    return GaussianTarget(np.zeros(d), rho ** np.abs(idx[:, None] - idx[None, :]))


def scaled_gaussian(d=20, smallest=1e-3, largest=1e3) -> GaussianTarget:
    """Independent Gaussian with standard deviations log-spaced from ``smallest`` to ``largest``
    and means equal to the standard deviations (so the start carries each scale)."""
    sd = np.logspace(np.log10(smallest), np.log10(largest), d)
    return GaussianTarget(sd.copy(), np.diag(sd**2))


class ConstantSS:
    """Sum-of-squares model that ignores ``theta`` (isolates the Gibbs variance step)."""

    def __init__(self, ss):
        self.ss = np.array(ss, dtype=float)

    def __call__(self, theta):
        return self.ss


class LinearRegressionSS:
    """Per-channel sums of squares of ``y_c = X theta + noise_c`` (tests of the SS model)."""

    def __init__(self, X, ys):
        self.X = np.asarray(X, dtype=float)
        self.ys = [np.asarray(y, dtype=float) for y in ys]

    def residuals(self, theta):
        """Per-channel residual vectors."""
        pred = self.X @ theta
        return [y - pred for y in self.ys]

    def __call__(self, theta):
        return np.array([float(r @ r) for r in self.residuals(theta)])


class LinearRegressionResiduals:
    """Picklable residual function of a :class:`LinearRegressionSS`."""

    def __init__(self, model: LinearRegressionSS):
        self.model = model

    def __call__(self, theta):
        return self.model.residuals(theta)
