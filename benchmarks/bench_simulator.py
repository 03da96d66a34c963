"""Benchmark: hydrolab's simulator against the integrators a user would otherwise reach for.

Standard profile (issue 2): 5 s at 1 kHz, a 1 V valve step for 1 s, then a 2 V 1 Hz sine;
Table 2 parameters; the piston starts at rest at xp = 0.3 m with force-balanced chambers. The
valve command is held over each 1 ms sample (zero-order hold), so every peer is restarted at
each sample. Accuracy target: max error ≤ 1 µm in xp and ≤ 1 kPa in p1, p2 against scipy's
Radau at rtol 1e-10 (the independent reference). For each peer the loosest tolerance of a
decade ladder that meets the target is used.

Run: ``.venv/bin/python benchmarks/bench_simulator.py`` (peers: ``pip install -r
benchmarks/requirements.txt``). ``--quick`` skips the plain-Python LSODA ladder.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numba as nb
import numpy as np
from scipy.integrate import solve_ivp

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hydrolab.plant import kernels, lanes, model
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.packs import RUN, SP, signals
from hydrolab.plant.params import ServoParams
from hydrolab.plant.simulate import DEFAULT_SUBSTEP_FACTOR, simulate, simulate_batch
from tests.plant import profiles
from tests.plant.reference import reference_trajectory

XP_TOL, P_TOL = 1e-6, 1e3
DURATION = 5.0
SCALE = np.array([1.0, 1.0, 1e7, 1e7, 10.0, 1e4, 1.0])  # atol = rtol * typical magnitude


def best_time(fn, repeat):
    best = np.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t0)
    return best, out


def errors(states, ref):
    e = np.abs(states - ref).max(axis=0)
    return e[0], max(e[2], e[3])


def meets(states, ref):
    ex, ep = errors(states, ref)
    return ex <= XP_TOL and ep <= P_TOL


# -- peers -----------------------------------------------------------------------------------
def lsoda_piecewise(rhs, u, x0, rtol, dt=1e-3):
    out = np.empty((u.size, 7))
    x = x0.copy()
    out[0] = x
    for k in range(u.size - 1):
        sol = solve_ivp(rhs, (0.0, dt), x, method="LSODA", rtol=rtol, atol=rtol * SCALE,
                        args=(u[k],))
        x = sol.y[:, -1]
        out[k + 1] = x
    return out


def make_python_rhs(params):
    def rhs(_t, y, uk):
        return model.rhs(y, uk, params)  # what a user writes: the numpy equations
    return rhs


@nb.njit(cache=True)
def numba_rhs(_t, y, uk, P, O):
    dx, dv, dp1, dp2, dz = kernels.derivs(y[0], y[1], y[2], y[3], y[4], y[6], P[SP.ps], P[SP.pt],
                                          1.0 / P[SP.m], 0.0, P, O)
    u = min(max(uk, -10.0), 10.0)
    wn = P[SP.wn]
    # Eq. 1 written out here: the peer's own second-order valve (y[4] = us, y[5] = dus/dt)
    ddus = P[SP.k] * wn ** 2 * u - 2.0 * P[SP.zeta] * wn * y[5] - wn ** 2 * y[4]
    out = np.empty(7)
    out[0], out[1], out[2], out[3], out[4], out[5], out[6] = dx, dv, dp1, dp2, y[5], ddus, dz
    return out


def cyrk_runner():
    from CyRK import nbsolve_ivp

    @nb.njit
    def cy_rhs(t, y, uk, P, O):
        return numba_rhs(t, y, uk, P, O)

    @nb.njit
    def run(u, x0, P, O, rtol, atol, dt):
        out = np.empty((u.size, 7))
        x = x0.copy()
        out[0] = x
        for k in range(u.size - 1):
            res = nbsolve_ivp(cy_rhs, (0.0, dt), x, args=(u[k], P, O), rtol=rtol, atols=atol,
                              rk_method=1, warnings=False)
            x = res.y[:, -1].copy()
            out[k + 1] = x
        return out

    return run


def ladder(run, ref, rtols):
    for rtol in rtols:
        t, states = run(rtol)
        if meets(states, ref):
            return rtol, t, states
    return None, t, states


def time_hydrolab(u, params, x0, P, O, ref):
    """Rows of :func:`simulate` and of its kernel alone (best of 200)."""
    simulate(u, params, x0=x0)  # compile (cached on disk after the first run)
    t_h, res = best_time(lambda: simulate(u, params, x0=x0), 200)
    ex, ep = errors(res.state, ref)
    out = np.empty((u.size, 7))
    forces = np.empty(u.size)
    z = np.zeros(u.size)
    sig, pl = signals(u, z, z, z, z), kernels.plant_pack(P, O, 1e-3)
    t_k, _ = best_time(lambda: kernels.run_open_loop(x0, sig, pl, out, forces), 200)
    return [("hydrolab simulate (exact valve + adaptive RK4)", "-", t_h, ex, ep),
            ("hydrolab kernel alone (no argument checks)", "-", t_k, ex, ep)]


def time_peers(u, params, x0, P, O, ref, quick):
    """Rows of the peers, each at the loosest rtol of the ladder that meets the target, and
    their times ``{"lsoda_numba", "lsoda_python", "cyrk"}`` (None when not run)."""
    rows, times = [], {"lsoda_python": None, "cyrk": None}
    rtols = [10.0**-k for k in range(3, 12)]
    numba_rhs(0.0, x0, 0.0, P, O)

    def run_lsoda_numba(rtol):
        return best_time(lambda: lsoda_piecewise(lambda t, y, uk: numba_rhs(t, y, uk, P, O),
                                                 u, x0, rtol), 1)

    r, times["lsoda_numba"], st = ladder(run_lsoda_numba, ref, rtols)
    rows.append(("scipy LSODA, numba RHS", r, times["lsoda_numba"], *errors(st, ref)))
    if not quick:
        rhs_py = make_python_rhs(params)
        r, times["lsoda_python"], st = ladder(lambda rtol: best_time(
            lambda: lsoda_piecewise(rhs_py, u, x0, rtol), 1), ref, rtols)
        rows.append(("scipy LSODA, plain-Python RHS", r, times["lsoda_python"],
                     *errors(st, ref)))
    try:
        run_cy = cyrk_runner()
        run_cy(u[:3], x0, P, O, 1e-6, 1e-6 * SCALE, 1e-3)
        r, times["cyrk"], st = ladder(lambda rtol: best_time(
            lambda: run_cy(u, x0, P, O, rtol, rtol * SCALE, 1e-3), 3), ref, rtols)
        rows.append(("CyRK nbsolve_ivp RK45 (numba), restarted per sample", r, times["cyrk"],
                     *errors(st, ref)))
    except ImportError:
        print("CyRK not installed: pip install -r benchmarks/requirements.txt")
    return rows, times


def print_single(rows, times):
    """The table of single-trajectory rows and the ratios to :func:`simulate`."""
    print(f"\n{'integrator':<54}{'rtol':>8}{'wall (s)':>11}{'x real time':>13}"
          f"{'xp err (m)':>12}{'p err (Pa)':>12}")
    for name, rtol, t, ex, ep in rows:
        rt = "-" if rtol in ("-", None) else f"{rtol:.0e}"
        flag = "" if (ex <= XP_TOL and ep <= P_TOL) else "  (misses the target)"
        print(f"{name:<54}{rt:>8}{t:>11.5f}{DURATION / t:>13.0f}{ex:>12.2e}{ep:>12.1f}{flag}")
    t_h = rows[0][2]
    print("\nratios (wall time of the peer / hydrolab simulate):")
    print(f"  vs scipy LSODA numba RHS    {times['lsoda_numba'] / t_h:10.0f}x")
    if times["lsoda_python"] is not None:
        print(f"  vs scipy LSODA plain Python {times['lsoda_python'] / t_h:10.0f}x"
              "   (target >= 1000x)")
    if times["cyrk"] is not None:
        print(f"  vs CyRK nbsolve_ivp         {times['cyrk'] / t_h:10.1f}x   (target >= 10x)")
    print(f"  hydrolab real-time factor   {DURATION / t_h:10.0f}x   (target >= 5000x, one core)")


def batch_sets(params, nsets):
    """``nsets`` parameter vectors around ``params`` (six parameters within ±10 %, seed 0)."""
    rng = np.random.default_rng(0)
    PP = np.tile(params.to_vector(), (nsets, 1))
    for name in ("cs", "Fc", "Fs", "Li", "a1", "zeta"):
        PP[:, SP._fields.index(name)] *= rng.uniform(0.9, 1.1, nsets)
    return PP


def time_batch(u, x0, PP):
    """Best wall times of :func:`simulate_batch` and of the one-set-per-thread kernel per
    thread count (alternated: a single pass right after the single-trajectory timings measured
    up to 30 % low on this shared machine), and the last batch result."""
    nsets = PP.shape[0]
    O = kernels.pack_options(ModelOptions(), None, DEFAULT_SUBSTEP_FACTOR)
    z = np.zeros(u.size)
    sig, plants = signals(u, z, z, z, z), kernels.plant_packs(PP, O, 1e-3)
    X0 = np.tile(x0, (nsets, 1))
    bufs = (np.empty((nsets, u.size, 7)), np.empty((nsets, u.size)),
            np.zeros((nsets, RUN.size), dtype=np.int64))

    def per_set():  # the one-set-per-thread path (used for the four-edge leakage or contact)
        kernels.run_batch(X0, sig, plants, *bufs)

    per_set()
    results, results_ps, b = {}, {}, None
    counts = sorted({1, nb.config.NUMBA_NUM_THREADS})
    for threads in counts * 2:
        nb.set_num_threads(threads)
        t_b, b = best_time(lambda: simulate_batch(u, PP, x0=x0), 5)
        results[threads] = min(t_b, results.get(threads, np.inf))
        t_p, _ = best_time(per_set, 3)
        results_ps[threads] = min(t_p, results_ps.get(threads, np.inf))
    return results, results_ps, b


def print_batch(results, results_ps, b, nsets, same):
    """The batch lines: simulated seconds per second per thread count and the speed-up."""
    print(f"simulate_batch rows equal simulate() bit for bit (3 sets checked): {same}")
    for threads in sorted(results):
        t_b, t_p = results[threads], results_ps[threads]
        print(f"simulate_batch {nsets} sets, {threads} thread(s): {t_b:.3f} s wall, "
              f"{nsets * DURATION / t_b:,.0f} simulated s per s, all ok: {bool(b.ok.all())}"
              f"   [one set per thread: {nsets * DURATION / t_p:,.0f}; vectorised blocks "
              f"of {lanes.LANES}: {t_p / t_b:.2f}x faster]")
    if len(results) > 1:
        t1, tn = results[1], results[max(results)]
        print(f"  speed-up all cores / one core: {t1 / tn:.2f}x; "
              f"{nsets * DURATION / tn:,.0f} simulated s per s on {max(results)} cores "
              f"(target >= 20,000 on 2 cores)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="skip the plain-Python LSODA ladder")
    ap.add_argument("--sets", type=int, default=256)
    args = ap.parse_args(argv)
    params = ServoParams()
    u = profiles.standard()
    x0 = profiles.loaded_state(params, xp=0.3)
    P = params.to_vector()
    O = kernels.pack_options(ModelOptions())
    print(f"machine: {os.cpu_count()} cores; numba threads {nb.get_num_threads()}; "
          "profile 5 s @ 1 kHz")
    t0 = time.perf_counter()
    ref = reference_trajectory(u, params, x0, method="Radau", rtol=1e-10)
    print(f"reference: scipy Radau rtol 1e-10, piecewise per sample: "
          f"{time.perf_counter() - t0:.1f} s wall")
    rows = time_hydrolab(u, params, x0, P, O, ref)
    peer_rows, times = time_peers(u, params, x0, P, O, ref, args.quick)
    print_single(rows + peer_rows, times)

    PP = batch_sets(params, args.sets)
    b = simulate_batch(u, PP, x0=x0)
    same = all(np.array_equal(b.states[j], simulate(u, ServoParams.from_vector(PP[j]), x0=x0)
                              .state) for j in (0, args.sets // 2, args.sets - 1))
    print_batch(*time_batch(u, x0, PP), args.sets, same)


if __name__ == "__main__":
    main()
