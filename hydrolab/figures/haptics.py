"""Figures of the haptic teleoperation chapter (thesis Figs. 41–45 and the high-frequency test;
docs/model.md §12, §13).

Each function takes :mod:`hydrolab.haptics` objects (a :class:`~hydrolab.haptics.PhantomSpec`, a
:class:`~hydrolab.haptics.TeleopResult`) and returns a :class:`matplotlib.figure.Figure`; nothing
here computes teleoperation numerics beyond unit conversions and the static contact law overlay.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from hydrolab._rng import as_generator
from hydrolab.haptics.device import forward_kinematics, inverse_kinematics

__all__ = ["fig41_workspace", "fig42_joint_space", "fig43_interaction", "fig44_contact",
           "fig45_slider_contact", "fig_high_frequency", "fig_passivity",
           "fig_calibration_in_loop", "fig_teleop_switch"]


def _box(ax, w, h, **kw):
    ax.plot([-w / 2, w / 2, w / 2, -w / 2, -w / 2], [-h / 2, -h / 2, h / 2, h / 2, -h / 2], **kw)


def fig41_workspace(spec, *, n: int = 4000, seed: int = 0) -> Figure:
    """Cartesian device space (Fig. 41): the force-feedback workspace box (Table 4) in the three
    planes of the HDAPI frame, with the tip positions the arm reaches (random joint angles
    through the kinematic model) and the slider-mapped x axis."""
    rng = as_generator(seed)
    q = np.column_stack([rng.uniform(-1.2, 1.2, n), rng.uniform(-0.9, 1.0, n),
                         rng.uniform(-0.8, 1.2, n)])
    p = forward_kinematics(q, spec.link_lengths) * 1e3
    W, H, D = (1e3 * v for v in spec.workspace)
    fig = Figure(figsize=(11, 3.8))
    axs = fig.subplots(1, 3)
    for ax, (i, j, a, b, la, lb) in zip(axs, ((0, 2, W, D, "x", "z"), (0, 1, W, H, "x", "y"),
                                              (2, 1, D, H, "z", "y")), strict=True):
        ax.scatter(p[:, i], p[:, j], s=1, alpha=0.15, color="C7", label="reachable tip")
        _box(ax, a, b, color="C0", lw=2, label="force-feedback workspace")
        ax.set_xlabel(f"{la} (mm)")
        ax.set_ylabel(f"{lb} (mm)")
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
    axs[0].annotate("", xy=(80, 0), xytext=(0, 0), arrowprops=dict(arrowstyle="->", color="C3"))
    axs[0].text(82, 4, "slider axis", color="C3", fontsize=8)
    axs[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"Cartesian device space of the {spec.name} "
                 "(values unverified, docs/model.md §12.1)")
    fig.tight_layout()
    return fig


def fig42_joint_space(spec, result) -> Figure:
    """Base joint space (Fig. 42): the joint angles θ1–θ3 of the arm along a run's stylus path
    (inverse kinematics of the measured position)."""
    xm = np.asarray(result["xm"])
    pos = np.column_stack([xm, np.zeros_like(xm), np.zeros_like(xm)])
    q = np.degrees(inverse_kinematics(pos, spec.link_lengths))
    fig = Figure(figsize=(9, 3.6))
    ax1, ax2 = fig.subplots(1, 2)
    for j in range(3):
        ax1.plot(result.t, q[:, j], label=f"θ{j + 1}")
    ax1.set_xlabel("t (s)")
    ax1.set_ylabel("joint angle (°)")
    ax1.legend(fontsize=8)
    ax1.grid(alpha=0.3)
    ax2.plot(q[:, 1], q[:, 2])
    ax2.set_xlabel("θ2 (°)")
    ax2.set_ylabel("θ3 (°)")
    ax2.grid(alpha=0.3)
    fig.suptitle("Base joint space along the run (kinematics of Çavuşoğlu et al. 2002)")
    fig.tight_layout()
    return fig


def fig43_interaction(result) -> Figure:
    """Interaction of teleoperation (Fig. 43): master and slave positions, contact, sensor and
    reflected forces, and the force on the operator's hand, against time."""
    s = result.meta["settings"]
    Kx, Kf, x0 = s["position_scale"], s["force_scale"], s["slave_start"]
    xm0 = result.meta["xm0"]
    t = result.t
    fig = Figure(figsize=(10, 6.5))
    a1, a2, a3 = fig.subplots(3, 1, sharex=True)
    a1.plot(t, 1e3 * (x0 + Kx * (result["xm"] - xm0)), label="x0 + Kx (xm − xm0)")
    a1.plot(t, 1e3 * result["xref"], "--", label="xref")
    a1.plot(t, 1e3 * result["xp_true"], label="xp (slider)")
    if np.isfinite(result.meta["environment_model"].get("gap", np.inf)):
        a1.axhline(1e3 * (x0 + result.meta["environment_model"]["gap"]), color="k", lw=0.8,
                   ls=":", label="object surface")
    a1.set_ylabel("position (mm)")
    a1.legend(fontsize=8, ncol=2)
    a2.plot(t, -result["F"], label="contact force −F")
    a2.plot(t, -result["Fsensor"], "--", label="sensor −Fsensor")
    a2.plot(t, -result["Fdev"] / Kf if Kf else 0 * t, ":", label="hand force / Kf")
    a2.set_ylabel("force (N)")
    a2.legend(fontsize=8)
    a3.plot(t, -result["Fdev"], label="force on the hand (N)")
    a3.axhline(1.4, color="C3", lw=0.8, ls="--", label="continuous 1.4 N")
    a3.set_ylabel("−Fm (N)")
    a3.set_xlabel("t (s)")
    a3.legend(fontsize=8)
    for a in (a1, a2, a3):
        a.grid(alpha=0.3)
    fig.suptitle(f"Interaction of teleoperation — {result.meta['scenario']}")
    fig.tight_layout()
    return fig


def fig44_contact(result) -> Figure:
    """Fig. 44: (a) stylus and slider position for a simple contact with forward and backward
    movement, (b) the XY position–force plot (loading/unloading loop)."""
    s = result.meta["settings"]
    Kf = s["force_scale"]
    gap = result.meta["environment_model"].get("gap", 0.0)
    xc = s["slave_start"] + (gap if np.isfinite(gap) else 0.0)
    fig = Figure(figsize=(10, 4))
    a, b = fig.subplots(1, 2)
    a.plot(result.t, 1e3 * result["xm"], label="stylus xm")
    a.plot(result.t, 1e3 * (result["xp_true"] - s["slave_start"]) / s["position_scale"], "--",
           label="slider (xp − x0)/Kx")
    a.set_xlabel("t (s)")
    a.set_ylabel("position, master scale (mm)")
    a.legend(fontsize=8)
    a.set_title("(a) position")
    d = 1e3 * (result["xp_true"] - xc)
    v = result["vp"]
    fwd, back = v >= 0, v < 0
    b.plot(d[fwd], -result["F"][fwd], ".", ms=1.5, label="contact force, forward")
    b.plot(d[back], -result["F"][back], ".", ms=1.5, label="contact force, backward")
    if Kf:
        b.plot(d, -result["Fdev"] / Kf, lw=0.6, color="k", alpha=0.6,
               label="reflected (hand force / Kf)")
    b.set_xlim(left=min(-1.0, float(np.nanmin(d))))
    b.set_xlabel("penetration xp − xc (mm)")
    b.set_ylabel("force (N)")
    b.legend(fontsize=8)
    b.set_title("(b) position–force")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def fig45_slider_contact(result, environment) -> Figure:
    """Fig. 45: (a) slider position in a simple contact, (b) its position–force curve against the
    static Hunt–Crossley law ``k δⁿ`` of the environment."""
    s = result.meta["settings"]
    xc = environment.surface(s["slave_start"])
    fig = Figure(figsize=(10, 4))
    a, b = fig.subplots(1, 2)
    a.plot(result.t, 1e3 * result["xref"], "--", label="xref")
    a.plot(result.t, 1e3 * result["xp_true"], label="xp")
    a.axhline(1e3 * xc, color="k", ls=":", lw=0.8, label="ball surface")
    a.set_xlabel("t (s)")
    a.set_ylabel("slider position (mm)")
    a.legend(fontsize=8)
    a.set_title("(a) slider position")
    d = result["xp_true"] - xc
    b.plot(1e3 * d, -result["F"], lw=0.8, label="simulated contact force")
    dd = np.linspace(0, max(float(np.nanmax(d)), 1e-4), 200)
    b.plot(1e3 * dd, environment.static_force(dd), "k--", lw=0.8, label="static law k δⁿ")
    b.set_xlim(left=-0.5)
    b.set_xlabel("penetration δ (mm)")
    b.set_ylabel("force (N)")
    b.legend(fontsize=8)
    b.set_title("(b) position–force")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def fig_high_frequency(result) -> Figure:
    """High-frequency test (§7.8): mapped stylus path and slider, tracking error, valve command."""
    s = result.meta["settings"]
    t = result.t
    fig = Figure(figsize=(10, 6))
    a1, a2, a3 = fig.subplots(3, 1, sharex=True)
    a1.plot(t, 1e3 * (s["slave_start"] + s["position_scale"] * (result["xm"]
                                                                 - result.meta["xm0"])),
            label="mapped stylus")
    a1.plot(t, 1e3 * result["xp_true"], label="slider")
    a1.set_ylabel("mm")
    a1.legend(fontsize=8)
    a2.plot(t, 1e3 * (result["xref"] - result["xp_true"]), label="xref − xp")
    a2.set_ylabel("error (mm)")
    a2.legend(fontsize=8)
    a3.plot(t, result["v"], lw=0.6, label="valve command v")
    a3.axhline(10, color="C3", ls="--", lw=0.8)
    a3.axhline(-10, color="C3", ls="--", lw=0.8)
    a3.set_ylabel("V")
    a3.set_xlabel("t (s)")
    a3.legend(fontsize=8)
    for a in (a1, a2, a3):
        a.grid(alpha=0.3)
    fig.suptitle("High-frequency test: operator sweep with rising frequency")
    fig.tight_layout()
    return fig


def fig_passivity(results: dict) -> Figure:
    """Passivity observer energy ``E_obs(t)`` of several runs (label -> TeleopResult)."""
    fig = Figure(figsize=(8, 3.5))
    ax = fig.subplots()
    for label, r in results.items():
        ax.plot(r.t, 1e3 * r["E"], label=label)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("E_obs (mJ)")
    ax.set_title("Passivity observer at the master port (Hannaford & Ryu 2002)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def fig_calibration_in_loop(results: dict) -> Figure:
    """Haptic force error ``F_dev/K_f − F`` over time for runs with different calibrations
    (label -> TeleopResult)."""
    fig = Figure(figsize=(9, 3.8))
    ax = fig.subplots()
    for label, r in results.items():
        Kf = r.meta["settings"]["force_scale"]
        ax.plot(r.t, r["Fdev"] / Kf - r["F"], lw=0.7, label=label)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("Fdev/Kf − F (N)")
    ax.set_title("Force reflection error with each calibration in the loop")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


_EVENT_STYLE = {"switch": ("C2", "-"), "revert": ("C3", "--"), "commit": ("C0", ":")}


def fig_teleop_switch(result) -> Figure:
    """Teleoperation under the intelligent switch: (a) slider reference and position with the
    hand-overs marked, (b) the gains the loop applied (``g_<name>`` columns, relative to the
    baseline) — switch (green), revert (red dashed), commit (blue dotted)."""
    t = result.t
    fig = Figure(figsize=(10, 5.5))
    a, b = fig.subplots(2, 1, sharex=True)
    a.plot(t, 1e3 * result["xref"], "--", lw=0.9, label="xref")
    a.plot(t, 1e3 * result["xp_true"], lw=1.0, label="xp")
    a.set_ylabel("slider position (mm)")
    gains = [k for k in result.columns if k.startswith("g_")]
    for k in gains:
        g = result[k]
        b.plot(t, g / g[0], label=f"{k[2:]} / {g[0]:g}")
    b.set_ylabel("gain / baseline")
    b.set_xlabel("t (s)")
    seen = set()
    for e in result.events:
        if e.kind in _EVENT_STYLE:
            color, ls = _EVENT_STYLE[e.kind]
            for ax in (a, b):
                ax.axvline(e.t, color=color, ls=ls, lw=1.0,
                           label=e.kind if (ax is a and e.kind not in seen) else None)
            seen.add(e.kind)
    a.legend(fontsize=8, ncol=5)
    b.legend(fontsize=8)
    for ax in (a, b):
        ax.grid(alpha=0.3)
    a.set_title("(a) slave under the intelligent switch  (b) gains handed over")
    fig.tight_layout()
    return fig
