"""Benchmark of hydrolab's optimisation engines against established peers (issue 4, item 7).

One run prints one table per section. Sections are listed in ``SECTIONS``; each is a function
``section(args) -> str`` that returns its table (later sections, such as the closed-loop tuning
problem and the swarm throughput of the control kernel, append themselves to that list).

Section "functions": BF-PSO, PSO and BFO of :func:`hydrolab.optim.minimize` (library defaults)
against pyswarms ``GlobalBestPSO`` and scipy ``differential_evolution`` (``polish=False``) at an
equal, exactly counted evaluation budget, on 10-D Sphere, Rosenbrock, Rastrigin and Ackley;
median and spread (25th-75th percentile, worst) of the best cost over the seeds.

Fairness rules. Every method gets the same budget and the same box; the counting wrapper fails
the run if a method uses more. The optima are moved off the box centre by a fixed offset (a
centre-biased method gains nothing). Peers run with their documented, standard settings:
pyswarms with Clerc-Kennedy constants (w = 0.7298, c1 = c2 = 1.49618, 40 particles), scipy DE
with its defaults (best1bin, popsize 15, mutation (0.5, 1), recombination 0.7) and ``tol=0`` so
that it spends the whole budget rather than stopping early.

Usage::

    python benchmarks/bench_optim.py            # 20 000 evaluations, 10 seeds, 10-D
    python benchmarks/bench_optim.py --quick    # 2 000 evaluations, 3 seeds (smoke test)
"""

from __future__ import annotations

import argparse
import logging
import sys
import time

import numpy as np
from scipy.optimize import differential_evolution

from hydrolab.optim import minimize

# ---------------------------------------------------------------- test functions (batch form)

#: fixed offset of the optimum, as a fraction of the half-width (same for every function)
SHIFT_FRACTION = 0.23


def sphere(Z):
    return np.sum(Z * Z, axis=1)


def rosenbrock(Z):
    Y = Z + 1.0  # optimum at Z = 0
    return np.sum(100.0 * (Y[:, 1:] - Y[:, :-1] ** 2) ** 2 + (1.0 - Y[:, :-1]) ** 2, axis=1)


def rastrigin(Z):
    return 10.0 * Z.shape[1] + np.sum(Z * Z - 10.0 * np.cos(2.0 * np.pi * Z), axis=1)


def ackley(Z):
    d = Z.shape[1]
    a = -20.0 * np.exp(-0.2 * np.sqrt(np.sum(Z * Z, axis=1) / d))
    return a - np.exp(np.sum(np.cos(2.0 * np.pi * Z), axis=1) / d) + 20.0 + np.e


#: name -> (function of the offset variable Z = X - x_opt, half-width of the box)
FUNCTIONS = {
    "Sphere": (sphere, 5.12),
    "Rosenbrock": (rosenbrock, 5.0),
    "Rastrigin": (rastrigin, 5.12),
    "Ackley": (ackley, 32.768),
}


def problem(name, dim):
    """Batch cost ``f(X)`` and bounds of a benchmark function with its optimum off-centre.

    The optimum sits at ``x_opt = s h (1, -1, 1, ...)`` with ``s = SHIFT_FRACTION``, ``h`` the
    half-width; every function's minimum value is 0.
    """
    f, h = FUNCTIONS[name]
    x_opt = SHIFT_FRACTION * h * np.where(np.arange(dim) % 2 == 0, 1.0, -1.0)

    def cost(X):
        return f(np.atleast_2d(X) - x_opt)

    return cost, [(-h, h)] * dim


class Counter:
    """Counts evaluations of a batch cost and refuses to exceed the budget."""

    def __init__(self, cost, budget):
        self.cost, self.budget, self.n, self.best = cost, budget, 0, np.inf

    def __call__(self, X):
        X = np.atleast_2d(X)
        self.n += X.shape[0]
        if self.n > self.budget:
            raise RuntimeError(f"budget exceeded: {self.n} > {self.budget}")
        J = self.cost(X)
        self.best = min(self.best, float(np.min(J)))
        return J


# ---------------------------------------------------------------- methods (uniform signature)


def run_hydrolab(method):
    def run(cost, bounds, budget, seed):
        c = Counter(cost, budget)
        res = minimize(c, bounds, method, max_evals=budget, seed=seed)
        assert res.nfev == c.n
        return c.best, c.n

    return run


def run_pyswarms(cost, bounds, budget, seed):
    import pyswarms as ps

    logging.getLogger("pyswarms").setLevel(logging.ERROR)
    n = 40
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    np.random.seed(seed)  # noqa: NPY002 - pyswarms draws from numpy's global stream
    c = Counter(cost, budget)
    opt = ps.single.GlobalBestPSO(
        n_particles=n, dimensions=len(bounds), bounds=(lo, hi),
        options={"c1": 1.49618, "c2": 1.49618, "w": 0.7298},
    )
    opt.optimize(c, iters=budget // n, verbose=False)
    return c.best, c.n


def run_de(cost, bounds, budget, seed):
    c = Counter(cost, budget)
    d = len(bounds)
    pop = 15 * d
    differential_evolution(
        lambda x: float(c(x[None, :])[0]), bounds, maxiter=budget // pop - 1, popsize=15,
        tol=0.0, atol=0.0, polish=False, seed=seed,
    )
    return c.best, c.n


def peers():
    """Peer methods available in this environment (pyswarms is optional)."""
    out = {}
    try:
        import pyswarms  # noqa: F401

        out["pyswarms GlobalBestPSO"] = run_pyswarms
    except ImportError:
        print("pyswarms not installed: its column is skipped "
              "(pip install -r benchmarks/requirements.txt)", file=sys.stderr)
    out["scipy DE"] = run_de
    return out


def methods():
    return {
        "hydrolab bfpso": run_hydrolab("bfpso"),
        "hydrolab pso": run_hydrolab("pso"),
        "hydrolab bfo": run_hydrolab("bfo"),
        **peers(),
    }


# ---------------------------------------------------------------- section: test functions


def function_section(args) -> str:
    """Median and spread of the best cost per method and function at an equal budget."""
    meths = methods()
    rows = []
    verdict = []
    for fname in FUNCTIONS:
        cost, bounds = problem(fname, args.dim)
        med = {}
        for mname, run in meths.items():
            t0 = time.perf_counter()
            best = []
            for seed in range(args.seeds):
                b, n = run(cost, bounds, args.budget, seed)
                if n > args.budget:
                    raise RuntimeError(f"{mname} used {n} > {args.budget} evaluations")
                best.append(b)
            best = np.array(best)
            q25, q50, q75 = np.percentile(best, [25, 50, 75])
            med[mname] = q50
            rows.append((fname, mname, q50, q25, q75, best.max(), time.perf_counter() - t0))
        peer_best = min(v for k, v in med.items() if not k.startswith("hydrolab"))
        ok = med["hydrolab bfpso"] <= peer_best
        verdict.append(ok)
    lines = [
        f"functions: {args.dim}-D, {args.budget} evaluations, {args.seeds} seeds "
        "(best cost: median [25 %, 75 %] worst; time = all seeds)",
        f"{'function':<11} {'method':<24} {'median':>10} {'q25':>10} {'q75':>10} "
        f"{'worst':>10} {'time s':>7}",
    ]
    for fname, mname, q50, q25, q75, worst, t in rows:
        lines.append(
            f"{fname:<11} {mname:<24} {q50:10.3e} {q25:10.3e} {q75:10.3e} {worst:10.3e} {t:7.1f}"
        )
    wins = ", ".join(f"{f}: {'yes' if ok else 'no'}" for f, ok in zip(FUNCTIONS, verdict,
                                                                       strict=True))
    lines.append(f"BF-PSO median at or ahead of the best peer: {wins} "
                 f"({sum(verdict)}/4; target >= 3)")
    return "\n".join(lines)


#: The sections of one benchmark run, in order.
SECTIONS = [function_section]


# ---------------------------------------------------------------- sections: closed-loop control
# (issue 4, hydrolab.control) The tuning problem is hydrolab's default TuningProblem: a PID on
# the thesis plant tracking a 0.1 m, 0.5 Hz sine over a 1 s window from a pressurised rest,
# cost = ISE (Eq. 12), candidates breaking the switch's safety limits penalised (1 + 10 v + J).
# "hydrolab bfpso" runs with the control layer's BF-PSO options (S = 8, what `hydrolab tune`
# and the switch use); "(S=24)" is the library default tuned on 10-D functions.

#: target ISE of the tuning problem (m^2 s): 25 % above the best value found by long runs
#: (7.36e-6 at Kp = 120, Ki = 5000, Kd = 0.23)
TUNING_TARGET = 9.2e-6


class TargetCounter(Counter):
    """Counter that also records the evaluation at which the best cost first met a target."""

    def __init__(self, cost, budget, target):
        super().__init__(cost, budget)
        self.target, self.hit = target, None

    def __call__(self, X):
        X = np.atleast_2d(X)
        J = self.cost(X)
        for j in np.asarray(J, dtype=float):
            self.n += 1
            if self.n > self.budget:
                raise RuntimeError(f"budget exceeded: {self.n} > {self.budget}")
            self.best = min(self.best, float(j))
            if self.hit is None and self.best <= self.target:
                self.hit = self.n
        return J


def _tuning_runs(budget, seed, target):
    """Evaluations-to-target of each method on the closed-loop tuning problem, one seed."""
    from hydrolab.control import TuningProblem
    from hydrolab.control.tuning import BFPSO_CONTROL_OPTIONS

    prob = TuningProblem()
    bounds = list(prob.bounds)
    out = {}
    for name, method, kw in (("hydrolab bfpso", "bfpso", BFPSO_CONTROL_OPTIONS),
                             ("hydrolab bfpso (S=24)", "bfpso", {}),
                             ("hydrolab pso", "pso", {}), ("hydrolab bfo", "bfo", {})):
        c = TargetCounter(prob.evaluator(), budget, target)
        minimize(c, bounds, method, max_evals=budget, seed=seed, **kw)
        out[name] = (c.hit, c.best)
    try:
        import pyswarms as ps

        logging.getLogger("pyswarms").setLevel(logging.ERROR)
        np.random.seed(seed)  # noqa: NPY002 - pyswarms draws from numpy's global stream
        c = TargetCounter(prob.evaluator(), budget, target)
        lo = np.array([b[0] for b in bounds])
        hi = np.array([b[1] for b in bounds])
        n = 24
        opt = ps.single.GlobalBestPSO(n_particles=n, dimensions=len(bounds), bounds=(lo, hi),
                                      options={"c1": 1.49618, "c2": 1.49618, "w": 0.7298})
        opt.optimize(c, iters=budget // n, verbose=False)
        out["pyswarms GlobalBestPSO"] = (c.hit, c.best)
    except ImportError:
        pass
    c = TargetCounter(prob.evaluator(), budget, target)
    pop = 15 * len(bounds)
    differential_evolution(lambda x: float(c(x[None, :])[0]), bounds,
                           maxiter=budget // pop - 1, popsize=15, tol=0.0, atol=0.0,
                           polish=False, seed=seed)
    out["scipy DE"] = (c.hit, c.best)
    return out


def tuning_section(args) -> str:
    """Evaluations to reach the target ISE on the closed-loop PID tuning problem."""
    budget = 400 if args.quick else 1500
    # 30 seeds: with 10 the medians of evaluations-to-target move by ~10 between seed sets
    # (BF-PSO 99 on seeds 0-9, 79 on seeds 100-119), more than the gaps between methods
    seeds = 3 if args.quick else max(30, args.seeds)
    runs = [_tuning_runs(budget, seed, TUNING_TARGET) for seed in range(seeds)]
    lines = [f"closed-loop tuning: PID on the thesis plant, sine 0.1 m 0.5 Hz, 1 s window, "
             f"target ISE {TUNING_TARGET:g} m^2 s, budget {budget}, {seeds} seeds",
             f"{'method':<24} {'reached':>8} {'median evals':>13} {'q25':>7} {'q75':>7} "
             f"{'median best ISE':>16}"]
    med = {}
    for name in runs[0]:
        hits = np.array([r[name][0] if r[name][0] is not None else np.inf for r in runs])
        best = np.array([r[name][1] for r in runs])
        q25, q50, q75 = np.percentile(hits, [25, 50, 75])
        med[name] = q50
        lines.append(f"{name:<24} {np.isfinite(hits).sum():>4}/{seeds:<3} {q50:>13.0f} "
                     f"{q25:>7.0f} {q75:>7.0f} {np.median(best):>16.4g}")
    peer = min(v for k, v in med.items() if not k.startswith("hydrolab"))
    ok = med["hydrolab bfpso"] <= peer
    lines.append(f"BF-PSO median evaluations at or below the best peer's: {'yes' if ok else 'no'}"
                 f" ({med['hydrolab bfpso']:.0f} vs {peer:.0f}; inf = target not reached)")
    return "\n".join(lines)


def throughput_section(args) -> str:
    """One-second closed-loop candidate windows per second of the swarm kernel."""
    import numba

    from hydrolab.control import TuningProblem

    ev = TuningProblem().evaluator()
    rng = np.random.default_rng(0)
    lo = np.array([b[0] for b in TuningProblem().bounds])
    hi = np.array([b[1] for b in TuningProblem().bounds])
    X = rng.uniform(lo, 0.4 * hi, size=(240, lo.size))  # mostly feasible, realistic gains
    ev(X[:4])  # compile / load the cache
    n_all = numba.config.NUMBA_NUM_THREADS
    lines = [f"closed-loop swarm kernel: 1 s windows (1000 samples at 1 kHz), batches of "
             f"{X.shape[0]} PID candidates"]
    rates = {}
    for threads in sorted({1, n_all}):
        numba.set_num_threads(threads)
        best = 0.0
        for _ in range(2 if args.quick else 5):
            t0 = time.perf_counter()
            ev(X)
            best = max(best, X.shape[0] / (time.perf_counter() - t0))
        rates[threads] = best
        lines.append(f"  {threads} thread(s): {best:8.0f} windows/s")
    numba.set_num_threads(n_all)
    lines.append(f"target >= 5000 windows/s on 2 cores: "
                 f"{'met' if rates[n_all] >= 5000 else 'NOT met'} ({rates[n_all]:.0f} on "
                 f"{n_all} threads; machine load average {_loadavg()})")
    return "\n".join(lines)


def _loadavg():
    try:
        import os

        return ", ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "n/a"


SECTIONS += [tuning_section, throughput_section]


def parse_args(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--budget", type=int, default=20_000, help="evaluations per run")
    p.add_argument("--seeds", type=int, default=10, help="seeds per method and function")
    p.add_argument("--dim", type=int, default=10, help="dimension of the test functions")
    p.add_argument("--quick", action="store_true", help="2 000 evaluations, 3 seeds")
    args = p.parse_args(argv)
    if args.quick:
        args.budget, args.seeds = 2_000, 3
    return args


def main(argv=None) -> int:
    args = parse_args(argv)
    for section in SECTIONS:
        t0 = time.perf_counter()
        print(section(args))
        print(f"({section.__name__}: {time.perf_counter() - t0:.1f} s)\n", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
