"""Online (in-place) re-calibration from 2–6 loadings (docs/model.md §9.5, Reading B; Figs. 21, 29;
Tables 7–8).

``recalibrate(prior, session, method=..., model=...)`` corrects a prior (factory or last)
calibration matrix ``C0`` with a few known loadings recorded in place.

``model`` — what may have drifted (:mod:`~hydrolab.calibration.drift`): ``gauge-gain``,
    ``gauge-gain+offset``, ``axis-gain``, ``element`` (with its drift prior), the hierarchical
    ``gauge-gain+element`` (gains plus a small element residual, both drift scales inferred
    from the session) or ``full``;
    ``"auto"`` (default) chooses from the session (Bayesian evidence, or leave-one-loading-out
    cross-validation) and reports which model and why. A model with more unknowns than the
    loadings identify is refused (:class:`~hydrolab.calibration.drift.UnderdeterminedError`),
    never fitted silently.

``method="auto"``/``"ls"`` — weighted least squares in the model (posterior mean for
    ``element``), with its covariance and the predicted 95 % error over the envelope
    (:mod:`~hydrolab.calibration.uncertainty`), drawn under the hierarchical model so that what
    a narrow model cannot express still widens it.

``method="ccd"`` — the thesis's CCD-based experimental optimisation (Fig. 21, Reading B of
    docs/model.md §9.5, INFERRED), now over the drift model's unknowns and iterated to
    convergence (:mod:`~hydrolab.calibration.ccd_drift`): the response (weighted residual sum of
    squares plus the prior term; for a model whose drift scales are inferred, the posterior
    expected loss) is exactly quadratic in the factors, so the converged loop reaches the
    estimate of ``"ls"`` in the same model; the number of loop steps is logged. The sensitivity of
    each element (Fig. 29) is still reported: the RMS change, in % FS, of its axis's output on
    the recorded loadings per 1 % change of the element.

``method="ridge"`` — the regularised update toward the prior (baseline of docs/model.md §9.5):
    ``Ĉ = argmin ‖ΔU − C·ΔV‖² + λ‖C − C0‖²``, i.e. ``Ĉ = (ΔU·ΔVᵀ + λ·C0)(ΔV·ΔVᵀ + λ·I)⁻¹``
    with ``weighting="uniform"`` and a given ``lam`` (the formula of docs/model.md §9.4); the
    default
    ``weighting="relative"`` is our improvement (INFERRED): each row is the posterior mean under
    a multiplicative drift prior ``c_ij ~ N(c0_ij, (σ_d·c0_ij)²)`` and load noise
    ``σ_v·‖c0_i‖`` (voltage noise through the row) plus ``load_std_pct_fs`` of FS, so λ is set by
    stated physical uncertainties instead of being tuned.

Bias: with tare rows (zero load) in the session, their mean voltage is the bias and every loaded
row is a loading; without tare rows (e.g. gravity loadings, where the tool is always attached)
the drift fits carry a free load offset (equivalent to centring, which costs one loading), and
the bias is then recovered from the fitted matrix.

Gravity loadings (:func:`gravity_loads`): a known tool mass held by the manipulator in several
orientations loads the sensor with ``F = Rᵀ·m·g`` and ``T = r × F`` — the in-situ approach used for
F/T sensors on humanoid robots — without external equipment. One payload spans only three load
directions (``T`` is tied to ``F``), a second adds the two of ``(r2 − r1) × F``, and a third with
a non-collinear centre of mass completes the six.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np

from hydrolab.calibration.ccd_drift import ccd_drift_fit, trust_region_step
from hydrolab.calibration.drift import (
    DRIFT_MODELS,
    HIERARCHICAL,
    DriftFit,
    DriftProblem,
    ModelChoice,
    choose_model,
    fit_drift,
    fit_with_choice,
)
from hydrolab.calibration.envelope import SensorRanges, require_in_envelope
from hydrolab.calibration.fits import ErrorReport, error_report
from hydrolab.calibration.uncertainty import PredictedError, predicted_error
from hydrolab.errors import ParameterError
from hydrolab.io.atical import AXES, CalFile
from hydrolab.io.calsession import CalibrationSession

__all__ = ["RecalibrationSettings", "RecalibrationResult", "recalibrate", "ridge_update",
           "element_sensitivity", "gravity_loads", "gravity_orientations", "trust_region_step",
           "increments", "STANDARD_GRAVITY"]

#: Standard gravity (m/s²).
STANDARD_GRAVITY = 9.80665


@dataclasses.dataclass(frozen=True)
class RecalibrationSettings:
    """Settings of :func:`recalibrate` (docs/model.md §9.5).

    Attributes
    ----------
    step_pct : float
        CCD: the multiplicative correction (in %) of coded level 1 (docs/model.md §9.5 suggests ±2
        %).
    alpha : {"rotatable", "face", "orthogonal"}
        CCD axial distance.
    max_factors_per_row : int
        CCD: at most this many elements per axis row (1–6).
    selection_rtol : float
        CCD: an element is not selected when its pivoted-QR diagonal is below this fraction of
        the first (it would be nearly collinear with those already chosen).
    min_relative_sensitivity : float
        CCD: elements whose sensitivity (Fig. 29) is below this fraction of the row's largest
        are never factors.
    max_iterations : int
        CCD: flowchart-loop iterations per row.
    tol_step : float
        CCD: the loop stops when the move of the centre is below this (coded units).
    weighting : {"relative", "uniform"}
        Ridge: multiplicative-drift prior (default) or the plain docs/model.md formula with ``lam``.
    lam : float or None
        Ridge, uniform weighting: λ (V²). Default ``1e-3·trace(ΔV·ΔVᵀ)/6``.
    drift_prior_pct : float
        Ridge, relative weighting: prior standard deviation of each element's drift (%).
    noise_std : float
        Gauge noise (V) assumed by the relative ridge.
    load_std_pct_fs : float
        Uncertainty of the applied standard loads (% FS) assumed by the relative ridge.
    """

    step_pct: float = 2.0
    alpha: str = "rotatable"
    max_factors_per_row: int = 6
    selection_rtol: float = 0.05
    min_relative_sensitivity: float = 0.1
    max_iterations: int = 20
    tol_step: float = 1e-8
    weighting: str = "relative"
    lam: float | None = None
    drift_prior_pct: float = 3.0
    noise_std: float = 1e-3
    load_std_pct_fs: float = 0.02

    def __post_init__(self):
        if not (math.isfinite(self.step_pct) and self.step_pct > 0):
            raise ParameterError(f"step_pct must be > 0, got {self.step_pct}")
        if self.alpha not in ("rotatable", "face", "orthogonal"):
            raise ParameterError(f"alpha must be 'rotatable', 'face' or 'orthogonal', got "
                                 f"{self.alpha!r}")
        if not (isinstance(self.max_factors_per_row, int) and 1 <= self.max_factors_per_row <= 6):
            raise ParameterError(f"max_factors_per_row must be an int in 1..6, got "
                                 f"{self.max_factors_per_row!r}")
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise ParameterError(f"max_iterations must be a positive int, got "
                                 f"{self.max_iterations!r}")
        if self.weighting not in ("relative", "uniform"):
            raise ParameterError(f"weighting must be 'relative' or 'uniform', got "
                                 f"{self.weighting!r}")
        if self.lam is not None and not (math.isfinite(self.lam) and self.lam >= 0):
            raise ParameterError(f"lam must be >= 0, got {self.lam}")
        for k in ("drift_prior_pct", "noise_std", "load_std_pct_fs", "selection_rtol",
                  "tol_step", "min_relative_sensitivity"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise ParameterError(f"{k} must be >= 0, got {v}")
        if self.drift_prior_pct == 0:
            raise ParameterError("drift_prior_pct must be > 0")


@dataclasses.dataclass(frozen=True)
class RecalibrationResult:
    """Result of :func:`recalibrate`.

    Attributes
    ----------
    matrix : numpy.ndarray, shape (6, 6)
        Final calibration matrix (Table 8), SI per volt.
    prior_matrix : numpy.ndarray, shape (6, 6)
        First (prior) matrix (Table 7).
    bias : numpy.ndarray, shape (6,)
        No-load voltages used or estimated (V).
    method : str
    n_loadings : int
        Loadings used (tare rows excluded).
    corrections : numpy.ndarray, shape (6, 6)
        Relative change ``C/C0 − 1`` (NaN where ``C0`` is 0).
    sensitivity : numpy.ndarray, shape (6, 6)
        Fig. 29: RMS change of axis i's output (% FS) on the recorded loadings per 1 % change of
        element (i, j).
    selected : numpy.ndarray of bool, shape (6, 6)
        CCD factors (all True for ridge).
    initial, final : ErrorReport
        Errors of the prior and final matrices on the recorded loadings.
    iterations : tuple of dict
        CCD flowchart log per row: ``row``, ``iteration``, ``nature``, ``interior``, ``accepted``,
        ``moved`` (coded units of ``step_pct``), ``width`` (region size), ``response``.
    surfaces : tuple of ResponseSurface
        The last response surface of each row (CCD).
    full_scale : numpy.ndarray, shape (6,)
    success : bool
    message : str
    """

    matrix: np.ndarray
    prior_matrix: np.ndarray
    bias: np.ndarray
    method: str
    n_loadings: int
    corrections: np.ndarray
    sensitivity: np.ndarray
    selected: np.ndarray
    initial: ErrorReport
    final: ErrorReport
    iterations: tuple = ()
    surfaces: tuple = ()
    full_scale: np.ndarray | None = None
    success: bool = True
    message: str = ""
    model: str | None = None
    choice: ModelChoice | None = None
    fit: DriftFit | None = None
    predicted: PredictedError | None = None

    def summary(self) -> str:
        lines = [f"re-calibration ({self.method}) from {self.n_loadings} loading(s): "
                 f"{self.message}",
                 "  error on the recorded loadings, % FS (RMS): prior "
                 + " ".join(f"{x:.3f}" for x in self.initial.rms_pct_fs)
                 + " -> final " + " ".join(f"{x:.3f}" for x in self.final.rms_pct_fs),
                 "  corrections (%):"]
        for a, row, sel in zip(AXES, self.corrections, self.selected, strict=True):
            lines.append(f"  {a}: " + " ".join(
                (f"{100 * x:+7.3f}" if np.isfinite(x) else "    nan") + ("*" if s else " ")
                for x, s in zip(row, sel, strict=True)))
        if self.method == "ccd":
            lines.append("  (* = element changed by the CCD factors)")
            steps = {}
            for d in self.iterations:
                steps[d["block"]] = d["iteration"]
            lines.append("  CCD loop steps per block: " + ", ".join(f"{k} {v}"
                                                                   for k, v in steps.items()))
        if self.choice is not None:
            lines.append(f"  drift model chosen: {self.choice.reason}")
            lines.append("  leave-one-loading-out RMS error (% FS): " + "; ".join(
                f"{m} {v:.3g}" if isinstance(v, float) else f"{m} ({v})"
                for m, v in self.choice.scores.items()))
        elif self.model is not None:
            lines.append(f"  drift model: {self.model} (given)")
        if self.fit is not None and self.fit.scales_pct is not None:
            names = {"gain": "gauge gains", "element": "elements", "offset": "load offsets"}
            lines.append("  drift scales inferred from the session: " + ", ".join(
                f"{names.get(g, g)} {v:.3g} " + ("% FS" if g == "offset" else "%")
                for g, v in self.fit.scales_pct.items() if not g.endswith("_map")))
        if self.predicted is not None:
            lines.append("  " + self.predicted.summary())
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"method": self.method, "n_loadings": self.n_loadings,
                "matrix": self.matrix.tolist(), "prior_matrix": self.prior_matrix.tolist(),
                "bias": self.bias.tolist(), "sensitivity": self.sensitivity.tolist(),
                "selected": self.selected.tolist(), "message": self.message,
                "final_rms_pct_fs": self.final.rms_pct_fs.tolist(),
                "model": self.model,
                "model_choice": None if self.choice is None else {
                    "model": self.choice.model, "reason": self.choice.reason,
                    "cv_rms_pct_fs": self.choice.scores},
                "matrix_std": None if self.fit is None else self.fit.matrix_std.tolist(),
                "matrix_cov": None if self.fit is None else self.fit.matrix_cov.tolist(),
                "noise_scale": None if self.fit is None else self.fit.sigma2,
                "drift_scales_pct": None if self.fit is None else self.fit.scales_pct,
                "ccd_steps": len(self.iterations), "converged": bool(self.success),
                "predicted_95": None if self.predicted is None else self.predicted.to_dict()}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1)


def increments(session: CalibrationSession):
    """Load and voltage increments ``(ΔU, ΔV, bias, n)`` of a session, as columns (6, n).

    With tare rows: ``ΔV = V − mean(V_tare)`` over the loaded rows; without: centred rows (one
    loading is spent on the unknown bias, the bias is returned as None).
    """
    bias = session.bias()
    if bias is not None:
        ld = session.loaded()
        if ld.n_rows == 0:
            raise ParameterError("session has only tare rows; apply at least one loading")
        return ld.loads.T.copy(), (ld.voltages - bias).T, bias, ld.n_rows
    if session.n_rows < 2:
        raise ParameterError("without tare rows at least two loadings are needed (the bias is "
                             "unknown)")
    U, V = session.loads, session.voltages
    return (U - U.mean(0)).T, (V - V.mean(0)).T, None, session.n_rows


def _prior_matrix(prior):
    if isinstance(prior, CalFile):
        return prior.matrix_si, prior.full_scale_si
    C = np.asarray(prior, float)
    if C.shape != (6, 6) or not np.all(np.isfinite(C)):
        raise ParameterError(f"prior must be a CalFile or a finite 6×6 matrix, got shape "
                             f"{C.shape}")
    return C, None


def element_sensitivity(matrix, dV, full_scale) -> np.ndarray:
    """Sensitivity of the matrix elements (Fig. 29).

    ``S_ij = RMS_k(c_ij·ΔV_jk) / FS_i`` in % FS per 1 % change of ``c_ij``: how much the output
    of axis i on the recorded loadings moves when element (i, j) changes by 1 %.

    Parameters
    ----------
    matrix : array_like, shape (6, 6)
    dV : array_like, shape (6, n)
        Voltage increments of the loadings.
    full_scale : array_like, shape (6,)
    """
    C = np.asarray(matrix, float)
    dV = np.asarray(dV, float)
    rms = np.sqrt(np.mean(dV ** 2, axis=1))
    return np.abs(C) * rms[None, :] / np.asarray(full_scale, float)[:, None]


def ridge_update(C0, dU, dV, *, lam=None, weighting="relative", full_scale=None,
                 drift_prior_pct=3.0, noise_std=1e-3, load_std_pct_fs=0.02) -> np.ndarray:
    """Regularised update of a calibration matrix toward the prior (docs/model.md §9.5 baseline).

    ``weighting="uniform"``: ``Ĉ = (ΔU·ΔVᵀ + λ·C0)(ΔV·ΔVᵀ + λ·I)⁻¹`` exactly (docs/model.md §9.4).
    ``weighting="relative"``: row by row, the posterior mean under ``c_ij ~ N(c0_ij,
    (σ_d·c0_ij)²)`` and load noise ``s_i² = σ_v²·‖c0_i‖² + (load_std·FS_i)²`` [INFERRED]:
    ``c_i = (ΔU_i·ΔVᵀ/s_i² + c0_i·W_i)(ΔV·ΔVᵀ/s_i² + W_i)⁻¹``, ``W_i = diag(1/(σ_d·c0_ij)²)``.

    Parameters
    ----------
    C0 : array_like, shape (6, 6)
    dU, dV : array_like, shape (6, n)
        Load and voltage increments (columns are loadings).
    lam : float, optional
        λ for the uniform form; default ``1e-3·trace(ΔV·ΔVᵀ)/6``.
    weighting : {"relative", "uniform"}
    full_scale : array_like, shape (6,)
        Needed by the relative form.
    drift_prior_pct, noise_std, load_std_pct_fs : float
        Relative form: prior drift (%), gauge noise (V), load uncertainty (% FS).
    """
    C0 = np.asarray(C0, float)
    dU = np.asarray(dU, float)
    dV = np.asarray(dV, float)
    G = dV @ dV.T
    if weighting == "uniform":
        if lam is None:
            lam = 1e-3 * np.trace(G) / 6
        return np.linalg.solve((G + lam * np.eye(6)).T, (dU @ dV.T + lam * C0).T).T
    if weighting != "relative":
        raise ParameterError(f"weighting must be 'relative' or 'uniform', got {weighting!r}")
    if full_scale is None:
        raise ParameterError("the relative ridge needs full_scale")
    fs = np.asarray(full_scale, float)
    sd = drift_prior_pct / 100.0
    C = np.empty_like(C0)
    for i in range(6):
        s2 = noise_std ** 2 * float(C0[i] @ C0[i]) + (load_std_pct_fs / 100 * fs[i]) ** 2
        s2 = max(s2, 1e-300)
        var = (sd * C0[i]) ** 2 + (1e-9 * np.max(np.abs(C0[i]))) ** 2
        W = np.diag(1.0 / var)
        lhs = G / s2 + W
        rhs = dU[i] @ dV.T / s2 + C0[i] @ W
        C[i] = np.linalg.solve(lhs.T, rhs)
    return C


def drift_problem(prior, session: CalibrationSession, *, ranges: SensorRanges | None = None,
                  settings: RecalibrationSettings | None = None) -> DriftProblem:
    """The linear drift problem (:class:`~hydrolab.calibration.drift.DriftProblem`) of a session.

    With tare rows the bias is their mean and ``ΔV = V − bias``; without, raw voltages and a
    free load offset (see :mod:`~hydrolab.calibration.drift`).
    """
    st = settings or RecalibrationSettings()
    C0, fs_prior = _prior_matrix(prior)
    if ranges is not None:
        fs = ranges.vector
    elif fs_prior is not None:
        fs = fs_prior
    else:
        fs = np.max(np.abs(session.loads), axis=0)
        fs = np.where(fs > 0, fs, 1.0)
    bias = session.bias()
    if bias is not None:
        ld = session.loaded()
        if ld.n_rows == 0:
            raise ParameterError("session has only tare rows; apply at least one loading")
        U, dV = ld.loads, ld.voltages - bias
    else:
        if session.n_rows < 2:
            raise ParameterError("without tare rows at least two loadings are needed (the bias "
                                 "is unknown)")
        U, dV = session.loads, session.voltages
    return DriftProblem(C0=C0, U=np.array(U, float), dV=np.array(dV, float),
                        tare=bias is not None, full_scale=np.asarray(fs, float),
                        noise_std=st.noise_std, load_std_pct_fs=st.load_std_pct_fs,
                        drift_prior_pct=st.drift_prior_pct, bias=bias)


def prior_problem(prior, ranges: SensorRanges | None = None,
                  settings: RecalibrationSettings | None = None, *,
                  tare: bool = True) -> DriftProblem:
    """A drift problem with no loadings yet: the start of a sequential design.

    ``tare=False`` when no no-load reading will be possible (gravity loadings with the tool
    attached): the design then marginalises the unknown offset.
    """
    st = settings or RecalibrationSettings()
    C0, fs_prior = _prior_matrix(prior)
    fs = ranges.vector if ranges is not None else fs_prior
    if fs is None:
        raise ParameterError("a prior matrix without full scale needs ranges")
    return DriftProblem(C0=C0, U=np.zeros((0, 6)), dV=np.zeros((0, 6)), tare=tare,
                        full_scale=np.asarray(fs, float), noise_std=st.noise_std,
                        load_std_pct_fs=st.load_std_pct_fs, drift_prior_pct=st.drift_prior_pct,
                        bias=np.zeros(6))


#: Models whose prediction is made under the hierarchical reference (they are nested in it or
#: in its element part); a fit with gauge offsets or in the ``full`` model predicts from its own
#: covariance (the reference carries neither a post-tare gauge shift nor additive elements).
_REFERENCED = ("axis-gain", "gauge-gain", "element")


def _reference_fit(pr: DriftProblem, fit: DriftFit, choice: ModelChoice | None):
    """The hierarchical posterior the predicted error is drawn from (see
    :mod:`~hydrolab.calibration.uncertainty`), with the same cross-validated noise floor."""
    if fit.model in HIERARCHICAL:
        return None
    if fit.model not in _REFERENCED:
        return None
    ref = fit_drift(pr, HIERARCHICAL[0])
    z = 1.0 if choice is None else choice.noise_scale.get(HIERARCHICAL[0], 1.0)
    if z > ref.sigma2:
        ref = dataclasses.replace(ref, cov=ref.cov * (z / ref.sigma2), sigma2=z)
    return ref


def recalibrate(prior, session: CalibrationSession, method: str = "auto", *,
                model: str = "auto", ranges: SensorRanges | None = None,
                settings: RecalibrationSettings | None = None,
                candidates=DRIFT_MODELS, selection: str = "evidence",
                predict: bool = True) -> RecalibrationResult:
    """Correct a prior calibration matrix with a few in-place loadings (Fig. 21; Tables 7–8).

    Parameters
    ----------
    prior : CalFile or array_like, shape (6, 6)
        First matrix ``C0`` (factory or last calibration), SI per volt.
    session : CalibrationSession
        Known loadings and recorded voltages, with tare rows or, without them, at least two
        loadings.
    method : {"auto", "ls", "ccd", "ridge"}
        ``"auto"`` (default) and ``"ls"``: weighted least squares in the drift model;
        ``"ccd"``: the thesis's CCD response-surface loop over the drift model's unknowns,
        iterated to convergence (:mod:`~hydrolab.calibration.ccd_drift`); ``"ridge"``: the
        regularised update of :func:`ridge_update` (ignores ``model``).
    model : str
        A drift model of :data:`~hydrolab.calibration.drift.DRIFT_MODELS`, or ``"auto"``
        (default): chosen from the session among ``candidates``
        (:func:`~hydrolab.calibration.drift.choose_model`); the choice and its reason are in
        the result.
    ranges : SensorRanges, optional
        Full scale for % FS and the envelope; default the prior file's ``max`` or the session's
        peak load.
    settings : RecalibrationSettings, optional
    candidates : sequence of str
        Models ``model="auto"`` chooses from.
    selection : {"evidence", "cv"}
        How ``model="auto"`` chooses: Bayesian evidence (default) or leave-one-loading-out
        cross-validation.
    predict : bool
        Compute the predicted 95 % error over the envelope (:mod:`.uncertainty`).

    Returns
    -------
    RecalibrationResult

    Raises
    ------
    ParameterError
        Unknown method or model, or a session without usable loadings.
    UnderdeterminedError
        Fewer (or more collinear) loadings than the requested model needs.

    References
    ----------
    Roozbahani (2015) §5.6, §6.2.3 (titles); docs/model.md §9.5; Hoerl (1959) ridge analysis.
    """
    st = settings or RecalibrationSettings()
    if method not in ("auto", "ls", "ccd", "ridge"):
        raise ParameterError(f"method must be 'auto', 'ls', 'ccd' or 'ridge', got {method!r}")
    if model != "auto" and model not in DRIFT_MODELS:
        raise ParameterError(f"model must be 'auto' or one of {', '.join(DRIFT_MODELS)}, got "
                             f"{model!r}")
    pr = drift_problem(prior, session, ranges=ranges, settings=st)
    C0, fs = pr.C0, pr.full_scale
    dU, dV, bias, n = increments(session)
    sens = element_sensitivity(C0, dV, fs)
    log, surfaces, choice, fit, converged = (), (), None, None, True
    chosen = None
    if method == "ridge":
        C = ridge_update(C0, dU, dV, lam=st.lam, weighting=st.weighting, full_scale=fs,
                         drift_prior_pct=st.drift_prior_pct, noise_std=st.noise_std,
                         load_std_pct_fs=st.load_std_pct_fs)
        selected = np.ones((6, 6), bool)
    else:
        if model == "auto":
            choice = choose_model(pr, candidates, selection=selection)
            chosen = choice.model
        else:
            chosen = model
        if method == "ccd":
            fit, log, surfaces, converged = ccd_drift_fit(
                pr, chosen, step_pct=st.step_pct, alpha=st.alpha,
                max_iterations=st.max_iterations, tol_step=st.tol_step)
        elif choice is not None:
            fit = fit_with_choice(pr, choice)
        else:
            fit = fit_drift(pr, chosen)
        if method == "ccd" and choice is not None:
            z = choice.noise_scale.get(chosen, 1.0)
            if z > fit.sigma2:
                fit = dataclasses.replace(fit, cov=fit.cov * (z / fit.sigma2), sigma2=z)
        C = fit.matrix
        selected = np.abs(C - C0) > 0
    if bias is None:
        V, U = session.voltages, session.loads
        bias = V.mean(0) - np.linalg.solve(C, U.mean(0))
    rs = SensorRanges.from_vector(fs)
    initial = error_report(C0, session, bias=bias, ranges=rs)
    final = error_report(C, session, bias=bias, ranges=rs)
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = np.where(C0 != 0, C / C0 - 1, np.nan)
    pred = None
    if predict and fit is not None:
        pred = predicted_error(fit, rs, noise_std=st.noise_std, seed=0,
                               reference=_reference_fit(pr, fit, choice))
    msg = (f"worst recorded-load error {initial.worst_pct_fs:.3g} -> {final.worst_pct_fs:.3g} "
           f"% FS")
    if chosen is not None:
        msg += f"; drift model {chosen}" + (f" ({choice.reason})" if choice else " (given)")
    if method == "ccd":
        msg += (f"; CCD loop {len(log)} step(s), "
                + ("converged" if converged else "NOT converged"))
    if pred is not None:
        msg += f"; predicted 95 % worst-axis error {pred.worst_axis:.3g} % FS"
    return RecalibrationResult(matrix=C, prior_matrix=C0, bias=np.asarray(bias, float),
                               method=method, n_loadings=n, corrections=corr, sensitivity=sens,
                               selected=selected, initial=initial, final=final, iterations=log,
                               surfaces=surfaces, full_scale=fs, success=converged, message=msg,
                               model=chosen, choice=choice, fit=fit, predicted=pred)


# ------------------------------------------------------------------------------------------------
def gravity_orientations(n: int) -> np.ndarray:
    """``n`` sensor orientations (rotation matrices sensor→world) for gravity loadings.

    The sequence points gravity along −z, +x, +y, −x, −y, +z of the sensor, then along the
    eight diagonals; it is deterministic so in-situ procedures are repeatable.

    Returns
    -------
    numpy.ndarray, shape (n, 3, 3)
    """
    if not (isinstance(n, int | np.integer) and 1 <= n <= 14):
        raise ParameterError(f"n must be an int in 1..14, got {n!r}")
    dirs = [(0, 0, -1), (1, 0, 0), (0, 1, 0), (-1, 0, 0), (0, -1, 0), (0, 0, 1)]
    dirs += [(sx, sy, sz) for sx in (1, -1) for sy in (1, -1) for sz in (-1, 1)]
    out = []
    for d in dirs[:n]:
        g = np.array(d, float) / np.linalg.norm(d)     # gravity direction in the sensor frame
        # R maps sensor to world; world gravity (0, 0, -1) seen in the sensor frame is R^T·ez(-)
        z = -g                                          # world z axis expressed in sensor frame
        a = np.array([1.0, 0, 0]) if abs(z[0]) < 0.9 else np.array([0, 1.0, 0])
        x = a - (a @ z) * z
        x /= np.linalg.norm(x)
        y = np.cross(z, x)
        out.append(np.vstack([x, y, z]))               # rows: world axes in the sensor frame
    return np.array(out)


def gravity_loads(payloads, orientations, *, g: float = STANDARD_GRAVITY,
                  ranges: SensorRanges | None = None) -> np.ndarray:
    """Loads from known tool masses held in several orientations (in-situ gravity loadings).

    Parameters
    ----------
    payloads : sequence of (mass_kg, (rx, ry, rz))
        Tool masses and their centres of mass in the sensor frame (m).
    orientations : array_like, shape (n, 3, 3)
        Rotation matrices sensor→world (e.g. :func:`gravity_orientations`).
    g : float
        Gravity (m/s²).
    ranges : SensorRanges, optional
        If given, every load must be inside the compound envelope.

    Returns
    -------
    numpy.ndarray, shape (len(payloads)·n, 6)
        ``F = Rᵀ·(0, 0, −m·g)``, ``T = r × F`` per payload and orientation (payload-major).
        One payload spans 3 load directions, two span 5, three with non-collinear centres of
        mass span 6.
    """
    R = np.asarray(orientations, float)
    if R.ndim != 3 or R.shape[1:] != (3, 3):
        raise ParameterError(f"orientations must have shape (n, 3, 3), got {R.shape}")
    rows = []
    for item in payloads:
        mass, com = item
        if not (math.isfinite(mass) and mass > 0):
            raise ParameterError(f"payload mass must be > 0 kg, got {mass}")
        r = np.asarray(com, float)
        if r.shape != (3,):
            raise ParameterError(f"centre of mass must have 3 components, got {r.shape}")
        for Rk in R:
            F = Rk.T @ np.array([0.0, 0.0, -mass * g])
            rows.append(np.concatenate([F, np.cross(r, F)]))
    U = np.array(rows)
    if ranges is not None:
        require_in_envelope(U, ranges, what="gravity load")
    return U

