"""Figures of the F/T sensor calibration chapter (thesis Figs. 20, 26–30, 32–36; docs/model.md §13).

Each function takes result objects of :mod:`hydrolab.calibration` and returns a
:class:`matplotlib.figure.Figure`; nothing here computes calibration numerics.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from hydrolab.calibration.envelope import SensorRanges, compound_utilisation, envelope_boundary
from hydrolab.io.atical import AXES

__all__ = ["fig20_loading_graph", "fig26_raw_outputs", "fig27_noise_control",
           "fig29_sensitivity", "fig30_after_calibration", "fig32_dynamic_output",
           "fig33_dynamic_inputs", "fig34_dynamic_error", "fig35_repetition",
           "fig_accuracy_vs_loadings", "fig_matrices", "fig_real_sensors", "fig_table9_loadings"]


def fig20_loading_graph(ranges: SensorRanges, loads=None, *, title=None) -> Figure:
    """Complex loading graph (Fig. 20; with Omega160 ranges Fig. 28): the two compound envelopes
    of ATI's rule with the loads of a design drawn inside (docs/model.md §9.4)."""
    fig = Figure(figsize=(10, 4.2))
    axes = fig.subplots(1, 2)
    for ax, which, xl, yl in ((axes[0], "fxy-tz", "|Fxy| (N)", "Tz (N·m)"),
                              (axes[1], "fz-txy", "|Txy| (N·m)", "Fz (N)")):
        x, y = envelope_boundary(ranges, which)
        ax.fill(x, y, alpha=0.15, color="C0", label="allowed (≤ 105 %)")
        ax.plot(x, y, color="C0")
        x1, y1 = envelope_boundary(ranges, which, limit=1.0)
        ax.plot(x1, y1, ls="--", color="C0", lw=0.8, label="100 %")
        if loads is not None:
            U = np.atleast_2d(np.asarray(loads, float))
            if which == "fxy-tz":
                px, py = np.hypot(U[:, 0], U[:, 1]), U[:, 5]
            else:
                px, py = np.hypot(U[:, 3], U[:, 4]), U[:, 2]
            util = compound_utilisation(U, ranges)[:, 0 if which == "fxy-tz" else 1]
            sc = ax.scatter(px, py, c=util, s=14, cmap="viridis", vmin=0, vmax=1.05,
                            zorder=3)
            fig.colorbar(sc, ax=ax, label="compound utilisation")
        ax.set_xlabel(xl)
        ax.set_ylabel(yl)
        ax.grid(alpha=0.3)
        ax.legend(loc="upper right", fontsize=8)
    fig.suptitle(title or f"Complex loading graph {ranges.name}".strip())
    fig.tight_layout()
    return fig


def fig26_raw_outputs(record, *, title="Raw outputs") -> Figure:
    """Six raw gauge voltages against time (Fig. 26)."""
    fig = Figure(figsize=(9, 5))
    axs = fig.subplots(3, 2, sharex=True).ravel()
    for j, ax in enumerate(axs):
        ax.plot(record.t, record.voltages[:, j], lw=0.6)
        ax.set_ylabel(f"g{j} (V)")
        ax.grid(alpha=0.3)
    for ax in axs[-2:]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig27_noise_control(record, filtered, *, title="Output after noise control") -> Figure:
    """Filtered, bias-removed voltages over the raw ones (Fig. 27)."""
    fig = Figure(figsize=(9, 5))
    axs = fig.subplots(3, 2, sharex=True).ravel()
    raw = record.voltages - record.voltages[: max(1, len(record.t) // 10)].mean(axis=0)
    for j, ax in enumerate(axs):
        ax.plot(record.t, raw[:, j], lw=0.4, color="0.7", label="raw − bias")
        ax.plot(record.t, filtered[:, j], lw=1.0, color="C1", label="filtered")
        ax.set_ylabel(f"g{j} (V)")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=7)
    for ax in axs[-2:]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig29_sensitivity(result, *, title="Sensitivity of the matrix elements") -> Figure:
    """Heat map of the element sensitivities (% FS per 1 % change) with CCD factors marked
    (Fig. 29)."""
    S = np.asarray(result.sensitivity)
    fig = Figure(figsize=(6.2, 4.8))
    ax = fig.subplots()
    im = ax.imshow(S, cmap="magma_r")
    fig.colorbar(im, ax=ax, label="% FS per 1 % change of c_ij")
    sel = np.asarray(result.selected)
    for i in range(6):
        for j in range(6):
            ax.text(j, i, f"{S[i, j]:.2g}" + ("*" if sel[i, j] and result.method == "ccd"
                                                else ""),
                    ha="center", va="center", fontsize=7,
                    color="w" if S[i, j] > 0.5 * S.max() else "k")
    ax.set_xticks(range(6), [f"g{j}" for j in range(6)])
    ax.set_yticks(range(6), AXES)
    ax.set_title(title + (" (* CCD factor)" if result.method == "ccd" else ""))
    fig.tight_layout()
    return fig


def fig30_after_calibration(tests: dict, *, title="Force sensor after calibration") -> Figure:
    """Measured against applied loads for each matrix (Fig. 30).

    ``tests`` maps a label to :class:`~hydrolab.calibration.validity.AppliedVsMeasured`.
    """
    fig = Figure(figsize=(10, 6))
    axs = fig.subplots(2, 3).ravel()
    for i, ax in enumerate(axs):
        for k, (label, r) in enumerate(tests.items()):
            ax.plot(r.applied[:, i], r.error_pct_fs[:, i], "o", ms=3, color=f"C{k}",
                    label=label)
        ax.axhline(0, color="k", lw=0.6)
        ax.axhspan(-1, 1, color="C2", alpha=0.08)
        unit = "N" if i < 3 else "N·m"
        ax.set_xlabel(f"applied {AXES[i]} ({unit})")
        ax.set_ylabel("error (% FS)")
        ax.grid(alpha=0.3)
    axs[0].legend(fontsize=8)
    fig.suptitle(title + " (band: ±1 % FS)")
    fig.tight_layout()
    return fig


def fig32_dynamic_output(results, *, title="Sensor output, dynamic test") -> Figure:
    """Measured and true contact force for step and sine inputs (Fig. 32)."""
    results = list(results)
    fig = Figure(figsize=(10, 3.6 * len(results)))
    axs = np.atleast_1d(fig.subplots(len(results), 1))
    for ax, r in zip(axs, results, strict=True):
        ax.plot(r.t, -r.true_force, color="k", lw=1.5, label="true contact force")
        for k, (label, f) in enumerate(r.measured.items()):
            ax.plot(r.t, -f, lw=0.9, color=f"C{k}", label=f"sensor ({label})")
        ax.set_ylabel("squeezing force −Fz (N)")
        ax.set_title(f"{r.kind} input")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axs[-1].set_xlabel("t (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig33_dynamic_inputs(results, *, title="Applied step and sine inputs") -> Figure:
    """Valve commands and slider position of the dynamic tests (Fig. 33)."""
    results = list(results)
    fig = Figure(figsize=(10, 4))
    ax1, ax2 = fig.subplots(1, 2)
    for k, r in enumerate(results):
        ax1.plot(r.t, r.u, color=f"C{k}", label=r.kind)
        ax2.plot(r.t, 1e3 * (r.xp - r.xp[0]), color=f"C{k}", label=r.kind)
    ax1.set_ylabel("valve command u (V)")
    ax2.set_ylabel("slider travel (mm)")
    for ax in (ax1, ax2):
        ax.set_xlabel("t (s)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig34_dynamic_error(result, *, title="Error in dynamic test") -> Figure:
    """Measured − true contact force in % FS (Fig. 34, sine input in the thesis)."""
    fig = Figure(figsize=(10, 3.6))
    ax = fig.subplots()
    for k, label in enumerate(result.error):
        ax.plot(result.t, result.error_pct_fs(label), lw=0.8, color=f"C{k}", label=label)
    ax.axhspan(-1, 1, color="C2", alpha=0.08)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("error (% FS of Fz)")
    ax.set_title(f"{title} ({result.kind} input)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def fig35_repetition(results: dict, *, title=None) -> Figure:
    """Error per repetition when applying Fz (Fig. 35) or Tz (Fig. 36).

    ``results`` maps a label to :class:`~hydrolab.calibration.validity.RepetitionResult`.
    """
    fig = Figure(figsize=(8, 3.8))
    ax = fig.subplots()
    axis = None
    for k, (label, r) in enumerate(results.items()):
        axis = r.axis
        i = AXES.index(r.axis)
        cyc = np.arange(1, r.errors.shape[0] + 1)
        unit = "N" if i < 3 else "N·m"
        ax.plot(cyc, r.errors[:, i], "o-", color=f"C{k}", ms=4,
                label=f"{label}: std {r.std[i]:.3g} {unit}")
        ax.set_ylabel(f"error in {r.axis} ({unit})")
    ax.axhline(0, color="k", lw=0.6)
    ax.set_xlabel("repetition")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title or f"Error when applying {axis}")
    fig.tight_layout()
    return fig


def fig_accuracy_vs_loadings(evaluation, *, title=None) -> Figure:
    """Worst-axis validation error against the number of loadings, per method (Table 9 data)."""
    fig = Figure(figsize=(8, 4.2))
    ax = fig.subplots()
    for k, m in enumerate(evaluation.errors):
        L, med, mx = evaluation.accuracy_vs_loadings(m)
        ax.plot(L, med, "o-", color=f"C{k}", label=f"{m} (median)")
        ax.plot(L, mx, "--", color=f"C{k}", lw=0.8, label=f"{m} (max)")
    ax.axhline(evaluation.settings.tol_pct_fs, color="k", lw=0.8, ls=":",
               label="tolerance")
    ax.set_yscale("log")
    ax.set_xlabel("number of loadings")
    ax.set_ylabel("worst-axis max |error| (% FS)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    ax.set_title(title or f"Validation error vs loadings ({evaluation.settings.n_sensors} "
                          "drifted sensors)")
    fig.tight_layout()
    return fig


def fig_matrices(first, final, *, title="First (Table 7) and final (Table 8) matrices") -> Figure:
    """Relative change of each element from the first to the final calibration matrix."""
    first = np.asarray(first, float)
    final = np.asarray(final, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = 100 * np.where(first != 0, final / first - 1, 0.0)
    fig = Figure(figsize=(6, 4.6))
    ax = fig.subplots()
    lim = max(float(np.max(np.abs(rel))), 1e-9)
    im = ax.imshow(rel, cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(im, ax=ax, label="change (%)")
    ax.set_xticks(range(6), [f"g{j}" for j in range(6)])
    ax.set_yticks(range(6), AXES)
    ax.set_title(title)
    fig.tight_layout()
    return fig


def fig_real_sensors(results, *, tol_pct_fs: float = 1.0,
                     title="Re-calibration on real ATI matrices and the synthetic Omega160"):
    """Worst-axis validation error per sensor and scenario (``auto`` method), with the predicted
    95 % error and the tolerance line.

    ``results`` is a list of :class:`~hydrolab.calibration.scenarios.ScenarioResult`.
    """
    scen = list(results[0].errors)
    fig = Figure(figsize=(9.0, 4.2))
    ax = fig.subplots()
    w = 0.8 / len(scen)
    for j, sc in enumerate(scen):
        x = np.arange(len(results)) + (j - (len(scen) - 1) / 2) * w
        med = [np.median(r.errors[sc]["auto"]) for r in results]
        mx = [np.max(r.errors[sc]["auto"]) for r in results]
        pr = [np.median(r.predicted[sc]) for r in results]
        ax.bar(x, med, w * 0.9, label=f"{sc} (median)")
        ax.plot(x, mx, "k_", ms=10)
        ax.plot(x, pr, "rv", ms=4)
    ax.axhline(tol_pct_fs, color="grey", ls="--", lw=1)
    ax.set_xticks(range(len(results)), [r.label for r in results], rotation=20, fontsize=8)
    ax.set_ylabel("worst-axis max |error|, % FS")
    ax.set_title(title + "\n(bars: median; black: max; red: predicted 95 %, median)",
                 fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    return fig


def fig_table9_loadings(evaluation, *, thesis=None, title=None) -> Figure:
    """Loadings each method needs to bring every axis within tolerance (Table 9), one dot per
    sensor, beside the thesis's ranges (``thesis``: method -> (lo, hi), drawn as bands)."""
    tol = evaluation.settings.tol_pct_fs
    methods = list(evaluation.errors)
    fig = Figure(figsize=(7, 3.6))
    ax = fig.subplots()
    rng = np.random.default_rng(0)                 # jitter only, for overlapping dots
    for k, m in enumerate(methods):
        need = evaluation.needed(m)
        ok = np.isfinite(need)
        y = k + rng.uniform(-0.15, 0.15, need.size)
        ax.plot(need[ok], y[ok], "o", color=f"C{k}", ms=5, alpha=0.8)
        if (~ok).any():
            ax.plot(np.full((~ok).sum(), evaluation.loadings[m][-1]), y[~ok], "x", color="k")
        if thesis and m in thesis:
            lo, hi = thesis[m]
            ax.fill_betweenx([k - 0.35, k + 0.35], lo, hi, color=f"C{k}", alpha=0.15,
                             label=f"thesis: {m} {lo}–{hi}")
    ax.set_yticks(range(len(methods)), methods)
    ax.set_xlabel(f"loadings needed for every axis within {tol:g} % FS")
    ax.grid(alpha=0.3, axis="x")
    if thesis:
        ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title or f"Table 9: loadings needed ({evaluation.settings.n_sensors} drifted "
                          "sensors; × = not met)")
    fig.tight_layout()
    return fig
