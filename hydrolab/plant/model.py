"""Pure-numpy reference model of the test bed: one function per equation of docs/model.md §2.2.

This module is the readable statement of the physics, and the independent reference the numba
kernels (:mod:`hydrolab.plant.kernels`) are tested against. All functions broadcast over numpy
arrays. State vector ``x = [xp, vp, p1, p2, us, dus, z]`` (docs/model.md §2.1).

References
----------
Roozbahani, H. (2015). Novel control, haptic and calibration methods for teleoperated
electrohydraulic servo systems. Acta Univ. Lappeenrantaensis 650, LUT, ch. 2, Eqs. 1-11.
Canudas de Wit, C., Olsson, H., Åström, K. J., Lischinsky, P. (1995). A new model for control of
systems with friction. IEEE TAC 40(3), 419-425 (LuGre).
"""

from __future__ import annotations

import numpy as np

from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import ServoParams

STATE_NAMES = ("xp", "vp", "p1", "p2", "us", "dus", "z")
U_MAX = 10.0  #: valve command saturation, V (docs/model.md §4.3)


def saturate(u):
    """Valve command saturation at ±10 V."""
    return np.clip(u, -U_MAX, U_MAX)


def valve_accel(us, dus, u, p: ServoParams):
    """Eq. 1: second-order valve, ``d²us/dt² = k ωn² u − 2 ζ ωn dus − ωn² us``."""
    return p.k * p.wn**2 * saturate(u) - 2.0 * p.zeta * p.wn * dus - p.wn**2 * us


def stribeck_g(vp, p: ServoParams):
    """Eq. 5: ``g(vp) = (Fc + (Fs − Fc) exp(−(vp/vs)²)) / σ0`` (m)."""
    return (p.Fc + (p.Fs - p.Fc) * np.exp(-((vp / p.vs) ** 2))) / p.sigma0


def bristle_rate(vp, z, p: ServoParams):
    """Eq. 4: ``dz/dt = vp − |vp| z / g(vp)``."""
    return vp - np.abs(vp) * z / stribeck_g(vp, p)


def friction_force(vp, z, p: ServoParams):
    """Eq. 3: ``Ff = σ0 z + σ1 dz/dt + kv vp`` (N)."""
    return p.sigma0 * z + p.sigma1 * bristle_rate(vp, z, p) + p.kv * vp


def steady_friction(vp, p: ServoParams):
    """Steady-state LuGre friction at constant velocity: ``sign(v) σ0 g(v) + kv v``."""
    return np.sign(vp) * p.sigma0 * stribeck_g(vp, p) + p.kv * vp


def orifice(dp, dp_lam):
    """Orifice law of Eq. 6, ``sign(Δp)·sqrt|Δp|``, as ``Δp/(Δp² + dp_lam²)^(1/4)``.

    Equal to the printed law to ``(dp_lam/Δp)²/4`` relative outside the laminar band
    ``|Δp| ≲ dp_lam`` (default 1 kPa, :class:`~hydrolab.plant.options.ModelOptions`), linear
    and smooth inside it. The compiled right-hand side (:func:`hydrolab.plant.kernels.rhs`,
    shared by the scalar kernels and the lanes) evaluates the same expression.
    """
    return dp / np.sqrt(np.sqrt(dp * dp + dp_lam * dp_lam))


def valve_flows(us, p1, p2, ps, pt, p: ServoParams, opts: ModelOptions):
    """Eq. 6: flows into chamber 1 (Q1) and out of chamber 2 (Q2), m³/s.

    For ``us ≥ 0`` the edges P→A and B→T are open; for ``us < 0`` A→T and P→B. The spool
    signal is used directly as the opening.
    """
    pos = us >= 0
    dp1 = np.where(pos, ps - p1, p1 - pt)
    dp2 = np.where(pos, p2 - pt, ps - p2)
    q1 = p.cs * us * orifice(dp1, opts.dp_lam)
    q2 = p.cs * us * orifice(dp2, opts.dp_lam)
    return q1, q2


def leakage_flows(us, p1, p2, ps, pt, p: ServoParams, opts: ModelOptions):
    """Eqs. 7-8 (and the four-edge option, docs/model.md §2.3): net leakage into chambers 1 and 2.

    Returns ``(qin1, qin2)``: with the printed model ``qin1 = QLi − QL1`` and
    ``qin2 = −QLi − QL2`` where ``QLi = Li (p2 − p1)``, ``QLj = lj (pj − pt)``.
    """
    qli = p.Li * (p2 - p1)
    if opts.leakage == "printed":
        return qli - p.l1 * (p1 - pt), -qli - p.l2 * (p2 - pt)

    def f(usi):
        return np.maximum(0.0, 1.0 - np.abs(us - usi) / opts.leak_width)

    qe1 = p.l1 * f(p.us1) * (ps - p1)  # P -> A
    qe2 = p.l2 * f(p.us2) * (p1 - pt)  # A -> T
    qe3 = p.l3 * f(p.us3) * (ps - p2)  # P -> B
    qe4 = p.l4 * f(p.us4) * (p2 - pt)  # B -> T
    return qli + qe1 - qe2, -qli + qe3 - qe4


def bulk_modulus(pressure, p: ServoParams):
    """Eq. 10: ``βe = a1 Emax log10(a2 p / pmax + a3)`` with ``p`` clamped at 0 (Pa)."""
    return p.a1 * p.Emax * np.log10(p.a2 * np.maximum(pressure, 0.0) / p.pmax + p.a3)


def volumes(xp, p: ServoParams):
    """Eq. 11: ``V1 = A1 xp + v01``, ``V2 = A2 (L − xp) + v02`` (m³)."""
    return p.A1 * xp + p.v01, p.A2 * (p.L - xp) + p.v02


def net_force(x, p: ServoParams, f_ext=0.0):
    """Eq. 2 right-hand side: ``p1 A1 − p2 A2 − Ff + f_ext`` (N)."""
    xp, vp, p1, p2, us, dus, z = x
    return p1 * p.A1 - p2 * p.A2 - friction_force(vp, z, p) + f_ext


def rhs(x, u, p: ServoParams, opts: ModelOptions | None = None, *, ps=None, pt=None, f_ext=0.0,
        m=None):
    """Time derivative of the state, Eqs. 1-11 plus the end stops (docs/model.md §2.2 item 10).

    Parameters
    ----------
    x : array_like, shape (7,) or (7, n)
        State ``[xp, vp, p1, p2, us, dus, z]``.
    u : float or array
        Valve command (V), saturated at ±10 V.
    p : ServoParams
    opts : ModelOptions, optional
    ps, pt, m : float, optional
        Supply and tank pressure (Pa) and moving mass (kg); default from ``p``.
    f_ext : float
        External force on the piston along +xp (N), e.g. a contact force.

    Returns
    -------
    numpy.ndarray
        ``dx/dt``, same shape as ``x``.

    Notes
    -----
    End stops are inelastic [INFERRED]: while the piston is at a stop (``xp ≤ 0`` with
    ``vp ≤ 0``, or ``xp ≥ L`` with ``vp ≥ 0``) and the net force pushes it outward, its
    acceleration is zero; the pressures keep evolving. The integrator zeroes ``vp`` on impact.
    """
    opts = ModelOptions() if opts is None else opts
    ps = p.ps if ps is None else ps
    pt = p.pt if pt is None else pt
    m = p.m if m is None else m
    x = np.asarray(x, dtype=np.float64)
    xp, vp, p1, p2, us, dus, z = x
    dz = bristle_rate(vp, z, p)
    force = p1 * p.A1 - p2 * p.A2 - (p.sigma0 * z + p.sigma1 * dz + p.kv * vp) + f_ext
    held = ((xp <= 0.0) & (vp <= 0.0) & (force < 0.0)) | ((xp >= p.L) & (vp >= 0.0) & (force > 0.0))
    acc = np.where(held, 0.0, force / m)
    q1, q2 = valve_flows(us, p1, p2, ps, pt, p, opts)
    qin1, qin2 = leakage_flows(us, p1, p2, ps, pt, p, opts)
    v1, v2 = volumes(xp, p)
    sign2 = 1.0 if opts.p2_sign == "physical" else -1.0
    dp1 = bulk_modulus(p1, p) / v1 * (q1 - p.A1 * vp + qin1)
    dp2 = bulk_modulus(p2, p) / v2 * (-q2 + sign2 * p.A2 * vp + qin2)
    ddus = valve_accel(us, dus, u, p)
    return np.array([vp, acc, dp1, dp2, dus, ddus, dz])


def equilibrium_state(p: ServoParams, xp: float = None, *, pt=None) -> np.ndarray:
    """An exact equilibrium at u = 0: valve closed, both chambers at tank pressure.

    With ``us = 0`` no valve flow passes and the leakages of Eqs. 7-8 vanish only at
    ``p1 = p2 = pt``; the net pressure force ``pt (A1 − A2)`` is then held by the bristles,
    ``z = pt (A1 − A2) / σ0``, at ``vp = 0`` (so ``dz/dt = 0``). Every derivative is zero.
    """
    pt = p.pt if pt is None else pt
    xp = 0.5 * p.L if xp is None else xp
    return np.array([xp, 0.0, pt, pt, 0.0, 0.0, pt * (p.A1 - p.A2) / p.sigma0])
