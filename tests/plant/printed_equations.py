"""An independent implementation of the printed plant equations (thesis Eqs. 1-11).

Written apart from :mod:`hydrolab.plant` (it imports nothing of it): its own right-hand side,
with Eq. 6 as printed — ``Q = cs·us·sign(Δp)·sqrt|Δp|``, no laminar band — and its own
integrators:

* :func:`rk4_trajectory` — classical RK4 on all seven states (the valve too, not its exact
  transition) at a fixed 1 µs step, compiled with numba so that seconds of simulated time take
  seconds;
* :func:`radau_trajectory` — scipy's Radau at rtol 1e-10 on a plain-Python copy of the same
  equations, restarted at every held input sample; used to check the RK4 reference itself.

Both hold the valve command constant over each 1 ms sample (zero-order hold) and saturate it at
±10 V. End stops are not modelled: callers keep the piston inside the stroke and check it.

Parameters are given as a mapping of the canonical names (``A1 A2 L m ps pt v01 v02 a1 a2 a3
Emax pmax cs Fc Fs k kv l1 l2 Li vs zeta sigma0 sigma1 wn``), SI units; the printed leakage
model (Eqs. 7-8) and the physical sign ``+A2·vp`` of Eq. 9 for chamber 2.

References
----------
Roozbahani, H. (2015). Novel control, haptic and calibration methods for teleoperated
electrohydraulic servo systems. Acta Univ. Lappeenrantaensis 650, LUT, ch. 2, Eqs. 1-11.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from scipy.integrate import solve_ivp

NAMES = ("A1", "A2", "L", "m", "ps", "pt", "v01", "v02", "a1", "a2", "a3", "Emax", "pmax",
         "cs", "Fc", "Fs", "k", "kv", "l1", "l2", "Li", "vs", "zeta", "sigma0", "sigma1", "wn")


def pack(values) -> np.ndarray:
    """Parameter mapping (or object with those attributes) -> vector in :data:`NAMES` order."""
    get = values.__getitem__ if isinstance(values, dict) else (lambda n: getattr(values, n))
    return np.array([float(get(n)) for n in NAMES])


def _f(y, u, q):
    """Eqs. 1-11, exact orifice law. ``y = [xp, vp, p1, p2, us, dus, z]``, ``q`` packed."""
    (A1, A2, L, m, ps, pt, v01, v02, a1, a2, a3, Emax, pmax, cs, Fc, Fs, k, kv, l1, l2, Li,
     vs, zeta, sig0, sig1, wn) = q
    xp, vp, p1, p2, us, dus, z = y
    u = min(10.0, max(-10.0, u))
    # Eq. 1, valve
    ddus = k * wn * wn * u - 2.0 * zeta * wn * dus - wn * wn * us
    # Eqs. 3-5, LuGre
    g = (Fc + (Fs - Fc) * math.exp(-(vp / vs) ** 2)) / sig0
    dz = vp - abs(vp) / g * z
    Ff = sig0 * z + sig1 * dz + kv * vp
    # Eq. 2
    acc = (p1 * A1 - p2 * A2 - Ff) / m
    # Eq. 6, printed turbulent law
    if us >= 0.0:
        da, db = ps - p1, p2 - pt
    else:
        da, db = p1 - pt, ps - p2
    Q1 = cs * us * math.copysign(math.sqrt(abs(da)), da) if da != 0.0 else 0.0
    Q2 = cs * us * math.copysign(math.sqrt(abs(db)), db) if db != 0.0 else 0.0
    # Eqs. 7-8
    QLi = Li * (p2 - p1)
    QL1 = l1 * (p1 - pt)
    QL2 = l2 * (p2 - pt)
    # Eqs. 10-11
    be1 = a1 * Emax * math.log10(a2 * max(p1, 0.0) / pmax + a3)
    be2 = a1 * Emax * math.log10(a2 * max(p2, 0.0) / pmax + a3)
    V1 = A1 * xp + v01
    V2 = A2 * (L - xp) + v02
    # Eq. 9 (+A2·vp for chamber 2)
    dp1 = be1 / V1 * (Q1 - A1 * vp + QLi - QL1)
    dp2 = be2 / V2 * (-Q2 + A2 * vp - QLi - QL2)
    return vp, acc, dp1, dp2, dus, ddus, dz


_f_jit = nb.njit(cache=True)(_f)


@nb.njit(cache=True)
def _rk4(x0, u, q, dt, nsub):
    n = u.shape[0]
    out = np.empty((n, 7))
    y = x0.copy()
    out[0] = y
    h = dt / nsub
    k1 = np.empty(7)
    k2 = np.empty(7)
    k3 = np.empty(7)
    k4 = np.empty(7)
    t = np.empty(7)
    for i in range(n - 1):
        uk = u[i]
        for _ in range(nsub):
            r = _f_jit(y, uk, q)
            for j in range(7):
                k1[j] = r[j]
                t[j] = y[j] + 0.5 * h * k1[j]
            r = _f_jit(t, uk, q)
            for j in range(7):
                k2[j] = r[j]
                t[j] = y[j] + 0.5 * h * k2[j]
            r = _f_jit(t, uk, q)
            for j in range(7):
                k3[j] = r[j]
                t[j] = y[j] + h * k3[j]
            r = _f_jit(t, uk, q)
            for j in range(7):
                k4[j] = r[j]
                y[j] += h / 6.0 * (k1[j] + 2.0 * k2[j] + 2.0 * k3[j] + k4[j])
        out[i + 1] = y
    return out


def rk4_trajectory(u, params, x0, *, dt=1e-3, step=1e-6):
    """States at every sample: RK4 at a fixed ``step`` (default 1 µs) with ``u[k]`` held."""
    nsub = int(round(dt / step))
    out = _rk4(np.asarray(x0, float), np.asarray(u, float), pack(params), dt, nsub)
    _check_stroke(out, params)
    return out


def radau_trajectory(u, params, x0, *, dt=1e-3, rtol=1e-10):
    """States at every sample: scipy Radau at ``rtol``, restarted at every held sample.

    Absolute tolerances 1e-12 m, 1e-10 m/s, 1e-3 Pa, 1e-9 V, 1e-7 V/s, 1e-12 m.
    """
    q = tuple(pack(params))
    atol = np.array([1e-12, 1e-10, 1e-3, 1e-3, 1e-9, 1e-7, 1e-12])
    n = len(u)
    out = np.empty((n, 7))
    y = np.array(x0, dtype=float)
    out[0] = y
    for i in range(n - 1):
        sol = solve_ivp(lambda _t, yy, uk=float(u[i]): _f(yy, uk, q), (0.0, dt), y,
                        method="Radau", rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(sol.message)
        y = sol.y[:, -1]
        out[i + 1] = y
    _check_stroke(out, params)
    return out


def _check_stroke(out, params):
    L = pack(params)[NAMES.index("L")]
    if not (np.all(np.isfinite(out)) and out[:, 0].min() > 0.0 and out[:, 0].max() < L):
        raise RuntimeError("the reference left the stroke (end stops are not modelled)")


def rig_profile(n=6000, dt=1e-3, seed=11):
    """A 6 s multi-sine with steps: 6 tones in 0.4-10 Hz (1.2 V peak) on valve steps of
    +1.5, -2, +1, -1 V (one each 1.2 s from 0.3 s), zero in the last 0.5 s."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    f = rng.uniform(0.4, 10.0, 6)
    ph = rng.uniform(0.0, 2 * np.pi, 6)
    ms = (np.sin(2 * np.pi * f[:, None] * t + ph[:, None]) / f[:, None] ** 0.5).sum(0)
    u = 1.2 * ms / np.abs(ms).max()
    level = np.zeros(n)
    for t0, v in ((0.3, 1.5), (1.5, -2.0), (2.7, 1.0), (3.9, -1.0), (5.1, 0.0)):
        level[t >= t0] = v
    u = u + level
    u[t >= 5.5] = 0.0
    return u
