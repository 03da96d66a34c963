"""End-to-end hydraulic identification benchmark (issue 3, item 7).

3 experiments x 5 s at 1 kHz (the three Fig. 2 programs recorded on the virtual test bed with a
non-thesis truth), 12 free physical parameters plus the 4 x 3 initial states, all four
channels, 4 adaptive-Metropolis chains. Targets: max R-hat <= 1.01, min bulk ESS >= 400, wall
time <= 10 min on 2 cores. Also prints the truth against the 99 % interval of each parameter.

Defaults (AM, 60000 draws after 10000 warm-up rows) from measurements on this problem (2
cores, quiet): AM's ESS per likelihood evaluation beat DRAM's (the delayed-rejection stage
costs a model call and rescues few proposals at ~20 % first-stage acceptance). Max R-hat, an
initial-state parameter each time: 30000 draws after 5000 warm-up 1.0114; 40000 after 10000
1.0090 (seed 2026, 314 s) and 1.0064 (seed 1, 309 s); 60000 after 10000 1.0035 (seed 2026,
450 s, min bulk ESS 1718) - the margin on R-hat is bought with wall time.

Kept apart from ``bench_mcmc.py`` (whose sampler sections belong to the mcmc engine and were
being edited at the same time).

Usage::

    .venv/bin/python benchmarks/bench_identification.py [--draws N] [--tune N] [--sampler dram]
    .venv/bin/python benchmarks/bench_identification.py --sbc 20   # simulation-based calibration
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hydrolab.ident import identify, interval_contains, make_priors, summary, summary_rows  # noqa: E402
from hydrolab.plant.params import ServoParams  # noqa: E402
from hydrolab.plant.testbed import get_experiment  # noqa: E402

FREE = ("cs", "k", "zeta", "wn", "Fc", "Fs", "kv", "sigma0", "sigma1", "vs", "Li", "l2")
CASES = ("fig2-case1", "fig2-case2", "fig2-case3")
#: the hidden truth: Table 2 moved by -15 % ... +15 % (deterministic)
FACTORS = np.linspace(0.85, 1.15, len(FREE))


def truth():
    th = ServoParams()
    return th.replace(**{n: getattr(th, n) * f for n, f in zip(FREE, FACTORS, strict=True)})


def end_to_end(args):
    tr = truth()
    logs = [get_experiment(c).run(tr, seed=100 + i) for i, c in enumerate(CASES)]
    # start at the thesis values (the fit has to move 0-15 %), default bounds around them
    pri = make_priors(FREE, base=tr, start={n: getattr(ServoParams(), n) for n in FREE})
    t0 = time.perf_counter()
    idata = identify(logs, priors=pri, channels="xp,p1,p2,us", initial_state="estimate",
                     sampler=args.sampler, n_chains=4, n_draws=args.draws, n_tune=args.tune,
                     seed=args.seed, workers=args.workers, progress=False,
                     out=args.out)
    wall = time.perf_counter() - t0
    print(summary(idata))
    rows = {r["name"]: r for r in summary_rows(idata, include_x0=True)}
    par = [r for n, r in rows.items() if not n.startswith("sigma2")]
    max_rhat = max(r["r_hat"] for r in par)
    min_ess = min(r["ess_bulk"] for r in par)
    cover = {n: interval_contains(idata, n, getattr(tr, n), 0.99) for n in FREE}
    print()
    print(f"machine: {os.cpu_count()} cores; 3 experiments x 5 s, {len(FREE)} free + "
          f"{len(par) - len(FREE)} initial-state parameters, 4 chains x {args.draws} draws "
          f"(+{args.tune} tuning), sampler {args.sampler}, seed {args.seed}")
    print(f"wall time {wall:.1f} s (target <= 600 s)   max R-hat {max_rhat:.4f} "
          f"(target <= 1.01)   min bulk ESS {min_ess:.0f} (target >= 400)")
    print(f"min ESS per 1000 evaluations {min(r['ess_per_1k_evals'] for r in par):.3f}; "
          f"truth inside the 99 % interval for {sum(cover.values())}/{len(cover)} parameters"
          + ("" if all(cover.values()) else f" (outside: "
             f"{', '.join(n for n, c in cover.items() if not c)})"))
    ok = wall <= 600 and max_rhat <= 1.01 and min_ess >= 400
    print("TARGETS MET" if ok else "TARGETS NOT MET")
    return ok


def sbc(n_datasets, args):
    """Simulation-based calibration: truth ~ prior, data ~ test bed, 90 % interval coverage.

    Prior: uniform +-20 % around Table 2 for cs, zeta, wn, kv (so that every draw gives a
    well-behaved plant); two 1 s experiments each; initial state estimated.
    """
    from scipy.stats import binom

    free = ("cs", "zeta", "wn", "kv")
    th = ServoParams()
    bounds = {n: (0.8 * getattr(th, n), 1.2 * getattr(th, n)) for n in free}
    rng = np.random.default_rng(7)
    hits, n_int = 0, 0
    t0 = time.perf_counter()
    for j in range(n_datasets):
        tr = th.replace(**{n: rng.uniform(*bounds[n]) for n in free})
        logs = [get_experiment(c).run(tr, seed=1000 + 10 * j + i).slice(0, 1000)
                for i, c in enumerate(CASES[:2])]
        pri = make_priors(free, base=tr, bounds=bounds,
                          start={n: getattr(th, n) for n in free})
        idata = identify(logs, priors=pri, channels="xp,p1,p2,us", initial_state="estimate",
                         n_chains=2, n_draws=2000, n_tune=1500, seed=j, workers=args.workers,
                         progress=False)
        for n in free:
            hits += interval_contains(idata, n, getattr(tr, n), 0.90)
            n_int += 1
    lo, hi = binom.ppf(0.005, n_int, 0.9), binom.ppf(0.995, n_int, 0.9)
    print(f"SBC: {n_datasets} datasets x {len(free)} parameters: {hits}/{n_int} 90 % intervals "
          f"cover the truth ({hits / n_int:.3f}); 99 % binomial band [{lo:.0f}, {hi:.0f}]; "
          f"{time.perf_counter() - t0:.0f} s")
    return lo <= hits <= hi


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--draws", type=int, default=60000)
    ap.add_argument("--tune", type=int, default=10000)
    ap.add_argument("--sampler", default="am", choices=("dram", "am"))
    ap.add_argument("--seed", type=int, default=2026, help="sampler seed (the data are fixed)")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--out", default=None, help="save the posterior netCDF here")
    ap.add_argument("--sbc", type=int, default=0, metavar="N",
                    help="run simulation-based calibration over N datasets instead")
    args = ap.parse_args()
    ok = sbc(args.sbc, args) if args.sbc else end_to_end(args)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
