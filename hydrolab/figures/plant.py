"""Figures of the plant chapter: valve step response, friction curve, Fig. 2 (validation)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure

from hydrolab.plant import model
from hydrolab.plant.params import PARAM_INFO, THESIS_VALUES, ServoParams

TABLE1 = ("A1", "A2", "L", "m", "ps", "pt", "v01", "v02")
TABLE2 = ("a1", "a2", "a3", "Emax", "pmax", "cs", "Fc", "Fs", "k", "kv", "l1", "l2", "l3", "l4",
          "Li", "us1", "us2", "us3", "us4", "vs", "zeta", "sigma0", "sigma1", "wn")


def parameter_table(names, params: ServoParams | None = None) -> str:
    """A Markdown table of parameters: symbol, value, thesis value, unit, meaning."""
    p = ServoParams() if params is None else params
    rows = ["| symbol | value | thesis | unit | meaning |", "|---|---|---|---|---|"]
    for n in names:
        unit, desc, _src = PARAM_INFO[n]
        rows.append(f"| {n} | {getattr(p, n):.6g} | {THESIS_VALUES[n]:.6g} | {unit} | {desc} |")
    return "\n".join(rows)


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
    1: ("p2", 1e-6, "p2 (MPa)"), 2: ("xp", 1e3, "xp (mm)"), 3: ("p1", 1e-6, "p1 (MPa)"),
}


def fig2(cases, bands=None) -> Figure:
    """Fig. 2: verification of the identified model — measured vs simulated, three cases.

    Parameters
    ----------
    cases : sequence of (ExperimentLog, SimResult)
        The three validation experiments (SPEC §2.5) and their replays; case 1 shows p2,
        case 2 xp, case 3 p1, as in the thesis.
    bands : sequence of (lower, upper) arrays, optional
        Posterior-predictive bands per case on the plotted channel (SI units).
    """
    fig = Figure(figsize=(7.5, 7.5), layout="constrained")
    axes = fig.subplots(len(cases), 1)
    axes = np.atleast_1d(axes)
    for i, (ax, (log, sim)) in enumerate(zip(axes, cases, strict=True), start=1):
        ch, scale, label = _CASE_CHANNEL.get(i, ("xp", 1e3, "xp (mm)"))
        ax.plot(log.t, log[ch] * scale, color="0.55", lw=1.0, label="measured (synthetic log)")
        ax.plot(sim.t, getattr(sim, ch) * scale, color="C0", lw=1.2, label="simulated")
        if bands is not None and bands[i - 1] is not None:
            lo, hi = bands[i - 1]
            ax.fill_between(sim.t, lo * scale, hi * scale, color="C0", alpha=0.25, lw=0,
                            label="posterior predictive 94 %")
        ax.set(ylabel=label, title=f"Case {i}: m = {log.mass:g} kg, "
                                   f"ps = {log.supply_pressure / 1e6:g} MPa")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("time (s)")
    fig.suptitle("Fig. 2 — Verification of the identified model")
    return fig
