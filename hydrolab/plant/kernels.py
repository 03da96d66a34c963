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
* End stops (docs/model.md §2.2 item 10) are inelastic: a sub-step that crosses ``0`` or ``L`` lands
on
  the stop with ``vp = 0``; while the net force pushes outward the piston stays there.

The parameter vector ``P`` is :meth:`ServoParams.to_vector` (canonical order); ``O`` is
:meth:`ModelOptions.to_array` followed by the contact model (see :func:`pack_options`).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from hydrolab.plant import vmath as vm

# indices into P (canonical order, hydrolab.plant.params.PARAM_NAMES)
A1, A2, L_, M_, PS, PT, V01, V02, AA1, AA2, AA3, EMAX, PMAX, CS, FC, FS, KV_GAIN, KV = range(18)
LL1, LL2, LL3, LL4, LI, US1, US2, US3, US4, VS, ZETA, SIG0, SIG1, WN = range(18, 32)
# indices into O
O_FOUR_EDGE, O_LEAKW, O_DPLAM, O_P2SIGN, O_CONTACT, O_XC, O_KC, O_NC, O_LC, O_SUBF, O_MAXSUB = (
    range(11)
)
N_OPTIONS = 11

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


def pack_options(opts, contact=None, substep_factor=1.0, max_substeps=2000) -> np.ndarray:
    """Pack model options and an optional contact model into the kernels' ``O`` array.

    ``contact`` is ``None`` or a tuple ``(x_c, k, n, lam)`` of a Hunt–Crossley contact
    ``F = −(k δⁿ + lam δⁿ dδ/dt)``, ``δ = xp − x_c > 0``, pushing the piston back (never
    pulling).
    """
    o = np.zeros(N_OPTIONS)
    o[:4] = opts.to_array()
    if contact is not None:
        o[O_CONTACT] = 1.0
        o[O_XC], o[O_KC], o[O_NC], o[O_LC] = (float(c) for c in contact)
    o[O_SUBF] = float(substep_factor)
    o[O_MAXSUB] = float(max_substeps)
    return o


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
    if O[O_CONTACT] == 0.0:
        return 0.0
    delta = xp - O[O_XC]
    if delta <= 0.0:
        return 0.0
    dn = delta ** O[O_NC]
    f = O[O_KC] * dn + O[O_LC] * dn * vp
    return -f if f > 0.0 else 0.0


@_jit_inline
def derivs(xp, vp, p1, p2, us, z, ps, pt, inv_m, fext, P, O):
    """Derivatives (dxp, dvp, dp1, dp2, dz) for a given spool signal ``us`` (Eqs. 2-11).

    ``inv_m`` is 1/m. Divisions are merged pairwise (one reciprocal serves two quotients).
    ``exp``, ``log`` and ``sqrt`` are those of :mod:`hydrolab.plant.vmath` (about 1 ulp, and
    vectorisable: :func:`hydrolab.plant.lanes.derivs_lanes` repeats this function operation
    for operation, so that batch and single runs agree bit for bit).
    """
    # LuGre friction, Eqs. 3-5
    r = vp / P[VS]
    gs = P[FC] + (P[FS] - P[FC]) * vm.exp(-r * r)
    # valve flows, Eq. 6: sign(d) sqrt|d| as d / (d^2 + dp_lam^2)^(1/4) (laminar band
    # dp_lam, default 1 kPa: the printed law outside it; model.orifice)
    lam2 = O[O_DPLAM] * O[O_DPLAM]
    if us >= 0.0:
        d1 = ps - p1
        d2 = p2 - pt
    else:
        d1 = p1 - pt
        d2 = ps - p2
    r1 = vm.sqrt(vm.sqrt(d1 * d1 + lam2))
    r2 = vm.sqrt(vm.sqrt(d2 * d2 + lam2))
    # bulk modulus Eq. 10 (log10, p clamped at 0) and volumes Eq. 11
    cb = P[AA1] * P[EMAX] * 0.4342944819032518
    ap = P[AA2] / P[PMAX]
    b1 = cb * vm.log(ap * max(p1, 0.0) + P[AA3])
    b2 = cb * vm.log(ap * max(p2, 0.0) + P[AA3])
    v1 = P[A1] * xp + P[V01]
    v2 = P[A2] * (P[L_] - xp) + P[V02]
    inv = 1.0 / (gs * r1 * r2 * v1 * v2)
    dz = vp - abs(vp) * z * P[SIG0] * (r1 * r2 * v1 * v2) * inv
    force = p1 * P[A1] - p2 * P[A2] - (P[SIG0] * z + P[SIG1] * dz + P[KV] * vp) + fext
    force += contact_force(xp, vp, O)
    acc = force * inv_m
    if xp <= 0.0 and vp <= 0.0 and force < 0.0:
        acc = 0.0
    elif xp >= P[L_] and vp >= 0.0 and force > 0.0:
        acc = 0.0
    csu = P[CS] * us * (gs * v1 * v2) * inv
    q1 = csu * d1 * r2
    q2 = csu * d2 * r1
    # leakage, Eqs. 7-8 or the four-edge option (docs/model.md §2.3)
    qli = P[LI] * (p2 - p1)
    if O[O_FOUR_EDGE] == 0.0:
        qin1 = qli - P[LL1] * (p1 - pt)
        qin2 = -qli - P[LL2] * (p2 - pt)
    else:
        w = O[O_LEAKW]
        f1 = max(0.0, 1.0 - abs(us - P[US1]) / w)
        f2 = max(0.0, 1.0 - abs(us - P[US2]) / w)
        f3 = max(0.0, 1.0 - abs(us - P[US3]) / w)
        f4 = max(0.0, 1.0 - abs(us - P[US4]) / w)
        qin1 = qli + P[LL1] * f1 * (ps - p1) - P[LL2] * f2 * (p1 - pt)
        qin2 = -qli + P[LL3] * f3 * (ps - p2) - P[LL4] * f4 * (p2 - pt)
    gv = gs * r1 * r2 * inv
    dp1 = b1 * v2 * gv * (q1 - P[A1] * vp + qin1)
    dp2 = b2 * v1 * gv * (-q2 + O[O_P2SIGN] * P[A2] * vp + qin2)
    return vp, acc, dp1, dp2, dz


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
    c = O[O_SUBF]
    bmax = cache[8]
    wh = cache[9]
    xp = x[0]
    p1 = x[2]
    p2 = x[3]
    usmax = max(abs(x[4]), abs(target)) * 1.25 + 1e-3
    lam = O[O_DPLAM]
    v1 = max(P[A1] * xp + P[V01], 0.1 * P[V01])
    v2 = max(P[A2] * (P[L_] - xp) + P[V02], 0.1 * P[V02])
    e1 = min(abs(ps - p1), abs(p1 - pt))
    e2 = min(abs(ps - p2), abs(p2 - pt))
    leak = P[LI] + P[LL1] + P[LL2] + P[LL3] + P[LL4]
    cu = P[CS] * usmax
    g = c / h - wh  # allowed orifice eigenvalue for one sub-step
    if g > 0.0:
        r1 = g * v1 / bmax - leak
        r2 = g * v2 / bmax - leak
        if r1 > 0.0 and r2 > 0.0 and cu * cu <= r1 * r1 * (4.0 * e1 + lam) \
                and cu * cu <= r2 * r2 * (4.0 * e2 + lam):
            return 1
    g1 = bmax / v1 * (cu / math.sqrt(4.0 * e1 + lam) + leak)
    g2 = bmax / v2 * (cu / math.sqrt(4.0 * e2 + lam) + leak)
    n = int(math.ceil(h * (max(g1, g2) + wh) / c))
    maxsub = int(O[O_MAXSUB])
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
    if us_start * us_end < 0.0 and abs(us_end - us_start) > US_CROSS and needed < N_CROSS:
        maxsub = int(O[O_MAXSUB])
        return N_CROSS if N_CROSS < maxsub else maxsub
    return needed


@_jit
def valve_cache(P, h):
    """Per-set cache: Φ(h/2), Φ(h), the bulk-modulus bound and the ωh bound (10 values)."""
    c = np.empty(10)
    bmax = P[AA1] * P[EMAX] * 0.4342944819032518 * math.log(P[AA2] * P_FAIL_HIGH / P[PMAX]
                                                            + P[AA3])
    c[8] = bmax
    # hydraulic natural frequency bound: smallest volumes at the two ends of the stroke
    k1 = P[A1] * P[A1] / P[V01] + P[A2] * P[A2] / (P[A2] * P[L_] + P[V02])
    k2 = P[A1] * P[A1] / (P[A1] * P[L_] + P[V01]) + P[A2] * P[A2] / P[V02]
    c[9] = math.sqrt(bmax * max(k1, k2) / (0.5 * P[M_]))
    c[0], c[1], c[2], c[3] = valve_transition(P[ZETA], P[WN], 0.5 * h)
    c[4], c[5], c[6], c[7] = valve_transition(P[ZETA], P[WN], h)
    return c


@_jit_inline
def rk4_sample(x, target, ps, pt, m, fext, P, O, h, cache, nsub):
    """Advance ``x`` (7,) in place over one held sample of length ``h`` by ``nsub`` RK4
    sub-steps (the valve exactly, Eq. 1; the rest by RK4, Eqs. 2-11 via :func:`derivs`), the
    spool target ``target = kv_gain·u``. Returns ``STATUS_OK`` or ``-STATUS_NONFINITE`` /
    ``-STATUS_PRESSURE``.

    The one RK4 body of the scalar core: :func:`step_sample`, :func:`step_fast` (``nsub``
    the literal 1, which the inlining turns into straight-line code: measured as fast as
    the hand-written one-step copy it replaced, 0.934 against 0.939 ms per 5 s trajectory)
    and :func:`step_multi` call it. :func:`hydrolab.plant.lanes.step_lanes` is its
    vectorised copy (see the note there).
    """
    if nsub == 1:
        hs = h
        a11, a12, a21, a22 = cache[0], cache[1], cache[2], cache[3]
        b11, b12, b21, b22 = cache[4], cache[5], cache[6], cache[7]
    else:
        hs = h / nsub
        a11, a12, a21, a22 = valve_transition(P[ZETA], P[WN], 0.5 * hs)
        b11, b12, b21, b22 = valve_transition(P[ZETA], P[WN], hs)
    inv_m = 1.0 / m
    xp = x[0]
    vp = x[1]
    p1 = x[2]
    p2 = x[3]
    e = x[4] - target
    de = x[5]
    z = x[6]
    L = P[L_]
    for _ in range(nsub):
        us0 = target + e
        usm = target + a11 * e + a12 * de
        en = b11 * e + b12 * de
        den = b21 * e + b22 * de
        us1 = target + en
        k1x, k1v, k1p, k1q, k1z = derivs(xp, vp, p1, p2, us0, z, ps, pt, inv_m, fext, P, O)
        hh = 0.5 * hs
        k2x, k2v, k2p, k2q, k2z = derivs(xp + hh * k1x, vp + hh * k1v, p1 + hh * k1p,
                                         p2 + hh * k1q, usm, z + hh * k1z, ps, pt, inv_m, fext,
                                         P, O)
        k3x, k3v, k3p, k3q, k3z = derivs(xp + hh * k2x, vp + hh * k2v, p1 + hh * k2p,
                                         p2 + hh * k2q, usm, z + hh * k2z, ps, pt, inv_m, fext,
                                         P, O)
        k4x, k4v, k4p, k4q, k4z = derivs(xp + hs * k3x, vp + hs * k3v, p1 + hs * k3p,
                                         p2 + hs * k3q, us1, z + hs * k3z, ps, pt, inv_m, fext, P,
                                         O)
        s6 = hs / 6.0
        xp += s6 * (k1x + 2.0 * (k2x + k3x) + k4x)
        vp += s6 * (k1v + 2.0 * (k2v + k3v) + k4v)
        p1 += s6 * (k1p + 2.0 * (k2p + k3p) + k4p)
        p2 += s6 * (k1q + 2.0 * (k2q + k3q) + k4q)
        z += s6 * (k1z + 2.0 * (k2z + k3z) + k4z)
        e = en
        de = den
        if xp <= 0.0 and vp < 0.0:
            xp = 0.0
            vp = 0.0
        elif xp >= L and vp > 0.0:
            xp = L
            vp = 0.0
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
def step_sample(x, u, ps, pt, m, fext, P, O, h, cache):
    """Advance state ``x`` (7,) in place over one held sample of length ``h``.

    Returns the number of RK4 sub-steps used, or a negative status on numerical failure
    (``-STATUS_NONFINITE`` or ``-STATUS_PRESSURE``).
    """
    if u > U_MAX:
        u = U_MAX
    elif u < -U_MAX:
        u = -U_MAX
    target = P[KV_GAIN] * u
    nsub = substeps_needed(x, target, ps, pt, m, P, O, h, cache)
    # the spool at the sample's end, exactly as the one-step loop computes it
    e0 = x[4] - target
    nsub = crossing_substeps(x[4], target + (cache[4] * e0 + cache[5] * x[5]), nsub, O)
    r = rk4_sample(x, target, ps, pt, m, fext, P, O, h, cache, nsub)
    return r if r < 0 else nsub


@_jit_inline
def step_fast(x, u, ps, pt, m, fext, P, O, h, cache):
    """:func:`step_sample` with exactly one RK4 step, in place. Returns the sub-steps the
    sample *needs*: 1 (done), more than 1 (the caller restores ``x`` and calls
    :func:`step_multi`), or a negative status on numerical failure of a one-step sample.

    The integrators' loops use this pair instead of :func:`step_sample`: with the sub-step
    count the constant 1 the common path compiles to straight-line code, measured ~14 %
    faster per sample than the general function."""
    if u > U_MAX:
        u = U_MAX
    elif u < -U_MAX:
        u = -U_MAX
    target = P[KV_GAIN] * u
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
    if u > U_MAX:
        u = U_MAX
    elif u < -U_MAX:
        u = -U_MAX
    r = rk4_sample(x, P[KV_GAIN] * u, ps, pt, m, fext, P, O, h, cache, nsub)
    return r if r < 0 else nsub


@_jit_inline
def at_stop(x, P):
    """True when the piston rests at an end stop."""
    return (x[0] <= 0.0 or x[0] >= P[L_]) and x[1] == 0.0


@_jit
def run_open_loop(x0, u, dps, dpt, dm, fext, P, O, h, out, forces):
    """Integrate one trajectory; ``out[k]`` is the state at sample ``k`` (``out[0] = x0``).

    ``u`` (V) and ``fext`` (N) are per-sample arrays held over each sample; ``dps``, ``dpt``
    (Pa) and ``dm`` (kg) are per-sample offsets added to the parameter set's ``ps``, ``pt``,
    ``m`` (schedules such as a supply-pressure step). ``forces[k]`` gets the contact force at
    sample ``k``. Returns ``(status, k_fail, substeps, stop_samples)``.
    """
    n = out.shape[0]
    x = x0.copy()
    cache = valve_cache(P, h)
    out[0, :] = x
    forces[0] = contact_force(x[0], x[1], O)
    total = 0
    stops = 1 if at_stop(x, P) else 0
    x_start = np.empty(7)
    for k in range(n - 1):
        for q in range(7):
            x_start[q] = x[q]
        r = step_fast(x, u[k], P[PS] + dps[k], P[PT] + dpt[k], P[M_] + dm[k], fext[k],
                      P, O, h, cache)
        if r > 1:  # a stiff sample: redo it with r sub-steps
            for q in range(7):
                x[q] = x_start[q]
            r = step_multi(x, u[k], P[PS] + dps[k], P[PT] + dpt[k], P[M_] + dm[k], fext[k],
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
def run_batch(X0, u, dps, dpt, dm, fext, PP, O, h, out, forces, status, kfail, substeps, stops):
    """Integrate one trajectory per row of ``PP`` (parameter sets) in parallel over sets,
    each exactly as :func:`run_open_loop` (so a batch row equals the single run bit for bit).

    The general batch path (any options); :func:`hydrolab.plant.lanes.run_batch_lanes`, 2.3-2.7x
    faster per set, covers the default leakage model without contact.

    ``X0`` (nsets, 7) initial states; ``out`` (nsets, n, 7); ``forces`` (nsets, n);
    ``status``/``kfail``/``substeps``/``stops`` (nsets,) per-set results.
    """
    nsets = PP.shape[0]
    for j in nb.prange(nsets):
        s, kf, tot, st = run_open_loop(X0[j], u, dps, dpt, dm, fext, PP[j], O, h, out[j],
                                       forces[j])
        status[j] = s
        kfail[j] = kf
        substeps[j] = tot
        stops[j] = st
