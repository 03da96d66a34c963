"""End-to-end hydraulic identification benchmark (issues 3 and 13).

3 experiments x 5 s at 1 kHz (the three Fig. 2 programs recorded on the virtual test bed with a
non-thesis truth), 12 free physical parameters plus the 4 x 3 initial states, all four
channels, 4 chains. One run prints, side by side, the default ``imh`` sampler (batched
independence Metropolis-Hastings in the batch simulator's lanes, stop on convergence) over
three seeds, and the AM and DRAM reference runs of fixed length, with the targets of issue 13:
max R-hat <= 1.01 and min bulk ESS >= 400 over all 24 parameters in <= 90 s (median of the
seeds), ESS per 1000 likelihood evaluations on the worst parameter >= 3x AM's, and the
physical posterior (5 %, 50 %, 95 % quantiles) of each imh run against the AM reference in
units of their combined Monte-Carlo standard error. ``--sbc N`` runs the simulation-based
calibration of the 12 physical parameters instead.

Measured (2 cores shared with five other agents' jobs, so wall times are inflated; the
evaluation counts are machine-independent): imh seeds 1, 2, 3 converged after 1856, 1408,
1856 draws per chain with 7550, 5987, 7651 likelihood evaluations (LS fit and starts
included), max R-hat 1.0093 / 1.0092 / 1.0097, min bulk ESS 568 / 506 / 567, worst ESS per
1000 evaluations 75.2 / 84.6 / 74.2, against AM's 6.6 (issue 13: 60000 draws, 259509
evaluations, min ESS 1718) - 11x; wall 146-227 s under that load. 2026-12-16 (2 cores, the
lead's run): 2048 / 1728 / 2048 draws, 8363 / 7157 / 8424 evaluations, max R-hat 1.0093 /
1.0089 / 1.0098, min bulk ESS 507 (Fs) / 592 (vs) / 447 (Fs), 60.6 / 82.7 / 53.1 per 1000
evaluations, wall 33.2 / 28.3 / 33.6 s; the slowest parameter is a friction parameter, no
longer an initial state.

2026-12-16, session 19 (2 cores shared with four other agents' jobs, load 5-9; evaluation
counts machine-independent), the proposal with the quadratic shear and gauss_scale 1.15
(hydrolab.mcmc.imh, "why the shear"): seeds 1, 2, 3 converged after 2752 / 3584 / 3648 draws
per chain, 10767 / 13783 / 14247 evaluations, max R-hat 1.0095 / 1.0100 / 1.0098, min bulk
ESS 701 / 908 / 926 (vs), 65.1 / 65.9 / 65.0 per 1000 evaluations against AM's 5.96 (10.9x;
AM seed 2026, 60000 draws: max R-hat 1.0058, min ESS 1563, 261988 evaluations, 1560 s at
that load); against that AM run the largest |quantile difference| 3.36 / 2.89 / 2.71 MC
standard errors (before: 2.83 / 3.48 / 4.31), q95 below AM's in 21 of 36 (before 28 of 36),
q05 below in 12 of 36; wall 236 / 164 / 153 s at that load (about 1.6x the evaluations of
the 33 s runs above). ``--reference-file`` with a file written by ``--save-reference``
compares imh variants with one stored AM run during development.

2026-12-16, session 20 (2 cores shared), the sheared/plain choice by held-out score
(hydrolab.mcmc.imh, "the choice"), ``--only new --reference-file`` against the same AM run:
seeds 1, 2, 3 kept the plain component throughout and converged after 2048 / 2048 / 2496
draws per chain, 8073 / 8128 / 9817 evaluations, max R-hat 1.0073 / 1.0085 / 1.0100, min
bulk ESS 724 / 600 / 686 (vs), 89.7 / 73.9 / 69.9 per 1000 evaluations (11.7x AM's 5.96);
largest |quantile difference| 1.84 / 3.54 / 2.94 MC standard errors, q05 below AM's in 14
of 36, q95 in 22 of 36 (p = 0.24); wall 56 / 43 / 30 s (median 42.7 s) at that load.
``--sbc 20``: 205/240 90 % intervals cover (band [203, 227]), 3 runs at the cap, rank
chi-square p = 0.25, 218064 evaluations, 680 s loaded (with the shear always: 199/240, 18 at
the cap, p = 0.031, 303119 evaluations, 1029 s).

SBC (``--sbc 20``, 2 s logs): datasets 0-2, 2 cores at load ~7-10 (about five times the
machine's capacity asked for): 28/36 90 % intervals covered, 3 of them converged after
4160-4864 draws per chain (the third hit the 5000 cap at R-hat 1.0146), ~200 s per dataset at
that load; D = 24.0 / 36.6 / 28.8 (chi-square(24)-like: the fits found the global optimum).

Earlier AM defaults (60000 draws after 10000 warm-up rows, 2 cores, quiet): AM's ESS per
likelihood evaluation beat DRAM's (the delayed-rejection stage costs a model call and rescues
few proposals at ~20 % first-stage acceptance). Max R-hat, an initial-state parameter each
time: 30000 draws after 5000 warm-up 1.0114; 40000 after 10000 1.0090 (seed 2026, 314 s) and
1.0064 (seed 1, 309 s); 60000 after 10000 1.0035 (seed 2026, 450 s, min bulk ESS 1718).

Usage::

    .venv/bin/python benchmarks/bench_identification.py                # imh x 3 seeds + AM + DRAM
    .venv/bin/python benchmarks/bench_identification.py --only new     # imh only
    .venv/bin/python benchmarks/bench_identification.py --only reference --reference am
    .venv/bin/python benchmarks/bench_identification.py --sbc 20       # calibration
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from hydrolab.ident import (
    IdentConfig,
    RunOptions,
    identify,
    interval_contains,
    make_priors,
    provenance,
    summary_rows,
)
from hydrolab.ident.summary import total_evals
from hydrolab.plant.params import ServoParams
from hydrolab.plant.testbed import get_experiment

FREE = ("cs", "k", "zeta", "wn", "Fc", "Fs", "kv", "sigma0", "sigma1", "vs", "Li", "l2")
CASES = ("fig2-case1", "fig2-case2", "fig2-case3")
#: the hidden truth: Table 2 moved by -15 % ... +15 % (deterministic)
FACTORS = np.linspace(0.85, 1.15, len(FREE))


def truth():
    th = ServoParams()
    return th.replace(**{n: getattr(th, n) * f for n, f in zip(FREE, FACTORS, strict=True)})


def _problem():
    tr = truth()
    logs = [get_experiment(c).run(tr, seed=100 + i) for i, c in enumerate(CASES)]
    # start at the thesis values (the fit has to move 0-15 %), default bounds around them
    pri = make_priors(FREE, base=tr, start={n: getattr(ServoParams(), n) for n in FREE})
    return tr, logs, pri


def _imh_settings(args):
    """The ``imh`` settings of the run: the defaults, or ``--imh-settings`` (development)."""
    import json

    from hydrolab.mcmc import IMHSettings

    extra = getattr(args, "imh_settings", None)
    return IMHSettings(**json.loads(extra)) if extra else None


def proposal_note(idata):
    """How an ``imh`` run's proposal ended: sheared or plain Gaussian component, the row of
    the last change and the number of changes (``hydrolab.mcmc.imh``, the choice); empty
    for the other samplers."""
    import json

    ch = json.loads(idata.posterior.attrs.get("info", "{}")).get("shear_choices")
    if not ch:
        return ""
    use, n, row = False, 0, 0  # a run starts with the plain component
    for upto, _, _, now in ch:
        if now != use:
            use, n, row = now, n + 1, upto
    if not n:
        return "proposal plain throughout"
    return f"proposal {'sheared' if use else 'plain'} from row {row} ({n} change(s))"


def run_one(sampler, seed, args, draws=None, tune=None):
    """One end-to-end identification; returns its figures and the InferenceData."""
    tr, logs, pri = _problem()
    t0 = time.perf_counter()
    cfg = IdentConfig(channels="xp,p1,p2,us", initial_state="estimate", sampler=sampler,
                      n_chains=4, n_tune=tune, **({} if draws is None else {"n_draws": draws}))
    idata = identify(logs, cfg, priors=pri, seed=seed,
                     settings=_imh_settings(args) if sampler == "imh" else None,
                     run=RunOptions(workers=args.workers, progress=False))
    wall = time.perf_counter() - t0
    rows = {r["name"]: r for r in summary_rows(idata, include_x0=True)}
    par = [r for n, r in rows.items() if not n.startswith("sigma2")]
    worst = min(par, key=lambda r: r["ess_bulk"])
    x0_ess = min(r["ess_bulk"] for r in par if r["name"].startswith("x0_"))
    phys_ess = min(r["ess_bulk"] for r in par if not r["name"].startswith("x0_"))
    prov = provenance(idata)
    return {"sampler": sampler, "seed": seed, "wall": wall,
            "max_rhat": max(r["r_hat"] for r in par), "min_ess": worst["ess_bulk"],
            "worst": worst["name"], "evals": total_evals(idata),
            "x0_ess": x0_ess, "phys_ess": phys_ess,
            "ess_per_1k": 1000.0 * worst["ess_bulk"] / total_evals(idata),
            "draws": int(idata.posterior.sizes["draw"]),
            "converged": prov["convergence"]["converged"], "proposal": proposal_note(idata),
            "cover": {n: interval_contains(idata, n, getattr(tr, n), 0.99) for n in FREE}}, idata


def _line(r):
    """One run's figures; the truth's coverage only where it was computed (a reference
    stored by ``--save-reference`` does not keep it)."""
    cover = (f"  truth in 99 % interval {sum(r['cover'].values())}/{len(r['cover'])}"
             if r.get("cover") else "")
    return (f"{r['sampler']:>5} seed {r['seed']:>5}: {r['draws']:>6} draws/chain  wall "
            f"{r['wall']:7.1f} s  max R-hat {r['max_rhat']:.4f}  min bulk ESS "
            f"{r['min_ess']:6.0f} ({r['worst']})  {r['evals']:>7} evaluations  min ESS/1k ev "
            f"{r['ess_per_1k']:7.2f}{cover}"
            + (f"  {r['proposal']}" if r.get("proposal") else ""))


def compare(new, ref):
    """Physical posterior of ``new`` against the reference run: median difference and 5 %/95 %
    quantile differences in units of their Monte-Carlo standard errors (arviz mcse).

    Returns the largest |difference|, the printed lines and the (12, 3) array of the
    differences (columns q05, median, q95)."""
    import arviz as az

    Z = np.zeros((len(FREE), 3))
    lines = []
    for i, n in enumerate(FREE):
        for j, q in enumerate((0.05, 0.5, 0.95)):
            a = np.quantile(new.posterior[n].values, q)
            b = np.quantile(ref.posterior[n].values, q)
            se = math.hypot(float(az.mcse(new.posterior[n], method="quantile", prob=q)[n]),
                            float(az.mcse(ref.posterior[n], method="quantile", prob=q)[n]))
            Z[i, j] = (a - b) / se
        lines.append(f"  {n:>7}: q05 {Z[i, 0]:+5.2f}  median {Z[i, 1]:+5.2f}  q95 "
                     f"{Z[i, 2]:+5.2f} (differences / combined MC standard error)")
    return float(np.abs(Z).max()), lines, Z


def _signs(Z, what):
    """``q95 below the reference in n/N`` with the two-sided binomial p-value (a sampler
    whose tails are too short or too long shows as a one-sided count)."""
    from scipy.stats import binomtest

    col = {"q05": 0, "median": 1, "q95": 2}[what]
    below = int(np.sum(Z[..., col] < 0))
    N = Z[..., col].size
    return f"{what} below AM's in {below}/{N} (binomial p = {binomtest(below, N).pvalue:.3f})"


def load_reference(path):
    """The AM reference run stored by ``--save-reference`` (netCDF: its posterior, and its
    figures in the attributes), for development runs of the new sampler against it."""
    import json

    import arviz as az

    idata = az.from_netcdf(path)
    return json.loads(idata.posterior.attrs["bench_figures"]), idata


def save_reference(path, r, idata):
    """Write the AM run's posterior group and figures (``r``) for :func:`load_reference`."""
    import json

    import arviz as az

    from hydrolab.io.atomic import atomic_path

    post = idata.posterior.copy()
    figs = dict(r, cover={n: bool(c) for n, c in r["cover"].items()})
    post.attrs = {"bench_figures": json.dumps(figs)}
    with atomic_path(path, ".nc") as tmp:
        az.InferenceData(posterior=post).to_netcdf(str(tmp))
    print(f"AM reference written to {path}")


def end_to_end(args):
    results = []
    new_runs = []
    if args.only in ("all", "new"):
        for seed in args.seeds:
            r, idata = run_one("imh", seed, args, draws=args.imh_cap)
            print(_line(r), flush=True)
            results.append(r)
            new_runs.append((r, idata))
    ref = None
    if args.reference_file:
        r, post = load_reference(args.reference_file)
        print(_line(r) + f"  (stored: {args.reference_file})", flush=True)
        ref = (r, post)
    elif args.only in ("all", "reference"):
        for sampler in args.reference:
            r, idata = run_one(sampler, args.seed, args, draws=args.draws, tune=args.tune)
            print(_line(r), flush=True)
            results.append(r)
            if sampler == "am":
                ref = (r, idata)
                if args.save_reference:
                    save_reference(args.save_reference, r, idata)
    print()
    print(f"machine: {os.cpu_count()} cores (shared: wall times inflated); 3 experiments x "
          f"5 s, {len(FREE)} free + 12 initial-state parameters, 4 chains")
    ok = True
    if new_runs:
        walls = sorted(r["wall"] for r, _ in new_runs)
        med = walls[len(walls) // 2]
        worst_r = max(r["max_rhat"] for r, _ in new_runs)
        worst_e = min(r["min_ess"] for r, _ in new_runs)
        per = min(r["ess_per_1k"] for r, _ in new_runs)
        print(f"imh, {len(new_runs)} seeds: median wall {med:.1f} s (target <= 90 s); worst "
              f"max R-hat {worst_r:.4f} (<= 1.01); worst min ESS {worst_e:.0f} (>= 400); "
              f"worst min ESS per 1000 evaluations {per:.2f}")
        ok &= med <= 90 and worst_r <= 1.01 and worst_e >= 400
        # issue 13 item 2: the initial states must stop setting the chain length
        for r in results:
            who = ("initial states" if r["x0_ess"] < r["phys_ess"] else "physical parameters")
            print(f"{r['sampler']} seed {r['seed']}: min bulk ESS of the 12 initial states "
                  f"{r['x0_ess']:.0f}, of the 12 physical parameters {r['phys_ess']:.0f} "
                  f"(the {who} set the chain length)")
        ok &= all(r["x0_ess"] >= r["phys_ess"] for r, _ in new_runs)
        if ref is not None:
            ratio = per / ref[0]["ess_per_1k"]
            print(f"ESS per 1000 evaluations on the worst parameter: imh {per:.2f} vs am "
                  f"{ref[0]['ess_per_1k']:.2f} = {ratio:.1f}x (target >= 3x)")
            ok &= ratio >= 3
            allZ = []
            for r, idata in new_runs:
                w, lines, Z = compare(idata, ref[1])
                allZ.append(Z)
                mx = np.abs(Z).max(axis=0)
                print(f"imh seed {r['seed']} vs am reference: largest |difference| "
                      f"{w:.2f} MC standard errors (q05 {mx[0]:.2f}, median {mx[1]:.2f}, "
                      f"q95 {mx[2]:.2f}; target <= 4); {_signs(Z, 'q05')}; "
                      f"{_signs(Z, 'q95')}; max R-hat {r['max_rhat']:.4f}, min bulk ESS "
                      f"{r['min_ess']:.0f}, {r['evals']} evaluations, wall {r['wall']:.1f} s")
                print("\n".join(lines))
                ok &= w <= 4.0
            Z = np.array(allZ)
            print(f"imh, all {len(allZ)} seeds vs am: {_signs(Z, 'q05')}; {_signs(Z, 'median')}; "
                  f"{_signs(Z, 'q95')}; mean difference q05 {Z[..., 0].mean():+.2f}, median "
                  f"{Z[..., 1].mean():+.2f}, q95 {Z[..., 2].mean():+.2f} MC s.e.")
        elif args.am_figure:
            ratio = per / args.am_figure
            print(f"vs the AM figure given ({args.am_figure:.2f} per 1000): {ratio:.1f}x")
    print("TARGETS MET" if ok else "TARGETS NOT MET")
    return ok


def _truth_vector(lik, tr, logs):
    """The true ``theta`` of the likelihood: the physical truth, then each log's true initial
    state (``xp, p1, p2, us`` at ``t0``, from the test bed's metadata)."""
    import json

    x0 = []
    for lg in logs:
        t0 = json.loads(lg.meta["true_x0"])
        x0 += [t0[s] for s in ("xp", "p1", "p2", "us")]
    return np.array([getattr(tr, n) for n in FREE] + x0)


def sbc(n_datasets, args):
    """Simulation-based calibration of the 12 physical parameters with the default engine.

    Truth ~ prior (uniform +-15 % around Table 2 for each of the 12, the identification's own
    bounds and prior, so that every draw gives a well-behaved plant); data ~ the test bed's
    three Fig. 2 programs, the first ``--sbc-samples`` samples of each (Gaussian sensor noise
    and the test bed's quantisation, which the likelihood does not model: 1 µm on 5 µm noise,
    0.4 kPa on 10 kPa, 0.3 mV on 2 mV); initial states estimated (their truth, rest with
    ``vp = dus = z = 0``, is what the likelihood assumes); ``identify()`` with its defaults
    (the ``imh`` sampler, stop on convergence).

    Reports (Talts et al. 2018): how many 90 % central intervals cover the truth against the
    99 % binomial band, and the uniformity of the ranks ``u = P(theta < truth | data)`` (the
    posterior CDF at the truth, uniform when calibrated) by a chi-square test on 10 bins. Both
    treat the 12 intervals of one dataset as independent, which they are not (the posterior
    correlations): the band and the p-value are approximate. Per dataset it also prints
    ``D = sum_c (SS_c(truth) - SS_c(fit)) / sigma2_c``, twice the log-likelihood by which the
    least-squares fit beats the truth: about chi-square(24) when the fit found the global
    optimum, negative when it stopped in a local one (then the independence sampler, centred
    on the fit, would miss the posterior).
    """
    from scipy.stats import binom, chi2

    from hydrolab.ident.identify import prepare_experiments
    from hydrolab.ident.likelihood import HydraulicLikelihood

    th = ServoParams()
    bounds = {n: (0.85 * getattr(th, n), 1.15 * getattr(th, n)) for n in FREE}
    rng = np.random.default_rng(7)
    hits, n_int, evals, unconv = 0, 0, 0, 0
    per = {n: 0 for n in FREE}
    ranks = []
    t0 = time.perf_counter()
    for j in range(n_datasets):
        tr = th.replace(**{n: rng.uniform(*bounds[n]) for n in FREE})
        if j < getattr(args, "sbc_first", 0) or (getattr(args, "sbc_datasets", None)
                                                 and j not in args.sbc_datasets):
            continue  # the truths are drawn in order: dataset j is the same in every run
        logs = [get_experiment(c).run(tr, seed=1000 + 10 * j + i).slice(0, args.sbc_samples)
                for i, c in enumerate(CASES)]
        pri = make_priors(FREE, base=tr, bounds=bounds,
                          start={n: getattr(th, n) for n in FREE})
        idata = identify(logs, IdentConfig(channels="xp,p1,p2,us"), priors=pri, seed=j,
                         settings=_imh_settings(args),
                         run=RunOptions(workers=args.workers, progress=False))
        evals += total_evals(idata)
        prov = provenance(idata)
        unconv += not prov["convergence"]["converged"]
        got = 0
        missed = []
        for n in FREE:
            c = interval_contains(idata, n, getattr(tr, n), 0.90)
            hits += c
            got += c
            per[n] += c
            n_int += 1
            x = idata.posterior[n].values
            ranks.append(float(np.mean(x < getattr(tr, n))))
            if not c:
                missed.append(f"{n} {(getattr(tr, n) - x.mean()) / x.std():+.1f} sd")
        lik = HydraulicLikelihood(prepare_experiments(logs), pri, ("xp", "p1", "p2", "us"),
                                  initial_state="estimate")
        s2 = np.asarray(idata.posterior["sigma2"].values).reshape(-1, 4).mean(axis=0)
        dev = float(np.sum((lik(_truth_vector(lik, tr, logs))
                            - lik(np.array(prov["fit"]["theta"]))) / s2))
        print(f"  dataset {j}: {got}/{len(FREE)} covered (missed: {', '.join(missed) or '-'}), "
              f"D = {dev:.1f}, {prov['convergence']['message']}, {proposal_note(idata)}, "
              f"{time.perf_counter() - t0:.0f} s so far; ranks "
              f"{' '.join(f'{u:.3f}' for u in ranks[-len(FREE):])}", flush=True)
    lo, hi = binom.ppf(0.005, n_int, 0.9), binom.ppf(0.995, n_int, 0.9)
    wall = time.perf_counter() - t0
    counts = np.histogram(ranks, bins=10, range=(0.0, 1.0))[0]
    stat = float(np.sum((counts - len(ranks) / 10) ** 2 / (len(ranks) / 10)))
    p_rank = float(chi2.sf(stat, 9))
    n_run = n_int // len(FREE)
    print(f"SBC: {n_run} datasets x {len(FREE)} parameters: {hits}/{n_int} 90 % intervals "
          f"cover the truth ({hits / max(n_int, 1):.3f}); 99 % binomial band [{lo:.0f}, "
          f"{hi:.0f}]; {wall:.0f} s (target <= 900 s); {evals} likelihood evaluations; "
          f"{unconv} run(s) unconverged")
    print(f"ranks P(theta < truth | data), 10 bins: {counts.tolist()}; chi-square {stat:.1f} "
          f"on 9 dof, p = {p_rank:.3f}")
    print("per parameter: " + ", ".join(f"{n} {v}/{n_run}" for n, v in per.items()))
    ok = lo <= hits <= hi and wall <= 900
    print("TARGETS MET" if ok else "TARGETS NOT MET")
    return {"ok": ok, "hits": hits, "n": n_int, "band": (lo, hi), "wall": wall,
            "rank_p": p_rank, "unconverged": unconv}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="all", choices=("all", "new", "reference"),
                    help="imh runs only, AM/DRAM reference runs only, or both (default)")
    ap.add_argument("--seeds", type=lambda s: [int(v) for v in s.split(",")],
                    default=[1, 2, 3], help="imh seeds (median wall time over them)")
    ap.add_argument("--imh-cap", type=int, default=5000, help="imh draw cap per chain")
    ap.add_argument("--reference", type=lambda s: [v for v in s.split(",") if v],
                    default=["am", "dram"], help="reference samplers (am,dram)")
    ap.add_argument("--draws", type=int, default=60000, help="reference draws per chain")
    ap.add_argument("--tune", type=int, default=10000, help="reference warm-up rows")
    ap.add_argument("--seed", type=int, default=2026, help="reference sampler seed")
    ap.add_argument("--am-figure", type=float, default=6.6,
                    help="AM's worst ESS per 1000 evaluations when the reference is not run "
                    "(issue 13: 6.6 from the 60000-draw run)")
    ap.add_argument("--save-reference", metavar="FILE.nc",
                    help="also write the AM run's posterior and figures to FILE.nc")
    ap.add_argument("--reference-file", metavar="FILE.nc",
                    help="development: compare with the AM run stored by --save-reference "
                    "instead of running AM and DRAM (the issue's figures come from one run "
                    "without it)")
    ap.add_argument("--imh-settings", metavar="JSON",
                    help='development: IMHSettings fields, e.g. \'{"rw_steps": 1}\'')
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--sbc", type=int, default=0, metavar="N",
                    help="run simulation-based calibration over N datasets instead")
    ap.add_argument("--sbc-first", type=int, default=0, metavar="J",
                    help="run SBC datasets J..N-1 only (the same datasets as in a full run)")
    ap.add_argument("--sbc-datasets", type=lambda s: [int(v) for v in s.split(",")],
                    default=None, metavar="J,K,...",
                    help="run these SBC datasets only (development; the same datasets as in "
                    "a full run)")
    ap.add_argument("--sbc-samples", type=int, default=2000,
                    help="samples per log in the SBC datasets (default 2000 = 2 s)")
    args = ap.parse_args()
    ok = sbc(args.sbc, args)["ok"] if args.sbc else end_to_end(args)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
