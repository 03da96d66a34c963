"""Figures of the identification (thesis §2.2, Table 2, Fig. 2): traces, pairs, posterior
correlations, and the Fig. 2 validation cases with posterior-predictive bands.

Each function takes the :class:`arviz.InferenceData` returned by
:func:`hydrolab.ident.identify` and returns a :class:`matplotlib.figure.Figure`.
"""

from __future__ import annotations

import warnings

import numpy as np
from matplotlib.figure import Figure

from hydrolab._imports import arviz
from hydrolab.ident.summary import correlations, free_names

_UNITS = {"xp": (1e3, "xp (mm)"), "p1": (1e-6, "p1 (MPa)"), "p2": (1e-6, "p2 (MPa)"),
          "us": (1.0, "us (V)")}


def trace(idata, names=None) -> Figure:
    """Trace and marginal density per chain of each free parameter (arviz ``plot_trace``)."""
    az = arviz()
    names = free_names(idata) if names is None else list(names)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        axes = az.plot_trace(idata, var_names=names, compact=False,
                             figsize=(9, 1.6 * len(names) + 0.5))
    fig = np.ravel(axes)[0].figure
    fig.suptitle("Posterior traces (one colour per chain)")
    return fig


def pair(idata, names=None, max_points: int = 2000) -> Figure:
    """Pairwise scatter of posterior draws (thinned to ``max_points``) of ``names``."""
    post = idata.posterior
    names = free_names(idata)[:6] if names is None else list(names)
    X = np.column_stack([np.asarray(post[n].values).ravel() for n in names])
    if X.shape[0] > max_points:
        X = X[np.linspace(0, X.shape[0] - 1, max_points).round().astype(int)]
    d = len(names)
    fig = Figure(figsize=(1.8 * d + 1, 1.8 * d + 1), layout="constrained")
    axes = fig.subplots(d, d, squeeze=False)
    for i in range(d):
        for j in range(d):
            ax = axes[i, j]
            if j > i:
                ax.set_axis_off()
                continue
            if i == j:
                ax.hist(X[:, i], bins=30, color="C0", alpha=0.8)
            else:
                ax.plot(X[:, j], X[:, i], ".", ms=1.5, alpha=0.4, color="C0")
            if i == d - 1:
                ax.set_xlabel(names[j], fontsize=8)
            if j == 0 and i > 0:
                ax.set_ylabel(names[i], fontsize=8)
            ax.tick_params(labelsize=6)
    fig.suptitle("Posterior pairs")
    return fig


def correlation_matrix(idata, names=None) -> Figure:
    """Posterior correlation matrix of the free parameters: |r| near 1 marks combinations
    the data determine while the parameters separately are not."""
    names, c = correlations(idata, names)
    d = len(names)
    fig = Figure(figsize=(0.45 * d + 2.5, 0.45 * d + 2), layout="constrained")
    ax = fig.add_subplot()
    im = ax.imshow(c, vmin=-1, vmax=1, cmap="RdBu_r")
    ax.set_xticks(range(d), names, rotation=90, fontsize=8)
    ax.set_yticks(range(d), names, fontsize=8)
    for i in range(d):
        for j in range(d):
            if i != j and abs(c[i, j]) >= 0.5:
                ax.text(j, i, f"{c[i, j]:.2f}", ha="center", va="center", fontsize=6)
    fig.colorbar(im, ax=ax, label="posterior correlation")
    ax.set_title("Posterior correlations")
    return fig


def fig2_bands(idata, cases=((0, "p2"), (1, "xp"), (2, "p1")), titles=None,
               prob: float = 0.94) -> Figure:
    """Fig. 2: each validation case's plotted output, measured vs the posterior-predictive
    band (central ``prob`` of the model output, and of model + measurement noise).

    Parameters
    ----------
    cases : sequence of (experiment index, channel)
        Default the thesis's choice: case 1 p2, case 2 xp, case 3 p1.
    """
    if not hasattr(idata, "posterior_predictive"):
        raise ValueError("the InferenceData has no posterior_predictive group; run identify "
                         "with n_predictive > 0")
    pp, obs = idata.posterior_predictive, idata.observed_data
    cases = [(e, c) for e, c in cases if f"{c}_model[{e}]" in pp]
    fig = Figure(figsize=(8, 2.6 * len(cases)), layout="constrained")
    axes = fig.subplots(len(cases), 1, squeeze=False)[:, 0]
    q = [(1 - prob) / 2, (1 + prob) / 2]
    for k, (ax, (e, ch)) in enumerate(zip(axes, cases, strict=True)):
        s, label = _UNITS[ch]
        tp = pp[f"{ch}_model[{e}]"].coords[f"tp[{e}]"].values
        model = np.asarray(pp[f"{ch}_model[{e}]"].values).reshape(-1, tp.size)
        noisy = np.asarray(pp[f"{ch}[{e}]"].values).reshape(-1, tp.size)
        lo_n, hi_n = np.nanquantile(noisy, q, axis=0)
        lo_m, hi_m = np.nanquantile(model, q, axis=0)
        t = obs[f"{ch}[{e}]"].coords[f"t[{e}]"].values
        ax.plot(t, s * obs[f"{ch}[{e}]"].values, color="0.35", lw=0.6, label="measured")
        ax.fill_between(tp, s * lo_n, s * hi_n, color="C1", alpha=0.3,
                        label=f"{prob:.0%} predictive (model + noise)")
        ax.fill_between(tp, s * lo_m, s * hi_m, color="C0", alpha=0.8,
                        label=f"{prob:.0%} model output")
        ax.set_ylabel(label)
        ax.set_title(titles[k] if titles else f"case {e + 1}: {ch}", fontsize=9)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("time (s)")
    axes[0].legend(fontsize=7, loc="upper right")
    fig.suptitle("Fig. 2 — simulator validity with posterior-predictive bands")
    return fig
