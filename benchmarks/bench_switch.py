"""The intelligent switch against the fixed gains a user would keep without it.

Per scenario and seed, four runs of the same real system (``cosimulate``, lock-step, the same
sensor-noise stream for the same seed): the switch (starting from the offline-tuned controller,
learning the plant as it runs), and with hand-overs disabled the fixed P baseline
(Kp = 60 V/m), the fixed offline-tuned controller (BF-PSO on the simulator as ``hydrolab
tune`` finds it, in the box from the linearised plant with the gain-margin check) and the PID
the issue measured (Kp 120, Ki 5000, Kd 0.3: the tuned gains of the old default box). ISE of
the real system from 2 s to the end (m² s).

In the sensor-bias scenario the switched run has the supervisor's position-sensor check
(:mod:`hydrolab.control.sensorcheck`, off in every fixed run); the fixed offline-tuned
controller is also run with the same check there, and the line after the targets says how much
of the switch's gain is the check's.

Printed per scenario: medians over the seeds of the four ISEs, switch/tuned (median of the
per-seed ratios) and the worst seed's, hand-overs, reverts (median and worst run), restores
(``rst``: back to the offline-tuned controller on a re-check, median; ``badrst``: restores the
hidden truth shows worse than keeping the committed gains over the decision horizon, summed
over the seeds, :func:`hydrolab.control.experiments.restore_verdicts`), unsafe
hand-overs (applied gains that break the safety limits on the hidden truth, summed over the
seeds), time to recover the pre-disturbance 1 s ISE, and the online estimate of the parameter
the disturbance changes: its largest relative error from 2 s after the step to the end
(``n/i``: not identified — Fc, see :mod:`hydrolab.control.learning`; ``-``: no parameter
changes).

Usage: ``python benchmarks/bench_switch.py [--quick | --full] [--seeds N] [--first-seed S]
[--scenarios a,b] [--workers N]``. The default runs seeds 1-3 at the scenarios' full
durations (what is measured is unchanged, only the number of seeds); ``--quick`` seed 1 only
(a few minutes); ``--full`` runs seeds 1-5, the issue's targets; ``--first-seed 6 --seeds 3``
checks seeds 6-8 (nothing was tuned to seeds 1-5). Runs are spread over ``--workers`` processes
(default: the machine's cores, at most
2; the project's spawn process pool, :func:`hydrolab.ident.executors.process_executor`).
Wall-clock time depends on the machine's load.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

ISSUE_PID = (120.0, 5000.0, 0.3)
P_BASELINE = (60.0, 0.0, 0.0)
ORDER = ("nominal", "pressure-disturbance", "mass-disturbance", "wrong-model",
         "friction-increase", "sensor-bias", "reference-change", "adversarial")
#: the parameter each scenario's disturbance changes (None: no plant parameter changes)
CHANGED = {"pressure-disturbance": "ps", "mass-disturbance": "m", "wrong-model": "cs",
           "friction-increase": "Fc"}
#: scenarios where the fixed offline-tuned controller is also run with the supervisor's
#: sensor check (:mod:`hydrolab.control.sensorcheck`): how much of the switch's gain is the check
WITH_CHECK = ("sensor-bias",)
DISTURBANCE = ("pressure-disturbance", "mass-disturbance", "wrong-model", "friction-increase",
               "sensor-bias", "reference-change")


def estimate_error(r, name, t_d) -> float:
    """Largest relative error of the online estimate of ``name`` from ``t_d + 2 s`` on."""
    from hydrolab.control.learning import LEARNED

    if name is None:
        return float("nan")
    if name not in r.scenario.learner.used or name not in LEARNED:
        return float("inf")  # not identified
    t, v, _ = r.estimate(name)
    m = t >= (t_d or 0.0) + 2.0
    if not np.any(m):
        return float("nan")
    return float(np.max(np.abs(v[m] / r.true_value(name, t[m]) - 1.0)))


def _tune(name):
    from hydrolab.control.cosim import SCENARIOS, offline_tuned

    return name, tuple(offline_tuned(SCENARIOS[name]).gains.values)


def _run(name, seed, kind, gains):
    """One run in a worker: a small dict of what the table needs."""
    from hydrolab.control.cosim import SCENARIOS, cosimulate
    from hydrolab.control.experiments import (
        disturbance_metrics,
        restore_verdicts,
        unsafe_handovers,
    )

    sc = SCENARIOS[name].with_(baseline=tuple(gains["tuned"]))
    if kind == "tuned+check":
        sc = sc.fixed(gains["tuned"], sensor_check=True)
    elif kind != "switch":
        sc = sc.fixed(gains[kind])
    r = cosimulate(sc, seed=seed)
    out = {"name": name, "seed": seed, "kind": kind, "ise": r.ise_between(2.0, 1e9)}
    if kind == "switch":
        t_d = sc.disturbance_time
        T = r.t[-1]
        out.update(ho=r.count("switch"), rev=r.count("revert"), rst=r.count("restore"),
                   badrst=sum(int(jr > jk) for _, jr, jk in restore_verdicts(r)),
                   unsafe=unsafe_handovers(r),
                   rec=(disturbance_metrics(r, t_d)["recovery_time"] if t_d and t_d < T - 1
                        else float("nan")),
                   est=estimate_error(r, CHANGED.get(name), t_d))
    else:
        out["ho"] = r.count("switch")  # must be 0: a fixed run never changes its gains
    return out


def _table(rows, seeds, full):
    lines = [f"bench_switch: seeds {seeds[0]}-{seeds[-1]} per scenario"
             f"{' (--full)' if full else ''}; ISE of the real system from 2 s to the end "
             "(m^2 s), medians over the seeds; sw/tuned = median of the per-seed ratios, "
             "worst = the largest"]
    hdr = (f"{'scenario':<21}{'switch':>10}{'P Kp=60':>10}{'tuned':>10}{'issue PID':>10}"
           f"{'sw/tuned':>9}{'worst':>7}{'sw/issue':>9}{'hand':>5}{'rev':>4}{'maxrev':>7}"
           f"{'rst':>4}{'badrst':>7}"
           f"{'unsafe':>7}{'recover s':>10}{'est err':>8}")
    lines.append(hdr)
    for name, m in rows:
        est = m["est"]
        est_s = ("-" if np.isnan(est) else
                 "n/i" if not np.isfinite(est) else f"{100 * est:.1f}%")
        lines.append(f"{name:<21}{m['sw']:>10.3g}{m['base']:>10.3g}{m['tuned']:>10.3g}"
                     f"{m['issue']:>10.3g}{m['ratio']:>9.2f}{m['worst']:>7.2f}"
                     f"{m['sw_issue']:>9.2f}{m['ho']:>5.0f}{m['rev']:>4.0f}{m['maxrev']:>7d}"
                     f"{m['rst']:>4.0f}{m['badrst']:>7d}"
                     f"{m['unsafe']:>7d}{m['rec']:>10.2f}{est_s:>8}")
    return lines


def _targets(rows):
    """The issue's targets, met or not, one line each."""
    d = dict(rows)
    out = []
    for name in DISTURBANCE:
        if name in d:
            v = d[name]["ratio"]
            out.append(f"  median switch/tuned <= 0.70 in {name}: {v:.2f} "
                       f"{'met' if v <= 0.7 else 'NOT met'}")
    worst = max(m["worst"] for m in d.values())
    out.append(f"  never above 1.0x in any scenario or seed: worst {worst:.2f} "
               f"{'met' if worst <= 1.0 else 'NOT met'}")
    if "adversarial" in d:
        u = d["adversarial"]["unsafe"]
        out.append(f"  zero unsafe hand-overs (adversarial): {u} {'met' if u == 0 else 'NOT met'}")
    mr = max(m["maxrev"] for m in d.values())
    out.append(f"  at most one revert per run: worst {mr} {'met' if mr <= 1 else 'NOT met'}")
    for name, par in CHANGED.items():
        if name in d:
            e = d[name]["est"]
            out.append(f"  estimate of {par} within 5 % from 2 s after the step ({name}): "
                       + ("not identified" if not np.isfinite(e) else
                          f"{100 * e:.1f} % {'met' if e <= 0.05 else 'NOT met'}"))
    return out


def main(argv=None):
    from hydrolab.ident.executors import process_executor

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--full", action="store_true", help="seeds 1-5 (the issue's targets)")
    mode.add_argument("--quick", action="store_true", help="seed 1 only")
    ap.add_argument("--seeds", type=int, default=None, help="number of seeds (default 3)")
    ap.add_argument("--first-seed", type=int, default=1,
                    help="first seed (default 1; e.g. --first-seed 6 --seeds 3: seeds 6-8, "
                         "a check that nothing was tuned to seeds 1-5)")
    ap.add_argument("--scenarios", default=None, help="comma-separated scenario names")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    a = ap.parse_args(argv)
    n_seeds = a.seeds or (5 if a.full else 1 if a.quick else 3)
    seeds = list(range(a.first_seed, a.first_seed + n_seeds))
    names = a.scenarios.split(",") if a.scenarios else list(ORDER)
    unknown = [n for n in names if n not in ORDER]
    if unknown:
        ap.error(f"--scenarios: unknown {', '.join(unknown)}; expected among {', '.join(ORDER)}")
    t_start = time.time()
    with process_executor(max(1, a.workers)) as ex:
        tuned = dict(f.result() for f in [ex.submit(_tune, n) for n in names])
        print(f"  offline tuning done ({time.time() - t_start:.0f} s)", flush=True)
        futs = {}
        for name in names:
            gains = {"tuned": tuned[name], "base": P_BASELINE, "issue": ISSUE_PID}
            kinds = ("switch", "tuned", "base", "issue") + (
                ("tuned+check",) if name in WITH_CHECK else ())
            futs[name] = [ex.submit(_run, name, seed, kind, gains) for seed in seeds
                          for kind in kinds]
        by = {}
        for name in names:  # in order, each as soon as its runs are done
            for f in futs[name]:
                r = f.result()
                by[r["name"], r["seed"], r["kind"]] = r
            sw = [by[name, s, "switch"]["ise"] / by[name, s, "tuned"]["ise"] for s in seeds]
            print(f"  {name}: switch/tuned per seed {', '.join(f'{v:.2f}' for v in sw)} "
                  f"({time.time() - t_start:.0f} s)", flush=True)
    assert all(r["ho"] == 0 for r in by.values() if r["kind"] != "switch")
    rows = []
    for name in names:
        sw = [by[name, s, "switch"] for s in seeds]
        ise = {k: [by[name, s, k]["ise"] for s in seeds] for k in ("tuned", "base", "issue")}
        ratio = [w["ise"] / t for w, t in zip(sw, ise["tuned"], strict=True)]
        rows.append((name, {
            "sw": float(np.median([w["ise"] for w in sw])),
            **{k: float(np.median(v)) for k, v in ise.items()},
            "ratio": float(np.median(ratio)), "worst": float(max(ratio)),
            "sw_issue": float(np.median([w["ise"] / i for w, i in
                                         zip(sw, ise["issue"], strict=True)])),
            "ho": float(np.median([w["ho"] for w in sw])),
            "rev": float(np.median([w["rev"] for w in sw])),
            "rst": float(np.median([w["rst"] for w in sw])),
            "badrst": int(sum(w["badrst"] for w in sw)),
            "maxrev": int(max(w["rev"] for w in sw)),
            "unsafe": int(sum(w["unsafe"] for w in sw)),
            "rec": float(np.median([w["rec"] for w in sw])),
            "est": float(max(w["est"] for w in sw))}))
    print()
    print("\n".join(_table(rows, seeds, a.full)))
    print("\ntargets:")
    print("\n".join(_targets(rows)))
    for name in names:
        if name in WITH_CHECK:
            r = [by[name, s, "switch"]["ise"] / by[name, s, "tuned+check"]["ise"] for s in seeds]
            c = [by[name, s, "tuned+check"]["ise"] / by[name, s, "tuned"]["ise"] for s in seeds]
            print(f"  {name}: the fixed offline-tuned controller with the same sensor check: "
                  f"its ISE / fixed tuned median {np.median(c):.2f}; switch / it median "
                  f"{np.median(r):.2f}, worst {max(r):.2f} (what the gains add beyond the "
                  "check)")
    print("\noffline-tuned gains per scenario (Kp, Ki, Kd): " + "; ".join(
        f"{n} ({', '.join(f'{v:.4g}' for v in tuned[n])})" for n in names))
    print(f"total wall time {time.time() - t_start:.0f} s ({a.workers} worker processes; "
          "the machine's load counts)")


if __name__ == "__main__":
    main()
