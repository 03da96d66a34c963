"""numba kernels of the plant: the equations of :mod:`hydrolab.plant.model`, compiled.

Integration scheme (one sample of length ``h`` with the valve command held, zero-order hold):

* The valve (Eq. 1) is linear with a constant input over the sample and is fed by nothing
  else, so it is propagated *exactly* with its 2×2 transition matrix ``Φ(τ) = exp(A τ)``.
* The rest of the state ``[xp, vp, p1, p2, z]`` is advanced by classical RK4 with ``n_sub``
  equal sub-steps, the stage values of ``us`` taken from the exact valve solution.
* ``n_sub`` is chosen per sample from a stiffness estimate (the largest of the pressure
  eigenvalues ``βe/V·∂Q/∂p`` — large when an orifice is nearly balanced and a chamber small —
  and the hydraulic natural frequency): ``n_sub = ceil(h·λ/c)`` with ``c = substep_factor``.
  In ordinary operation that is one RK4 step per 1 ms sample; a sample in which the spool
  signal crosses zero (Eq. 6 switches edges: a kink) gets at least :data:`N_CROSS`.
* End stops (docs/model.md §2.2 item 10) are inelastic: a sub-step that crosses ``0`` or
  ``L`` lands on the stop with ``vp = 0``; while the net force pushes outward the piston stays
  there.

The physics is written once: :func:`rhs` (Eqs. 2-11) and :func:`rk4_substep` (one RK4
sub-step) serve the scalar kernels here and the vectorised batch of
:mod:`hydrolab.plant.lanes`; they read parameter ``q`` at ``P[o + s·q]`` (``o``, ``s``
compile-time constants of each caller) and take the options lanes do not cover as a
compile-time flag. The numpy :mod:`hydrolab.plant.model` is the independent reference they
are tested against.

The parameter vector ``P`` is :meth:`ServoParams.to_vector`, read by name through the layout
:data:`~hydrolab.plant.packs.SP` (``P[SP.cs]``); ``O`` is :func:`pack_options`, layout
:data:`~hydrolab.plant.packs.OPT`; the valve cache has layout :data:`~hydrolab.plant.packs.VC`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from hydrolab.plant import vmath as vm
from hydrolab.plant.packs import (
    N_CACHE,
    N_OPTIONS,
    N_PARAMS,
    N_PLANT,
    OPT,
    PL,
    RUN,
    SIG,
    SP,
    VC,
)
from hydrolab.plant.packs import pack_options as pack_options  # re-exported: pk.pack_options
from hydrolab.plant.packs import unpack_contact as unpack_contact

STATUS_OK = 0
STATUS_NONFINITE = 1
STATUS_PRESSURE = 2
P_FAIL_LOW = -10.0e6   #: a pressure below this is numerical failure, not physics (Pa)
P_FAIL_HIGH = 100.0e6  #: a pressure above this is numerical failure (Pa)
U_MAX = 10.0
N_CROSS = 4  #: least RK4 sub-steps of a sample in which the spool signal crosses zero ...
US_CROSS = 0.01  #: ... by a swing of more than this (V); the kink is ∝ the swing

_jit = nb.njit(cache=True, fastmath=False, error_model="numpy")
_jit_inline = nb.njit(cache=True, fastmath=False, error_model="numpy", inline="always")


@_jit_inline
def valve_transition(zeta, wn, tau):
    """Entries (f11, f12, f21, f22) of exp(A τ), A = [[0, 1], [−ωn², −2ζωn]]."""
    s = zeta * wn
    d = 1.0 - zeta * zeta
    ex = math.exp(-s * tau)
    if d > 1e-12:
        wd = wn * math.sqrt(d)
        c = math.cos(wd * tau)
        sn = math.sin(wd * tau) / wd
    elif d < -1e-12:
        wd = wn * math.sqrt(-d)
        c = math.cosh(wd * tau)
        sn = math.sinh(wd * tau) / wd
    else:
        c = 1.0
        sn = tau
    return ex * (c + s * sn), ex * sn, -ex * wn * wn * sn, ex * (c - s * sn)


@_jit_inline
def contact_force(xp, vp, O):
    """Hunt–Crossley contact force on the piston (N, ≤ 0), zero without contact."""
    if O[OPT.contact] == 0.0:
        return 0.0
    delta = xp - O[OPT.contact_x_c]
    if delta <= 0.0:
        return 0.0
    dn = delta ** O[OPT.contact_n]
    f = O[OPT.contact_k] * dn + O[OPT.contact_lam] * dn * vp
    return -f if f > 0.0 else 0.0


@_jit_inline
def rhs(y, us, env, P, o, s, O, general):
    """Derivatives ``(dxp, dvp, dp1, dp2, dz)`` of ``y = (xp, vp, p1, p2, z)`` for a given
    spool signal ``us`` (Eqs. 2-11): the one statement of the physics in the compiled core.

    ``env = (ps, pt, 1/m, f_ext, dp_lam², p2_sign)``. Parameter ``q`` (an offset of
    :data:`~hydrolab.plant.packs.SP`) is read at ``P[o + s·q]``: the scalar kernels pass
    ``P, 0, 1`` (``P[q]``), :mod:`hydrolab.plant.lanes` its block, the lane's first parameter
    element and the lane count, so that after inlining each path loads what a copy of the
    equations written for it would load.
    ``general`` is a compile-time constant of each caller (``P``, ``O`` are
    :func:`~hydrolab.plant.vmath.data_ptr` pointers). ``True`` in the scalar kernels: the
    four-edge leakage option and the contact model of ``O`` are honoured, and the open edges
    and the end-stop hold are predicted branches (written as selects, which put the
    comparisons on the critical path, the single trajectory measured 5-7 % slower). ``False``
    in :mod:`hydrolab.plant.lanes`: default leakage, no contact (those branches fold away),
    the two choices as :func:`~hydrolab.plant.vmath.select`, so that the body vectorises.
    ``exp``, ``log``, ``sqrt`` are those of :mod:`hydrolab.plant.vmath` (about 1 ulp and
    vectorisable), so a set gives the same bits in a vectorised batch and alone.
    Divisions are merged pairwise (one reciprocal serves two quotients).
    """
    xp, vp, p1, p2, z = y
    ps, pt, inv_m, fext, lam2, p2sign = env
    # LuGre friction, Eqs. 3-5
    r = vp / P[o + s * SP.vs]
    fc = P[o + s * SP.Fc]
    gs = fc + (P[o + s * SP.Fs] - fc) * vm.exp(-r * r)
    # valve flows, Eq. 6: sign(d) sqrt|d| as d / (d^2 + dp_lam^2)^(1/4) (laminar band
    # dp_lam, default 1 kPa: the printed law outside it; model.orifice)
    if not general:  # lanes: selects
        pos = us >= 0.0
        d1 = vm.select(pos, ps - p1, p1 - pt)
        d2 = vm.select(pos, p2 - pt, ps - p2)
    elif us >= 0.0:
        d1 = ps - p1
        d2 = p2 - pt
    else:
        d1 = p1 - pt
        d2 = ps - p2
    r1 = vm.sqrt(vm.sqrt(d1 * d1 + lam2))
    r2 = vm.sqrt(vm.sqrt(d2 * d2 + lam2))
    # bulk modulus Eq. 10 (log10, p clamped at 0) and volumes Eq. 11
    cb = P[o + s * SP.a1] * P[o + s * SP.Emax] * 0.4342944819032518
    ap = P[o + s * SP.a2] / P[o + s * SP.pmax]
    b1 = cb * vm.log(ap * vm.fmax(p1, 0.0) + P[o + s * SP.a3])
    b2 = cb * vm.log(ap * vm.fmax(p2, 0.0) + P[o + s * SP.a3])
    a1 = P[o + s * SP.A1]
    a2 = P[o + s * SP.A2]
    L = P[o + s * SP.L]
    v1 = a1 * xp + P[o + s * SP.v01]
    v2 = a2 * (L - xp) + P[o + s * SP.v02]
    inv = 1.0 / (gs * r1 * r2 * v1 * v2)
    sig0 = P[o + s * SP.sigma0]
    dz = vp - abs(vp) * z * sig0 * (r1 * r2 * v1 * v2) * inv
    force = (p1 * a1 - p2 * a2 - (sig0 * z + P[o + s * SP.sigma1] * dz + P[o + s * SP.kv] * vp)
             + fext)
    force += contact_force(xp, vp, O) if general else 0.0
    acc = force * inv_m
    # end stops (docs/model.md §2.2 item 10): held while the net force pushes outward
    if general:
        if (xp <= 0.0 and vp <= 0.0 and force < 0.0) or (xp >= L and vp >= 0.0 and force > 0.0):
            acc = 0.0
    else:  # lanes: the same condition as a select
        acc = vm.select(((xp <= 0.0) & (vp <= 0.0) & (force < 0.0))
                        | ((xp >= L) & (vp >= 0.0) & (force > 0.0)), 0.0, acc)
    csu = P[o + s * SP.cs] * us * (gs * v1 * v2) * inv
    q1 = csu * d1 * r2
    q2 = csu * d2 * r1
    # leakage, Eqs. 7-8 or the four-edge option (docs/model.md §2.3)
    qli = P[o + s * SP.Li] * (p2 - p1)
    if general and O[OPT.leakage] != 0.0:
        w = O[OPT.leak_width]
        f1 = max(0.0, 1.0 - abs(us - P[o + s * SP.us1]) / w)
        f2 = max(0.0, 1.0 - abs(us - P[o + s * SP.us2]) / w)
        f3 = max(0.0, 1.0 - abs(us - P[o + s * SP.us3]) / w)
        f4 = max(0.0, 1.0 - abs(us - P[o + s * SP.us4]) / w)
        qin1 = qli + P[o + s * SP.l1] * f1 * (ps - p1) - P[o + s * SP.l2] * f2 * (p1 - pt)
        qin2 = -qli + P[o + s * SP.l3] * f3 * (ps - p2) - P[o + s * SP.l4] * f4 * (p2 - pt)
    else:
        qin1 = qli - P[o + s * SP.l1] * (p1 - pt)
        qin2 = -qli - P[o + s * SP.l2] * (p2 - pt)
    gv = gs * r1 * r2 * inv
    dp1 = b1 * v2 * gv * (q1 - a1 * vp + qin1)
    dp2 = b2 * v1 * gv * (-q2 + p2sign * a2 * vp + qin2)
    return vp, acc, dp1, dp2, dz


@_jit_inline
def derivs(xp, vp, p1, p2, us, z, ps, pt, inv_m, fext, P, O):
    """:func:`rhs` of one parameter vector ``P`` and options ``O`` (``inv_m`` is 1/m)."""
    env = (ps, pt, inv_m, fext, O[OPT.dp_lam] * O[OPT.dp_lam], O[OPT.p2_sign])
    return rhs((xp, vp, p1, p2, z), us, env, vm.data_ptr(P), 0, 1, vm.data_ptr(O), True)


@_jit_inline
def rk4_substep(y, e, de, target, phi, hs, env, P, o, s, O, general):
    """One RK4 sub-step of length ``hs`` of ``y = (xp, vp, p1, p2, z)`` (:func:`rhs`), the
    valve exact (Eq. 1): ``e = us − target`` and ``de = dus/dt`` propagate by
    ``phi = (a11, a12, b11, b12, b21, b22)``, the first row of Φ(hs/2) and Φ(hs). An end stop
    crossed lands the piston on it with ``vp = 0``. Returns ``(y, e, de)`` at the step's end.

    The one RK4 body of the compiled core: :func:`rk4_sample` loops over it and
    :func:`hydrolab.plant.lanes.step_lanes` calls it per lane (``general`` as in :func:`rhs`).
    """
    xp, vp, p1, p2, z = y
    a11, a12, b11, b12, b21, b22 = phi
    us0 = target + e
    usm = target + a11 * e + a12 * de
    en = b11 * e + b12 * de
    den = b21 * e + b22 * de
    us1 = target + en
    k1x, k1v, k1p, k1q, k1z = rhs(y, us0, env, P, o, s, O, general)
    hh = 0.5 * hs
    k2x, k2v, k2p, k2q, k2z = rhs((xp + hh * k1x, vp + hh * k1v, p1 + hh * k1p, p2 + hh * k1q,
                                   z + hh * k1z), usm, env, P, o, s, O, general)
    k3x, k3v, k3p, k3q, k3z = rhs((xp + hh * k2x, vp + hh * k2v, p1 + hh * k2p, p2 + hh * k2q,
                                   z + hh * k2z), usm, env, P, o, s, O, general)
    k4x, k4v, k4p, k4q, k4z = rhs((xp + hs * k3x, vp + hs * k3v, p1 + hs * k3p, p2 + hs * k3q,
                                   z + hs * k3z), us1, env, P, o, s, O, general)
    s6 = hs / 6.0
    xp += s6 * (k1x + 2.0 * (k2x + k3x) + k4x)
    vp += s6 * (k1v + 2.0 * (k2v + k3v) + k4v)
    p1 += s6 * (k1p + 2.0 * (k2p + k3p) + k4p)
    p2 += s6 * (k1q + 2.0 * (k2q + k3q) + k4q)
    z += s6 * (k1z + 2.0 * (k2z + k3z) + k4z)
    L = P[o + s * SP.L]
    low = (xp <= 0.0) & (vp < 0.0)
    high = (xp >= L) & (vp > 0.0)
    xp = vm.select(low, 0.0, vm.select(high, L, xp))
    vp = vm.select(low | high, 0.0, vp)
    return (xp, vp, p1, p2, z), en, den


@_jit_inline
def stiffness(xp, p1, p2, us_now, target, ps, pt, P, o, s, rule):
    """Whether one RK4 sub-step suffices for the coming sample (decided without square roots),
    and the terms ``t`` of the bound for :func:`substep_count` (:func:`substeps_needed`).
    ``rule = (bmax, wh, lam, c, h)``: ``bmax``, ``wh`` from the valve cache, ``lam`` the laminar
    band, ``c`` the sub-step factor, ``h`` the sample period. Parameters read as in :func:`rhs`.
    Shared by :func:`substeps_needed` and :func:`hydrolab.plant.lanes.step_lanes`."""
    bmax, wh, lam, c, h = rule
    usmax = vm.fmax(abs(us_now), abs(target)) * 1.25 + 1e-3
    v01 = P[o + s * SP.v01]
    v02 = P[o + s * SP.v02]
    v1 = vm.fmax(P[o + s * SP.A1] * xp + v01, 0.1 * v01)
    v2 = vm.fmax(P[o + s * SP.A2] * (P[o + s * SP.L] - xp) + v02, 0.1 * v02)
    e1 = vm.fmin(abs(ps - p1), abs(p1 - pt))
    e2 = vm.fmin(abs(ps - p2), abs(p2 - pt))
    leak = (P[o + s * SP.Li] + P[o + s * SP.l1] + P[o + s * SP.l2] + P[o + s * SP.l3]
            + P[o + s * SP.l4])
    cu = P[o + s * SP.cs] * usmax
    g = c / h - wh  # allowed orifice eigenvalue for one sub-step
    r1 = g * v1 / bmax - leak
    r2 = g * v2 / bmax - leak
    one = (g > 0.0) & (r1 > 0.0) & (r2 > 0.0) & (cu * cu <= r1 * r1 * (4.0 * e1 + lam)) \
        & (cu * cu <= r2 * r2 * (4.0 * e2 + lam))
    return one, (v1, v2, e1, e2, leak, cu, bmax, wh, lam, c, h)


@_jit_inline
def substep_count(t):
    """``h·λ/c`` of the sub-step rule before rounding up, from the terms ``t`` of
    :func:`stiffness` (two square roots: off the one-step path of the scalar kernels)."""
    v1, v2, e1, e2, leak, cu, bmax, wh, lam, c, h = t
    g1 = bmax / v1 * (cu / vm.sqrt(4.0 * e1 + lam) + leak)
    g2 = bmax / v2 * (cu / vm.sqrt(4.0 * e2 + lam) + leak)
    return h * (vm.fmax(g1, g2) + wh) / c


@_jit_inline
def crosses(us_start, us_end):
    """Whether the spool signal changes sign by a swing of more than :data:`US_CROSS`."""
    return (us_start * us_end < 0.0) & (abs(us_end - us_start) > US_CROSS)


@_jit_inline
def substeps_needed(x, target, ps, pt, m, P, O, h, cache):
    """RK4 sub-steps for the coming sample: ``ceil(h·λ/c)``, λ an upper estimate (1/s) of the
    fastest eigenvalue of the non-valve dynamics.

    λ = max over chambers of ``βmax/Vi·(cs·|us|max·φ'(Δp) + Σ leakages) + ωh``, with
    ``1/sqrt(4|Δp| + dp_lam)`` estimating the slope φ' of the smoothed orifice law: exact at
    Δp = 0 and for |Δp| >> dp_lam, and at most 1.4815 times below it (at |Δp| ≈
    0.59 dp_lam, for every band: the law scales with dp_lam), so with the default factor
    c = 0.5 the true λ·h per sub-step stays ≤ 0.74, inside RK4's stability limit 2.785
    (tests/plant/test_printed_law.py);
    ``βmax`` the bulk modulus at the failure limit and ``ωh`` the hydraulic natural frequency
    bound at the end positions (both cached per parameter set). The common case of one
    sub-step is decided without square roots. A spool zero crossing inside the sample adds
    to this count (:func:`crossing_substeps`).
    """
    rule = (cache[VC.bmax], cache[VC.wh], O[OPT.dp_lam], O[OPT.substep_factor], h)
    one, t = stiffness(x[0], x[2], x[3], x[4], target, ps, pt, vm.data_ptr(P), 0, 1, rule)
    if one:
        return 1
    n = int(math.ceil(substep_count(t)))
    maxsub = int(O[OPT.max_substeps])
    return 1 if n < 1 else (maxsub if n > maxsub else n)


@_jit_inline
def crossing_substeps(us_start, us_end, needed, O):
    """The sub-steps a sample needs once its spool signal is known at both ends: ``needed``
    (:func:`substeps_needed`), raised to :data:`N_CROSS` (within ``O``'s cap) when the signal
    changes sign by a swing of more than :data:`US_CROSS`.

    Eq. 6 switches the open edges at ``us = 0``: the flows have a kink there and one RK4 step
    across it is only first-order accurate (measured on a 6 s multi-sine with 3.5 V steps
    through zero, 238 kg / 12 MPa, against the independent printed-law reference: max |Δp2|
    1.3 kPa with one step, 85 Pa with 4, for ~2 % more sub-steps). The swing threshold keeps
    a spool resting at zero (ADC-quantum wiggles of a replayed first row) on one sub-step.
    ``us_end`` is the exact valve solution at the end of the sample, ``target + en`` as the
    RK4 loop computes it, so the test costs nothing on the one-step path: :func:`step_fast`
    applies it after its step and the rare crossing sample is redone out of line.
    """
    if crosses(us_start, us_end) and needed < N_CROSS:
        maxsub = int(O[OPT.max_substeps])
        return N_CROSS if N_CROSS < maxsub else maxsub
    return needed


@_jit
def valve_cache(P, h):
    """Per-set cache (layout :data:`~hydrolab.plant.packs.VC`): Φ(h/2), Φ(h), the
    bulk-modulus bound and the ωh bound."""
    c = np.empty(N_CACHE)
    bmax = P[SP.a1] * P[SP.Emax] * 0.4342944819032518 * math.log(P[SP.a2] * P_FAIL_HIGH
                                                                 / P[SP.pmax] + P[SP.a3])
    c[VC.bmax] = bmax
    # hydraulic natural frequency bound: smallest volumes at the two ends of the stroke
    A1, A2, L = P[SP.A1], P[SP.A2], P[SP.L]
    k1 = A1 * A1 / P[SP.v01] + A2 * A2 / (A2 * L + P[SP.v02])
    k2 = A1 * A1 / (A1 * L + P[SP.v01]) + A2 * A2 / P[SP.v02]
    c[VC.wh] = math.sqrt(bmax * max(k1, k2) / (0.5 * P[SP.m]))
    c[VC.a11], c[VC.a12], c[VC.a21], c[VC.a22] = valve_transition(P[SP.zeta], P[SP.wn], 0.5 * h)
    c[VC.b11], c[VC.b12], c[VC.b21], c[VC.b22] = valve_transition(P[SP.zeta], P[SP.wn], h)
    return c


@_jit_inline
def rk4_sample(x, target, ps, pt, m, fext, P, O, h, cache, nsub):
    """Advance ``x`` (7,) in place over one held sample of length ``h`` by ``nsub``
    :func:`rk4_substep` sub-steps (the valve exactly, Eq. 1; the rest by RK4, Eqs. 2-11), the
    spool target ``target = kv_gain·u``. Returns ``STATUS_OK`` or ``-STATUS_NONFINITE`` /
    ``-STATUS_PRESSURE``.

    :func:`step_sample`, :func:`step_fast` (``nsub`` the literal 1, which the inlining turns
    into straight-line code) and :func:`step_multi` call it.
    """
    if nsub == 1:
        hs = h
        phi = (cache[VC.a11], cache[VC.a12], cache[VC.b11], cache[VC.b12], cache[VC.b21],
               cache[VC.b22])
    else:
        hs = h / nsub
        a11, a12, _, _ = valve_transition(P[SP.zeta], P[SP.wn], 0.5 * hs)
        b11, b12, b21, b22 = valve_transition(P[SP.zeta], P[SP.wn], hs)
        phi = (a11, a12, b11, b12, b21, b22)
    env = (ps, pt, 1.0 / m, fext, O[OPT.dp_lam] * O[OPT.dp_lam], O[OPT.p2_sign])
    y = (x[0], x[1], x[2], x[3], x[6])
    e = x[4] - target
    de = x[5]
    p = vm.data_ptr(P)
    o = vm.data_ptr(O)
    for _ in range(nsub):
        y, e, de = rk4_substep(y, e, de, target, phi, hs, env, p, 0, 1, o, True)
    xp, vp, p1, p2, z = y
    x[0] = xp
    x[1] = vp
    x[2] = p1
    x[3] = p2
    x[4] = target + e
    x[5] = de
    x[6] = z
    tot = xp + vp + p1 + p2 + e + de + z
    if not math.isfinite(tot):
        return -STATUS_NONFINITE
    if p1 < P_FAIL_LOW or p1 > P_FAIL_HIGH or p2 < P_FAIL_LOW or p2 > P_FAIL_HIGH:
        return -STATUS_PRESSURE
    return STATUS_OK


@_jit_inline
def spool_target(u, P):
    """Steady spool signal ``k·sat(u)`` of a held command (Eq. 1; ``u`` saturated at ±10 V)."""
    if u > U_MAX:
        u = U_MAX
    elif u < -U_MAX:
        u = -U_MAX
    return P[SP.k] * u


@_jit_inline
def step_sample(x, u, ps, pt, m, fext, P, O, h, cache):
    """Advance state ``x`` (7,) in place over one held sample of length ``h``.

    Returns the number of RK4 sub-steps used, or a negative status on numerical failure
    (``-STATUS_NONFINITE`` or ``-STATUS_PRESSURE``).
    """
    target = spool_target(u, P)
    nsub = substeps_needed(x, target, ps, pt, m, P, O, h, cache)
    # the spool at the sample's end, exactly as the one-step loop computes it
    e0 = x[4] - target
    nsub = crossing_substeps(x[4], target + (cache[VC.b11] * e0 + cache[VC.b12] * x[5]), nsub, O)
    r = rk4_sample(x, target, ps, pt, m, fext, P, O, h, cache, nsub)
    return r if r < 0 else nsub


def plant_pack(P, O, h) -> np.ndarray:
    """The plant pack (layout :data:`~hydrolab.plant.packs.PL`) of parameter vector ``P``,
    options ``O`` and sample period ``h`` (s), with the valve cache of ``P`` at ``h``
    (:func:`plant_packs` of one set: compiled, ~1 µs against ~3.5 µs for
    :meth:`PL.pack <hydrolab._layout.layout>`, a share of every :func:`simulate` call)."""
    return plant_packs(np.ascontiguousarray(P, dtype=np.float64).reshape(1, -1),
                       np.ascontiguousarray(O, dtype=np.float64), float(h))[0]


@_jit
def plant_packs(PP, O, h):
    """The plant packs (rows, layout :data:`~hydrolab.plant.packs.PL`) of the parameter sets
    ``PP`` (nsets, N_PARAMS) under options ``O`` at sample period ``h``: each row holds its
    set, ``O``, the set's :func:`valve_cache` at ``h`` and ``h`` (one call for a batch)."""
    nsets = PP.shape[0]
    pls = np.empty((nsets, N_PLANT))
    for j in range(nsets):
        cache = valve_cache(PP[j], h)
        for q in range(N_PARAMS):
            pls[j, PL.P + q] = PP[j, q]
        for q in range(N_OPTIONS):
            pls[j, PL.O + q] = O[q]
        for q in range(N_CACHE):
            pls[j, PL.cache + q] = cache[q]
        pls[j, PL.h] = h
    return pls


@_jit_inline
def plant_views(pl):
    """``(P, O, h, cache)`` of the plant pack ``pl`` (layout :data:`~hydrolab.plant.packs.PL`),
    the arguments of :func:`step_sample` (views, no copy). Take them once before a loop: a
    view made per sample costs ~10 % of a closed-loop window, measured; a kernel that loops
    over many samples passes them to a loop of its own (:func:`run_open_loop`) or takes
    :func:`plant_copies`."""
    return (pl[PL.P:PL.P + N_PARAMS], pl[PL.O:PL.O + N_OPTIONS], pl[PL.h],
            pl[PL.cache:PL.cache + N_CACHE])


@_jit_inline
def plant_copies(pl):
    """:func:`plant_views` of the plant pack ``pl`` as fresh arrays, for a kernel that loops
    over many samples and writes output arrays: the compiled loop then knows that its stores
    do not touch the parameters, options and cache. Measured (one core, 2 cores shared):
    :func:`hydrolab.control.loop.run_window` over 5000 samples 1.31-1.34 ms against
    1.41-1.43 ms with the views; the open-loop kernel, the same sample loop, 0.93 ms against
    1.17-1.30 ms (+25 %) with the views read in the loop's own function (it now takes them
    out of line, :func:`run_open_loop`)."""
    P, O, h, cache = plant_views(pl)
    return P.copy(), O.copy(), h, cache.copy()


@_jit_inline
def step_fast(x, u, ps, pt, m, fext, P, O, h, cache):
    """:func:`step_sample` with exactly one RK4 step, in place. Returns the sub-steps the
    sample *needs*: 1 (done), more than 1 (the caller restores ``x`` and calls
    :func:`step_multi`), or a negative status on numerical failure of a one-step sample.

    The integrators' loops use this pair instead of :func:`step_sample`: with the sub-step
    count the constant 1 the common path compiles to straight-line code, measured ~14 %
    faster per sample than the general function."""
    target = spool_target(u, P)
    needed = substeps_needed(x, target, ps, pt, m, P, O, h, cache)
    us_start = x[4]
    r = rk4_sample(x, target, ps, pt, m, fext, P, O, h, cache, 1)
    needed = crossing_substeps(us_start, x[4], needed, O)
    if r < 0:
        return r if needed == 1 else needed
    return needed


@nb.njit(cache=True, fastmath=False, error_model="numpy", inline="never")
def step_multi(x, u, ps, pt, m, fext, P, O, h, cache, nsub):
    """:func:`step_sample` with a given number ``nsub`` of sub-steps (out of line: the rare
    stiff samples of the integrators' loops, see :func:`step_fast`)."""
    r = rk4_sample(x, spool_target(u, P), ps, pt, m, fext, P, O, h, cache, nsub)
    return r if r < 0 else nsub


@_jit_inline
def at_stop(x, P):
    """True when the piston rests at an end stop."""
    return (x[0] <= 0.0 or x[0] >= P[SP.L]) and x[1] == 0.0


@_jit
def run_open_loop(x0, sig, pl, out, forces):
    """Integrate one trajectory; ``out[k]`` is the state at sample ``k`` (``out[0] = x0``).

    ``sig`` holds the per-sample signals (rows :data:`~hydrolab.plant.packs.SIG`), each held
    over its sample: the command ``u`` (V), the force ``fext`` (N) and the offsets ``dps``,
    ``dpt`` (Pa), ``dm`` (kg) added to the parameter set's ``ps``, ``pt``, ``m`` (schedules such
    as a supply-pressure step). ``pl`` is the plant pack (:func:`plant_pack`). ``forces[k]``
    gets the contact force at sample ``k``. Returns ``(status, k_fail, substeps,
    stop_samples)`` (the slots of :data:`~hydrolab.plant.packs.RUN`).

    Passes views of ``pl`` to the out-of-line :func:`integrate_open_loop`, no copies. Measured
    (one process, best of process_time, one thread, 2 cores shared, 16 sets x 5 s): inside
    :func:`run_batch`'s ``prange`` the same compiled loop reads its parameters 6-8 % faster
    from the batch's pack matrix than from copies made per set in the worker thread (14.7 ms
    against 15.6-16.0 ms, whatever the copies' offset or alignment); called alone (the
    thread of :func:`~hydrolab.plant.simulate.simulate`) views and copies time the same
    (15.9-16.0 ms for the 16 sets). Views read *inside* the loop's own function cost
    +25-38 %, which is why the loop is a function of its own.
    """
    P, O, h, cache = plant_views(pl)
    return integrate_open_loop(x0, sig, P, O, h, cache, out, forces)


@_jit
def integrate_open_loop(x0, sig, P, O, h, cache, out, forces):
    """The sample loop of :func:`run_open_loop` on its plant pack's parts ``(P, O, h, cache)``
    (:func:`plant_views`): :func:`step_fast` per sample, a stiff sample redone by
    :func:`step_multi` from its saved start, the first failure ending the run (NaN from there
    on). Arguments and result otherwise as :func:`run_open_loop`."""
    n = out.shape[0]
    x = x0.copy()
    u, dps, dpt, dm, fext = sig[SIG.u], sig[SIG.dps], sig[SIG.dpt], sig[SIG.dm], sig[SIG.fext]
    out[0, :] = x
    forces[0] = contact_force(x[0], x[1], O)
    total = 0
    stops = 1 if at_stop(x, P) else 0
    x_start = np.empty(7)
    for k in range(n - 1):
        for q in range(7):
            x_start[q] = x[q]
        r = step_fast(x, u[k], P[SP.ps] + dps[k], P[SP.pt] + dpt[k], P[SP.m] + dm[k], fext[k],
                      P, O, h, cache)
        if r > 1:  # a stiff sample: redo it with r sub-steps
            for q in range(7):
                x[q] = x_start[q]
            r = step_multi(x, u[k], P[SP.ps] + dps[k], P[SP.pt] + dpt[k], P[SP.m] + dm[k], fext[k],
                           P, O, h, cache, r)
        if r < 0:
            out[k + 1:, :] = np.nan
            forces[k + 1:] = np.nan
            return -r, k + 1, total, stops
        total += r
        out[k + 1, :] = x
        forces[k + 1] = contact_force(x[0], x[1], O)
        if at_stop(x, P):
            stops += 1
    return STATUS_OK, -1, total, stops


@nb.njit(cache=True, parallel=True, fastmath=False, error_model="numpy")
def run_batch(X0, sig, plants, out, forces, res):
    """Integrate one trajectory per row of ``plants`` (plant packs, :func:`plant_packs`) in
    parallel over sets, each exactly as :func:`run_open_loop` (so a batch row equals the single
    run bit for bit), all driven by the signals ``sig``.

    The general batch path (any options); :func:`hydrolab.plant.lanes.run_batch_lanes`, 2.3-2.7x
    faster per set, covers the default leakage model without contact.

    ``X0`` (nsets, 7) initial states; ``out`` (nsets, n, 7); ``forces`` (nsets, n); ``res``
    (nsets, RUN.size) ``int64``, per-set outcomes (layout :data:`~hydrolab.plant.packs.RUN`).
    """
    nsets = plants.shape[0]
    for j in nb.prange(nsets):
        s, kf, tot, st = run_open_loop(X0[j], sig, plants[j], out[j], forces[j])
        res[j, RUN.status] = s
        res[j, RUN.k_fail] = kf
        res[j, RUN.substeps] = tot
        res[j, RUN.stops] = st
