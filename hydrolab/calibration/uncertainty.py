"""Predicted error of a re-calibrated matrix over the compound-load envelope.

The covariance ``Σ`` of a drift fit (:class:`~hydrolab.calibration.drift.DriftFit`) says how far
the corrected matrix may be from the truth. What a user needs is its consequence: the largest
error each axis can show anywhere in the envelope. :func:`predicted_error` draws matrix errors
``δθ ~ N(0, Σ)``, adds the reading noise of a validation load (gauge noise σ_v through each row,
and the ADC step), evaluates the error of every axis on a fixed set of loads spread inside the
envelope (``random_design`` scaled to 95 % of the compound envelope — the same kind of set the
benchmark validates on), takes the maximum over the set per draw, and reports the ``level``
quantile over draws, per axis and for the worst axis (both in % FS). The prediction is for
readings taken after a fresh tare, so the fitted load offset plays no part.

A fit in a narrow model (``gauge-gain``: 6 unknowns) knows nothing of what its model cannot
express; its own covariance would promise an accuracy an unmodelled element drift breaks. So
the truth is drawn from a ``reference`` posterior — by default (in
:func:`~hydrolab.calibration.recalibrate.recalibrate`) the hierarchical ``gauge-gain+element``
model, whose drift scales are inferred from the same session — and the error of the chosen
matrix is ``(C_fit − C_ref)·ΔV + δ``, δ the reference's posterior spread: the bias of the
narrow model and every source of the session's uncertainty (gauge noise, ADC, the load errors
of the loadings, through the equation weights; the unknown drift scales, through the
mixture covariance) are in it; the reading noise of the validation load is added.
[INFERRED: our construction; thesis Tables 7–8 carry no uncertainty.]
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from hydrolab._rng import as_generator
from hydrolab.calibration.designs import random_design, scale_into_envelope
from hydrolab.calibration.drift import DriftFit, model_jacobian, n_params
from hydrolab.calibration.envelope import SensorRanges
from hydrolab.io.atical import AXES

__all__ = ["PredictedError", "predicted_error", "envelope_points", "prediction_sd"]


def envelope_points(ranges: SensorRanges, n: int = 300, *, seed=0, fill: float = 0.95):
    """``n`` combined loads spread inside the compound envelope (deterministic for a seed)."""
    return scale_into_envelope(random_design(n, seed=seed), ranges, fill=fill).physical


@dataclasses.dataclass(frozen=True)
class PredictedError:
    """Predicted largest error over the envelope.

    Attributes
    ----------
    level : float
        Probability (0.95).
    per_axis : numpy.ndarray, shape (6,)
        ``level`` quantile of the max |error| over the envelope, per axis (% FS).
    worst_axis : float
        ``level`` quantile of the worst axis's max |error| (% FS).
    model : str
    n_points, n_draws : int
    reference_model : str or None
        The model the truth was drawn from (None: the fit's own covariance).
    """

    level: float
    per_axis: np.ndarray
    worst_axis: float
    model: str
    n_points: int
    n_draws: int
    reference_model: str | None = None

    def summary(self) -> str:
        return (f"predicted {100 * self.level:g} % error over the envelope ({self.model}), % FS: "
                + " ".join(f"{a} {x:.3f}" for a, x in zip(AXES, self.per_axis, strict=True))
                + f"; worst axis {self.worst_axis:.3f}")

    def to_dict(self) -> dict:
        return {"level": self.level, "per_axis_pct_fs": dict(zip(AXES, map(float, self.per_axis),
                                                                 strict=True)),
                "worst_axis_pct_fs": float(self.worst_axis), "model": self.model,
                "n_points": self.n_points, "n_draws": self.n_draws,
                "reference_model": self.reference_model}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)


def prediction_sd(fit_model: str, C0, matrix, cov_theta, loads) -> np.ndarray:
    """Standard deviation (SI) of each axis's reading error at each load, (m, 6), from the
    matrix uncertainty alone (the design criterion of :mod:`~hydrolab.calibration.nextload`)."""
    dV = np.linalg.solve(matrix, np.asarray(loads, float).T).T
    J = model_jacobian(fit_model, C0, dV)
    return np.sqrt(np.maximum(np.einsum("mip,pq,miq->mi", J, cov_theta, J), 0))


def predicted_error(fit: DriftFit, ranges: SensorRanges, *, noise_std: float = 1e-3,
                    lsb: float = 0.0, level: float = 0.95, n_points: int = 300,
                    n_draws: int = 400, seed=0,
                    reference: DriftFit | None = None) -> PredictedError:
    """Predicted ``level`` error per axis over the envelope (module docstring).

    Parameters
    ----------
    fit : DriftFit
    ranges : SensorRanges
        Full scale and envelope.
    noise_std : float
        Gauge noise of a reading (V).
    lsb : float
        ADC step (V); adds ``lsb²/12`` of variance per gauge.
    level : float
    n_points, n_draws : int
    seed : int or Generator
        Fixes the envelope points and the draws (same seed → same numbers).
    reference : DriftFit, optional
        Posterior the truth is drawn from (module docstring); default ``fit`` itself.
    """
    rng = as_generator(seed)
    fs = ranges.vector
    pts = envelope_points(ranges, n_points, seed=rng)
    src = fit if reference is None else reference
    dV = np.linalg.solve(fit.matrix, np.asarray(pts, float).T).T        # (m, 6)
    J = model_jacobian(src.model, src.matrix_prior, dV)                # (m, 6, p)
    bias = dV @ (fit.matrix - src.matrix).T                            # (m, 6)
    p = n_params(src.model)
    cov = src.cov[:p, :p]
    w, Q = np.linalg.eigh(0.5 * (cov + cov.T))
    L = Q * np.sqrt(np.maximum(w, 0))[None, :]
    z = rng.standard_normal((n_draws, p)) @ L.T                        # (d, p)
    E = np.einsum("mip,dp->dmi", J, z) + bias[None]                    # (d, m, 6)
    read_sd = np.sqrt((noise_std ** 2 + lsb ** 2 / 12) * np.sum(fit.matrix ** 2, axis=1))
    E = E + rng.standard_normal(E.shape) * read_sd[None, None, :]
    mx = np.max(np.abs(E), axis=1) / fs[None, :] * 100                 # (d, 6)
    per_axis = np.quantile(mx, level, axis=0)
    worst = float(np.quantile(mx.max(axis=1), level))
    return PredictedError(level=level, per_axis=per_axis, worst_axis=worst, model=fit.model,
                          n_points=n_points, n_draws=n_draws,
                          reference_model=None if reference is None else reference.model)
