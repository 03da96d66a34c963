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
from hydrolab.plant.packs import N_CACHE, N_OPTIONS, N_PARAMS, OPT, PL, RUN, SIG, SP, VC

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
_jit_inline = nb.njit(cache=True, fastmath=False, error_model="numpy", inline="always")


@_jit
def step_lanes(B, N, inp, O):
    """One held sample for all lanes: :func:`hydrolab.plant.kernels.step_fast` per lane.
    ``inp = (u, dps, dpt, dm, fext, h, lam, p2sign, subf, maxsub)``: the sample's command
    (already clipped to ±U_MAX), offsets and force (:func:`sample_inputs`), the sample period
    and the options read once per block.

    ``B`` and ``N`` are flat row-major blocks: element ``(row, lane)`` at ``row * LANES +
    lane``. Reads the state and parameters from ``B`` (layout :data:`BLOCK`), writes the new
    state to rows 0-6 of ``N`` (layout :data:`OUT`), the sub-steps the sample needs
    (:func:`~hydrolab.plant.kernels.stiffness`, raised to
    :data:`~hydrolab.plant.kernels.N_CROSS` at a spool zero crossing) to row ``OUT.need`` and a
    failure code (0, ``STATUS_NONFINITE``, ``STATUS_PRESSURE``) of the one-step result to row
    ``OUT.code``. The branches that ``general=False`` removes (four-edge leakage, contact) are
    not read from ``O``.
    """
    u, dps, dpt, dm, fext, h, lam, p2sign, subf, maxsub = inp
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
        rule = (B[c0 + VC.bmax * LANES], B[c0 + VC.wh * LANES], lam, subf, h)
        one, t = K.stiffness(xp, p1, p2, us_now, target, ps, pt, b, o, s, rule)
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


@_jit_inline
def sample_inputs(sig, k, O, h):
    """The argument ``inp`` of :func:`step_lanes` for sample ``k`` of the signals ``sig``."""
    u = sig[SIG.u, k]
    if u > K.U_MAX:
        u = K.U_MAX
    elif u < -K.U_MAX:
        u = -K.U_MAX
    return (u, sig[SIG.dps, k], sig[SIG.dpt, k], sig[SIG.dm, k], sig[SIG.fext, k], h,
            O[OPT.dp_lam], O[OPT.p2_sign], O[OPT.substep_factor], O[OPT.max_substeps])


@_jit_inline
def load_block(B, X0, plants, out, forces, res, j0, nreal):
    """Fill the input block ``B`` with the initial states, parameters and valve caches of sets
    ``j0 .. j0+nreal-1`` (the block's other lanes repeat set ``j0``), and write each real set's
    first output sample and its outcome so far (ok, no failure, no sub-step, the start at a
    stop counted)."""
    for j in range(LANES):
        s = j0 + (j if j < nreal else 0)
        for q in range(7):
            B[q * LANES + j] = X0[s, q]
        for q in range(N_PARAMS):
            B[(BLOCK.P + q) * LANES + j] = plants[s, PL.P + q]
        for q in range(N_CACHE):
            B[(BLOCK.c + q) * LANES + j] = plants[s, PL.cache + q]
    for j in range(nreal):
        s = j0 + j
        for q in range(7):
            out[s, 0, q] = X0[s, q]
        forces[s, 0] = 0.0
        res[s, RUN.status] = K.STATUS_OK
        res[s, RUN.k_fail] = -1
        res[s, RUN.substeps] = 0
        res[s, RUN.stops] = 1 if K.at_stop(X0[s], plants[s, PL.P:PL.P + N_PARAMS]) else 0


@_jit_inline
def redo_lane(B, N, x, j, k, sig, pl, r):
    """Redo the sample ``k`` of lane ``j`` with ``r`` RK4 sub-steps from the saved state ``B``
    (:func:`~hydrolab.plant.kernels.step_multi`, ``x`` (7,) scratch, ``pl`` the set's plant
    pack), exactly as :func:`~hydrolab.plant.kernels.run_open_loop` does; the new state goes
    to ``N``. Returns step_multi's result (the rare path of the scalar pass)."""
    for q in range(7):
        x[q] = B[q * LANES + j]
    P, O, h, cache = K.plant_views(pl)
    r = K.step_multi(x, sig[SIG.u, k], P[SP.ps] + sig[SIG.dps, k], P[SP.pt] + sig[SIG.dpt, k],
                     P[SP.m] + sig[SIG.dm, k], sig[SIG.fext, k], P, O, h, cache, r)
    for q in range(7):
        N[q * LANES + j] = x[q]
    return r


@_jit_inline
def fail_lane(B, N, j, s, k, r, out, forces, res):
    """End set ``s`` (lane ``j``) failed at sample ``k + 1`` with status ``-r``: its outcome,
    NaN output from there on, and a finite state kept in the dead lane."""
    res[s, RUN.status] = -r
    res[s, RUN.k_fail] = k + 1
    out[s, k + 1:, :] = np.nan
    forces[s, k + 1:] = np.nan
    for q in range(7):  # keep the dead lane's arithmetic finite
        N[q * LANES + j] = B[q * LANES + j]


@_jit
def run_block(X0, sig, plants, out, forces, res, j0, nreal):
    """Integrate sets ``j0 .. j0+nreal-1`` (``nreal <= LANES``) in lock-step; the block's
    other lanes repeat set ``j0`` and are never written. Arguments as
    :func:`hydrolab.plant.kernels.run_batch` (every set shares the options and the sample
    period of ``plants[j0]``); results equal its, bit for bit.

    After each vector step (:func:`step_lanes`) a scalar pass per set: a sample that needs more
    than one RK4 sub-step is redone (:func:`redo_lane`), a failure ends the set
    (:func:`fail_lane`), else the new state is recorded."""
    n = out.shape[1]
    B = np.empty(BLOCK_ROWS * LANES)
    N = np.empty(OUT_ROWS * LANES)
    x = np.empty(7)
    load_block(B, X0, plants, out, forces, res, j0, nreal)
    alive = np.zeros(LANES, dtype=np.bool_)
    alive[:nreal] = True
    O = plants[j0, PL.O:PL.O + N_OPTIONS]
    h = plants[j0, PL.h]
    n_alive = nreal
    for k in range(n - 1):
        if n_alive == 0:
            break
        step_lanes(B, N, sample_inputs(sig, k, O, h), O)
        for j in range(nreal):
            if not alive[j]:
                continue
            s = j0 + j
            rn = N[OUT.need * LANES + j]
            r = int(rn) if rn >= 1.0 else 1  # NaN (a non-finite state): as kernels' int(ceil)
            if r > 1:  # a stiff sample
                r = redo_lane(B, N, x, j, k, sig, plants[s], r)
            elif N[OUT.code * LANES + j] != 0.0:
                r = -int(N[OUT.code * LANES + j])
            if r < 0:
                fail_lane(B, N, j, s, k, r, out, forces, res)
                alive[j] = False
                n_alive -= 1
                continue
            res[s, RUN.substeps] += r
            for q in range(7):
                out[s, k + 1, q] = N[q * LANES + j]
            forces[s, k + 1] = 0.0
            xp_new = N[0 * LANES + j]
            if (xp_new <= 0.0 or xp_new >= plants[s, PL.P + SP.L]) and N[1 * LANES + j] == 0.0:
                res[s, RUN.stops] += 1
        for q in range(7):
            for j in range(LANES):
                B[q * LANES + j] = N[q * LANES + j]


@nb.njit(cache=True, parallel=True, fastmath=False, error_model="numpy")
def run_batch_lanes(X0, sig, plants, out, forces, res):
    """:func:`hydrolab.plant.kernels.run_batch` in blocks of :data:`LANES` sets, the blocks in
    parallel (numba prange). Same arguments and results."""
    nsets = plants.shape[0]
    nblocks = (nsets + LANES - 1) // LANES
    for b in nb.prange(nblocks):
        j0 = b * LANES
        nreal = min(LANES, nsets - j0)
        run_block(X0, sig, plants, out, forces, res, j0, nreal)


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
