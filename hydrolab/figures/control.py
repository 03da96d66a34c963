"""Figures of the control chapters: Figs. 9-14 (optimisation convergence, valve saturation)
and Figs. 37-39 (stability under pressure and mass disturbances), docs/model.md §13.

Each function takes result objects of :mod:`hydrolab.control` and returns a
:class:`matplotlib.figure.Figure`; nothing here computes control numerics.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

__all__ = ["fig9_search_behaviour", "fig10_answer_space", "fig11_convergence",
           "fig12_valve_step", "fig13_sine_response", "fig14_valve_sine",
           "fig37_pressure_disturbance", "fig38_minimum_error", "fig39_mass_disturbance",
           "fig_learned_parameters", "fig_switch_log"]

_EVENT_STYLE = {"switch": ("C2", "-"), "revert": ("C3", "--"), "commit": ("C0", ":"),
                "restore": ("C7", "-.")}


def fig9_search_behaviour(result, *, title=None) -> Figure:
    """Fig. 9 "Random search behaviour": every evaluated parameter value against the
    iteration, one panel per gain (a :class:`~hydrolab.control.tuning.TuningResult`)."""
    h = result.optimize.history
    names = result.problem.spec.gain_names
    fig = Figure(figsize=(9, 2.4 * len(names)))
    axes = fig.subplots(len(names), 1, sharex=True, squeeze=False)[:, 0]
    for i, (ax, name) in enumerate(zip(axes, names, strict=True)):
        ax.scatter(h.iteration, h.X[:, i], s=4, c=h.member, cmap="tab20", alpha=0.7)
        ax.plot(np.arange(h.nit + 1), h.best_x[:, i], color="k", lw=1.5, label="best so far")
        ax.set_ylabel(f"{name} ({result.problem.spec.gain_units[i]})")
    axes[0].legend(loc="upper right")
    axes[-1].set_xlabel("iteration")
    fig.suptitle(title or f"Fig. 9 - search behaviour of {result.optimize.method.upper()}")
    return fig


def fig10_answer_space(result, grid=None, i: int = 0, j: int = 1, *, title=None) -> Figure:
    """Fig. 10 "... in the space of answers": evaluated points in the (θi, θj) plane coloured
    by iteration, over cost contours ``grid = (gi, gj, J)`` from
    :func:`hydrolab.control.experiments.cost_grid` when given."""
    h = result.optimize.history
    names = result.problem.spec.gain_names
    fig = Figure(figsize=(7, 5.5))
    ax = fig.subplots()
    if grid is not None:
        gi, gj, J = grid
        Jl = np.log10(np.where(np.isfinite(J), J, np.nanmax(J[np.isfinite(J)])))
        cs = ax.contourf(gi, gj, Jl, levels=20, cmap="Greys", alpha=0.6)
        fig.colorbar(cs, ax=ax, label="log10 cost")
    sc = ax.scatter(h.X[:, i], h.X[:, j], c=h.iteration, s=8, cmap="viridis")
    ax.plot(result.gains.values[i], result.gains.values[j], "r*", ms=14, label="best")
    fig.colorbar(sc, ax=ax, label="iteration")
    ax.set_xlabel(names[i])
    ax.set_ylabel(names[j])
    ax.legend(loc="upper right")
    ax.set_title(title or "Fig. 10 - candidates in the space of answers")
    return fig


def fig11_convergence(results: dict, *, title=None) -> Figure:
    """Fig. 11 "Optimization convergence": best cost against evaluations per method."""
    fig = Figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for m, r in results.items():
        h = r.optimize.history
        best = np.minimum.accumulate(h.J)
        ax.semilogy(np.arange(1, best.size + 1), best, label=m)
    ax.set_xlabel("cost evaluations (1 s closed-loop windows)")
    ax.set_ylabel("best cost (ISE, m² s)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend()
    ax.set_title(title or "Fig. 11 - optimisation convergence")
    return fig


def _valve(ax, lr):
    ax.plot(lr.t, lr.v, color="C7", lw=0.8, label="controller output v")
    ax.plot(lr.t, lr.u, color="C0", label="valve command u (saturated)")
    ax.plot(lr.t, lr.us, color="C1", label="spool signal us")
    for s in (-lr.spec.u_max, lr.spec.u_max):
        ax.axhline(s, color="r", ls="--", lw=0.8)
    lim = 1.3 * lr.spec.u_max
    ax.set_ylim(-lim, lim)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("V")
    ax.legend(loc="upper right", fontsize=8)


def fig12_valve_step(lr, *, title=None) -> Figure:
    """Fig. 12 "Valve output during step input": u, us (and the raw output) with ±10 V."""
    fig = Figure(figsize=(8, 6))
    a0, a1 = fig.subplots(2, 1, sharex=True)
    a0.plot(lr.t, lr.xref, "k--", label="reference")
    a0.plot(lr.t, lr.xp, "C0", label="xp")
    a0.set_ylabel("position (m)")
    a0.legend()
    _valve(a1, lr)
    share = 100 * lr.metrics["sat_share"]
    fig.suptitle(title or f"Fig. 12 - valve output during a step ({share:.0f} % saturated)")
    return fig


def fig13_sine_response(lr, *, title=None) -> Figure:
    """Fig. 13 "Slider response to a sine input": reference and position, and the error."""
    fig = Figure(figsize=(8, 5.5))
    a0, a1 = fig.subplots(2, 1, sharex=True, gridspec_kw={"height_ratios": (2, 1)})
    a0.plot(lr.t, lr.xref, "k--", label="reference")
    a0.plot(lr.t, lr.xp, "C0", label="xp")
    a0.set_ylabel("position (m)")
    a0.legend()
    a1.plot(lr.t, 1e3 * lr.e, "C3")
    a1.set_ylabel("error (mm)")
    a1.set_xlabel("t (s)")
    fig.suptitle(title or "Fig. 13 - slider response to a sine input")
    return fig


def fig14_valve_sine(lr, *, title=None) -> Figure:
    """Fig. 14 "Valve output during the sine input"."""
    fig = Figure(figsize=(8, 3.8))
    _valve(fig.subplots(), lr)
    fig.suptitle(title or "Fig. 14 - valve output during the sine input")
    return fig


def _events(ax, result, kinds=("switch", "revert", "restore")):
    seen = set()
    for e in result.events:
        if e.kind in kinds:
            c, ls = _EVENT_STYLE[e.kind]
            ax.axvline(e.t, color=c, ls=ls, lw=0.8,
                       label=e.kind if e.kind not in seen else None)
            seen.add(e.kind)


_BASE_STYLE = ("C7", "C5", "C8", "C9")


def _cosim_panels(result, title, third, baselines=None):
    c = result.columns
    baselines = dict(baselines or {})
    fig = Figure(figsize=(10, 9.5))
    a0, a1, a2, a3 = fig.subplots(4, 1, sharex=True,
                                  gridspec_kw={"height_ratios": (2.2, 1.3, 1, 1)})
    a0.plot(c["t"], c["xref"], "k--", lw=1, label="reference")
    a0.plot(c["t"], c["xp"], "C0", lw=1, label="real xp (measured), switch")
    a0.plot(c["t"], c["xs"], "C1", lw=0.8, alpha=0.8, label="simulator xs")
    _events(a0, result)
    a0.set_ylabel("position (m)")
    a0.legend(loc="upper right", fontsize=8, ncol=2)
    a1.semilogy(c["t"], np.maximum(result.windowed_ise(), 1e-12), "C3", label="switch")
    gname = result.scenario.spec.gain_names[0]
    a2.plot(c["t"], c["g_" + gname], "C2", label="switch")
    for (label, b), col in zip(baselines.items(), _BASE_STYLE, strict=False):
        a1.semilogy(b.t, np.maximum(b.windowed_ise(), 1e-12), color=col, lw=0.9,
                    label=f"fixed {label}")
        a2.plot(b.t, b.columns["g_" + gname], color=col, lw=0.9, ls="--",
                label=f"fixed {label}")
    _events(a1, result)
    a1.set_ylabel("1 s ISE (m² s)")
    a1.legend(loc="upper right", fontsize=7, ncol=2)
    a2.set_ylabel(f"{gname} in use")
    if baselines:
        a2.legend(loc="upper right", fontsize=7, ncol=2)
    key, label, scale = third[:3]
    if key in c:
        a3.plot(c["t"], c[key] * scale, "C4", label="measured")
        if len(third) > 4 and third[4] is not None:
            t, v = third[4](result)
            a3.plot(t, v * scale, "k:", lw=1.2, label="learned simulator")
            a3.legend(loc="upper right", fontsize=7)
    else:
        a3.plot(c["t"], third[3](result), "C4", label="switch")
        for (lbl, b), col in zip(baselines.items(), _BASE_STYLE, strict=False):
            a3.plot(b.t, third[3](b), color=col, lw=0.8, label=f"fixed {lbl}")
        if baselines:
            a3.legend(loc="upper right", fontsize=7, ncol=2)
    a3.set_ylabel(label)
    a3.set_xlabel("t (s)")
    fig.suptitle(title)
    return fig


def _learned_ps(result):
    if getattr(result, "estimates", None) is None or not len(result.estimates):
        return np.zeros(0), np.zeros(0)
    t, v, _ = result.estimate("ps")
    return t, v


def fig37_pressure_disturbance(result, baselines=None, *, title=None) -> Figure:
    """Fig. 37: real response to the sine with the supply-pressure disturbance (reference,
    real and simulated position, windowed ISE, gains in use, measured and learned supply
    pressure). ``baselines``: ``{label: CosimResult}`` of fixed-gain runs (e.g.
    ``scenario.fixed(...)``) drawn into the ISE and gain panels."""
    return _cosim_panels(result, title or "Fig. 37 - sine response with a supply-pressure "
                         "disturbance", ("ps", "ps (MPa)", 1e-6, None, _learned_ps),
                         baselines)


def fig38_minimum_error(result, t0: float | None = None, span: float = 2.0, baselines=None, *,
                        title=None) -> Figure:
    """Fig. 38: inputs and outputs over ``span`` seconds where the windowed ISE is smallest
    (after ``t0``, default after the first quarter of the run); the real position of the
    fixed-gain ``baselines`` (``{label: CosimResult}``) over the same span too."""
    c = result.columns
    t = c["t"]
    w = result.windowed_ise()
    t0 = t[-1] / 4 if t0 is None else t0
    ok = (t >= t0 + span) & (t <= t[-1])
    k_end = int(np.flatnonzero(ok)[np.argmin(w[ok])]) if ok.any() else t.size - 1
    m = (t > t[k_end] - span) & (t <= t[k_end])
    fig = Figure(figsize=(9, 6))
    a0, a1 = fig.subplots(2, 1, sharex=True)
    a0.plot(t[m], c["xref"][m], "k--", label="reference")
    a0.plot(t[m], c["xp"][m], "C0", label="real xp")
    a0.plot(t[m], c["xs"][m], "C1", label="simulator xs")
    for (label, b), col in zip((baselines or {}).items(), _BASE_STYLE, strict=False):
        a0.plot(t[m], b.columns["xp"][m], color=col, lw=0.8, label=f"real xp, fixed {label}")
    a0.set_ylabel("position (m)")
    a0.legend(fontsize=8)
    a1.plot(t[m], c["u"][m], "C0", label="u")
    a1.plot(t[m], c["us"][m], "C1", label="us")
    a1.set_ylabel("V")
    a1.set_xlabel("t (s)")
    a1.legend(fontsize=8)
    fig.suptitle(title or f"Fig. 38 - inputs and outputs where the error is smallest "
                 f"(1 s ISE {w[k_end]:.3g} m² s)")
    return fig


def fig39_mass_disturbance(result, baselines=None, *, title=None) -> Figure:
    """Fig. 39: real ramp response with the mass disturbance (with the real error of the
    switch and of the fixed-gain ``baselines``, ``{label: CosimResult}``)."""
    return _cosim_panels(result, title or "Fig. 39 - ramp response with a mass disturbance",
                         ("err", "error (mm)", 1e3, lambda r: 1e3 * r.error), baselines)


def fig_learned_parameters(results: dict, names=("ps", "cs", "m", "Emax"), *,
                           title=None) -> Figure:
    """The learned simulator's estimates (± 2 standard errors) against the hidden truth, one
    row per scenario run of ``results`` (``{label: CosimResult}``), one column per parameter,
    as ratios to the truth in force."""
    fig = Figure(figsize=(3.6 * len(names), 2.4 * len(results)))
    axes = fig.subplots(len(results), len(names), squeeze=False, sharex=True)
    for row, (label, r) in zip(axes, results.items(), strict=True):
        for ax, name in zip(row, names, strict=True):
            t, v, sd = r.estimate(name)
            tv = r.true_value(name, t)
            ax.fill_between(t, (v - 2 * sd) / tv, (v + 2 * sd) / tv, color="C0", alpha=0.25)
            ax.plot(t, v / tv, "C0")
            ax.axhspan(0.95, 1.05, color="C2", alpha=0.15, lw=0)
            ax.axhline(1.0, color="k", lw=0.8)
            used = name in r.scenario.learner.used
            ax.set_title(f"{label}: {name}{'' if used else ' (not used)'}", fontsize=9)
            ax.set_ylim(0.7, 1.4)
        row[0].set_ylabel("estimate / truth")
    for ax in axes[-1]:
        ax.set_xlabel("t (s)")
    fig.suptitle(title or "learned simulator: online estimates against the hidden truth "
                 "(band: ±5 %)")
    return fig


def fig_switch_log(result, *, title=None) -> Figure:
    """Predicted against realised ISE of every hand-over that ended (commit or revert)."""
    fig = Figure(figsize=(5.5, 5))
    ax = fig.subplots()
    for kind, mk in (("commit", "o"), ("revert", "x")):
        ev = [e for e in result.events if e.kind == kind]
        if ev:
            ax.loglog([e.predicted_ise for e in ev], [e.realised_ise for e in ev], mk,
                      label=f"{kind} ({len(ev)})")
    lims = ax.get_xlim()
    ax.plot(lims, lims, "k:", lw=0.8)
    ax.set_xlabel("predicted window ISE (m² s)")
    ax.set_ylabel("realised ISE at commit/revert (m² s)")
    ax.legend()
    ax.set_title(title or f"switch log: {result.scenario.name}")
    return fig
