"""Batch integration vectorised across parameter sets ("lanes").

:func:`hydrolab.simulate_batch` drives every set with the same input, so the sets can advance
in lock-step: for each sample, one loop over :data:`LANES` sets performs the sample's RK4 step
for all of them, and LLVM vectorises that loop (4 sets per AVX2 instruction). The loop body
is :func:`hydrolab.plant.kernels.step_fast` for lane ``j`` of a block, built from the same
functions: the stiffness estimate :func:`~hydrolab.plant.kernels.stiffness` and the RK4
sub-step :func:`~hydrolab.plant.kernels.rk4_substep` (so the one right-hand side
:func:`~hydrolab.plant.kernels.rhs`), reading parameters, per-set cache and state from rows of
one flat row-major block (element ``(row, lane)`` at ``row * LANES + lane``, parameter
``q`` of lane ``j`` at ``B[(BLOCK.P + q) * LANES + j]``), with the flag ``general=False`` that
leaves out the four-edge leakage and the contact model (the only branches; every other choice is a
:func:`~hydrolab.plant.vmath.select`, ``exp``/``log``/``sqrt`` come from
:mod:`hydrolab.plant.vmath`). After the vector step a scalar pass handles, per set, what is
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

from hydrolab._layout import layout
from hydrolab.plant import kernels as K
from hydrolab.plant import vmath as vm
from hydrolab.plant.packs import N_CACHE, N_PARAMS, OPT, SP, VC

#: Sets per block. 16 = four AVX2 vectors of 4 doubles. Measured on one core, 256 sets x 5 s:
#: 14,900 simulated s per s at 16, 14,200 at 32, 4,760 at 8 (LLVM then keeps the loop scalar),
#: vs ~5,400 for one set at a time.
LANES = 16
#: Rows of the input block: state (7), parameters (:data:`~hydrolab.plant.packs.SP`), per-set
#: cache (:data:`~hydrolab.plant.packs.VC`).
BLOCK = layout("LaneBlock", [("x", 7), ("P", SP.size), ("c", VC.size)])
#: Rows of the output block: new state (7), sub-steps needed, failure code.
OUT = layout("LaneOut", [("x", 7), "need", "code"])
BLOCK_ROWS = BLOCK.size
OUT_ROWS = OUT.size

_jit = nb.njit(cache=True, fastmath=False, error_model="numpy")


@_jit
def step_lanes(B, N, u, dps, dpt, dm, fext, h, lam, p2sign, subf, maxsub, O):
    """One held sample for all lanes: :func:`hydrolab.plant.kernels.step_fast` per lane.

    ``B`` and ``N`` are flat row-major blocks: element ``(row, lane)`` at ``row * LANES +
    lane``. Reads the state and parameters from ``B`` (layout :data:`BLOCK`), writes the new
    state to rows 0-6 of ``N`` (layout :data:`OUT`), the sub-steps the sample needs
    (:func:`~hydrolab.plant.kernels.stiffness`, raised to
    :data:`~hydrolab.plant.kernels.N_CROSS` at a spool zero crossing) to row ``OUT.need`` and a
    failure code (0, ``STATUS_NONFINITE``, ``STATUS_PRESSURE``) of the one-step result to row
    ``OUT.code``. ``u`` is already clipped to ±U_MAX. ``O`` is only passed to type the
    branches that ``general=False`` removes.
    """
    lam2 = lam * lam
    b = vm.data_ptr(B)
    o_ptr = vm.data_ptr(O)
    for j in range(LANES):
        o = BLOCK.P * LANES + j  # parameter q of this lane at B[o + LANES * q]
        s = LANES
        c0 = BLOCK.c * LANES + j
        target = B[o + s * SP.k] * u
        ps = B[o + s * SP.ps] + dps
        pt = B[o + s * SP.pt] + dpt
        m = B[o + s * SP.m] + dm
        xp = B[0 * LANES + j]
        vp = B[1 * LANES + j]
        p1 = B[2 * LANES + j]
        p2 = B[3 * LANES + j]
        us_now = B[4 * LANES + j]
        de = B[5 * LANES + j]
        z = B[6 * LANES + j]
        # ---- kernels.substeps_needed and crossing_substeps, as masks
        one, t = K.stiffness(xp, p1, p2, us_now, target, ps, pt, b, o, s,
                             B[c0 + VC.bmax * LANES], B[c0 + VC.wh * LANES], lam, subf, h)
        us_end = target + (B[c0 + VC.b11 * LANES] * (us_now - target)
                           + B[c0 + VC.b12 * LANES] * de)
        cross = K.crosses(us_now, us_end)
        nf = vm.fmax(math.ceil(K.substep_count(t)), vm.select(cross, float(K.N_CROSS), 1.0))
        nf = vm.select(nf < 1.0, 1.0, vm.select(nf > maxsub, maxsub, nf))
        # ---- one RK4 step (step_fast with nsub = 1)
        phi = (B[c0 + VC.a11 * LANES], B[c0 + VC.a12 * LANES], B[c0 + VC.b11 * LANES],
               B[c0 + VC.b12 * LANES], B[c0 + VC.b21 * LANES], B[c0 + VC.b22 * LANES])
        env = (ps, pt, 1.0 / m, fext, lam2, p2sign)
        y, en, den = K.rk4_substep((xp, vp, p1, p2, z), us_now - target, de, target, phi, h,
                                   env, b, o, s, o_ptr, False)
        xp, vp, p1, p2, z = y
        N[0 * LANES + j] = xp
        N[1 * LANES + j] = vp
        N[2 * LANES + j] = p1
        N[3 * LANES + j] = p2
        N[4 * LANES + j] = target + en
        N[5 * LANES + j] = den
        N[6 * LANES + j] = z
        N[OUT.need * LANES + j] = vm.select(one & ~cross, 1.0, nf)
        tot = xp + vp + p1 + p2 + en + den + z
        nonfinite = tot - tot != 0.0  # NaN or ±inf
        bad_p = (p1 < K.P_FAIL_LOW) | (p1 > K.P_FAIL_HIGH) | (p2 < K.P_FAIL_LOW) \
            | (p2 > K.P_FAIL_HIGH)
        N[OUT.code * LANES + j] = vm.select(nonfinite, float(K.STATUS_NONFINITE),
                                            vm.select(bad_p, float(K.STATUS_PRESSURE), 0.0))


@_jit
def run_block(X0, u, dps, dpt, dm, fext, PP, O, h, out, forces, status, kfail, substeps,
              stops, j0, nreal):
    """Integrate sets ``j0 .. j0+nreal-1`` (``nreal <= LANES``) in lock-step; the block's
    other lanes repeat set ``j0`` and are never written. Arguments as
    :func:`hydrolab.plant.kernels.run_batch`; results equal its, bit for bit."""
    n = out.shape[1]
    B = np.empty(BLOCK_ROWS * LANES)
    N = np.empty(OUT_ROWS * LANES)
    caches = np.empty((LANES, N_CACHE))
    alive = np.zeros(LANES, dtype=np.bool_)
    total = np.zeros(LANES, dtype=np.int64)
    nstop = np.zeros(LANES, dtype=np.int64)
    x = np.empty(7)
    for j in range(LANES):
        s = j0 + (j if j < nreal else 0)
        caches[j, :] = K.valve_cache(PP[s], h)
        for q in range(7):
            B[q * LANES + j] = X0[s, q]
        for q in range(N_PARAMS):
            B[(BLOCK.P + q) * LANES + j] = PP[s, q]
        for q in range(N_CACHE):
            B[(BLOCK.c + q) * LANES + j] = caches[j, q]
    for j in range(nreal):
        s = j0 + j
        alive[j] = True
        for q in range(7):
            out[s, 0, q] = X0[s, q]
        forces[s, 0] = 0.0
        nstop[j] = 1 if K.at_stop(X0[s], PP[s]) else 0
    lam = O[OPT.dp_lam]
    p2sign = O[OPT.p2_sign]
    subf = O[OPT.substep_factor]
    maxsub = O[OPT.max_substeps]
    n_alive = nreal
    for k in range(n - 1):
        if n_alive == 0:
            break
        uk = u[k]
        if uk > K.U_MAX:
            uk = K.U_MAX
        elif uk < -K.U_MAX:
            uk = -K.U_MAX
        step_lanes(B, N, uk, dps[k], dpt[k], dm[k], fext[k], h, lam, p2sign, subf, maxsub,
                   O)
        for j in range(nreal):
            if not alive[j]:
                continue
            s = j0 + j
            rn = N[OUT.need * LANES + j]
            r = int(rn) if rn >= 1.0 else 1  # NaN (a non-finite state): as kernels' int(ceil)
            if r > 1:  # a stiff sample: redo it with r sub-steps from the saved state
                for q in range(7):
                    x[q] = B[q * LANES + j]
                r = K.step_multi(x, u[k], PP[s, SP.ps] + dps[k], PP[s, SP.pt] + dpt[k],
                                 PP[s, SP.m] + dm[k], fext[k], PP[s], O, h, caches[j], r)
                for q in range(7):
                    N[q * LANES + j] = x[q]
            elif N[OUT.code * LANES + j] != 0.0:
                r = -int(N[OUT.code * LANES + j])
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
            if (xp_new <= 0.0 or xp_new >= PP[s, SP.L]) and N[1 * LANES + j] == 0.0:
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
    return O[OPT.leakage] == 0.0 and O[OPT.contact] == 0.0


def worthwhile(O, nsets: int) -> bool:
    """Whether :func:`run_batch_lanes` should integrate ``nsets`` sets: options covered and at
    least one full block. A block costs about as much as 16 sets whether they are real or
    padding (~74 ns per sample on one core, vs ~190 ns for one set alone), so fewer sets are
    faster one per thread."""
    return supports(O) and nsets >= LANES
