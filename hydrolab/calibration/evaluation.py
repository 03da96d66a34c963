"""How many loadings each calibration method needs — the measurement behind Table 9 and Table 11
(docs/model.md §9.5–9.6, §10.3; issue 5 item 6).

For each of ``n_sensors`` synthetic Omega160 sensors whose true matrix drifted by a random 1–5 %
away from the prior (factory) matrix, every method calibrates from the first ``n`` loadings of a
standard sequence (:func:`~hydrolab.calibration.designs.standard_loadings`, one tare row first)
and is scored on an *independent* validation set (random combined loads inside the envelope,
another noise stream): the largest |error| per axis in % FS. The loadings a method needs is the
smallest ``n`` that brings every axis within ``tol_pct_fs``.

Methods: ``auto``, ``ccd`` and ``ridge`` (online, from the prior, n = 1..``max_online``;
``auto`` is :func:`~hydrolab.calibration.recalibrate.recalibrate`'s default, weighted least
squares in the drift model it chooses), ``traditional`` (combined-load regression without a
prior on the same standard sequence, n = 7..``max_traditional``: seven coefficients per axis
need at least seven loadings plus the tare) and ``axes`` — the traditional calibration as
laboratories do it, one axis at a time with several load levels, loaded and unloaded
(:mod:`~hydrolab.calibration.axes_protocol`), over the protocols of ``axes_sweep`` (6 to 60
loadings); its sessions are drawn from a stream spawned from ``seed``, so adding it leaves the
other methods' numbers unchanged.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hydrolab._rng import as_generator
from hydrolab.calibration.axes_protocol import SWEEP, axes_protocol, axes_protocol_loadings
from hydrolab.calibration.designs import random_design, scale_into_envelope, standard_loadings
from hydrolab.calibration.drift import UnderdeterminedError
from hydrolab.calibration.fits import error_report, fit_traditional
from hydrolab.calibration.recalibrate import RecalibrationSettings, recalibrate
from hydrolab.calibration.sensor import SensorModel, drifted, synthetic_omega160
from hydrolab.errors import ParameterError

__all__ = ["EvaluationSettings", "EvaluationResult", "evaluate_methods", "table11"]

ONLINE_METHODS = ("auto", "ccd", "ridge")
METHODS = ONLINE_METHODS + ("traditional", "axes")


@dataclasses.dataclass(frozen=True)
class EvaluationSettings:
    """Settings of :func:`evaluate_methods`.

    Attributes
    ----------
    n_sensors : int
        Number of drifted sensors (20 in the benchmark).
    drift_pct : tuple of 2 float
        Range of the drift size, drawn uniformly per sensor (%).
    drift_mode : {"element", "gauge", "mixed"}
        See :func:`~hydrolab.calibration.sensor.drift_matrix`.
    tol_pct_fs : float
        Acceptance: every axis's max |error| on the validation set ≤ this (% FS).
    max_online, max_traditional : int
        Largest number of loadings tried.
    n_validation : int
        Size of the independent validation set.
    load_error_pct_fs : float
        Uncertainty of each applied standard load component (% FS), see
        :meth:`~hydrolab.calibration.sensor.SensorModel.session`.
    noise_std : float
        Gauge noise (V).
    calibration : str
        Omega160 range set.
    fill : float
        Fraction of the compound envelope the standard loadings use.
    axes_sweep : tuple of (signs, levels, unload)
        The one-axis-at-a-time protocols tried for ``axes``
        (:data:`~hydrolab.calibration.axes_protocol.SWEEP`); must be in increasing order of
        loadings.
    axes_fill : float
        Top load level of ``axes`` as a fraction of each single-axis range.
    """

    n_sensors: int = 20
    drift_pct: tuple = (1.0, 5.0)
    drift_mode: str = "element"
    tol_pct_fs: float = 1.0
    max_online: int = 6
    max_traditional: int = 30
    n_validation: int = 60
    load_error_pct_fs: float = 0.1
    noise_std: float = 1e-3
    calibration: str = "SI-1500-240"
    fill: float = 0.8
    axes_sweep: tuple = SWEEP
    axes_fill: float = 0.9

    def __post_init__(self):
        if not (isinstance(self.n_sensors, int) and self.n_sensors >= 1):
            raise ParameterError(f"n_sensors must be a positive int, got {self.n_sensors!r}")
        lo, hi = self.drift_pct
        if not (0 <= lo <= hi):
            raise ParameterError(f"drift_pct must be (lo, hi) with 0 <= lo <= hi, got "
                                 f"{self.drift_pct}")
        if not (isinstance(self.max_online, int) and 1 <= self.max_online <= 12):
            raise ParameterError(f"max_online must be in 1..12, got {self.max_online!r}")
        if not (isinstance(self.max_traditional, int) and self.max_traditional >= 7):
            raise ParameterError(f"max_traditional must be >= 7, got {self.max_traditional!r}")
        n_ax = [axes_protocol_loadings(lv, signs=sg, unload=u) for sg, lv, u in self.axes_sweep]
        if not n_ax or any(b <= a for a, b in zip(n_ax, n_ax[1:], strict=False)):
            raise ParameterError(f"axes_sweep must be non-empty and strictly increasing in "
                                 f"loadings, got {self.axes_sweep} ({n_ax} loadings)")
        if not self.tol_pct_fs > 0:
            raise ParameterError(f"tol_pct_fs must be > 0, got {self.tol_pct_fs}")


@dataclasses.dataclass(frozen=True)
class EvaluationResult:
    """Per-sensor errors of every method against the number of loadings.

    Attributes
    ----------
    settings : EvaluationSettings
    drift_pct : numpy.ndarray, shape (n_sensors,)
    prior_error : numpy.ndarray, shape (n_sensors, 6)
        Max |error| per axis of the prior matrix on the validation set (% FS).
    loadings : dict
        Method -> tried numbers of loadings (1-D int array).
    errors : dict
        Method -> array (n_sensors, len(loadings), 6): max |error| per axis (% FS).
    """

    settings: EvaluationSettings
    drift_pct: np.ndarray
    prior_error: np.ndarray
    loadings: dict
    errors: dict

    def needed(self, method: str) -> np.ndarray:
        """Loadings ``method`` needs per sensor (NaN where none of the tried numbers suffices).

        For the online methods 0 means the prior matrix was already within tolerance (no
        re-calibration needed); the traditional fit has no prior and always needs loadings.
        """
        tol = self.settings.tol_pct_fs
        ok = np.all(self.errors[method] <= tol, axis=2)
        out = np.full(ok.shape[0], np.nan)
        prior_ok = np.all(self.prior_error <= tol, axis=1)
        for s in range(ok.shape[0]):
            if method in ONLINE_METHODS and prior_ok[s]:
                out[s] = 0
                continue
            idx = np.flatnonzero(ok[s])
            if idx.size:
                out[s] = self.loadings[method][idx[0]]
        return out

    def final_error(self, method: str) -> np.ndarray:
        """Worst-axis error (% FS) at the loadings needed (at the largest tried if never met)."""
        need = self.needed(method)
        L = self.loadings[method]
        out = np.empty(need.size)
        for s, n in enumerate(need):
            if n == 0:
                out[s] = self.prior_error[s].max()
                continue
            j = int(np.flatnonzero(L == n)[0]) if np.isfinite(n) else L.size - 1
            out[s] = self.errors[method][s, j].max()
        return out

    def accuracy_vs_loadings(self, method: str):
        """(loadings, median and max over sensors of the worst-axis error, % FS)."""
        w = self.errors[method].max(axis=2)
        return self.loadings[method], np.median(w, axis=0), np.max(w, axis=0)

    def table9(self) -> str:
        """Table 9, "Number of necessary loadings in each calibration cycle", as measured."""
        st = self.settings
        lines = [f"Table 9 (measured): loadings needed to bring every axis within "
                 f"{st.tol_pct_fs:g} % FS (max |error| on {st.n_validation} validation loads); "
                 f"{st.n_sensors} sensors drifted {st.drift_pct[0]:g}-{st.drift_pct[1]:g} % "
                 f"({st.drift_mode}), load uncertainty {st.load_error_pct_fs:g} % FS, noise "
                 f"{st.noise_std * 1e3:g} mV",
                 f"  {'method':<12} {'tried':>7} {'met':>6} {'min':>5} {'median':>7} {'max':>5}"
                 f" {'final err med/max %FS':>22}"]
        for m in METHODS:
            if m not in self.errors:
                continue
            need = self.needed(m)
            met = np.isfinite(need)
            L = self.loadings[m]
            fe = self.final_error(m)

            def f(x):
                return "-" if not np.isfinite(x) else f"{x:g}"
            lines.append(
                f"  {m:<12} {f'{L[0]}-{L[-1]}':>7} {f'{met.sum()}/{met.size}':>6} "
                f"{f(np.nanmin(need)) if met.any() else '-':>5} "
                f"{f(np.nanmedian(need)) if met.any() else '-':>7} "
                f"{f(np.nanmax(need)) if met.any() else '-':>5} "
                f"{np.median(fe):10.3f} / {np.max(fe):.3f}")
        lines.append("  prior (no re-calibration): worst-axis error median "
                     f"{np.median(self.prior_error.max(1)):.3f}, max "
                     f"{np.max(self.prior_error.max(1)):.3f} % FS")
        return "\n".join(lines)

    def needed_range(self, method: str) -> tuple:
        """(min, median, max) of the loadings ``method`` needs over the sensors that met the
        tolerance, and how many met it: ``(lo, med, hi, n_met, n_sensors)``; NaNs if none."""
        need = self.needed(method)
        met = need[np.isfinite(need)]
        if met.size == 0:
            return (np.nan, np.nan, np.nan, 0, need.size)
        return (float(met.min()), float(np.median(met)), float(met.max()), int(met.size),
                need.size)

    def table9_rows(self):
        """Table 9 as (header, rows): per method the loadings tried, how many sensors met the
        tolerance, min/median/max loadings needed and the final worst-axis error (% FS)."""
        header = ["method", "loadings tried", "sensors within tol.", "min", "median", "max",
                  "final error median / max (% FS)"]
        rows = []
        for m in METHODS:
            if m not in self.errors:
                continue
            lo, med, hi, k, n = self.needed_range(m)
            L = self.loadings[m]
            fe = self.final_error(m)
            tried = ", ".join(str(int(x)) for x in L) if m == "axes" else f"{L[0]}–{L[-1]}"

            def f(x):
                return "–" if not np.isfinite(x) else f"{x:g}"
            rows.append([m, tried, f"{k}/{n}", f(lo), f(med), f(hi),
                         f"{np.median(fe):.3f} / {np.max(fe):.3f}"])
        return header, rows

    def accuracy_table(self, method: str = "traditional") -> str:
        """Worst-axis error (median / max over sensors) against the number of loadings."""
        L, med, mx = self.accuracy_vs_loadings(method)
        lines = [f"{method}: worst-axis validation error vs number of loadings (% FS)",
                 "  loadings  median     max"]
        lines += [f"  {n:8d} {a:8.3f} {b:8.3f}" for n, a, b in zip(L, med, mx, strict=True)]
        return "\n".join(lines)

    def summary(self) -> str:
        return self.table9()


def evaluate_methods(settings: EvaluationSettings | None = None, *, seed=0,
                     methods=("ccd", "ridge", "traditional"), progress=None) -> EvaluationResult:
    """Measure the loadings each method needs on drifted synthetic sensors (Table 9).

    Parameters
    ----------
    settings : EvaluationSettings, optional
    seed : int or Generator
        One stream for the sensors, drifts, validation sets and noise.
    methods : sequence of str
        Any of ``"auto"``, ``"ccd"``, ``"ridge"``, ``"traditional"``, ``"axes"``. An online
        method given too few loadings for its drift model (``UnderdeterminedError``) scores
        ``inf`` at that number.
    progress : callable, optional
        Called with the index of each finished sensor.

    Returns
    -------
    EvaluationResult
    """
    st = settings or EvaluationSettings()
    unknown = set(methods) - set(METHODS)
    if unknown:
        raise ParameterError(f"unknown method(s) {sorted(unknown)}")
    rng = as_generator(seed)
    aux = rng.spawn(1)[0]      # the axes sessions' stream: leaves rng's sequence as before
    rs = RecalibrationSettings(noise_std=st.noise_std,
                               load_std_pct_fs=max(st.load_error_pct_fs, 1e-3),
                               drift_prior_pct=max(st.drift_pct[1] * 0.6, 0.5))
    n_max = max(st.max_online, st.max_traditional)
    L_online = np.arange(1, st.max_online + 1)
    L_trad = np.arange(7, st.max_traditional + 1)
    L_axes = np.array([axes_protocol_loadings(lv, signs=sg, unload=u)
                       for sg, lv, u in st.axes_sweep])
    L_of = {"traditional": L_trad, "axes": L_axes}
    errors = {m: [] for m in methods}
    drift = []
    prior_err = []
    for s in range(st.n_sensors):
        base: SensorModel = synthetic_omega160(st.calibration, seed=rng, noise_std=st.noise_std)
        pct = float(rng.uniform(*st.drift_pct))
        true = drifted(base, pct, mode=st.drift_mode, seed=rng)
        drift.append(pct)
        val_loads = scale_into_envelope(random_design(st.n_validation, seed=rng),
                                        base.ranges, fill=0.95).physical
        val = true.session(val_loads, seed=rng)
        loads = standard_loadings(n_max, base.ranges, fill=st.fill, seed=rng)
        cal = true.session(loads, seed=rng, load_error_pct_fs=st.load_error_pct_fs)
        prior_err.append(error_report(base.matrix, val, ranges=base.ranges).max_pct_fs)
        for m in methods:
            row = []
            if m == "axes":
                for sg, lv, u in st.axes_sweep:
                    loads, ids = axes_protocol(lv, base.ranges, signs=sg, unload=u,
                                               fill=st.axes_fill)
                    ses = true.session(loads, seed=aux, run_ids=ids,
                                       load_error_pct_fs=st.load_error_pct_fs)
                    C = fit_traditional(ses, ranges=base.ranges).matrix
                    row.append(error_report(C, val, ranges=base.ranges).max_pct_fs)
                errors[m].append(row)
                continue
            for n in L_of.get(m, L_online):
                sub = cal.first_loadings(int(n))
                if m == "traditional":
                    C = fit_traditional(sub, ranges=base.ranges).matrix
                else:
                    try:
                        C = recalibrate(base.matrix, sub, m, ranges=base.ranges,
                                        settings=rs).matrix
                    except UnderdeterminedError:
                        row.append(np.full(6, np.inf))
                        continue
                row.append(error_report(C, val, ranges=base.ranges).max_pct_fs)
            errors[m].append(row)
        if progress is not None:
            progress(s)
    loadings = {m: L_of.get(m, L_online) for m in methods}
    return EvaluationResult(settings=st, drift_pct=np.array(drift),
                            prior_error=np.array(prior_err), loadings=loadings,
                            errors={m: np.array(v) for m, v in errors.items()})


def table11(result: EvaluationResult, online: str = "ridge",
            traditional: str = "traditional") -> str:
    """Table 11, proposed vs traditional methods; the loadings rows come from ``result``.

    ``traditional`` names the method of ``result`` that stands for the traditional calibration:
    ``"axes"`` (one axis at a time, as laboratories do it) or ``"traditional"`` (combined loads).

    The qualitative rows (dismantling, on-line capability) are the thesis's claims
    (docs/model.md §13, INFERRED row set); the numbers are measured.
    """
    def rng_txt(m):
        need = result.needed(m)
        met = need[np.isfinite(need)]
        if met.size == 0:
            return f"> {result.loadings[m][-1]}"
        lo, hi = int(met.min()), int(met.max())
        txt = f"{lo}" if lo == hi else f"{lo}-{hi}"
        if met.size < need.size:
            txt += f" ({need.size - met.size} not met)"
        return txt

    fe_on = result.final_error(online)
    fe_tr = result.final_error(traditional) if traditional in result.errors else None
    rows = [("dismantling / removal needed", "no (in place)", "yes"),
            ("loadings per cycle (measured)", rng_txt(online),
             rng_txt(traditional) if fe_tr is not None else "n/a"),
            ("prior matrix needed", "yes (factory or last)", "no"),
            ("on-line capability", "yes", "no"),
            ("final worst-axis error, median % FS", f"{np.median(fe_on):.3f}",
             f"{np.median(fe_tr):.3f}" if fe_tr is not None else "n/a")]
    w = max(len(r[0]) for r in rows)
    lines = [f"Table 11: proposed ({online}) vs traditional ({traditional}) calibration",
             f"  {'':<{w}}  {'proposed':<24} traditional"]
    lines += [f"  {a:<{w}}  {b:<24} {c}" for a, b, c in rows]
    return "\n".join(lines)

