"""MCMC benchmark: hydrolab AM/DRAM against emcee and PINTS, side by side.

Run: ``.venv/bin/python benchmarks/bench_mcmc.py [--seeds 5] [--evals 20000]``

Section "samplers" (issue 3, item 7): on a correlated 8-D Gaussian (AR(1), rho = 0.9), the 8-D
Haario banana (b = 0.03) and a 20-D Gaussian with standard deviations 1e-3 ... 1e3, every
sampler gets the same model-evaluation budget and the same start (one exact draw of the target
per seed, shared by all chains); the first quarter of each run (``--warmup``) is warm-up, for
every sampler alike. Reported per sampler:
median [min, max] over seeds of the minimum over parameters of the bulk ESS (arviz, rank
normalised) per 1000 model evaluations - every call counted, including initialisation - and
per second of wall time; then the sampler overhead per iteration on a trivial target.

Initial proposals: PINTS, emcee and "hydrolab AM (diag)" start from mcmcstat's diagonal
(standard deviation 5 % of |x0|, which for these targets carries each coordinate's scale).
"hydrolab AM"/"hydrolab DRAM" use ``init_cov="laplace"`` (axis curvature search, L-BFGS-B and
a finite-difference Hessian; its evaluations are charged to the sampler).

PINTS is a benchmark-only peer (benchmarks/requirements.txt) and is skipped if missing. PINTS
draws from numpy's global RNG, so this script seeds it with ``np.random.seed``; the library
itself never touches global state.

The script is a list of sections (``SECTIONS`` at the bottom); each is a function of the
parsed arguments that prints its own table, so further sections (the end-to-end hydraulic
identification) can be appended.
"""

from __future__ import annotations

import argparse
import math
import time
import warnings

import numpy as np

warnings.simplefilter("ignore", FutureWarning)
warnings.filterwarnings("ignore", category=RuntimeWarning, module="pints")

import arviz as az  # noqa: E402

from hydrolab.mcmc import (  # noqa: E402
    DRAMSettings,
    EmceeSettings,
    LogDensityModel,
    ParameterSpace,
    RunOptions,
    sample,
)
from hydrolab.mcmc.toy import BananaTarget, correlated_gaussian, scaled_gaussian  # noqa: E402

try:
    import pints
except ImportError:  # benchmark-only peer
    pints = None


class Counted:
    """Wrap a target and count its calls."""

    def __init__(self, fn):
        self.fn = fn
        self.calls = 0

    def __call__(self, x):
        self.calls += 1
        return self.fn(x)


def _min_ess(chains):
    """Minimum bulk ESS over parameters of an array (chain, draw, d)."""
    return float(min(az.ess(chains[..., i], method="bulk") for i in range(chains.shape[-1])))


def _diag_cov(x0):
    return np.diag(np.where(x0 == 0, 1.0, (0.05 * np.abs(x0)) ** 2))


# ------------------------------------------------------------------------------- samplers
WARMUP = [0.25]  # fraction of each run discarded as warm-up (set from --warmup)


def _split(n_total):
    n_tune = int(round(WARMUP[0] * n_total))
    return n_total - n_tune, n_tune


def run_hydrolab(method, init):
    def run(target, x0, budget, seed):
        d = x0.size
        space = ParameterSpace(names=tuple(f"x{i}" for i in range(d)), x0=x0)
        per_iter = 1.0 if method == "am" else 1.6
        n_total = int(budget / 4 / per_iter)
        t0 = time.perf_counter()
        n_draws, n_tune = _split(n_total)
        res = sample(LogDensityModel(target), space, sampler=method,
                     settings=DRAMSettings(method=method), n_draws=n_draws,
                     n_tune=n_tune, n_chains=4, seed=seed, init_cov=init,
                     run=RunOptions(workers=1, progress=False))
        return res.posterior, res.total_evals, time.perf_counter() - t0
    return run


def run_emcee(moves):
    def run(target, x0, budget, seed):
        d = x0.size
        space = ParameterSpace(names=tuple(f"x{i}" for i in range(d)), x0=x0)
        st = EmceeSettings(moves=moves)
        steps = int(budget / st.walkers_for(d))
        t0 = time.perf_counter()
        n_draws, n_tune = _split(steps)
        res = sample(LogDensityModel(target), space, sampler="emcee", n_draws=n_draws,
                     n_tune=n_tune, seed=seed, settings=st, init_cov="diag",
                     run=RunOptions(progress=False))
        return res.posterior, res.total_evals, time.perf_counter() - t0
    return run


if pints is not None:
    class _PintsTarget(pints.LogPDF):
        def __init__(self, fn, d):
            self.fn, self.d = fn, d

        def n_parameters(self):
            return self.d

        def __call__(self, x):
            return self.fn(np.asarray(x))


def run_pints(method_name):
    def run(target, x0, budget, seed):
        d = x0.size
        counted = Counted(target)
        np.random.seed(seed)  # noqa: NPY002 - PINTS uses the global numpy RNG
        per_iter = 1.6 if "Dram" in method_name else 1.0
        n_total = int(budget / 4 / per_iter)
        ctl = pints.MCMCController(_PintsTarget(counted, d), 4, [x0.copy() for _ in range(4)],
                                   sigma0=_diag_cov(x0), method=getattr(pints, method_name))
        ctl.set_max_iterations(n_total)
        ctl.set_log_to_screen(False)
        t0 = time.perf_counter()
        chains = ctl.run()
        return chains[:, _split(n_total)[1]:], counted.calls, time.perf_counter() - t0
    return run


def peers():
    out = [
        ("hydrolab AM", run_hydrolab("am", "laplace")),
        ("hydrolab DRAM", run_hydrolab("dram", "laplace")),
        ("hydrolab AM (diag)", run_hydrolab("am", "diag")),
        ("emcee stretch", run_emcee("stretch")),
        ("emcee DE", run_emcee("de")),
    ]
    if pints is not None:
        out += [("PINTS HaarioBardenetACMC", run_pints("HaarioBardenetACMC")),
                ("PINTS DramACMC", run_pints("DramACMC"))]
    return out


TARGETS = {
    "gauss8 (rho 0.9)": correlated_gaussian(8, 0.9),
    "banana8 (b 0.03)": BananaTarget(8, 0.03),
    "gauss20 (1e-3..1e3)": scaled_gaussian(20),
}


def _fmt(values):
    v = np.asarray(values)
    return f"{np.median(v):7.2f} [{v.min():6.2f},{v.max():7.2f}]"


def section_samplers(args):
    """ESS per 1000 evaluations and per second, all peers, all targets, several seeds."""
    print(f"== samplers: budget {args.evals} evaluations, warm-up {args.warmup:.0%}, "
          f"{args.seeds} seeds; "
          "min bulk ESS per 1000 evals / per s: median [min, max]")
    if pints is None:
        print("   (PINTS not installed: its rows are skipped; pip install -r "
              "benchmarks/requirements.txt)")
    table = {}
    for tname, target in TARGETS.items():
        print(f"\n{tname}")
        print(f"  {'sampler':<26} {'ESS/1000 evals':>24} {'ESS/s':>26}")
        for pname, run in peers():
            per_k, per_s = [], []
            for seed in range(args.seeds):
                x0 = target.draw(np.random.default_rng(1000 + seed))
                chains, evals, secs = run(target, x0, args.evals, seed)
                ess = _min_ess(np.asarray(chains))
                per_k.append(1000.0 * ess / evals)
                per_s.append(ess / secs)
            table[(tname, pname)] = float(np.median(per_k))
            print(f"  {pname:<26} {_fmt(per_k):>24} {_fmt(per_s):>26}", flush=True)
    print("\ntarget check: hydrolab AM >= best of emcee DE and PINTS (ESS per evaluation)")
    for tname in TARGETS:
        others = [v for (t, p), v in table.items()
                  if t == tname and (p == "emcee DE" or p.startswith("PINTS"))]
        ours = table[(tname, "hydrolab AM")]
        verdict = "OK" if ours >= max(others) else "MISSED"
        print(f"  {tname:<22} AM {ours:6.2f} vs best peer {max(others):6.2f}: {verdict}")


class _Trivial:
    """Trivial 8-D target: a standard normal log-density (a dot product)."""

    def __call__(self, x):
        return -0.5 * float(x @ x)


def section_overhead(args):
    """Sampler overhead per iteration: wall time minus the time spent in the target."""
    d, n = 8, args.overhead_iters
    target = _Trivial()
    pts = np.random.default_rng(0).standard_normal((2000, d))
    t0 = time.perf_counter()
    for p in pts:
        target(p)
    per_call = (time.perf_counter() - t0) / len(pts)
    print(f"\n== sampler overhead per iteration (8-D, target call {per_call * 1e6:.2f} us "
          "subtracted)")
    space = ParameterSpace(names=tuple(f"x{i}" for i in range(d)), x0=np.full(d, 0.1))
    rows = []
    for method in ("am", "dram"):
        best = math.inf
        for rep in range(3):
            counted = Counted(target)
            t0 = time.perf_counter()
            sample(LogDensityModel(counted), space, sampler=method, n_draws=n, n_tune=0,
                   n_chains=1, seed=rep, init_cov=np.eye(d) * 0.1, run=RunOptions(progress=False))
            wall = time.perf_counter() - t0
            best = min(best, (wall - counted.calls * per_call) / n)
        rows.append((f"hydrolab {method.upper()}", best))
    for moves in ("stretch", "de"):
        counted = Counted(target)
        t0 = time.perf_counter()
        sample(LogDensityModel(counted), space, sampler="emcee", n_draws=n // 16, n_tune=0,
               seed=0, init_cov=np.eye(d) * 0.1, settings=EmceeSettings(moves=moves),
               run=RunOptions(progress=False))
        wall = time.perf_counter() - t0
        rows.append((f"emcee {moves} (per walker step)",
                     (wall - counted.calls * per_call) / counted.calls))
    if pints is not None:
        for name in ("HaarioBardenetACMC", "DramACMC"):
            counted = Counted(target)
            m = max(n // 10, 500)
            ctl = pints.MCMCController(_PintsTarget(counted, d), 1, [np.full(d, 0.1)],
                                       sigma0=np.eye(d) * 0.1, method=getattr(pints, name))
            ctl.set_max_iterations(m)
            ctl.set_log_to_screen(False)
            t0 = time.perf_counter()
            ctl.run()
            wall = time.perf_counter() - t0
            rows.append((f"PINTS {name}", (wall - counted.calls * per_call) / m))
    for name, sec in rows:
        print(f"  {name:<34} {sec * 1e6:8.2f} us")


# Sections run in this order; append further (args) -> None functions to extend the benchmark.
SECTIONS = [section_samplers, section_overhead]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=5)
    parser.add_argument("--evals", type=int, default=40000, help="evaluation budget per run")
    parser.add_argument("--warmup", type=float, default=0.25,
                        help="fraction of every run discarded as warm-up (same for all)")
    parser.add_argument("--overhead-iters", type=int, default=50000)
    args = parser.parse_args(argv)
    WARMUP[0] = args.warmup
    t0 = time.perf_counter()
    for section in SECTIONS:
        section(args)
    print(f"\ntotal {time.perf_counter() - t0:.0f} s")


if __name__ == "__main__":
    main()
