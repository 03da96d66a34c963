"""Benchmark of in-place F/T sensor re-calibration (issue 5, item 10; SPEC §9.5, §10.3).

For 20 synthetic Omega160 sensors whose true matrix drifted by a random 1–5 % from the prior
(factory) matrix, every method calibrates from the first n loadings of a standard sequence (one
tare reading first) and is scored on an independent validation set of random combined loads
inside the compound envelope: the largest |error| per axis, % FS. Printed per scenario:

* Table 9 as measured — loadings each method needs to bring every axis within 1 % FS, and its
  final error;
* the accuracy of the traditional fit (no prior) against the number of loadings;
* the accuracy of the two online methods (CCD over matrix-element corrections, and the
  relative-ridge update toward the prior) against the number of loadings.

Target (issue 5): the online method within 1 % FS on all axes with ≤ 6 loadings, where the
traditional fit needs ≥ 12. The verdict line states for each scenario which parts hold.

Scenarios: "baseline" (element-wise drift, 1 mV gauge noise, standard loads known to 0.1 % FS),
"uncertain loads" (loads known to 0.5 % FS: in-place loading equipment is less exact than a
calibration lab's), "gauge drift" (the drift is one gain change per gauge instead of per element).

Usage::

    python benchmarks/bench_calibration.py           # 20 sensors per scenario
    python benchmarks/bench_calibration.py --quick   # 4 sensors (smoke test)
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hydrolab.calibration.evaluation import EvaluationSettings, evaluate_methods, table11

SCENARIOS = {
    "baseline": dict(drift_mode="element", load_error_pct_fs=0.1),
    "uncertain loads": dict(drift_mode="element", load_error_pct_fs=0.5),
    "gauge drift": dict(drift_mode="gauge", load_error_pct_fs=0.1),
}


def _verdict(res) -> str:
    tol = res.settings.tol_pct_fs
    parts = []
    for m in ("ccd", "ridge"):
        need = res.needed(m)
        ok = np.all(np.isfinite(need)) and np.nanmax(need) <= 6
        parts.append(f"{m}: {'all' if ok else int(np.isfinite(need).sum())}/{need.size} sensors "
                     f"within {tol:g} % FS with <= 6 loadings "
                     f"({'PASS' if ok else 'FAIL'})")
    nt = res.needed("traditional")
    met = nt[np.isfinite(nt)]
    if met.size:
        ok = np.all(met >= 12) and met.size == nt.size
        parts.append(f"traditional needs {int(met.min())}-{int(met.max())} "
                     f"(median {np.median(met):g}) loadings: '>= 12' "
                     f"{'HOLDS' if ok else 'DOES NOT HOLD'}")
    else:
        parts.append(f"traditional never within {tol:g} % FS up to "
                     f"{res.loadings['traditional'][-1]} loadings")
    return "verdict: " + "; ".join(parts)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="4 sensors per scenario")
    ap.add_argument("--seed", type=int, default=2015)
    args = ap.parse_args(argv)
    n = 4 if args.quick else 20
    for name, kw in SCENARIOS.items():
        st = EvaluationSettings(n_sensors=n, max_online=6, max_traditional=30,
                                n_validation=60, **kw)
        t0 = time.perf_counter()
        res = evaluate_methods(st, seed=args.seed)
        dt = time.perf_counter() - t0
        print(f"=== scenario: {name} ({dt:.1f} s) ===")
        print(res.table9())
        print(res.accuracy_table("traditional"))
        print(res.accuracy_table("ccd"))
        print(res.accuracy_table("ridge"))
        print(table11(res, online="ccd"))
        print(_verdict(res))
        print()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
