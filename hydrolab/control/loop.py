"""Closed-loop kernels: the controller law compiled together with the plant's sample step.

:func:`run_window` simulates one closed loop sample by sample — the controller of
:mod:`hydrolab.control.law` reads ``xp`` and the reference, its saturated command drives
:func:`hydrolab.plant.kernels.step_sample` over one held sample — and accumulates the costs and
the safety metrics of the window. Optionally it continues, after the window, with *recovery*
gains (the trusted baseline of the switch) to show whether the baseline can recover from where
the candidate leaves the plant (docs/model.md §8.2 step 3; Sha 2001).

:func:`eval_batch` runs :func:`run_window` for every (candidate, parameter draw) pair in
parallel (numba ``prange``): a whole swarm of gain vectors, each under one or several plant
parameter sets (posterior draws), in one call. This is what makes on-line tuning affordable.

Metric layout (``NMET`` values per run, indices ``M_*``): cost, ISE, IAE, ITAE, overshoot,
saturation penalty, saturation share, max |e|, status, failing sample, xp min/max, chamber
pressure min/max, then the same limits for the recovery phase, and the late-window error.

Sample convention (as in :func:`hydrolab.plant.simulate.simulate`): at sample ``k`` the
controller reads ``y_k = xp(t_k)`` and ``r_k``, computes ``u_k``, and the plant is advanced to
``t_{k+1}``. The window costs sum ``e_k = r_k − y_k`` over ``k = 0 … n−1`` (Eq. 12 discretised,
``J = h Σ e_k²``).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from hydrolab.control.law import N_STATE, blend_weight, ctrl_step
from hydrolab.plant import kernels as pk

(M_COST, M_ISE, M_IAE, M_ITAE, M_OS, M_SATPEN, M_SAT, M_MAXE, M_STATUS, M_KFAIL, M_XMIN,
 M_XMAX, M_PMIN, M_PMAX, M_RSTATUS, M_RISE, M_RMAXE_LATE, M_RSAT, M_RXMIN, M_RXMAX, M_RPMIN,
 M_RPMAX, M_ISE_LATE, M_MAXE_LATE, M_RMAXE) = range(25)
NMET = 25
METRIC_NAMES = ("cost", "ise", "iae", "itae", "overshoot", "sat_penalty", "sat_share", "max_e",
                "status", "k_fail", "xp_min", "xp_max", "p_min", "p_max", "rec_status",
                "rec_ise", "rec_max_e_late", "rec_sat_share", "rec_xp_min", "rec_xp_max",
                "rec_p_min", "rec_p_max", "ise_late", "max_e_late", "rec_max_e")

#: indices of the cost-weight array ``w`` (see :meth:`hydrolab.control.costs.CostSettings.pack`)
W_ISE, W_IAE, W_ITAE, W_OS, W_SAT, W_OSDIR, W_RFINAL, W_T0 = range(8)
N_WEIGHTS = 8

_jit = nb.njit(cache=True, fastmath=False, error_model="numpy")


@_jit
def run_window(th, th_from, n_blend, th_rec, kind, cs, x0, c0, ref, n, nrec, ps, m, fext, P, O,
               h, cache, w, met, xrec, urec, c_end):
    """Simulate one closed loop over ``n`` window samples plus ``nrec`` recovery samples.

    Parameters
    ----------
    th, th_from : ndarray (d,)
        Candidate gains and the gains in use; the applied gains blend from ``th_from`` to
        ``th`` over ``n_blend`` samples (cosine ramp; ``n_blend = 0``: ``th`` at once).
    th_rec : ndarray (d,)
        Recovery (baseline) gains used for samples ``n … n+nrec−1``.
    kind : int
        Controller kind (:mod:`hydrolab.control.law`); ``cs`` its settings.
    x0 : ndarray (7,)
        Initial plant state; ``c0`` (N_STATE,) the initial controller state (copied).
    ref, ps, m, fext : ndarray (>= n + nrec,)
        Reference (m), supply pressure (Pa), moving mass (kg), external force (N) per sample.
    P, O, h, cache
        Plant parameter vector, options, sample period (s) and :func:`valve_cache` of ``P``.
    w : ndarray (N_WEIGHTS,)
        Cost weights (ISE, IAE, ITAE, overshoot, saturation penalty), the overshoot direction
        and final reference value, and the time origin of the ITAE weight.
    met : ndarray (NMET,)
        Output metrics.
    xrec, urec : ndarray (n+nrec+1, 7), (n+nrec,) or empty
        If non-empty, the state at every sample and the raw (unsaturated) command.
    c_end : ndarray (N_STATE,)
        Output: controller state at the end of the window (before recovery).
    """
    x = x0.copy()
    c = c0.copy()
    d = th.shape[0]
    g = np.empty(d)
    record = xrec.shape[0] > 0
    umax = cs[0]
    pt = P[pk.SP.pt]
    ise = 0.0
    iae = 0.0
    itae = 0.0
    satpen = 0.0
    nsat = 0
    maxe = 0.0
    ise_late = 0.0
    maxe_late = 0.0
    osmax = -1e300
    xmin = x[0]
    xmax = x[0]
    pmin = min(x[2], x[3])
    pmax = max(x[2], x[3])
    status = 0
    kfail = -1
    rise = 0.0
    rmaxe = 0.0
    rmaxe_late = 0.0
    rsat = 0
    rxmin = 1e300
    rxmax = -1e300
    rpmin = 1e300
    rpmax = -1e300
    rstatus = 0
    half = n // 2
    rhalf = n + nrec // 2
    if record:
        xrec[0, :] = x
    ntot = n + nrec
    for i in range(d):
        g[i] = th[i]
    for k in range(ntot):
        if k < n_blend and k < n:
            s = blend_weight(k, n_blend)
            for i in range(d):
                g[i] = th_from[i] + (th[i] - th_from[i]) * s
        elif k == n_blend and k < n:
            for i in range(d):
                g[i] = th[i]
        if k == n:
            for i in range(d):
                g[i] = th_rec[i]
            for i in range(N_STATE):
                c_end[i] = c[i]
        y = x[0]
        e = ref[k] - y
        v, u = ctrl_step(kind, g, c, e, y, h, cs)
        ae = abs(e)
        saturated = abs(v) >= umax
        if k < n:
            e2 = e * e
            ise += e2
            iae += ae
            itae += (w[W_T0] + k * h) * ae
            if ae > maxe:
                maxe = ae
            if k >= half:
                ise_late += e2
                if ae > maxe_late:
                    maxe_late = ae
            exc = abs(v) - umax
            if exc > 0.0:
                satpen += exc * exc
            if saturated:
                nsat += 1
            osv = w[W_OSDIR] * (y - w[W_RFINAL])
            if osv > osmax:
                osmax = osv
        else:
            rise += e * e
            if ae > rmaxe:
                rmaxe = ae
            if k >= rhalf and ae > rmaxe_late:
                rmaxe_late = ae
            if saturated:
                rsat += 1
        if record:
            urec[k] = v
        r = pk.step_sample(x, u, ps[k], pt, m[k], fext[k], P, O, h, cache)
        if r < 0:
            if k < n:
                status = -r
                kfail = k + 1
            else:
                rstatus = -r
            if record:
                for j in range(k + 1, ntot + 1):
                    for i in range(7):
                        xrec[j, i] = np.nan
            break
        if record:
            xrec[k + 1, :] = x
        p_lo = min(x[2], x[3])
        p_hi = max(x[2], x[3])
        if k < n:
            xmin = min(xmin, x[0])
            xmax = max(xmax, x[0])
            pmin = min(pmin, p_lo)
            pmax = max(pmax, p_hi)
        else:
            rxmin = min(rxmin, x[0])
            rxmax = max(rxmax, x[0])
            rpmin = min(rpmin, p_lo)
            rpmax = max(rpmax, p_hi)
    if nrec == 0 or status != 0:
        for i in range(N_STATE):
            c_end[i] = c[i]
    met[M_ISE] = h * ise
    met[M_IAE] = h * iae
    met[M_ITAE] = h * itae
    met[M_OS] = max(osmax, 0.0)
    met[M_SATPEN] = h * satpen
    met[M_SAT] = nsat / n if n > 0 else 0.0
    met[M_MAXE] = maxe
    met[M_STATUS] = status
    met[M_KFAIL] = kfail
    met[M_XMIN] = xmin
    met[M_XMAX] = xmax
    met[M_PMIN] = pmin
    met[M_PMAX] = pmax
    met[M_RSTATUS] = rstatus if status == 0 else status
    met[M_RISE] = h * rise
    met[M_RMAXE_LATE] = rmaxe_late
    met[M_RSAT] = rsat / nrec if nrec > 0 else 0.0
    met[M_RXMIN] = rxmin
    met[M_RXMAX] = rxmax
    met[M_RPMIN] = rpmin
    met[M_RPMAX] = rpmax
    met[M_ISE_LATE] = h * ise_late
    met[M_MAXE_LATE] = maxe_late
    met[M_RMAXE] = rmaxe
    cost = (w[W_ISE] * met[M_ISE] + w[W_IAE] * met[M_IAE] + w[W_ITAE] * met[M_ITAE]
            + w[W_OS] * met[M_OS] + w[W_SAT] * met[M_SATPEN])
    if status != 0 or not math.isfinite(cost):
        cost = np.inf
    met[M_COST] = cost


@nb.njit(cache=True, parallel=True, fastmath=False, error_model="numpy")
def eval_batch(TH, th_from, n_blend, th_rec, kind, cs, x0, c0, ref, n, nrec, ps, m, fext, PP,
               O, h, CACHE, w, out):
    """:func:`run_window` for every candidate row of ``TH`` (nc, d) under every parameter set
    row of ``PP`` (nd, 32), in parallel; ``CACHE`` (nd, 10) the valve caches of ``PP``;
    metrics into ``out`` (nc, nd, NMET)."""
    nc = TH.shape[0]
    nd = PP.shape[0]
    no_x = np.empty((0, 7))
    no_u = np.empty(0)
    for jj in nb.prange(nc * nd):
        i = jj // nd
        j = jj - i * nd
        c_end = np.empty(N_STATE)
        run_window(TH[i], th_from, n_blend, th_rec, kind, cs, x0, c0, ref, n, nrec, ps, m,
                   fext, PP[j], O, h, CACHE[j], w, out[i, j], no_x, no_u, c_end)
