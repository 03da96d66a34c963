"""Figures of the plant chapter: valve step response, friction curve, Fig. 2 (validation)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from hydrolab.figures.units import typeset_unit
from hydrolab.plant import model
from hydrolab.plant.params import PARAM_INFO, THESIS_VALUES, ServoParams

TABLE1 = ("A1", "A2", "L", "m", "ps", "pt", "v01", "v02")
TABLE2 = ("a1", "a2", "a3", "Emax", "pmax", "cs", "Fc", "Fs", "k", "kv", "l1", "l2", "l3", "l4",
          "Li", "us1", "us2", "us3", "us4", "vs", "zeta", "sigma0", "sigma1", "wn")


def parameter_rows(names, params: ServoParams | None = None):
    """Header and rows of a parameter table: symbol, value, thesis value, unit (typeset HTML),
    meaning."""
    p = ServoParams() if params is None else params
    rows = []
    for n in names:
        unit, desc, _src = PARAM_INFO[n]
        rows.append([n, f"{getattr(p, n):.6g}", f"{THESIS_VALUES[n]:.6g}", typeset_unit(unit),
                     desc])
    return ["symbol", "value", "thesis", "unit", "meaning"], rows


def parameter_table(names, params: ServoParams | None = None) -> str:
    """A Markdown table of parameters: symbol, value, thesis value, unit (typeset), meaning."""
    header, rows = parameter_rows(names, params)
    lines = ["| " + " | ".join(header) + " |", "|---|---|---|---|---|"]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def valve_step(res, params: ServoParams | None = None) -> Figure:
    """Valve spool response to a command step (Eq. 1) with the second-order overshoot marked."""
    p = ServoParams() if params is None else params
    fig = Figure(figsize=(6.5, 3.6), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(res.t * 1e3, res.u, "k--", lw=1, label="command u")
    ax.plot(res.t * 1e3, res.us, lw=1.6, label="spool signal us (simulated)")
    os_ = math.exp(-math.pi * p.zeta / math.sqrt(1 - p.zeta**2))
    ax.axhline(p.k * res.u[-1] * (1 + os_), color="C3", lw=0.8, ls=":",
               label=f"k·u·(1 + e^(−πζ/√(1−ζ²))) = {100 * os_:.1f} % overshoot")
    ax.set(xlabel="time (ms)", ylabel="V",
           title=f"Valve step response (ζ = {p.zeta:g}, ωn = {p.wn:g} rad/s)")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def friction_curve(params: ServoParams | None = None, vmax: float = 0.6) -> Figure:
    """Steady-state LuGre friction (Eqs. 3-5): Fc + (Fs − Fc)·exp(−(v/vs)²) + kv·v."""
    p = ServoParams() if params is None else params
    v = np.linspace(-vmax, vmax, 2001)
    v = v[v != 0]
    fig = Figure(figsize=(6.5, 3.6), layout="constrained")
    ax = fig.add_subplot()
    ax.plot(v, model.steady_friction(v, p), lw=1.6)
    ax.axhline(p.Fs, color="0.6", lw=0.8, ls=":")
    ax.axhline(p.Fc, color="0.6", lw=0.8, ls="--")
    ax.text(vmax, p.Fs, " Fs", va="center", fontsize=8)
    ax.text(vmax, p.Fc, " Fc", va="center", fontsize=8)
    ax.set(xlabel="piston velocity vp (m/s)", ylabel="friction force Ff (N)",
           title="LuGre steady-state friction (Table 2)")
    ax.grid(alpha=0.3)
    return fig


_CASE_CHANNEL = {
    1: ("p2", 1e-6, "p2 (MPa)", "MPa"), 2: ("xp", 1e3, "xp (mm)", "mm"),
    3: ("p1", 1e-6, "p1 (MPa)", "MPa"),
}


def fig2_channel(case: int) -> tuple[str, float, str]:
    """The output channel plotted for Fig. 2 case ``case`` (1: p2, 2: xp, 3: p1, as in the
    thesis), its display scale and unit."""
    ch, scale, _label, unit = _CASE_CHANNEL.get(case, ("xp", 1e3, "xp (mm)", "mm"))
    return ch, scale, unit


def fig2(cases, bands=None, errors=None) -> Figure:
    """Fig. 2: verification of the identified model, laid out as in the thesis — one column
    per case; the valve-input row (command ``u`` and spool signal ``us``, measured vs model)
    above the output row (case 1 ``p2``, case 2 ``xp``, case 3 ``p1``, measured vs model).

    Parameters
    ----------
    cases : sequence of (ExperimentLog, SimResult)
        The three validation experiments (docs/model.md §2.5) and their replays.
    bands : sequence of (lower, upper) arrays, optional
        Posterior-predictive bands per case on the output channel (SI units).
    errors : sequence of (rms, max_abs) dicts, optional
        Per case, the replay errors per channel (SI; :class:`~hydrolab.plant.replay.
        ReplayResult`'s ``rms`` and ``max_abs``), printed in each output panel.
    """
    n = len(cases)
    fig = Figure(figsize=(4.0 * n, 6.2), layout="constrained")
    axes = np.asarray(fig.subplots(2, n, squeeze=False))
    for i, (log, sim) in enumerate(cases, start=1):
        top, bot = axes[0, i - 1], axes[1, i - 1]
        top.plot(log.t, log.u, color="k", lw=0.8, ls="--", label="command u")
        top.plot(log.t, log.us, color="0.55", lw=1.0, label="spool us, measured")
        top.plot(sim.t, sim.us, color="C1", lw=1.0, label="spool us, model")
        top.set(title=f"Case {i}: m = {log.mass:g} kg, ps = {log.supply_pressure / 1e6:g} MPa",
                ylabel="valve input (V)" if i == 1 else None)
        ch, scale, label, unit = _CASE_CHANNEL.get(i, ("xp", 1e3, "xp (mm)", "mm"))
        bot.plot(log.t, log[ch] * scale, color="0.55", lw=1.0, label="measured (synthetic log)")
        bot.plot(sim.t, getattr(sim, ch) * scale, color="C0", lw=1.2, label="model")
        if bands is not None and bands[i - 1] is not None:
            lo, hi = bands[i - 1]
            bot.fill_between(sim.t, lo * scale, hi * scale, color="C0", alpha=0.25, lw=0,
                             label="posterior predictive 94 %")
        if errors is not None and errors[i - 1] is not None:
            rms, mx = errors[i - 1]
            bot.text(0.02, 0.03, f"RMS {rms[ch] * scale:.3g} {unit}, max {mx[ch] * scale:.3g} "
                     f"{unit}", transform=bot.transAxes, fontsize=8,
                     bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
        bot.set(ylabel=label, xlabel="time (s)")
        for ax in (top, bot):
            ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=7)
    axes[1, 0].legend(loc="upper right", fontsize=7)
    fig.suptitle("Fig. 2 — Verification of the identified model (valve input above, output "
                 "below)")
    return fig
