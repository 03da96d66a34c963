"""The thesis's CCD response-surface loop (Fig. 21) over the unknowns of a drift model.

The factors are the drift model's unknowns θ (gauge gains, axis gains or matrix elements),
coded ±1 = ±``step_pct`` %. Every CCD run is a computation on the recorded session (no extra
loadings), and the response is a quadratic function of θ whose minimum is the estimate that
``method="ls"``/``"auto"`` returns in the same model, so the converged loop and least squares
target the same estimator:

* a model with a stated prior (``axis-gain``, ``gauge-gain``, ``full``, ``gauge-gain+offset``
  without a tare): the weighted residual sum of squares of the session plus the prior term,
  with the free load offsets (where the model has them) profiled out; its minimum is the
  weighted least-squares (posterior-mode) point;
* a model whose drift scales are inferred from the session (``element``,
  ``gauge-gain+element``, ``gauge-gain+offset`` after a tare;
  :data:`~hydrolab.calibration.drift.SCALED`): the scales are integrated out on their grids,
  so the posterior of θ is a mixture over the grid and the fit is its mean. The response is
  the posterior expected squared error of the correction in the posterior's own metric,
  ``E[(θ − θ_true)ᵀ Σ⁻¹ (θ − θ_true)] = (θ − θ̄)ᵀ Σ⁻¹ (θ − θ̄) + q`` (θ̄ and Σ the mixture
  mean and covariance of the fit): at a single grid scale this is the weighted residual sum
  of squares plus the prior term, up to a constant, and its minimiser is the posterior mean
  (the Bayes estimate under squared loss). [Earlier versions ran these models at the most
  probable grid scale, a different estimator than ``auto``'s: up to 15 % worse on the
  validation loads.]

A second-order surface is fitted by statsmodels formula OLS
(:func:`~hydrolab.calibration.fits.fit_response_surface`); its stationary point is taken when it
is a minimum inside the design region, otherwise a ridge-analysis step moves the centre to the
region's boundary (:func:`trust_region_step`) and the loop repeats; it runs until the
stationary point moves the centre by less than ``tol_step`` (coded), i.e. to convergence.

Blocks of factors: a model whose session equations separate by axis (``full``: an element of row
i changes only axis i) runs one CCD per row (6 factors) on that axis's equations; ``element``
runs one CCD per row too, with the other rows' elements profiled out (closed form), since its
inferred scale couples the rows; the gain models run one 6-factor CCD on the gains, with the
element residuals of ``gauge-gain+element`` and the load offsets of ``gauge-gain+offset`` after
a tare (which carry a prior) profiled out. Profiling is exact for a quadratic, so every block
ends at its component of the joint minimum. [INFERRED]
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydrolab.calibration.designs import CCDSettings, ccd
from hydrolab.calibration.drift import (
    DriftFit,
    DriftProblem,
    apply_params,
    fit_drift,
    has_offset,
    n_params,
)
from hydrolab.calibration.fits import fit_response_surface
from hydrolab.errors import ParameterError
from hydrolab.io.atical import AXES

__all__ = ["CCDLoop", "ccd_drift_fit", "trust_region_step"]


def trust_region_step(b, B, radius: float):
    """Minimise ``bᵀx + xᵀBx`` over ``‖x‖ ≤ radius`` (ridge analysis of a response surface).

    The unconstrained stationary point is returned when it is a minimum inside the ball;
    otherwise the minimiser on the sphere, ``(2B + μI)x = −b`` with the μ ≥ max(0, −2λ_min) that
    gives ``‖x‖ = radius`` (Moré & Sorensen 1983, incl. the "hard case").

    Returns
    -------
    x : numpy.ndarray
    interior : bool
        True if the unconstrained minimum was inside.
    """
    b = np.asarray(b, float)
    B = np.asarray(B, float)
    lam, Q = np.linalg.eigh(2 * B)
    g = Q.T @ b
    if lam[0] > 0:
        x = -Q @ (g / lam)
        if np.linalg.norm(x) <= radius:
            return x, True

    def norm(mu):
        return np.linalg.norm(g / (lam + mu))

    lo = max(0.0, -lam[0]) * (1 + 1e-12) + 1e-300
    if norm(lo) < radius:  # hard case: add the eigenvector of the smallest eigenvalue
        mu = max(0.0, -lam[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(np.abs(lam + mu) > 1e-14 * max(1.0, np.abs(lam).max()),
                         -g / (lam + mu), 0.0)
        tau = math.sqrt(max(radius ** 2 - float(z @ z), 0.0))
        z[0] += tau
        return Q @ z, False
    hi = lo + 1.0
    while norm(hi) > radius:
        hi = lo + 2 * (hi - lo)
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if norm(mid) > radius:
            lo = mid
        else:
            hi = mid
    return -Q @ (g / (lam + hi)), False


@dataclasses.dataclass(frozen=True)
class CCDLoop:
    """Settings of the Fig. 21 loop (docs/model.md §9.5).

    Attributes
    ----------
    step_pct : float
        Correction (%) of coded level 1 (docs/model.md §9.5 suggests ±2 %).
    alpha : {"rotatable", "face", "orthogonal"}
        CCD axial distance.
    max_iterations : int
        Loop iterations per block of factors.
    tol_step : float
        The loop stops when the move of the centre is below this (coded units).
    """

    step_pct: float = 2.0
    alpha: str = "rotatable"
    max_iterations: int = 20
    tol_step: float = 1e-8

    def __post_init__(self):
        if not (math.isfinite(self.step_pct) and self.step_pct > 0):
            raise ParameterError(f"step_pct must be > 0, got {self.step_pct}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise ParameterError(f"max_iterations must be a positive int, got "
                                 f"{self.max_iterations!r}")


@dataclasses.dataclass(frozen=True)
class _Objective:
    """The CCD response ``‖y − X·θ − D·d‖² + θᵀ·diag(P)·θ`` with the free offsets d projected
    out; ``rows`` = equations cycle through the six axes (session form), so a block of one
    row's unknowns sees only that axis's equations."""

    X: np.ndarray
    D: np.ndarray
    y: np.ndarray
    P: np.ndarray
    profile: bool
    rows: bool


@dataclasses.dataclass(frozen=True)
class _Block:
    name: str
    idx: list
    row: int | None


def _session_objective(problem: DriftProblem, model: str) -> _Objective:
    """Weighted residual sum of squares plus the stated prior (models without inferred
    scales)."""
    X, y, P = problem.design(model)
    k = n_params(model)
    return _Objective(X=X[:, :k], D=X[:, k:], y=y, P=P[:k], profile=False, rows=True)


def _posterior_objective(problem: DriftProblem, model: str, fit: DriftFit) -> _Objective:
    """``(θ − θ̄)ᵀΣ⁻¹(θ − θ̄)`` over the unknowns (load offsets included) of a fit whose scales
    were integrated out, as a least-squares form ``‖Σ^{-1/2}(θ̄ − θ)‖²``."""
    k = n_params(model)
    mean = fit.theta
    q = k
    if has_offset(model, problem.tare):
        mean = np.concatenate([fit.theta, fit.offset / problem.full_scale])
        q = k + 6
    cov = fit.cov[:q, :q]
    w, Q = np.linalg.eigh(0.5 * (cov + cov.T))
    H = (Q / np.sqrt(np.maximum(w, 1e-300 * w.max()))[None, :]) @ Q.T
    return _Objective(X=H, D=np.zeros((q, 0)), y=H @ mean, P=np.zeros(q), profile=True,
                      rows=False)


def _blocks(model):
    if model in ("element", "full"):
        return [_Block(f"row {AXES[i]}", list(range(6 * i, 6 * i + 6)), i) for i in range(6)]
    return [_Block("gains", list(range(6)), None)]


def ccd_drift_fit(problem: DriftProblem, model: str, *, step_pct: float = 2.0,
                  alpha: str = "rotatable", max_iterations: int = 20, tol_step: float = 1e-8,
                  loop: CCDLoop | None = None):
    """Run the Fig. 21 CCD loop on a drift model to convergence.

    Parameters
    ----------
    problem : DriftProblem
    model : str
    step_pct, alpha, max_iterations, tol_step
        The loop's settings (:class:`CCDLoop`), unless ``loop`` is given.
    loop : CCDLoop, optional

    Returns
    -------
    fit : DriftFit
        θ at the converged CCD point; covariance of the model's least-squares fit.
    log : tuple of dict
        One entry per loop step: ``block``, ``iteration``, ``nature``, ``interior``,
        ``accepted``, ``moved`` (coded), ``width``, ``response``.
    surfaces : tuple of ResponseSurface
        The last surface of each block.
    converged : bool
        Every block ended with a move below ``tol_step``.

    Raises
    ------
    UnderdeterminedError
        As :func:`~hydrolab.calibration.drift.fit_drift`.
    """
    loop = loop or CCDLoop(step_pct=step_pct, alpha=alpha, max_iterations=max_iterations,
                           tol_step=tol_step)
    ls = fit_drift(problem, model)          # identifiability check, covariance, estimator
    obj = (_session_objective(problem, model) if ls.scales_pct is None
           else _posterior_objective(problem, model, ls))
    theta = np.zeros(obj.X.shape[1])
    log, surfaces = [], []
    converged = True
    in_block = np.zeros(obj.X.shape[1], bool)
    for block in _blocks(model):
        done, rs = _ccd_block(obj, theta, block, loop, log)
        converged = converged and done
        surfaces.append(rs)
        in_block[block.idx] = True
    rest = np.flatnonzero(~in_block)
    if rest.size:                           # the profiled unknowns at the CCD factors
        theta[rest] = _profiled(obj, rest, obj.y - obj.X[:, in_block] @ theta[in_block])
    return _finish(problem, model, ls, obj, theta, log, surfaces, converged)


def _profiled(obj: _Objective, rest, r):
    Z = obj.X[:, rest]
    if obj.D.shape[1]:
        Qd, _ = np.linalg.qr(obj.D)
        Z = Z - Qd @ (Qd.T @ Z)
        r = r - Qd @ (Qd.T @ r)
    return np.linalg.solve(Z.T @ Z + np.diag(obj.P[rest]), Z.T @ r)


def _block_response(obj: _Objective, block: _Block):
    """The response of one block's factors (exactly quadratic): offsets (unpenalised) are
    projected out; with ``obj.profile`` the unknowns outside the block are profiled out too."""
    n_eq = obj.y.size
    eq = (np.arange(block.row, n_eq, 6) if obj.rows and block.row is not None
          else np.arange(n_eq))
    A = obj.X[np.ix_(eq, block.idx)]
    yb = obj.y[eq]
    D = obj.D[eq]
    if D.shape[1]:
        D = D[:, np.any(D != 0, axis=0)]
        Qd, _ = np.linalg.qr(D)
        A = A - Qd @ (Qd.T @ A)
        yb = yb - Qd @ (Qd.T @ yb)
    Pb = obj.P[block.idx]
    Z = Hinv = None
    if obj.profile:
        rest = np.setdiff1d(np.arange(obj.X.shape[1]), block.idx)
        Z = obj.X[np.ix_(eq, rest)]
        if D.shape[1]:
            Z = Z - Qd @ (Qd.T @ Z)
        Hinv = np.linalg.inv(Z.T @ Z + np.diag(obj.P[rest]))

    def resp(T):
        R = yb[None, :] - np.atleast_2d(T) @ A.T
        out = np.sum(R ** 2, axis=1) + np.atleast_2d(T) ** 2 @ Pb
        if Z is not None:
            RZ = R @ Z
            out = out - np.sum((RZ @ Hinv) * RZ, axis=1)
        return out

    return resp


def _ccd_block(obj: _Objective, theta, block: _Block, loop: CCDLoop, log):
    """The Fig. 21 loop on one block of factors; updates ``theta[block.idx]``."""
    resp = _block_response(obj, block)
    step = loop.step_pct / 100.0
    m = len(block.idx)
    d = ccd(CCDSettings(m, alpha=loop.alpha, center=(1, 1)))
    Xc, a = d.coded, d.alpha
    centre = np.zeros(m)
    width = 1.0
    done = False
    rs = None
    for it in range(loop.max_iterations):
        yr = resp(step * (centre + width * Xc))
        rs = fit_response_surface(Xc, yr)
        if rs.nature == "minimum" and np.linalg.norm(rs.stationary_point) <= a:
            move, interior = rs.stationary_point, True
        else:
            move, interior = trust_region_step(rs.b, rs.B, a)
        predicted = float(rs.predict(move)[0] - rs.predict(np.zeros(m))[0])
        new = centre + width * move
        here = float(resp(step * centre)[0])
        actual = float(resp(step * new)[0]) - here
        accepted = actual <= 0
        moved = float(width * np.linalg.norm(move))
        if accepted:
            centre = new
        log.append({"block": block.name, "row": block.name, "iteration": it + 1,
                    "nature": rs.nature, "interior": bool(interior), "accepted": bool(accepted),
                    "moved": moved if accepted else 0.0, "width": width,
                    "response": float(resp(step * centre)[0])})
        # converged: the surface's minimum is at the centre (a move below tol_step), or the
        # response cannot be lowered beyond its round-off (an interior move that changes it
        # by less than 1e-12 of the largest response of the design's runs: the posterior form
        # is ~0 at its minimum, a difference of terms as large as those responses)
        scale = max(abs(here), float(np.max(np.abs(yr))), 1e-300)
        if interior and (moved < max(loop.tol_step, 1e-12) if accepted
                         else actual <= 1e-12 * scale):
            done = True
            break
        if interior and accepted:
            continue          # re-centre on the new point and confirm (convergence test)
        ratio = actual / predicted if predicted < 0 else 0.0
        width = width * 2.0 if ratio > 0.75 else width * 0.5 if ratio < 0.25 else width
        if width * a < 1e-14:
            break
    theta[block.idx] = step * centre
    return done, rs


def _finish(problem, model, ls, obj, theta_all, log, surfaces, converged):
    k = n_params(model)
    theta = theta_all[:k]
    res = obj.y - obj.X @ theta_all
    offset = np.zeros(6)
    if theta_all.size > k:                  # offsets profiled with their prior
        offset = theta_all[k:] * problem.full_scale
    elif obj.D.shape[1]:                    # free offsets at the CCD point (closed form)
        dd = np.linalg.lstsq(obj.D, res, rcond=None)[0]
        offset = dd * problem.full_scale
        res = res - obj.D @ dd
    if not obj.rows:                        # the session's residuals, not the response's
        X, y, _ = problem.design(model)
        res = y - X @ (theta_all if theta_all.size == X.shape[1] else theta)
    fit = DriftFit(model=model, theta=theta, offset=offset, cov=ls.cov,
                   matrix=apply_params(model, problem.C0, theta), sigma2=ls.sigma2, dof=ls.dof,
                   rss=float(res @ res), n_loadings=ls.n_loadings, matrix_prior=ls.matrix_prior,
                   scales_pct=ls.scales_pct)
    if not math.isfinite(fit.rss):  # pragma: no cover - defensive
        converged = False
    return fit, tuple(log), tuple(surfaces), converged
