"""Gain boxes from the linearised plant: stability limits of the sampled loop [INFERRED].

The thesis gives no search box; the controllers' default boxes were guesses, and the tuned
integral gain sat on the upper edge of one (``Ki = 5000``). Here the box comes from the plant.

1. *Operating point*: the piston sliding at the reference's mean speed ``v0`` (mean |dxref/dt|,
   at least 1 cm/s) at mid-reference in steady state: the spool opened so that both orifice
   flows carry the displacement (Eq. 6, Eq. 9 with ``dp/dt = 0``, leakage neglected), the
   pressure force holding the steady friction (Eq. 2) and the LuGre bristle at its steady
   deflection (Eqs. 3-5). Sliding, not rest: at rest the bristle damping σ1 makes
   the plant look far better damped than it is while tracking.
2. *Linearisation*: the Jacobian of the reference right-hand side
   (:func:`hydrolab.plant.model.rhs`, Eqs. 1-11) by central differences, discretised with a
   zero-order hold at the sample period (matrix exponential), closed with the sampled law of
   :mod:`hydrolab.control.law` (filtered derivative, forward-Euler integral; the command of
   sample k acts over [t_k, t_k+1)).
3. *Limits*: a gain set is stable when the closed loop's spectral radius is below 1. The
   ultimate proportional gain ``Ku`` (P only) and its period come by bisection; the upper edge
   of each gain is the largest value along that axis that keeps the loop stable with the
   other gains at a moderate centre (``Kp = Ku/4``, the others 0), multiplied by
   ``headroom`` (default 1: the stability limit itself; the optimizer, which judges the
   nonlinear window, decides within it).
4. *Valve saturation*: ``Kp_sat = u_max / e_sat`` is the proportional gain at which an error
   of ``e_sat`` (default 5 cm) saturates the valve; it is reported, and caps Kp when lower.

:func:`tune` widens an edge that the optimum sits on (:func:`widen_edges`) and reports it.

References
----------
.. [1] H. E. Merritt, *Hydraulic Control Systems*, Wiley, 1967 (ch. 7: the linearised valve-
       cylinder, hydraulic natural frequency and the stability limit of the position loop).
.. [2] K. J. Åström, B. Wittenmark, *Computer-Controlled Systems*, 3rd ed., 1997 (ZOH
       sampling of a linear plant; stability by the eigenvalues of the sampled loop).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from hydrolab.control.controllers import ControllerSpec
from hydrolab.control.reference import Reference
from hydrolab.errors import ParameterError
from hydrolab.plant import model
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import ServoParams

#: Eigenvalues this close to the unit circle count as marginal, not unstable: the plant has
#: a force-neutral pressure mode (δp1/δp2 = A2/A1) that only the leakages move, at
#: |λ| = 1 − 2e-9 per 1 ms sample, which no gain can shift.
MARGINAL = 1e-6
#: Gain margin (both ways) the tuning and the switch's gate require on the linearised loop
#: [INFERRED]: a supply drop 14 → 11 MPa lowers the valve gain by ~12 %, a 30 % error in cs
#: by 30 %; 1.5 (3.5 dB) covers both, with the loop's other uncertainties on top.
GAIN_MARGIN = 1.5


def operating_point(params: ServoParams, reference: Reference | None = None, *,
                    v0: float | None = None) -> tuple[np.ndarray, float]:
    """The sliding operating point ``(x0 (7,), u0)`` of the linearisation (module docstring)."""
    p = params
    ref = Reference() if reference is None else reference
    if v0 is None:
        t = np.linspace(0.0, 4.0, 4001)
        r = ref.sample(t)
        v0 = float(np.mean(np.abs(np.diff(r)) / (t[1] - t[0])))
        xm = float(np.mean(r))
    else:
        xm = float(ref.sample(0.0))
    v0 = max(float(v0), 0.01)
    # steady sliding: both orifice flows carry the piston's displacement (Eq. 6, Eq. 9 with
    # dp/dt = 0, leakage neglected) and the pressure force holds the steady friction (Eq. 2)
    r2 = (p.A2 / p.A1) ** 2
    force = float(model.steady_friction(v0, p))
    p1 = (force + p.A2 * (p.pt + r2 * p.ps)) / (p.A1 + r2 * p.A2)
    p2 = p.pt + r2 * (p.ps - p1)
    us = p.A1 * v0 / (p.cs * math.sqrt(max(p.ps - p1, 1.0)))
    z = float(model.stribeck_g(v0, p)) / p.sigma0  # steady bristle deflection (dz/dt = 0)
    return np.array([xm, v0, p1, p2, us, 0.0, z]), us / p.k


def sampled_plant(params: ServoParams, dt: float, x0, u0, *,
                  options: ModelOptions | None = None):
    """ZOH-sampled linearisation ``(Ad (7, 7), Bd (7,))`` of Eqs. 1-11 around ``(x0, u0)``."""
    opts = ModelOptions() if options is None else options
    x0 = np.asarray(x0, dtype=float)
    n = x0.size
    scale = np.array([1e-4, 1e-4, 1e3, 1e3, 1e-4, 1e-2, 1e-5])
    A = np.zeros((n, n))
    for i in range(n):
        dx = np.zeros(n)
        dx[i] = scale[i]
        A[:, i] = (model.rhs(x0 + dx, u0, params, opts) - model.rhs(x0 - dx, u0, params, opts)) \
            / (2 * scale[i])
    du = 1e-4
    B = (model.rhs(x0, u0 + du, params, opts) - model.rhs(x0, u0 - du, params, opts)) / (2 * du)
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = A * dt
    M[:n, n] = B * dt
    E = expm(M)
    return E[:n, :n], E[:n, n]


def closed_loop_matrix(Ad, Bd, spec: ControllerSpec, gains) -> np.ndarray:
    """The sampled closed loop (plant, integral term, derivative filter, previous error) of a
    PID-family law (:mod:`hydrolab.control.law`) at zero reference: ``z_{k+1} = Φ z_k``."""
    kp, ki, kd = _pid(spec, gains)
    h, tf = spec.dt, spec.derivative_filter
    n = Ad.shape[0]
    C = np.zeros(n)
    C[0] = 1.0
    a, b = tf / (tf + h), kd / (tf + h)
    # state [x (n), I, d = D_{k-1}, e_{k-1}];  e_k = -C x_k
    N = n + 3
    # D_k = a d + b (e_k - e_prev);  v_k = kp e_k + I + D_k
    Dk = np.zeros(N)
    Dk[:n] = -b * C
    Dk[n + 1] = a
    Dk[n + 2] = -b
    vk = Dk.copy()
    vk[:n] += -kp * C
    vk[n] += 1.0
    Phi = np.zeros((N, N))
    Phi[:n, :n] = Ad
    Phi[:n, :] += np.outer(Bd, vk)
    Phi[n, n] = 1.0
    Phi[n, :n] += -h * ki * C
    Phi[n + 1, :] = Dk
    Phi[n + 2, :n] = -C
    return Phi


def _pid(spec, gains):
    g = np.asarray(gains, dtype=float)
    if spec.kind == "p":
        return g[0], 0.0, 0.0
    if spec.kind == "pi":
        return g[0], g[1], 0.0
    if spec.kind == "pd":
        return g[0], 0.0, g[1]
    if spec.kind == "pid":
        return g[0], g[1], g[2]
    raise ParameterError(f"gain boxes are derived for P/PI/PD/PID laws, not {spec.kind!r}")


def spectral_radius(Ad, Bd, spec, gains, gain_margin: float = 1.0) -> float:
    """Largest |eigenvalue| of the sampled closed loop (< 1: stable); with ``gain_margin``
    > 1 the largest over the plant's input gain scaled by 1, ``gain_margin`` and
    ``1/gain_margin`` (stable for all three: a gain margin both ways)."""
    out = 0.0
    for f in ((1.0,) if gain_margin == 1.0 else (1.0, gain_margin, 1.0 / gain_margin)):
        ev = np.linalg.eigvals(closed_loop_matrix(Ad, f * np.asarray(Bd), spec, gains))
        out = max(out, float(np.max(np.abs(ev))))
    return out


def spectral_radii(Ad, Bd, spec, gains, gain_margin: float = 1.0) -> np.ndarray:
    """:func:`spectral_radius` of every row of ``gains`` (n, n_gains), in one batched
    eigenvalue call: the closed loop is affine in the gains, so ``Φ(θ) = Φ₀ + Σ θ_i Φ_i``."""
    G = np.atleast_2d(np.asarray(gains, dtype=float))
    out = np.zeros(G.shape[0])
    n_g = G.shape[1]
    for f in ((1.0,) if gain_margin == 1.0 else (1.0, gain_margin, 1.0 / gain_margin)):
        B = f * np.asarray(Bd)
        base = closed_loop_matrix(Ad, B, spec, np.zeros(n_g))
        parts = []
        for i in range(n_g):
            e = np.zeros(n_g)
            e[i] = 1.0
            parts.append(closed_loop_matrix(Ad, B, spec, e) - base)
        Phi = base[None] + np.einsum("ni,ijk->njk", G, np.array(parts))
        out = np.maximum(out, np.max(np.abs(np.linalg.eigvals(Phi)), axis=1))
    return out


def _edge(stable, lo, hi, iters=40):
    """Largest value in [lo, hi] with ``stable(value)``, by bisection (``stable(lo)`` holds)."""
    if stable(hi):
        return hi
    for _ in range(iters):
        mid = 0.5 * (lo + hi)
        if stable(mid):
            lo = mid
        else:
            hi = mid
    return lo


@dataclass(frozen=True)
class GainBox:
    """A search box derived from the linearised plant.

    Attributes
    ----------
    bounds : tuple of (low, high)
        The box, in the order of the spec's gain names.
    Ku : float
        Ultimate proportional gain of the sampled loop (V/m).
    period_u : float
        Period of the oscillation at ``Ku`` (s; from the angle of the critical eigenvalue).
    Kp_sat : float
        Proportional gain at which an error of ``e_sat`` saturates the valve (V/m).
    operating_point : ndarray (7,)
    limits : dict
        Stability limit along each gain axis (before headroom and the saturation cap).
    """

    bounds: tuple
    Ku: float
    period_u: float
    Kp_sat: float
    operating_point: np.ndarray
    limits: dict

    def summary(self) -> str:
        b = ", ".join(f"{k} in [{lo:.4g}, {hi:.4g}]" for k, (lo, hi) in
                      zip(self.limits, self.bounds, strict=True))
        return (f"gain box from the linearised plant: {b}; ultimate gain Ku = {self.Ku:.4g} V/m "
                f"(period {self.period_u * 1e3:.1f} ms), valve saturates at Kp = "
                f"{self.Kp_sat:.4g} V/m for a {0.05 * 1e2:g} cm error")


def gain_box(params: ServoParams | None = None, spec: ControllerSpec | None = None,
             reference: Reference | None = None, *, headroom: float = 1.0,
             e_sat: float = 0.05, options: ModelOptions | None = None) -> GainBox:
    """Derive a search box for ``spec``'s gains from the plant ``params`` (module docstring).

    Parameters
    ----------
    params : ServoParams, optional
        The simulator's parameters (default Tables 1-2).
    spec : ControllerSpec, optional
        A P, PI, PD or PID law (default PID).
    reference : Reference, optional
        Sets the operating point's speed and position (default the 0.1 m, 0.5 Hz sine).
    headroom : float
        Factor on each axis's stability limit (default 1).
    e_sat : float
        Error (m) at which ``Kp_sat`` saturates the valve.

    Returns
    -------
    GainBox
    """
    p = ServoParams() if params is None else params
    spec = ControllerSpec() if spec is None else spec
    if spec.kind not in ("p", "pi", "pd", "pid"):
        raise ParameterError(f"gain boxes are derived for P/PI/PD/PID laws, not {spec.kind!r}")
    if not (isinstance(headroom, (int, float)) and 0 < headroom <= 10):
        raise ParameterError(f"headroom must be in (0, 10], got {headroom!r}")
    if not (isinstance(e_sat, (int, float)) and e_sat > 0):
        raise ParameterError(f"e_sat must be > 0 m, got {e_sat!r}")
    x0, u0 = operating_point(p, reference)
    Ad, Bd = sampled_plant(p, spec.dt, x0, u0, options=options)
    pid = ControllerSpec("pid", dt=spec.dt, derivative_filter=spec.derivative_filter)

    def stable(kp, ki=0.0, kd=0.0):
        return spectral_radius(Ad, Bd, pid, (kp, ki, kd)) < 1.0 + MARGINAL

    ku = _edge(lambda k: stable(k), 1e-3, 1e5)
    ev = np.linalg.eigvals(closed_loop_matrix(Ad, Bd, pid, (ku * 1.001, 0.0, 0.0)))
    crit = ev[np.argmax(np.abs(ev))]
    ang = abs(np.angle(crit))
    period = 2 * math.pi * spec.dt / ang if ang > 1e-9 else math.inf
    kc = ku / 4
    ki_lim = _edge(lambda k: stable(kc, k, 0.0), 0.0, 1e7)
    kd_lim = _edge(lambda k: stable(kc, 0.0, k), 0.0, 1e3)
    kp_sat = spec.u_max / e_sat
    kp_hi = min(headroom * ku, max(kp_sat, ku / 2))
    lims = {"Kp": ku, "Ki": ki_lim, "Kd": kd_lim}
    his = {"Kp": kp_hi, "Ki": headroom * ki_lim, "Kd": headroom * kd_lim}
    bounds = tuple((0.0, float(his[n])) for n in spec.gain_names)
    return GainBox(bounds=bounds, Ku=float(ku), period_u=float(period), Kp_sat=float(kp_sat),
                   operating_point=x0, limits={n: float(lims[n]) for n in spec.gain_names})


def widen_edges(bounds, x, *, rel: float = 0.01, factor: float = 2.0):
    """Widen the upper edges that ``x`` sits on (within ``rel`` of the width) by ``factor``.

    Returns ``(new_bounds, names_of_widened_indices)``; lower edges at 0 stay (gains of a
    negative-feedback loop are not negative)."""
    out, hit = [], []
    for i, ((lo, hi), v) in enumerate(zip(bounds, x, strict=True)):
        if hi - v <= rel * (hi - lo):
            out.append((lo, lo + factor * (hi - lo)))
            hit.append(i)
        else:
            out.append((lo, hi))
    return tuple(out), hit


__all__ = ["GainBox", "closed_loop_matrix", "gain_box", "operating_point", "sampled_plant",
           "spectral_radii", "spectral_radius", "widen_edges"]
