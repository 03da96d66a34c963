"""Online (in-place) re-calibration from 2–6 loadings (SPEC §9.5, Reading B; Figs. 21, 29;
Tables 7–8).

``recalibrate(prior, session, method=...)`` corrects a prior (factory or last) calibration matrix
``C0`` with a few known loadings recorded in place:

``method="ccd"`` — the thesis's CCD-based experimental optimisation as reconstructed in SPEC §9.5
    (Reading B, INFERRED): the factors are multiplicative corrections ``c_ij ← c_ij·(1 + δ_ij)``
    of the matrix elements; the *sensitivity* of each element (Fig. 29) is the RMS change, in %
    FS, of its axis's output on the recorded loadings per 1 % change of the element; per axis
    row the most sensitive, mutually independent elements (column-pivoted QR; at most as many as
    there are loadings) become the CCD factors, coded ±1 = ±``step_pct``; every CCD run is a
    *computation* on the same recorded voltages (no extra loadings): the response is the mean
    squared error in (% FS)²; a second-order response surface is fitted (statsmodels formula OLS,
    :func:`~hydrolab.calibration.fits.fit_response_surface`), and its stationary point is taken
    when it is a minimum inside the design region, otherwise the region moves by a ridge-analysis
    step to its boundary and the loop repeats (the flowchart of Fig. 21). Rows are independent
    (an element of row i changes only axis i), so one CCD is run per axis.

    Note: the mean squared error is exactly quadratic in δ, so the fitted surface is exact and
    the loop ends in one step unless the minimum lies outside the region — the CCD is then a
    faithful but elaborate way to reach the least-squares correction in the selected subspace.

``method="ridge"`` — the regularised update toward the prior (baseline of SPEC §9.5):
    ``Ĉ = argmin ‖ΔU − C·ΔV‖² + λ‖C − C0‖²``, i.e. ``Ĉ = (ΔU·ΔVᵀ + λ·C0)(ΔV·ΔVᵀ + λ·I)⁻¹``
    with ``weighting="uniform"`` and a given ``lam`` (the SPEC formula); the default
    ``weighting="relative"`` is our improvement (INFERRED): each row is the posterior mean under
    a multiplicative drift prior ``c_ij ~ N(c0_ij, (σ_d·c0_ij)²)`` and load noise
    ``σ_v·‖c0_i‖`` (voltage noise through the row) plus ``load_std_pct_fs`` of FS, so λ is set by
    stated physical uncertainties instead of being tuned.

Bias: with tare rows (zero load) in the session, their mean voltage is the bias and every loaded
row is a loading; without tare rows (e.g. gravity loadings, where the tool is always attached)
loads and voltages are centred, which removes the unknown bias at the cost of one loading.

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
import scipy.linalg

from hydrolab.calibration.designs import CCDSettings, ccd
from hydrolab.calibration.envelope import SensorRanges, require_in_envelope
from hydrolab.calibration.fits import ErrorReport, error_report, fit_response_surface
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
    """Settings of :func:`recalibrate` (SPEC §9.5).

    Attributes
    ----------
    step_pct : float
        CCD: the multiplicative correction (in %) of coded level 1 (SPEC suggests ±2 %).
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
        Ridge: multiplicative-drift prior (default) or the plain SPEC formula with ``lam``.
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
            lines.append("  (* = CCD factor)")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"method": self.method, "n_loadings": self.n_loadings,
                "matrix": self.matrix.tolist(), "prior_matrix": self.prior_matrix.tolist(),
                "bias": self.bias.tolist(), "sensitivity": self.sensitivity.tolist(),
                "selected": self.selected.tolist(), "message": self.message,
                "final_rms_pct_fs": self.final.rms_pct_fs.tolist()}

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


def _select(A, m_max, rtol, min_rel):
    """Column-pivoted QR: up to m_max well-conditioned columns of A (n, 6), in order.

    Columns whose RMS is below ``min_rel`` of the largest are never candidates (Fig. 29: only
    influential elements become factors).
    """
    if not np.any(A):
        return []
    cn = np.sqrt(np.mean(A ** 2, axis=0))
    cand = np.flatnonzero(cn >= min_rel * cn.max())
    _, R, piv = scipy.linalg.qr(A[:, cand], mode="economic", pivoting=True)
    piv = cand[piv]
    d = np.abs(np.diag(R))
    keep = [int(piv[i]) for i in range(min(m_max, d.size)) if d[i] > rtol * d[0]]
    return keep


def _local_design(m, settings: CCDSettings | None):
    if m == 1:
        a = math.sqrt(2.0)
        return np.array([[-a], [-1.0], [0.0], [0.0], [1.0], [a]]), a
    d = ccd(settings)
    return d.coded, d.alpha


def _ccd_rows(C0, dU, dV, fs, st: RecalibrationSettings, n_eff):
    C = C0.copy()
    step = st.step_pct / 100.0
    selected = np.zeros((6, 6), bool)
    log = []
    surfaces = []
    m_max = min(st.max_factors_per_row, n_eff)
    for i in range(6):
        A_full = 100 * (C0[i][:, None] * dV).T / fs[i]      # (n, 6): error change per unit δ
        S = _select(A_full, m_max, st.selection_rtol, st.min_relative_sensitivity)
        if not S:
            continue
        selected[i, S] = True
        m = len(S)
        A = A_full[:, S] * step                                # per coded unit
        r0 = 100 * (C0[i] @ dV - dU[i]) / fs[i]

        def mse(X, A=A, r0=r0):
            R = r0[None, :] + np.atleast_2d(X) @ A.T
            return np.mean(R ** 2, axis=1)

        cset = None if m == 1 else CCDSettings(m, alpha=st.alpha, center=(1, 1))
        Xd, alpha = _local_design(m, cset)
        centre = np.zeros(m)
        width = 1.0          # coded units of the global grid per local coded unit
        rs = None
        for it in range(st.max_iterations):
            y = mse(centre + width * Xd)
            rs = fit_response_surface(Xd, y)
            if rs.nature == "minimum" and np.linalg.norm(rs.stationary_point) <= alpha:
                move = rs.stationary_point
                interior = True
            else:
                move, interior = trust_region_step(rs.b, rs.B, alpha)
            predicted = float(rs.predict(move)[0] - rs.predict(np.zeros(m))[0])
            new_centre = centre + width * move
            actual = float(mse(new_centre)[0] - mse(centre)[0])
            accepted = actual <= 0
            if accepted:
                centre = new_centre
            log.append({"row": AXES[i], "iteration": it + 1, "nature": rs.nature,
                        "interior": bool(interior), "accepted": bool(accepted),
                        "moved": float(width * np.linalg.norm(move)) if accepted else 0.0,
                        "width": width, "response": float(mse(centre)[0]),
                        "factors": [int(j) for j in S]})
            if accepted and (interior or width * np.linalg.norm(move) < st.tol_step):
                break
            # flowchart: the optimum lies beyond the region -> move there and widen it when the
            # surface predicted the gain well, narrow it when it did not
            ratio = actual / predicted if predicted < 0 else 0.0
            width = width * 2.0 if ratio > 0.75 else width * 0.5 if ratio < 0.25 else width
        surfaces.append(rs)
        C[i, S] = C0[i, S] * (1 + step * centre)
    return C, selected, tuple(log), tuple(surfaces)


def ridge_update(C0, dU, dV, *, lam=None, weighting="relative", full_scale=None,
                 drift_prior_pct=3.0, noise_std=1e-3, load_std_pct_fs=0.02) -> np.ndarray:
    """Regularised update of a calibration matrix toward the prior (SPEC §9.5 baseline).

    ``weighting="uniform"``: ``Ĉ = (ΔU·ΔVᵀ + λ·C0)(ΔV·ΔVᵀ + λ·I)⁻¹`` exactly (SPEC).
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


def recalibrate(prior, session: CalibrationSession, method: str = "ccd", *,
                ranges: SensorRanges | None = None,
                settings: RecalibrationSettings | None = None) -> RecalibrationResult:
    """Correct a prior calibration matrix with a few in-place loadings (SPEC §9.5, Fig. 21).

    Parameters
    ----------
    prior : CalFile or array_like, shape (6, 6)
        First matrix ``C0`` (factory or last calibration), SI per volt.
    session : CalibrationSession
        Known loadings and recorded voltages (2–6 loadings is the thesis's use; any number works),
        with tare rows or, without them, at least two loadings.
    method : {"ccd", "ridge"}
        See the module docstring.
    ranges : SensorRanges, optional
        Full scale for % FS; default the prior file's ``max`` or the session's peak load.
    settings : RecalibrationSettings, optional

    Returns
    -------
    RecalibrationResult

    Raises
    ------
    ParameterError
        Unknown method, or a session without usable loadings.

    References
    ----------
    Roozbahani (2015) §5.6, §6.2.3 (titles); SPEC §9.5 Reading B; Hoerl (1959) ridge analysis.
    """
    st = settings or RecalibrationSettings()
    if method not in ("ccd", "ridge"):
        raise ParameterError(f"method must be 'ccd' or 'ridge', got {method!r}")
    C0, fs_prior = _prior_matrix(prior)
    if ranges is not None:
        fs = ranges.vector
    elif fs_prior is not None:
        fs = fs_prior
    else:
        fs = np.max(np.abs(session.loads), axis=0)
        fs = np.where(fs > 0, fs, 1.0)
    dU, dV, bias, n = increments(session)
    n_eff = n if bias is not None else n - 1
    sens = element_sensitivity(C0, dV, fs)
    log, surfaces = (), ()
    if method == "ccd":
        C, selected, log, surfaces = _ccd_rows(C0, dU, dV, fs, st, n_eff)
    else:
        C = ridge_update(C0, dU, dV, lam=st.lam, weighting=st.weighting, full_scale=fs,
                         drift_prior_pct=st.drift_prior_pct, noise_std=st.noise_std,
                         load_std_pct_fs=st.load_std_pct_fs)
        selected = np.ones((6, 6), bool)
    if bias is None:
        V, U = session.voltages, session.loads
        bias = V.mean(0) - np.linalg.solve(C, U.mean(0))
    rs = SensorRanges.from_vector(fs)
    initial = error_report(C0, session, bias=bias, ranges=rs)
    final = error_report(C, session, bias=bias, ranges=rs)
    with np.errstate(divide="ignore", invalid="ignore"):
        corr = np.where(C0 != 0, C / C0 - 1, np.nan)
    msg = (f"worst recorded-load error {initial.worst_pct_fs:.3g} -> {final.worst_pct_fs:.3g} "
           f"% FS; {int(selected.sum())} element(s) adjusted")
    return RecalibrationResult(matrix=C, prior_matrix=C0, bias=np.asarray(bias, float),
                               method=method, n_loadings=n, corrections=corr, sensitivity=sens,
                               selected=selected, initial=initial, final=final, iterations=log,
                               surfaces=surfaces, full_scale=fs, success=True, message=msg)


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

