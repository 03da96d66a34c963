"""The thesis's CCD response-surface loop (Fig. 21) over the unknowns of a drift model.

The factors are the drift model's unknowns θ (gauge gains, axis gains or matrix elements),
coded ±1 = ±``step_pct`` %. Every CCD run is a computation on the recorded voltages (no extra
loadings): the response is the weighted residual sum of squares of the session plus the
model's prior term, with the load offsets (where the model has them) profiled out — so the
response is exactly quadratic in θ. A second-order surface is fitted by statsmodels formula OLS
(:func:`~hydrolab.calibration.fits.fit_response_surface`); its stationary point is taken when it
is a minimum inside the design region, otherwise a ridge-analysis step moves the centre to the
region's boundary (:func:`~hydrolab.calibration.recalibrate.trust_region_step`) and the loop
repeats; it runs until the stationary point moves the centre by less than ``tol_step`` (coded),
i.e. to convergence. Because the response is quadratic, the converged point is the weighted
least-squares (posterior-mean) solution in the model's subspace; the benchmark checks that it is
never more than 10 % worse on validation loads.

Models whose unknowns separate by axis (``element``, ``full``: an element of row i changes only
axis i) run one CCD per row (6 factors); the gain models run one 6-factor CCD. The hierarchical
``gauge-gain+element`` model runs one 6-factor CCD on the gauge gains, at the drift scales
inferred from the session (their most probable grid values), with its 36 element residuals
profiled out (closed form, like the offsets): the response is still exactly quadratic in the
gains and the converged point is the joint posterior mode at those scales. Likewise
``element`` runs at its inferred element scale, and ``gauge-gain+offset`` after a tare (whose
load offsets carry a prior with an inferred scale) profiles its offsets with that prior.
[INFERRED]
"""

from __future__ import annotations

import math

import numpy as np

from hydrolab.calibration.designs import CCDSettings, ccd
from hydrolab.calibration.drift import (
    HIERARCHICAL,
    DriftFit,
    DriftProblem,
    apply_params,
    fit_drift,
    map_scales,
    n_params,
)
from hydrolab.calibration.fits import fit_response_surface
from hydrolab.io.atical import AXES

__all__ = ["ccd_drift_fit", "trust_region_step"]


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


def _blocks(model):
    if model in ("element", "full"):
        return [(f"row {AXES[i]}", list(range(6 * i, 6 * i + 6)), i) for i in range(6)]
    return [("gains", list(range(6)), None)]


def ccd_drift_fit(problem: DriftProblem, model: str, *, step_pct: float = 2.0,
                  alpha: str = "rotatable", max_iterations: int = 20, tol_step: float = 1e-8):
    """Run the Fig. 21 CCD loop on a drift model to convergence.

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
    ls = fit_drift(problem, model)          # identifiability check and covariance
    scales = map_scales(ls)                 # the CCD runs at the inferred (MAP) drift scales
    X, y, P = problem.design(model, scales)
    k = n_params(model)
    off_pen = X.shape[1] > k and bool(np.all(P[k:] > 0))
    if off_pen:             # offsets with a prior are profiled like the hierarchical residuals
        Xt, Xd = X, X[:, :0]
    else:
        Xt, Xd = X[:, :k], X[:, k:]
    profile = model in HIERARCHICAL or off_pen
    step = step_pct / 100.0
    theta = np.zeros(Xt.shape[1])
    log, surfaces = [], []
    converged = True
    n = problem.n
    in_block = np.zeros(Xt.shape[1], bool)
    for name, idx, row in _blocks(model):
        done, rs = _ccd_block(Xt, Xd, y, P, theta, name, idx, row, n, step, alpha,
                              max_iterations, tol_step, log, profile=profile)
        converged = converged and done
        surfaces.append(rs)
        in_block[idx] = True
    rest = np.flatnonzero(~in_block)
    if rest.size:                           # the profiled unknowns at the CCD factors
        Z = Xt[:, rest]
        r = y - Xt[:, in_block] @ theta[in_block]
        if Xd.shape[1]:
            Qd, _ = np.linalg.qr(Xd)
            Z = Z - Qd @ (Qd.T @ Z)
            r = r - Qd @ (Qd.T @ r)
        theta[rest] = np.linalg.solve(Z.T @ Z + np.diag(P[rest]), Z.T @ r)
    return _finish(problem, model, ls, X, y, Xt, Xd, theta, log, surfaces, converged)


def _ccd_block(Xt, Xd, y, P, theta, name, idx, row, n, step, alpha, max_iterations, tol_step,
               log, profile=False):
    """The Fig. 21 loop on one block of factors; updates ``theta[idx]``.

    Offsets (unpenalised) are profiled out by projection; with ``profile`` the unknowns outside
    the block (the hierarchical model's element residuals, with their prior) are profiled out
    too, so the response stays exactly quadratic in the block's factors.
    """
    eq = np.arange(6 * n) if row is None else np.arange(row, 6 * n, 6)
    A = Xt[np.ix_(eq, idx)]
    yb = y[eq]
    D = Xd[eq] if Xd.shape[1] else np.zeros((eq.size, 0))
    if D.shape[1]:
        D = D[:, np.any(D != 0, axis=0)]
        Qd, _ = np.linalg.qr(D)
        A = A - Qd @ (Qd.T @ A)
        yb = yb - Qd @ (Qd.T @ yb)
    Pb = P[idx]
    Z = Hinv = None
    if profile:
        rest = np.setdiff1d(np.arange(Xt.shape[1]), idx)
        Z = Xt[np.ix_(eq, rest)]
        if D.shape[1]:
            Z = Z - Qd @ (Qd.T @ Z)
        Hinv = np.linalg.inv(Z.T @ Z + np.diag(P[rest]))

    def resp(T, A=A, yb=yb, Pb=Pb, Z=Z, Hinv=Hinv):
        R = yb[None, :] - np.atleast_2d(T) @ A.T
        out = np.sum(R ** 2, axis=1) + np.atleast_2d(T) ** 2 @ Pb
        if Z is not None:
            RZ = R @ Z
            out = out - np.sum((RZ @ Hinv) * RZ, axis=1)
        return out

    m = len(idx)
    d = ccd(CCDSettings(m, alpha=alpha, center=(1, 1)))
    Xc, a = d.coded, d.alpha
    centre = np.zeros(m)
    width = 1.0
    done = False
    rs = None
    for it in range(max_iterations):
        yr = resp(step * (centre + width * Xc))
        rs = fit_response_surface(Xc, yr)
        if rs.nature == "minimum" and np.linalg.norm(rs.stationary_point) <= a:
            move, interior = rs.stationary_point, True
        else:
            move, interior = trust_region_step(rs.b, rs.B, a)
        predicted = float(rs.predict(move)[0] - rs.predict(np.zeros(m))[0])
        new = centre + width * move
        actual = float(resp(step * new)[0] - resp(step * centre)[0])
        accepted = actual <= 0
        moved = float(width * np.linalg.norm(move))
        if accepted:
            centre = new
        log.append({"block": name, "row": name, "iteration": it + 1, "nature": rs.nature,
                    "interior": bool(interior), "accepted": bool(accepted),
                    "moved": moved if accepted else 0.0, "width": width,
                    "response": float(resp(step * centre)[0])})
        if accepted and interior and moved < max(tol_step, 1e-12):
            done = True
            break
        if interior and accepted:
            continue          # re-centre on the new point and confirm (convergence test)
        ratio = actual / predicted if predicted < 0 else 0.0
        width = width * 2.0 if ratio > 0.75 else width * 0.5 if ratio < 0.25 else width
        if width * a < 1e-14:
            break
    theta[idx] = step * centre
    return done, rs


def _finish(problem, model, ls, X, y, Xt, Xd, theta_all, log, surfaces, converged):
    k = n_params(model)
    theta = theta_all[:k]
    res = y - Xt @ theta_all
    offset = np.zeros(6)
    if theta_all.size > k:                  # offsets profiled with their prior
        offset = theta_all[k:] * problem.full_scale
    elif Xd.shape[1]:                       # free offsets at the CCD point (closed form)
        dd = np.linalg.lstsq(Xd, res, rcond=None)[0]
        offset = dd * problem.full_scale
        res = res - Xd @ dd
    fit = DriftFit(model=model, theta=theta, offset=offset, cov=ls.cov,
                   matrix=apply_params(model, problem.C0, theta), sigma2=ls.sigma2, dof=ls.dof,
                   rss=float(res @ res), n_loadings=ls.n_loadings, matrix_prior=ls.matrix_prior)
    if not math.isfinite(fit.rss):  # pragma: no cover - defensive
        converged = False
    return fit, tuple(log), tuple(surfaces), converged
