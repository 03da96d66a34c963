"""Calibration fits with statsmodels: the traditional full calibration, error reports in % FS, and
the second-order response surface with its stationary point and lack-of-fit test (docs/model.md
§9.4–9.5).

Formula engine
--------------
The response surface is fitted through a statsmodels formula. statsmodels 0.15 can parse formulas
with *patsy* or *formulaic* and picks one from a global option (or ``SM_FORMULA_ENGINE``); we pin
**formulaic** explicitly for each fit (and restore the caller's setting afterwards) because patsy
is in maintenance-only mode and statsmodels is moving to formulaic, and because a pinned engine
makes the fitted design matrix independent of whatever the environment chose. The coefficients
are mapped to the linear, square and interaction terms by comparing design-matrix columns with the
products themselves, not by parsing term names, so the mapping does not depend on how an engine
spells ``I(x0 ** 2)``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import itertools
import json

import numpy as np
import pandas as pd
import statsmodels.api as sm
import statsmodels.formula.api as smf
from scipy import stats
from statsmodels.formula import options as _formula_options

from hydrolab.calibration.envelope import SensorRanges
from hydrolab.errors import ParameterError
from hydrolab.io.atical import AXES
from hydrolab.io.calsession import CalibrationSession

__all__ = ["FORMULA_ENGINE", "ErrorReport", "error_report", "TraditionalFit", "fit_traditional",
           "ResponseSurface", "fit_response_surface", "quadratic_formula", "full_scale_of"]

#: The statsmodels formula engine every response-surface fit uses (see the module docstring).
FORMULA_ENGINE = "formulaic"


@contextlib.contextmanager
def _pinned_formula_engine(engine: str = FORMULA_ENGINE):
    old = _formula_options.formula_engine
    _formula_options.formula_engine = engine
    try:
        yield
    finally:
        _formula_options.formula_engine = old


def full_scale_of(session: CalibrationSession, ranges: SensorRanges | None):
    """Full scale for % FS: ``ranges`` if given, else the session's peak |load| per axis."""
    if ranges is not None:
        return ranges.vector
    fs = np.max(np.abs(session.loads), axis=0)
    if np.any(fs == 0):
        raise ParameterError("session does not load every axis; pass ranges= for % FS")
    return fs


# ------------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class ErrorReport:
    """Errors of a calibration matrix on a set of known loads, in % of full scale.

    Attributes
    ----------
    rms_pct_fs, max_pct_fs : numpy.ndarray, shape (6,)
        Per axis Fx..Tz: RMS and largest |error| over the loadings, % FS.
    errors : numpy.ndarray, shape (n, 6)
        ``C·(V − V0) − U`` per loading (N, N·m).
    cross_talk : numpy.ndarray, shape (6, 6) or None
        Least-squares slope of the error on axis i (% FS_i) against the load on axis j
        (fraction of FS_j): the apparent output per full-scale load on another axis. None with
        fewer than six loadings.
    full_scale : numpy.ndarray, shape (6,)
    n_loadings : int
    """

    rms_pct_fs: np.ndarray
    max_pct_fs: np.ndarray
    errors: np.ndarray
    cross_talk: np.ndarray | None
    full_scale: np.ndarray
    n_loadings: int

    @property
    def worst_pct_fs(self) -> float:
        """Largest per-axis max |error| (% FS)."""
        return float(np.max(self.max_pct_fs))

    def within(self, tol_pct_fs: float = 1.0, *, statistic: str = "max") -> bool:
        """True if every axis is within ``tol_pct_fs`` (``statistic`` "max" or "rms")."""
        v = self.max_pct_fs if statistic == "max" else self.rms_pct_fs
        return bool(np.all(v <= tol_pct_fs))

    def summary(self) -> str:
        head = "        " + " ".join(f"{a:>8}" for a in AXES)
        return "\n".join([
            f"error on {self.n_loadings} loadings (% FS):", head,
            "  RMS   " + " ".join(f"{x:8.3f}" for x in self.rms_pct_fs),
            "  max   " + " ".join(f"{x:8.3f}" for x in self.max_pct_fs)])


def error_report(matrix, session: CalibrationSession, *, bias=None,
                 ranges: SensorRanges | None = None) -> ErrorReport:
    """Per-axis error in % FS of ``matrix`` on the loadings of ``session`` (docs/model.md §9.4).

    Parameters
    ----------
    matrix : array_like, shape (6, 6)
        Calibration matrix (SI per volt).
    session : CalibrationSession
        Known loads and recorded voltages.
    bias : array_like, shape (6,), optional
        No-load voltages; default: the session's tare rows (as a user biases the sensor before
        applying loads), else zero.
    ranges : SensorRanges, optional
        Full scale; default the session's peak |load|.
    """
    C = np.asarray(matrix, float)
    if C.shape != (6, 6):
        raise ParameterError(f"matrix must be 6×6, got {C.shape}")
    if bias is None:
        bias = session.bias()
        if bias is None:
            bias = np.zeros(6)
    loaded = session.loaded()
    fs = full_scale_of(loaded, ranges)
    err = (loaded.voltages - bias) @ C.T - loaded.loads
    pct = 100 * err / fs
    n = loaded.n_rows
    ct = None
    if n >= 6:
        A = loaded.loads / fs
        ct, *_ = np.linalg.lstsq(A, pct, rcond=None)
        ct = ct.T
    return ErrorReport(rms_pct_fs=np.sqrt(np.mean(pct ** 2, axis=0)),
                       max_pct_fs=np.max(np.abs(pct), axis=0), errors=err, cross_talk=ct,
                       full_scale=fs, n_loadings=n)


# ------------------------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class TraditionalFit:
    """Result of the traditional (full) calibration, docs/model.md §9.4.

    Attributes
    ----------
    matrix : numpy.ndarray, shape (6, 6)
        Estimated calibration matrix ``Ĉ`` (N, N·m per V).
    bias : numpy.ndarray, shape (6,)
        Estimated no-load voltages ``V0 = −Ĉ⁻¹·a`` from the intercepts ``a``.
    intercept : numpy.ndarray, shape (6,)
        Intercepts ``a`` (N, N·m) of ``U = a + Ĉ·V``.
    std_errors : numpy.ndarray, shape (6, 6)
        Standard errors of the entries of ``Ĉ``.
    intercept_std_errors : numpy.ndarray, shape (6,)
    r_squared : numpy.ndarray, shape (6,)
    residual : ErrorReport
        Errors on the fitting data (% FS). Its ``cross_talk`` shows only what a linear model
        cannot absorb (second-order terms); use :func:`error_report` on a validation set for the
        real cross-talk.
    method : str
        ``"mvls"`` (statsmodels ``MultivariateLS``) or ``"ols"`` (six ``OLS``).
    n_rows, df_resid : int
    success : bool
    message : str
    """

    matrix: np.ndarray
    bias: np.ndarray
    intercept: np.ndarray
    std_errors: np.ndarray
    intercept_std_errors: np.ndarray
    r_squared: np.ndarray
    residual: ErrorReport
    method: str
    n_rows: int
    df_resid: int
    success: bool = True
    message: str = ""

    def summary(self) -> str:
        lines = [f"traditional calibration ({self.method}, {self.n_rows} rows, df_resid "
                 f"{self.df_resid}): {self.message}",
                 "  C [N, N·m per V] (standard error):"]
        for a, row, se, r2 in zip(AXES, self.matrix, self.std_errors, self.r_squared,
                                  strict=True):
            lines.append(f"  {a}: " + " ".join(f"{c:10.4f}({s:.1e})" for c, s in
                                               zip(row, se, strict=True)) + f"  R²={r2:.8f}")
        lines.append("  bias V0 [V]: " + " ".join(f"{b:.5f}" for b in self.bias))
        lines.append(self.residual.summary())
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """JSON-serialisable contents (matrix, bias, standard errors, R², errors)."""
        return {"method": self.method, "n_rows": self.n_rows, "matrix": self.matrix.tolist(),
                "bias": self.bias.tolist(), "std_errors": self.std_errors.tolist(),
                "r_squared": self.r_squared.tolist(),
                "rms_pct_fs": self.residual.rms_pct_fs.tolist(),
                "max_pct_fs": self.residual.max_pct_fs.tolist()}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)


def fit_traditional(session: CalibrationSession, *, ranges: SensorRanges | None = None,
                    method: str = "mvls") -> TraditionalFit:
    """Traditional calibration: regress the six loads on the six voltages (docs/model.md §9.4).

    Fits ``U = a + Ĉ·V`` by least squares over every row (tare rows are data points at zero
    load), i.e. ``Ĉ = ΔU·ΔVᵀ(ΔV·ΔVᵀ)⁻¹`` on the centred data, then ``V0 = −Ĉ⁻¹·a``. Noise-free
    linear data are recovered exactly.

    Parameters
    ----------
    session : CalibrationSession
        At least 8 rows spanning all six load directions (7 coefficients per axis + 1 residual
        degree of freedom).
    ranges : SensorRanges, optional
        Full scale for % FS (default: the session's peak |load|).
    method : {"mvls", "ols"}
        statsmodels ``MultivariateLS`` (one multivariate fit) or six per-axis ``OLS`` fits; both
        give the same coefficients.

    Returns
    -------
    TraditionalFit

    Raises
    ------
    ParameterError
        Too few rows, or voltages that do not span six directions.
    """
    if method not in ("mvls", "ols"):
        raise ParameterError(f"method must be 'mvls' or 'ols', got {method!r}")
    n = session.n_rows
    if n < 8:
        raise ParameterError(f"a traditional calibration needs at least 8 rows (got {n}): "
                             "7 coefficients per axis plus a residual degree of freedom")
    V, U = session.voltages, session.loads
    X = sm.add_constant(V, has_constant="add")
    rank = np.linalg.matrix_rank(X - X.mean(axis=0) * [0, 1, 1, 1, 1, 1, 1])
    if rank < 7:
        raise ParameterError(f"the session's voltages span only {rank - 1} of 6 directions; "
                             "load more independent directions")
    if method == "mvls":
        with np.errstate(invalid="ignore"):  # exact data: round-off gives tiny negative variances
            res = sm.MultivariateLS(U, X).fit()
            params, bse = np.asarray(res.params), np.asarray(res.bse)
        bse = np.nan_to_num(bse, nan=0.0)
        resid = U - X @ params
        df_resid = int(res.df_resid)
    else:
        params = np.empty((7, 6))
        bse = np.empty((7, 6))
        for i in range(6):
            r = sm.OLS(U[:, i], X).fit()
            params[:, i], bse[:, i] = r.params, r.bse
        resid = U - X @ params
        df_resid = n - 7
    sst = np.sum((U - U.mean(axis=0)) ** 2, axis=0)
    r2 = 1 - np.sum(resid ** 2, axis=0) / np.where(sst > 0, sst, np.nan)
    C = params[1:].T
    a = params[0]
    bias = -np.linalg.solve(C, a)
    rep = error_report(C, session, bias=bias, ranges=ranges)
    worst = rep.worst_pct_fs
    return TraditionalFit(matrix=C, bias=bias, intercept=a, std_errors=bse[1:].T,
                          intercept_std_errors=bse[0], r_squared=r2, residual=rep,
                          method=method, n_rows=n, df_resid=df_resid, success=True,
                          message=f"fitted; worst fitting error {worst:.3g} % FS")


# ------------------------------------------------------------------------------------------------
def quadratic_formula(names) -> str:
    """The full second-order model ``y ~ x + x² + xᵢ:xⱼ`` as a formula (docs/model.md §9.5)."""
    names = list(names)
    terms = list(names) + [f"I({n} ** 2)" for n in names]
    terms += [f"{a}:{b}" for a, b in itertools.combinations(names, 2)]
    return "y ~ " + " + ".join(terms)


@dataclasses.dataclass(frozen=True)
class ResponseSurface:
    """A fitted second-order response surface ``y = β0 + bᵀx + xᵀBx`` (docs/model.md §9.5).

    Attributes
    ----------
    intercept : float
    b : numpy.ndarray, shape (k,)
        Linear coefficients βi.
    B : numpy.ndarray, shape (k, k)
        Symmetric: ``B_ii = βii``, ``B_ij = βij/2``.
    params, bse : pandas.Series
        statsmodels coefficients and standard errors, by term name.
    r_squared, r_squared_adj : float
    stationary_point : numpy.ndarray, shape (k,) or None
        ``x* = −½·B⁻¹·b`` (None if B is singular).
    stationary_value : float
        Predicted y at ``x*`` (NaN if none).
    eigenvalues : numpy.ndarray, shape (k,)
        Of ``B`` (canonical analysis).
    nature : str
        ``"minimum"``, ``"maximum"``, ``"saddle"`` or ``"ridge"`` (near-zero eigenvalue).
    lack_of_fit : dict
        ``F``, ``p_value``, ``df_lof``, ``df_pe``, ``ss_lof``, ``ss_pe`` — or ``message`` when the
        test is not possible (no replicates, or zero pure error as in a computer experiment).
    formula : str
    engine : str
        The formula engine used (:data:`FORMULA_ENGINE`).
    n_runs : int
    """

    intercept: float
    b: np.ndarray
    B: np.ndarray
    params: pd.Series
    bse: pd.Series
    r_squared: float
    r_squared_adj: float
    stationary_point: np.ndarray | None
    stationary_value: float
    eigenvalues: np.ndarray
    nature: str
    lack_of_fit: dict
    formula: str
    engine: str
    n_runs: int
    names: tuple = ()

    def predict(self, X) -> np.ndarray:
        """Evaluate the fitted quadratic at coded points ``X`` (n, k)."""
        X = np.atleast_2d(np.asarray(X, float))
        return self.intercept + X @ self.b + np.einsum("ni,ij,nj->n", X, self.B, X)

    def gradient(self, x) -> np.ndarray:
        """``b + 2·B·x``."""
        return self.b + 2 * self.B @ np.asarray(x, float)

    def summary(self) -> str:
        lof = self.lack_of_fit
        lof_s = (f"lack of fit F={lof['F']:.4g} (df {lof['df_lof']}, {lof['df_pe']}), "
                 f"p={lof['p_value']:.4g}" if "F" in lof else f"lack of fit: {lof['message']}")
        xs = ("none" if self.stationary_point is None else
              "[" + ", ".join(f"{v:.5g}" for v in self.stationary_point) + "]")
        return "\n".join([
            f"second-order response surface ({self.n_runs} runs, engine {self.engine}): "
            f"R²={self.r_squared:.6f}, adj R²={self.r_squared_adj:.6f}",
            f"  stationary point x* = {xs} ({self.nature}), predicted y = "
            f"{self.stationary_value:.6g}",
            "  eigenvalues of B: " + ", ".join(f"{v:.4g}" for v in self.eigenvalues),
            "  " + lof_s])


_DESIGN_CACHE: dict = {}


def _formula_design(X, names, formula):
    """Design matrix of ``formula`` on ``X`` through statsmodels/formulaic (cached per design).

    The flowchart loop of the re-calibration refits the same coded design many times with new
    responses; the formula is materialised once per distinct design and reused.
    """
    key = (X.shape, X.tobytes(), names)
    hit = _DESIGN_CACHE.get(key)
    if hit is None:
        df = pd.DataFrame(X, columns=list(names))
        df["y"] = 0.0
        with _pinned_formula_engine():
            model = smf.ols(formula, data=df)
        hit = (np.asarray(model.exog), list(model.exog_names))
        if len(_DESIGN_CACHE) > 64:
            _DESIGN_CACHE.clear()
        _DESIGN_CACHE[key] = hit
    return hit


def _lack_of_fit(X, resid, p):
    keys = [tuple(np.round(r, 12)) for r in X]
    groups = {}
    for i, k in enumerate(keys):
        groups.setdefault(k, []).append(i)
    ss_pe = 0.0
    df_pe = 0
    for idx in groups.values():
        if len(idx) > 1:
            r = resid[idx]
            ss_pe += float(np.sum((r - r.mean()) ** 2))
            df_pe += len(idx) - 1
    ss_res = float(np.sum(resid ** 2))
    df_lof = len(groups) - p
    if df_pe == 0:
        return {"message": "not possible: no replicated design points (pure error df = 0)"}
    if df_lof <= 0:
        return {"message": f"not possible: {len(groups)} distinct points for {p} terms"}
    ss_lof = max(ss_res - ss_pe, 0.0)
    if ss_pe <= 1e-300:
        return {"message": "not possible: zero pure error (deterministic responses, e.g. a "
                           "computer experiment)", "ss_lof": ss_lof, "df_lof": df_lof}
    F = (ss_lof / df_lof) / (ss_pe / df_pe)
    return {"F": F, "p_value": float(stats.f.sf(F, df_lof, df_pe)), "df_lof": df_lof,
            "df_pe": df_pe, "ss_lof": ss_lof, "ss_pe": ss_pe}


def fit_response_surface(X, y, *, names=None, ridge_tol: float = 1e-9) -> ResponseSurface:
    """Fit the full second-order model by formula OLS and analyse it (docs/model.md §9.5).

    Parameters
    ----------
    X : array_like, shape (n, k)
        Coded design points (e.g. a CCD).
    y : array_like, shape (n,)
        Responses.
    names : sequence of str, optional
        Factor names for the formula (valid identifiers); default ``x0..x{k-1}``.
    ridge_tol : float
        Eigenvalues of B with ``|λ| ≤ ridge_tol·max|λ|`` count as zero (a ridge).

    Returns
    -------
    ResponseSurface
        With the stationary point ``x* = −½·B⁻¹·b`` and its nature, and the lack-of-fit F test
        (pure error from replicated points, e.g. CCD centre points).

    Raises
    ------
    ParameterError
        If the design cannot estimate the ``(k+1)(k+2)/2`` coefficients.

    References
    ----------
    Box & Wilson (1951); Myers, Montgomery & Anderson-Cook, *Response Surface Methodology*,
    ch. 6 (canonical analysis, lack of fit).
    """
    X = np.atleast_2d(np.asarray(X, float))
    y = np.asarray(y, float).ravel()
    n, k = X.shape
    if y.shape != (n,) or not np.all(np.isfinite(X)) or not np.all(np.isfinite(y)):
        raise ParameterError("X (n, k) and y (n,) must be finite and of matching length")
    names = tuple(names) if names is not None else tuple(f"x{i}" for i in range(k))
    if len(names) != k or not all(s.isidentifier() for s in names):
        raise ParameterError(f"names must be {k} identifiers, got {names}")
    p = (k + 1) * (k + 2) // 2
    cols = [np.ones(n)] + [X[:, i] for i in range(k)] + [X[:, i] ** 2 for i in range(k)]
    cols += [X[:, i] * X[:, j] for i, j in itertools.combinations(range(k), 2)]
    if n < p or np.linalg.matrix_rank(np.column_stack(cols)) < p:
        raise ParameterError(f"the design cannot estimate the {p} terms of a full quadratic in "
                             f"{k} factors ({n} runs)")
    formula = quadratic_formula(names)
    exog, exog_names = _formula_design(X, names, formula)
    res = sm.OLS(y, exog).fit()
    # map design-matrix columns to terms by value (engine-independent)
    b = np.zeros(k)
    B = np.zeros((k, k))
    intercept = 0.0
    params = np.asarray(res.params)
    for col, coef in zip(exog.T, params, strict=True):
        if np.allclose(col, 1.0):
            intercept = coef
            continue
        for i in range(k):
            if np.allclose(col, X[:, i]):
                b[i] = coef
                break
            if np.allclose(col, X[:, i] ** 2):
                B[i, i] = coef
                break
        else:
            for i, j in itertools.combinations(range(k), 2):
                if np.allclose(col, X[:, i] * X[:, j]):
                    B[i, j] = B[j, i] = coef / 2
                    break
            else:  # pragma: no cover - the formula has no other terms
                raise ParameterError("unrecognised design-matrix column")
    ev = np.linalg.eigvalsh(B)
    scale = np.max(np.abs(ev)) if ev.size else 0.0
    if scale == 0 or np.any(np.abs(ev) <= ridge_tol * scale):
        nature = "ridge"
        xs = None
    else:
        xs = -0.5 * np.linalg.solve(B, b)
        nature = "minimum" if np.all(ev > 0) else "maximum" if np.all(ev < 0) else "saddle"
    sv = float(intercept + b @ xs + xs @ B @ xs) if xs is not None else float("nan")
    lof = _lack_of_fit(X, np.asarray(res.resid), p)
    return ResponseSurface(intercept=float(intercept), b=b, B=B,
                           params=pd.Series(params, index=exog_names),
                           bse=pd.Series(np.asarray(res.bse), index=exog_names),
                           r_squared=float(res.rsquared), r_squared_adj=float(res.rsquared_adj),
                           stationary_point=xs, stationary_value=sv, eigenvalues=ev,
                           nature=nature, lack_of_fit=lof, formula=formula,
                           engine=FORMULA_ENGINE, n_runs=n, names=names)
