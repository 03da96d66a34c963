"""Benchmark: hydrolab's orifice-law band against an independent implementation of the printed
equations (issue 10, item 1).

Rig off the thesis defaults: 238 kg, 12 MPa supply. The reference is
``tests/plant/printed_equations.py`` — its own code for Eqs. 1-11 with Eq. 6 exactly as printed
(``sign(Δp)·sqrt|Δp|``), RK4 at 1 µs on all seven states — itself checked against scipy's
Radau at rtol 1e-10 (``--radau``: the whole 6 s profile, a few minutes; otherwise the first
0.5 s).

Part 1, replay: a 6 s multi-sine with steps, max |Δxp| and max |Δp1|, |Δp2| of hydrolab's
``simulate()`` for the laminar bands ``dp_lam`` = 50 kPa (the default before issue 10),
10 kPa and the default.

Part 2, identification (``--ident``): two 5 s logs made with the printed law (the reference
plus Gaussian sensor noise: 10 kPa on pressures, 5 µm on xp, 2 mV on us; fixed seed) from a
truth with six parameters moved off Table 2; hydrolab identifies those six by AM (2 chains x
2000 draws after 2000 tuning rows, estimated initial state) for the wide band and the
default; prints the
median error of every parameter and whether the truth lies inside the 99.9 % interval.

Run: ``.venv/bin/python benchmarks/bench_printed_law.py [--ident] [--radau]``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hydrolab.io.logs import ExperimentLog
from hydrolab.plant.options import DP_LAM_WIDE, ModelOptions
from hydrolab.plant.params import ServoParams
from hydrolab.plant.simulate import simulate
from tests.plant import printed_equations as pe

RIG = dict(m=238.0, ps=12.0e6)
BANDS = (DP_LAM_WIDE, 1.0e4, ModelOptions().dp_lam)
FREE = ("cs", "k", "Fc", "Fs", "kv", "sigma1")
FACTORS = (1.08, 0.95, 1.12, 0.90, 1.10, 0.93)


def rest_state(p: ServoParams, xp=0.5):
    """Rest with force-balanced chambers, p1 = 0.4 ps (as the Fig. 2 experiments start)."""
    p1 = 0.4 * p.ps
    return np.array([xp, 0.0, p1, p1 * p.A1 / p.A2, 0.0, 0.0, 0.0])


def replay(args):
    p = ServoParams(**RIG)
    u = pe.rig_profile()
    x0 = rest_state(p)
    t0 = time.perf_counter()
    ref = pe.rk4_trajectory(u, p, x0)
    print(f"reference RK4 at 1 us, 6 s: {time.perf_counter() - t0:.1f} s wall")
    n_chk = u.size if args.radau else 500
    t0 = time.perf_counter()
    rad = pe.radau_trajectory(u[:n_chk], p, x0)
    e = np.abs(rad - ref[:n_chk]).max(axis=0)
    print(f"reference RK4 vs scipy Radau rtol 1e-10 over {n_chk / 1000:.1f} s: max |dxp| "
          f"{e[0]:.2e} m, max |dp1| {e[2]:.2e} Pa, max |dp2| {e[3]:.2e} Pa "
          f"({time.perf_counter() - t0:.0f} s wall)")
    near_tank = min(ref[:, 2].min(), ref[:, 3].min()) - p.pt
    print(f"profile: xp in [{ref[:, 0].min():.3f}, {ref[:, 0].max():.3f}] m, closest chamber "
          f"approach to tank pressure {near_tank / 1e3:.0f} kPa")
    print()
    print("| dp_lam | max |dxp| | max |dp1| | max |dp2| | RK4 sub-steps / sample |")
    print("|---|---|---|---|---|")
    for lam in BANDS:
        res = simulate(u, p, x0=x0, options=ModelOptions(dp_lam=lam))
        e = np.abs(res.state - ref).max(axis=0)
        print(f"| {lam / 1e3:g} kPa | {e[0] * 1e6:.3f} um | {e[2] / 1e3:.3f} kPa | "
              f"{e[3] / 1e3:.3f} kPa | {res.substeps / (u.size - 1):.3f} |")


def printed_law_log(truth, u, x0, rng, name):
    st = pe.rk4_trajectory(u, truth, x0)
    n = u.size
    cols = dict(
        t=np.arange(n) * 1e-3, u=u, us=st[:, 4] + rng.normal(0, 2e-3, n),
        xp=st[:, 0] + rng.normal(0, 5e-6, n), p1=st[:, 2] + rng.normal(0, 1e4, n),
        p2=st[:, 3] + rng.normal(0, 1e4, n), ps=truth.ps + rng.normal(0, 1e4, n),
        pt=truth.pt + rng.normal(0, 1e4, n))
    meta = {"mass_kg": truth.m, "supply_pressure_pa": truth.ps,
            "tank_pressure_pa": truth.pt, "sample_rate_hz": 1000.0,
            "source": "synthetic (independent printed-law reference, "
                      "benchmarks/bench_printed_law.py)", "experiment": name}
    return ExperimentLog.from_arrays(meta=meta, **cols)


def identification(args):
    from hydrolab.ident import IdentConfig, RunOptions, identify, interval_contains, make_priors

    base = ServoParams(**RIG)
    truth = base.replace(**{n: getattr(base, n) * f for n, f in zip(FREE, FACTORS,
                                                                     strict=True)})
    rng = np.random.default_rng(2026)
    logs = [printed_law_log(truth, pe.rig_profile(n=5000, seed=s)[:5000],
                            rest_state(truth, xp), rng, f"printed-law-{i}")
            for i, (s, xp) in enumerate(((21, 0.45), (22, 0.55)))]
    pri = make_priors(FREE, base=truth, start={n: getattr(base, n) for n in FREE})
    print()
    moved = ", ".join(f"{n} x{f:g}" for n, f in zip(FREE, FACTORS, strict=True))
    print(f"identification: truth = {moved}"
          f" of Table 2 on the 238 kg / 12 MPa rig; 2 printed-law logs x 5 s; AM 2 x "
          f"{args.draws} draws after {args.tune}; seed {args.seed}")
    print("| dp_lam | median error per parameter | worst | truth inside 99.9 % | wall |")
    print("|---|---|---|---|---|")
    for lam in (DP_LAM_WIDE, ModelOptions().dp_lam):
        t0 = time.perf_counter()
        cfg = IdentConfig(channels="xp,p1,p2,us", initial_state="estimate", sampler="am",
                          n_chains=2, n_draws=args.draws, n_tune=args.tune,
                          options=ModelOptions(dp_lam=lam))
        idata = identify(logs, cfg, priors=pri, seed=args.seed, run=RunOptions(progress=False))
        wall = time.perf_counter() - t0
        err = {n: float(np.median(idata.posterior[n].values)) / getattr(truth, n) - 1.0
               for n in FREE}
        inside = {n: interval_contains(idata, n, getattr(truth, n), 0.999) for n in FREE}
        worst = max(err, key=lambda n: abs(err[n]))
        out = [n for n, ok in inside.items() if not ok]
        print(f"| {lam / 1e3:g} kPa | " + ", ".join(f"{n} {100 * e:+.2f} %" for n, e in
                                                    err.items())
              + f" | {worst} {100 * err[worst]:+.2f} % | "
              + ("all" if not out else "no: " + ", ".join(out)) + f" | {wall:.0f} s |")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--ident", action="store_true", help="also run the identification part")
    ap.add_argument("--radau", action="store_true", help="check the reference over all 6 s")
    ap.add_argument("--draws", type=int, default=2000)
    ap.add_argument("--tune", type=int, default=2000)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    print("2 cores, shared machine: wall times are indicative only")
    replay(args)
    if args.ident:
        identification(args)


if __name__ == "__main__":
    main()
