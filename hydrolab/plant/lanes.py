"""Batch integration vectorised across parameter sets ("lanes").

:func:`hydrolab.simulate_batch` drives every set with the same input, so the sets can advance
in lock-step: for each sample, one loop over :data:`LANES` sets performs the sample's RK4 step
for all of them, and LLVM vectorises that loop (4 sets per AVX2 instruction). The loop body
is :func:`hydrolab.plant.kernels.step_fast` written for lane ``j`` of a block: parameters,
per-set cache and state are rows of one flat row-major block (element ``(row, lane)`` at
``row * LANES + lane``), every ``if`` is a
:func:`~hydrolab.plant.vmath.select`, and ``exp``/``log``/``sqrt`` come from
:mod:`hydrolab.plant.vmath`. After the vector step a scalar pass handles, per set, what is
rare: a sample that needs more than one RK4 sub-step is redone with
:func:`~hydrolab.plant.kernels.step_multi` from the saved state, exactly as
:func:`~hydrolab.plant.kernels.run_open_loop` does; a numerical failure ends that set.

Every floating-point operation is the one :func:`~hydrolab.plant.kernels.run_open_loop` does,
in the same order (no fast-math, so no contraction into FMAs), hence a batch row equals the
single run bit for bit; ``tests/plant/test_lanes.py`` checks it, including stiff samples,
end stops, failures and padded blocks.

Scope: the default leakage model (Eqs. 7-8) without a contact model. With the four-edge
leakage option or a contact, :func:`hydrolab.plant.kernels.run_batch` (one set per thread,
the same results) is used instead.

The block layout is fixed at compile time (flat arrays, :data:`LANES` and the row offsets
constants): with 2-D blocks or a run-time lane count the row stride is a run-time value, LLVM
needs a run-time alias check per pair of rows and gives up ("too many memory checks needed");
with constant offsets all rows of the input block form one checked range and the output
block another. (Also measured: an ``exp`` rounding with ``int(x / ln 2 + 0.5 + 1024)``
vectorised alone but not inside this body; :func:`hydrolab.plant.vmath.exp` rounds with
the 1.5·2^52 shifter, no float-to-int conversion at all.)
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from hydrolab.plant import kernels as K
from hydrolab.plant import vmath as vm

#: Sets per block. 16 = four AVX2 vectors of 4 doubles. Measured on one core, 256 sets x 5 s:
#: 14,900 simulated s per s at 16, 14,200 at 32, 4,760 at 8 (LLVM then keeps the loop scalar),
#: vs ~5,400 for one set at a time.
LANES = 16
#: Row offsets in the input block: state (7), parameters (32), per-set cache (10).
R_P = 7
R_C = R_P + 32
ROWS = R_C + 10
#: Rows of the output block: new state (7), sub-steps needed, failure code.
R_NEED = 7
R_CODE = 8
OUT_ROWS = 9

_jit = nb.njit(cache=True, fastmath=False, error_model="numpy")
_jit_inline = nb.njit(cache=True, fastmath=False, error_model="numpy", inline="always")


# derivs_lanes and step_lanes' RK4 step repeat kernels.derivs and kernels.rk4_sample
# operation for operation (only the parameter access differs: B[(R_P + name) * LANES + j]
# instead of P[name], and every branch is a select); tests/plant/test_lanes.py proves them
# equal through bitwise equality of batch rows and single runs, stiff samples, end stops and
# failures included. Tried (issue 14): one rhs and one RK4 sub-step shared by both, parameters
# read at P[o + q*s] and branches as selects: bit-identical, but the single-set path measured
# 1.64 ms against 1.07 ms per 5 s trajectory (A/B in one process, best of 150), so the
# vectorised copy stays.
@_jit_inline
def derivs_lanes(xp, vp, p1, p2, us, z, ps, pt, inv_m, fext, B, j, lam2, p2sign):
    """:func:`hydrolab.plant.kernels.derivs` for lane ``j`` of block ``B`` (default leakage,
    no contact)."""
    r = vp / B[(R_P + K.VS) * LANES + j]
    fc = B[(R_P + K.FC) * LANES + j]
    fs = B[(R_P + K.FS) * LANES + j]
    gs = fc + (fs - fc) * vm.exp(-r * r)
    pos = us >= 0.0
    d1 = vm.select(pos, ps - p1, p1 - pt)
    d2 = vm.select(pos, p2 - pt, ps - p2)
    r1 = vm.sqrt(vm.sqrt(d1 * d1 + lam2))
    r2 = vm.sqrt(vm.sqrt(d2 * d2 + lam2))
    cb = B[(R_P + K.AA1) * LANES + j] * B[(R_P + K.EMAX) * LANES + j] * 0.4342944819032518
    ap = B[(R_P + K.AA2) * LANES + j] / B[(R_P + K.PMAX) * LANES + j]
    b1 = cb * vm.log(ap * vm.fmax(p1, 0.0) + B[(R_P + K.AA3) * LANES + j])
    b2 = cb * vm.log(ap * vm.fmax(p2, 0.0) + B[(R_P + K.AA3) * LANES + j])
    a1 = B[(R_P + K.A1) * LANES + j]
    a2 = B[(R_P + K.A2) * LANES + j]
    L = B[(R_P + K.L_) * LANES + j]
    v1 = a1 * xp + B[(R_P + K.V01) * LANES + j]
    v2 = a2 * (L - xp) + B[(R_P + K.V02) * LANES + j]
    inv = 1.0 / (gs * r1 * r2 * v1 * v2)
    sig0 = B[(R_P + K.SIG0) * LANES + j]
    dz = vp - abs(vp) * z * sig0 * (r1 * r2 * v1 * v2) * inv
    sig1 = B[(R_P + K.SIG1) * LANES + j]
    kv = B[(R_P + K.KV) * LANES + j]
    force = p1 * a1 - p2 * a2 - (sig0 * z + sig1 * dz + kv * vp) + fext
    force += 0.0  # kernels.derivs adds contact_force(), 0.0 without a contact model
    acc = force * inv_m
    acc = vm.select((xp <= 0.0) & (vp <= 0.0) & (force < 0.0), 0.0, acc)
    acc = vm.select((xp >= L) & (vp >= 0.0) & (force > 0.0), 0.0, acc)
    csu = B[(R_P + K.CS) * LANES + j] * us * (gs * v1 * v2) * inv
    q1 = csu * d1 * r2
    q2 = csu * d2 * r1
    qli = B[(R_P + K.LI) * LANES + j] * (p2 - p1)
    qin1 = qli - B[(R_P + K.LL1) * LANES + j] * (p1 - pt)
    qin2 = -qli - B[(R_P + K.LL2) * LANES + j] * (p2 - pt)
    gv = gs * r1 * r2 * inv
    dp1 = b1 * v2 * gv * (q1 - a1 * vp + qin1)
    dp2 = b2 * v1 * gv * (-q2 + p2sign * a2 * vp + qin2)
    return vp, acc, dp1, dp2, dz


@_jit
def step_lanes(B, N, u, dps, dpt, dm, fext, h, lam, p2sign, subf, maxsub):
    """One held sample for all lanes: :func:`hydrolab.plant.kernels.step_fast` per lane.

    ``B`` and ``N`` are flat row-major blocks: element ``(row, lane)`` at ``row * LANES +
    lane``. Reads the state and parameters from ``B`` (``ROWS`` rows), writes the new state to
    rows 0-6 of ``N``, the sub-steps the sample needs
    (:func:`~hydrolab.plant.kernels.substeps_needed`, raised by
    :func:`~hydrolab.plant.kernels.crossing_substeps`) to row ``R_NEED`` and a failure code (0,
    ``STATUS_NONFINITE``, ``STATUS_PRESSURE``) of the one-step result to row ``R_CODE``.
    ``u`` is already clipped to ±U_MAX.
    """
    lam2 = lam * lam
    for j in range(LANES):
        # ---- substeps_needed
        target = B[(R_P + K.KV_GAIN) * LANES + j] * u
        ps = B[(R_P + K.PS) * LANES + j] + dps
        pt = B[(R_P + K.PT) * LANES + j] + dpt
        m = B[(R_P + K.M_) * LANES + j] + dm
        xp = B[0 * LANES + j]
        vp = B[1 * LANES + j]
        p1 = B[2 * LANES + j]
        p2 = B[3 * LANES + j]
        us_now = B[4 * LANES + j]
        de = B[5 * LANES + j]
        z = B[6 * LANES + j]
        a1 = B[(R_P + K.A1) * LANES + j]
        a2 = B[(R_P + K.A2) * LANES + j]
        L = B[(R_P + K.L_) * LANES + j]
        v01 = B[(R_P + K.V01) * LANES + j]
        v02 = B[(R_P + K.V02) * LANES + j]
        bmax = B[(R_C + 8) * LANES + j]
        wh = B[(R_C + 9) * LANES + j]
        usmax = vm.fmax(abs(us_now), abs(target)) * 1.25 + 1e-3
        v1 = vm.fmax(a1 * xp + v01, 0.1 * v01)
        v2 = vm.fmax(a2 * (L - xp) + v02, 0.1 * v02)
        e1 = vm.fmin(abs(ps - p1), abs(p1 - pt))
        e2 = vm.fmin(abs(ps - p2), abs(p2 - pt))
        leak = (B[(R_P + K.LI) * LANES + j] + B[(R_P + K.LL1) * LANES + j]
                + B[(R_P + K.LL2) * LANES + j] + B[(R_P + K.LL3) * LANES + j]
                + B[(R_P + K.LL4) * LANES + j])
        cu = B[(R_P + K.CS) * LANES + j] * usmax
        # a spool crossing zero in the sample (kernels.crossing_substeps, here as a mask):
        # at least N_CROSS
        us_end = target + (B[(R_C + 4) * LANES + j] * (us_now - target)
                           + B[(R_C + 5) * LANES + j] * de)
        cross = (us_now * us_end < 0.0) & (abs(us_end - us_now) > K.US_CROSS)
        g = subf / h - wh
        r1 = g * v1 / bmax - leak
        r2 = g * v2 / bmax - leak
        one = (~cross) & (g > 0.0) & (r1 > 0.0) & (r2 > 0.0) \
            & (cu * cu <= r1 * r1 * (4.0 * e1 + lam)) & (cu * cu <= r2 * r2 * (4.0 * e2 + lam))
        g1 = bmax / v1 * (cu / vm.sqrt(4.0 * e1 + lam) + leak)
        g2 = bmax / v2 * (cu / vm.sqrt(4.0 * e2 + lam) + leak)
        nf = vm.fmax(math.ceil(h * (vm.fmax(g1, g2) + wh) / subf),
                     vm.select(cross, float(K.N_CROSS), 1.0))
        nf = vm.select(nf < 1.0, 1.0, vm.select(nf > maxsub, maxsub, nf))
        N[(R_NEED) * LANES + j] = vm.select(one, 1.0, nf)
        # ---- one RK4 step (step_fast with nsub = 1)
        hs = h
        a11 = B[(R_C + 0) * LANES + j]
        a12 = B[(R_C + 1) * LANES + j]
        b11 = B[(R_C + 4) * LANES + j]
        b12 = B[(R_C + 5) * LANES + j]
        b21 = B[(R_C + 6) * LANES + j]
        b22 = B[(R_C + 7) * LANES + j]
        inv_m = 1.0 / m
        e = us_now - target
        us0 = target + e
        usm = target + a11 * e + a12 * de
        en = b11 * e + b12 * de
        den = b21 * e + b22 * de
        us1 = target + en
        k1x, k1v, k1p, k1q, k1z = derivs_lanes(xp, vp, p1, p2, us0, z, ps, pt, inv_m, fext, B,
                                               j, lam2, p2sign)
        hh = 0.5 * hs
        k2x, k2v, k2p, k2q, k2z = derivs_lanes(xp + hh * k1x, vp + hh * k1v, p1 + hh * k1p,
                                               p2 + hh * k1q, usm, z + hh * k1z, ps, pt, inv_m,
                                               fext, B, j, lam2, p2sign)
        k3x, k3v, k3p, k3q, k3z = derivs_lanes(xp + hh * k2x, vp + hh * k2v, p1 + hh * k2p,
                                               p2 + hh * k2q, usm, z + hh * k2z, ps, pt, inv_m,
                                               fext, B, j, lam2, p2sign)
        k4x, k4v, k4p, k4q, k4z = derivs_lanes(xp + hs * k3x, vp + hs * k3v, p1 + hs * k3p,
                                               p2 + hs * k3q, us1, z + hs * k3z, ps, pt, inv_m,
                                               fext, B, j, lam2, p2sign)
        s6 = hs / 6.0
        xp += s6 * (k1x + 2.0 * (k2x + k3x) + k4x)
        vp += s6 * (k1v + 2.0 * (k2v + k3v) + k4v)
        p1 += s6 * (k1p + 2.0 * (k2p + k3p) + k4p)
        p2 += s6 * (k1q + 2.0 * (k2q + k3q) + k4q)
        z += s6 * (k1z + 2.0 * (k2z + k3z) + k4z)
        low = (xp <= 0.0) & (vp < 0.0)
        high = (xp >= L) & (vp > 0.0)
        xp = vm.select(low, 0.0, vm.select(high, L, xp))
        vp = vm.select(low | high, 0.0, vp)
        N[0 * LANES + j] = xp
        N[1 * LANES + j] = vp
        N[2 * LANES + j] = p1
        N[3 * LANES + j] = p2
        N[4 * LANES + j] = target + en
        N[5 * LANES + j] = den
        N[6 * LANES + j] = z
        tot = xp + vp + p1 + p2 + en + den + z
        nonfinite = tot - tot != 0.0  # NaN or ±inf
        bad_p = (p1 < K.P_FAIL_LOW) | (p1 > K.P_FAIL_HIGH) | (p2 < K.P_FAIL_LOW) \
            | (p2 > K.P_FAIL_HIGH)
        N[(R_CODE) * LANES + j] = vm.select(nonfinite, float(K.STATUS_NONFINITE),
                                 vm.select(bad_p, float(K.STATUS_PRESSURE), 0.0))


@_jit
def run_block(X0, u, dps, dpt, dm, fext, PP, O, h, out, forces, status, kfail, substeps,
              stops, j0, nreal):
    """Integrate sets ``j0 .. j0+nreal-1`` (``nreal <= LANES``) in lock-step; the block's
    other lanes repeat set ``j0`` and are never written. Arguments as
    :func:`hydrolab.plant.kernels.run_batch`; results equal its, bit for bit."""
    n = out.shape[1]
    B = np.empty(ROWS * LANES)
    N = np.empty(OUT_ROWS * LANES)
    caches = np.empty((LANES, 10))
    alive = np.zeros(LANES, dtype=np.bool_)
    total = np.zeros(LANES, dtype=np.int64)
    nstop = np.zeros(LANES, dtype=np.int64)
    x = np.empty(7)
    for j in range(LANES):
        s = j0 + (j if j < nreal else 0)
        caches[j, :] = K.valve_cache(PP[s], h)
        for q in range(7):
            B[q * LANES + j] = X0[s, q]
        for q in range(32):
            B[(R_P + q) * LANES + j] = PP[s, q]
        for q in range(10):
            B[(R_C + q) * LANES + j] = caches[j, q]
    for j in range(nreal):
        s = j0 + j
        alive[j] = True
        for q in range(7):
            out[s, 0, q] = X0[s, q]
        forces[s, 0] = 0.0
        nstop[j] = 1 if K.at_stop(X0[s], PP[s]) else 0
    lam = O[K.O_DPLAM]
    p2sign = O[K.O_P2SIGN]
    subf = O[K.O_SUBF]
    maxsub = O[K.O_MAXSUB]
    n_alive = nreal
    for k in range(n - 1):
        if n_alive == 0:
            break
        uk = u[k]
        if uk > K.U_MAX:
            uk = K.U_MAX
        elif uk < -K.U_MAX:
            uk = -K.U_MAX
        step_lanes(B, N, uk, dps[k], dpt[k], dm[k], fext[k], h, lam, p2sign, subf, maxsub)
        for j in range(nreal):
            if not alive[j]:
                continue
            s = j0 + j
            rn = N[R_NEED * LANES + j]
            r = int(rn) if rn >= 1.0 else 1  # NaN (a non-finite state): as kernels' int(ceil)
            if r > 1:  # a stiff sample: redo it with r sub-steps from the saved state
                for q in range(7):
                    x[q] = B[q * LANES + j]
                r = K.step_multi(x, u[k], PP[s, K.PS] + dps[k], PP[s, K.PT] + dpt[k],
                                 PP[s, K.M_] + dm[k], fext[k], PP[s], O, h, caches[j], r)
                for q in range(7):
                    N[q * LANES + j] = x[q]
            elif N[R_CODE * LANES + j] != 0.0:
                r = -int(N[R_CODE * LANES + j])
            if r < 0:
                status[s] = -r
                kfail[s] = k + 1
                substeps[s] = total[j]
                stops[s] = nstop[j]
                out[s, k + 1:, :] = np.nan
                forces[s, k + 1:] = np.nan
                alive[j] = False
                n_alive -= 1
                for q in range(7):  # keep the dead lane's arithmetic finite
                    N[q * LANES + j] = B[q * LANES + j]
                continue
            total[j] += r
            for q in range(7):
                out[s, k + 1, q] = N[q * LANES + j]
            forces[s, k + 1] = 0.0
            xp_new = N[0 * LANES + j]
            if (xp_new <= 0.0 or xp_new >= PP[s, K.L_]) and N[1 * LANES + j] == 0.0:
                nstop[j] += 1
        for q in range(7):
            for j in range(LANES):
                B[q * LANES + j] = N[q * LANES + j]
    for j in range(nreal):
        if alive[j]:
            s = j0 + j
            status[s] = K.STATUS_OK
            kfail[s] = -1
            substeps[s] = total[j]
            stops[s] = nstop[j]


@nb.njit(cache=True, parallel=True, fastmath=False, error_model="numpy")
def run_batch_lanes(X0, u, dps, dpt, dm, fext, PP, O, h, out, forces, status, kfail,
                    substeps, stops):
    """:func:`hydrolab.plant.kernels.run_batch` in blocks of :data:`LANES` sets, the blocks in
    parallel (numba prange). Same arguments and results."""
    nsets = PP.shape[0]
    nblocks = (nsets + LANES - 1) // LANES
    for b in nb.prange(nblocks):
        j0 = b * LANES
        nreal = min(LANES, nsets - j0)
        run_block(X0, u, dps, dpt, dm, fext, PP, O, h, out, forces, status, kfail, substeps,
                  stops, j0, nreal)


def supports(O) -> bool:
    """Whether :func:`run_batch_lanes` covers the options ``O`` (default leakage model, no
    contact)."""
    return O[K.O_FOUR_EDGE] == 0.0 and O[K.O_CONTACT] == 0.0


def worthwhile(O, nsets: int) -> bool:
    """Whether :func:`run_batch_lanes` should integrate ``nsets`` sets: options covered and at
    least one full block. A block costs about as much as 16 sets whether they are real or
    padding (~74 ns per sample on one core, vs ~190 ns for one set alone), so fewer sets are
    faster one per thread."""
    return supports(O) and nsets >= LANES
