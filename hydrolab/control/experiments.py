"""The experiments of SPEC §4.3, §8.3 and §11 as functions returning result objects (the
figures of :mod:`hydrolab.figures.control` draw them; the notebooks call them).

* :func:`valve_saturation` — Figs. 12-14: a step and a sine under gains that drive the valve
  into its ±10 V limit [INFERRED: amplitudes and gains; the thesis shows only the plots].
* :func:`convergence_study` — Figs. 9-11, Table 3: the same tuning problem by BF-PSO, PSO
  and BFO with their full histories; :func:`table3` lists the converged parameters.
* :func:`cost_grid` — the cost surface over two gains (the contours behind Fig. 10).
* :func:`disturbance_metrics` — SPEC §11 metrics of a disturbance run: windowed ISE before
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
    flow-limited slew (SPEC §4.3 CHECKED); a 0.1 m, 1 Hz sine needs a piston speed of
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
    thesis's own numbers were not found, SPEC §13)."""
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
    """SPEC §11 metrics of a co-simulation with a disturbance at ``t_disturbance``.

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
