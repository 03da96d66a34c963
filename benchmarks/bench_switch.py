"""The intelligent switch against the fixed gains a user would keep without it.

Per scenario and seed, four runs of the same real system (``cosimulate``, lock-step): the
switch (starting from the offline-tuned controller, learning the plant as it runs), and with
hand-overs disabled the fixed P baseline (Kp = 60 V/m), the fixed offline-tuned controller
(BF-PSO on the simulator as ``hydrolab tune`` finds it, in the box from the linearised plant
with the gain-margin check) and the PID the issue measured (Kp 120, Ki 5000, Kd 0.3: the
tuned gains of the old default box). ISE of the real system from 2 s to the end (m² s).
Printed: medians over the seeds, the worst switch/tuned ratio, hand-overs, reverts, unsafe
hand-overs (applied gains that break the safety limits on the hidden truth), time to recover
the pre-disturbance 1 s ISE, and the online estimates' error 2 s after the disturbance.

Usage: ``python benchmarks/bench_switch.py [--quick] [--seeds N] [--scenarios a,b]``
(``--quick``: 1 seed, 8 s runs). Wall-clock time depends on the machine's load.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hydrolab.control.cosim import SCENARIOS, cosimulate, offline_tuned
from hydrolab.control.experiments import disturbance_metrics, unsafe_handovers

ISSUE_PID = (120.0, 5000.0, 0.3)
P_BASELINE = (60.0, 0.0, 0.0)
ORDER = ("nominal", "pressure-disturbance", "mass-disturbance", "wrong-model",
         "friction-increase", "sensor-bias", "reference-change", "adversarial")


def estimate_error(r, t_d):
    """Largest relative error of the used estimates (ps, cs) at ``t_d + 2 s`` (or at the end)."""
    out = {}
    for name in r.scenario.learner.used:
        t, v, _ = r.estimate(name)
        if t.size == 0:
            continue
        k = int(np.searchsorted(t, min((t_d or 0.0) + 2.0, t[-1])))
        k = min(k, t.size - 1)
        tv = r.true_value(name, t[k:k + 1])[0]
        out[name] = abs(v[k] / tv - 1.0)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", type=int, default=None)
    ap.add_argument("--scenarios", default=None)
    a = ap.parse_args(argv)
    seeds = list(range(1, 1 + (a.seeds or (1 if a.quick else 5))))
    names = a.scenarios.split(",") if a.scenarios else list(ORDER)
    t_start = time.time()
    rows = []
    for name in names:
        sc = SCENARIOS[name]
        T = min(sc.duration, 8.0) if a.quick else sc.duration
        tuned = offline_tuned(sc)
        per = []
        for seed in seeds:
            r = cosimulate(sc, seed=seed, duration=T)
            fx = {k: cosimulate(sc.fixed(g), seed=seed, duration=T) for k, g in
                  (("base", P_BASELINE), ("tuned", tuned.gains.values), ("issue", ISSUE_PID))}
            t_d = sc.disturbance_time
            rec = (disturbance_metrics(r, t_d)["recovery_time"] if t_d and t_d < T - 1
                   else float("nan"))
            per.append({"sw": r.ise_between(2, 1e9), "base": fx["base"].ise_between(2, 1e9),
                        "tuned": fx["tuned"].ise_between(2, 1e9),
                        "issue": fx["issue"].ise_between(2, 1e9),
                        "ho": r.count("switch"), "rev": r.count("revert"),
                        "unsafe": unsafe_handovers(r), "rec": rec,
                        "est": max(estimate_error(r, t_d).values(), default=float("nan"))})
        med = {k: float(np.median([p[k] for p in per])) for k in per[0]}
        worst = max(p["sw"] / p["tuned"] for p in per)
        rows.append((name, med, worst, max(p["rev"] for p in per),
                     sum(p["unsafe"] for p in per), tuned.gains.values))
        print(f"  {name}: done ({time.time() - t_start:.0f} s)", flush=True)
    q = "(quick: runs cut to 8 s)" if a.quick else ""
    print(f"\nbench_switch: {len(seeds)} seed(s) per scenario {q}; ISE of the real system "
          "from 2 s to the end (m^2 s), medians; 'worst' = largest switch/tuned over seeds")
    hdr = (f"{'scenario':<21}{'switch':>10}{'P Kp=60':>10}{'tuned':>10}{'issue PID':>10}"
           f"{'sw/tuned':>9}{'worst':>7}{'sw/issue':>9}{'hand':>5}{'rev':>4}{'maxrev':>7}"
           f"{'unsafe':>7}{'recover s':>10}{'est err':>8}")
    print(hdr)
    for name, m, worst, maxrev, unsafe, _ in rows:
        print(f"{name:<21}{m['sw']:>10.3g}{m['base']:>10.3g}{m['tuned']:>10.3g}"
              f"{m['issue']:>10.3g}{m['sw'] / m['tuned']:>9.2f}{worst:>7.2f}"
              f"{m['sw'] / m['issue']:>9.2f}{m['ho']:>5.0f}{m['rev']:>4.0f}{maxrev:>7d}"
              f"{unsafe:>7d}{m['rec']:>10.2f}{100 * m['est']:>7.1f}%")
    print("\noffline-tuned gains per scenario (Kp, Ki, Kd): " + "; ".join(
        f"{n} ({', '.join(f'{v:.4g}' for v in g)})" for n, *_, g in rows))
    print(f"total wall time {time.time() - t_start:.0f} s")


if __name__ == "__main__":
    main()
