"""The experiments of docs/model.md §4.3, §8.3 and §11 as functions returning result objects (the
figures of :mod:`hydrolab.figures.control` draw them; the notebooks call them).

* :func:`valve_saturation` — Figs. 12-14: a step and a sine under gains that drive the valve
  into its ±10 V limit [INFERRED: amplitudes and gains; the thesis shows only the plots].
* :func:`convergence_study` — Figs. 9-11, Table 3: the same tuning problem by BF-PSO, PSO
  and BFO with their full histories; :func:`table3` lists the converged parameters.
* :func:`convergence_race` — evaluations to a common target cost per method over seeds
  (the "BF-PSO converges faster than PSO" claim).
* :func:`cost_grid` — the cost surface over two gains (the contours behind Fig. 10).
* :func:`disturbance_metrics` — docs/model.md §11 metrics of a disturbance run: windowed ISE before
  and after, time for the switch to recover the pre-disturbance ISE, max |e|, switches.
"""

from __future__ import annotations

import numpy as np

from hydrolab.control.closedloop import LoopResult, closed_loop
from hydrolab.control.controllers import ControllerSpec
from hydrolab.control.reference import Reference
from hydrolab.control.tuning import TuningProblem, TuningResult, tune
from hydrolab.errors import ParameterError


def valve_saturation(*, step_size: float = 0.1, sine_amplitude: float = 0.1,
                     sine_frequency: float = 1.0, gains=(300.0, 0.0, 0.0),
                     duration: float = 2.0, params=None) -> dict[str, LoopResult]:
    """Step and sine responses whose valve command saturates (Figs. 12-14).

    With ``Kp = 300 V/m`` a 0.1 m step asks for 30 V: the valve sits at +10 V during the
    flow-limited slew (docs/model.md §4.3 CHECKED); a 0.1 m, 1 Hz sine needs a piston speed of
    0.63 m/s, close to the flow limit, so the command touches the limit near the speed peaks.
    Returns ``{"step": LoopResult, "sine": LoopResult}``.
    """
    spec = ControllerSpec("pid")
    step = Reference("step", size=step_size, t_step=0.05)
    sine = Reference("sine", amplitude=sine_amplitude, frequency=sine_frequency)
    return {"step": closed_loop(spec, gains, step, duration=duration, params=params),
            "sine": closed_loop(spec, gains, sine, duration=duration, params=params)}


def convergence_study(problem: TuningProblem | None = None, methods=("bfpso", "pso", "bfo"), *,
                      max_evals: int = 600, seed: int = 0) -> dict[str, TuningResult]:
    """Tune ``problem`` with each method (same budget, same seed, the box not widened, so
    that one history per method compares); histories included."""
    problem = TuningProblem() if problem is None else problem
    return {m: tune(problem, m, max_evals=max_evals, seed=seed, widen=0) for m in methods}


def table3(results: dict[str, TuningResult]) -> list[dict]:
    """Table 3 "Control parameters based on optimization convergence": one row per method
    with the converged gains, the cost and the evaluations used (values INFERRED — the
    thesis's own numbers were not found, docs/model.md §13)."""
    rows = []
    for m, r in results.items():
        row = {"method": m, **{k: float(v) for k, v in r.gains.as_dict().items()},
               "ISE": float(r.metrics["ise"]), "cost": float(r.cost),
               "evaluations": int(r.optimize.nfev), "feasible": bool(r.feasible)}
        rows.append(row)
    return rows


def format_table(rows: list[dict]) -> str:
    """Plain-text table of :func:`table3` rows."""
    if not rows:
        return ""
    keys = list(rows[0])
    out = ["  ".join(f"{k:>12}" for k in keys)]
    for r in rows:
        out.append("  ".join(f"{v:>12.5g}" if isinstance(v, float) else f"{v!s:>12}"
                             for v in r.values()))
    return "\n".join(out)


def cost_grid(problem: TuningProblem, gains, i: int = 0, j: int = 1, n: int = 25):
    """Cost over a grid of gains ``i`` and ``j`` (others fixed at ``gains``), across the box.

    Returns ``(gi (n,), gj (n,), J (n, n))`` with ``J[a, b]`` at ``(gi[b], gj[a])``.
    """
    if not (isinstance(n, int) and n >= 2):
        raise ParameterError("n must be an int >= 2")
    lo_i, hi_i = problem.bounds[i]
    lo_j, hi_j = problem.bounds[j]
    gi = np.linspace(lo_i, hi_i, n)
    gj = np.linspace(lo_j, hi_j, n)
    G = np.tile(np.asarray(gains, dtype=float), (n * n, 1))
    A, B = np.meshgrid(gi, gj)
    G[:, i] = A.ravel()
    G[:, j] = B.ravel()
    J = problem.evaluator()(G).reshape(n, n)
    return gi, gj, J


def disturbance_metrics(result, t_disturbance: float, window: float = 1.0) -> dict:
    """docs/model.md §11 metrics of a co-simulation with a disturbance at ``t_disturbance``.

    ``ise_before``: realised window ISE just before the disturbance; ``ise_after_peak``: the
    largest window ISE after it; ``recovery_time``: time from the disturbance until the window
    ISE is back at or below ``ise_before`` (``inf`` if never); ``max_abs_error`` (m) after the
    disturbance; ``switches``/``reverts`` after it.
    """
    t = result.t
    w = result.windowed_ise(window)
    k0 = int(np.searchsorted(t, t_disturbance))
    before = float(w[k0 - 1]) if k0 > 0 else float("nan")
    after = w[k0:]
    k_w = int(round(window / result.scenario.spec.dt))
    rec = np.flatnonzero(after[k_w:] <= before * 1.0001)
    return {"ise_before": before,
            "ise_after_peak": float(after.max()) if after.size else float("nan"),
            "recovery_time": float(rec[0] * result.scenario.spec.dt + window) if rec.size
            else float("inf"),
            "max_abs_error": float(np.abs(result.error[k0:]).max()) if after.size else 0.0,
            "switches": sum(1 for e in result.events if e.kind == "switch"
                            and e.t >= t_disturbance),
            "reverts": sum(1 for e in result.events if e.kind == "revert"
                           and e.t >= t_disturbance)}


def convergence_race(problem: TuningProblem | None = None, methods=("bfpso", "pso"), *,
                     seeds=(0, 1, 2), max_evals: int = 600, target_factor: float = 1.1,
                     known: dict | None = None) -> dict:
    """Evaluations each method needs to reach a common target cost, over several seeds (the
    thesis's claim that BF-PSO converges faster than PSO, §4 / Fig. 11).

    Every ``(method, seed)`` run is :func:`convergence_study`'s (same problem, budget, box not
    widened). The target is ``target_factor`` times the lowest final cost of all runs [a
    choice: the thesis states no target]; a run that never reaches it counts as ``inf``.

    Parameters
    ----------
    known : dict, optional
        ``{seed: {method: TuningResult}}`` already computed (for example the notebook's
        seed-0 study), reused instead of rerun.

    Returns
    -------
    dict
        ``target`` (cost), ``evals[method]`` (list per seed, ``inf`` if not reached),
        ``median_evals[method]``, ``reached[method]`` (count), ``median_cost[method]`` (median
        final cost), ``seeds`` and ``max_evals``.
    """
    if not (isinstance(target_factor, (int, float)) and target_factor >= 1.0):
        raise ParameterError("target_factor must be a number >= 1")
    problem = TuningProblem() if problem is None else problem
    known = {} if known is None else known
    runs = {}
    for s in seeds:
        have = known.get(s, {})
        todo = tuple(m for m in methods if m not in have)
        got = convergence_study(problem, todo, max_evals=max_evals, seed=s) if todo else {}
        runs[s] = {m: (have[m] if m in have else got[m]) for m in methods}
    best = {(s, m): np.minimum.accumulate(runs[s][m].optimize.history.J)
            for s in seeds for m in methods}
    target = target_factor * min(float(b[-1]) for b in best.values())
    evals = {m: [] for m in methods}
    for (_s, m), b in best.items():
        hit = np.flatnonzero(b <= target)
        evals[m].append(float(hit[0] + 1) if hit.size else float("inf"))
    return {"target": target, "evals": evals, "seeds": tuple(seeds), "max_evals": max_evals,
            "median_evals": {m: float(np.median(v)) for m, v in evals.items()},
            "reached": {m: int(np.isfinite(v).sum()) for m, v in evals.items()},
            "median_cost": {m: float(np.median([best[(s, m)][-1] for s in seeds]))
                            for m in methods}}


def unsafe_handovers(result) -> int:
    """Hand-overs of a co-simulation whose new gains break the safety limits on the hidden
    truth (1 s closed-loop window from the true state at the hand-over, noise-free).

    An after-the-fact check with the hidden truth, which the monitor never sees.
    """
    from hydrolab.control.limits import SafetyLimits
    from hydrolab.control.loop import METRIC_NAMES

    sc = result.scenario
    dt = sc.spec.dt
    n_w = int(round(1.0 / dt))
    n = 0
    for ho in result.handovers:
        ref = sc.reference.sample(dt * np.arange(ho.k, ho.k + n_w))
        lr = closed_loop(sc.spec, ho.theta_new, ref, n=n_w, params=sc.truth,
                         x0=ho.true_state, c0=ho.controller_state)
        met = np.array([lr.metrics[k] for k in METRIC_NAMES])
        n += int(not (lr.success and SafetyLimits().feasible(met, sc.truth.ps, sc.truth.L)))
    return n


def restore_verdicts(result) -> list[tuple[float, float, float]]:
    """The hidden truth's verdict on every re-check restore of a co-simulation
    (``CosimResult.restores``): ``(t, J_restored, J_kept)``, the ISE of the real plant over
    the decision horizon (``SearchSettings.horizon``) from the true state at the restore,
    noise-free, under the initial baseline (blended in as the switch does) and under the
    committed gains kept (:func:`~hydrolab.control.cosim.counterfactual`). A restore was
    right when ``J_restored <= J_kept``.

    An after-the-fact check with the hidden truth, which the re-check never sees. Measured on
    the mass scenario, seeds 1-5, before the search's horizon-aware pick: all eight restores
    were right (J_restored / J_kept 0.16-0.97). With the pick (``bench_switch.py``, column
    ``badrst``): none wrong on seeds 1-5, four on seeds 6-8 (pressure 2, mass 1,
    reference-change 1).
    """
    from hydrolab.control.cosim import counterfactual

    h = result.scenario.search.horizon
    out = []
    for ho in result.restores:
        j_restored, j_kept = counterfactual(result, ho, window=h)
        out.append((ho.k * result.scenario.spec.dt, float(j_restored), float(j_kept)))
    return out


def handover_audit(runs: dict, baselines: dict | None = None, *, t_from: float = 2.0) -> dict:
    """Audit of the switch's hand-overs over several co-simulations, against the hidden truth
    (the claim "the switch only hands over gains that are better and stable", §7.1-7.3).

    Parameters
    ----------
    runs : dict
        ``{name: CosimResult}`` under the switch.
    baselines : dict, optional
        ``{name: CosimResult}`` of the same scenario, seed and noise with the gains held fixed
        (the offline-tuned controller); gives the realised ISE ratio switch / fixed.
    t_from : float
        Start of the ISE comparison (s).

    Returns
    -------
    dict
        Totals ``handovers``, ``reverts``, ``commits``, ``refused``, ``unsafe``
        (:func:`unsafe_handovers`), ``worse`` (hand-overs whose new gains do worse on the truth
        than the old ones over the probation window, :func:`~hydrolab.control.cosim.
        counterfactual`), ``restores`` and ``restores_wrong`` (re-check restores, and those
        the truth shows worse than keeping the committed gains over the decision horizon,
        :func:`restore_verdicts`), ``unstable_runs`` (runs whose real piston left the stroke
        ``[0, L]`` or diverged), ``realised_over_predicted`` (list over revert/commit
        events of realised / predicted ISE over the probation) and ``ise_ratio``
        (``{name: switch / fixed}``, realised ISE from
        ``t_from``).
    """
    from hydrolab.control.cosim import counterfactual

    out = {"handovers": 0, "reverts": 0, "commits": 0, "refused": 0,
           "unsafe": 0, "worse": 0, "restores": 0, "restores_wrong": 0,
           "unstable_runs": 0, "realised_over_predicted": [], "ise_ratio": {}}
    for name, r in runs.items():
        out["handovers"] += r.count("switch")
        out["reverts"] += r.count("revert")
        out["commits"] += r.count("commit")
        out["refused"] += r.count("reject")
        out["unsafe"] += unsafe_handovers(r)
        for ho in r.handovers:
            j_new, j_old = counterfactual(r, ho)
            out["worse"] += int(j_new > j_old)
        verdicts = restore_verdicts(r)
        out["restores"] += len(verdicts)
        out["restores_wrong"] += sum(int(jr > jk) for _, jr, jk in verdicts)
        xp = r.columns["xp_true"]
        out["unstable_runs"] += int(not np.all(np.isfinite(xp)) or xp.min() < 0.0
                                    or xp.max() > r.scenario.truth.L)
        out["realised_over_predicted"] += [e.realised_ise / e.predicted_ise for e in r.events
                                           if e.kind in ("revert", "commit")
                                           and e.predicted_ise > 0]
        if baselines and name in baselines:
            out["ise_ratio"][name] = (r.ise_between(t_from, 1e9)
                                      / baselines[name].ise_between(t_from, 1e9))
    return out
