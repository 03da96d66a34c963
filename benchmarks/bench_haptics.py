"""Teleoperation loop performance: lock-step speed (× real time, one core) and real-time tick
jitter at 1 kHz (issue 6, item 7). Prints the figures; run with the project venv:

    .venv/bin/python benchmarks/bench_haptics.py [--realtime-seconds S]
"""

from __future__ import annotations

import argparse
import os
import time

import numba

from hydrolab.haptics.scenarios import teleoperate, warm_up


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--realtime-seconds", type=float, default=5.0)
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    numba.set_num_threads(1)
    t = time.perf_counter()
    warm_up()
    print(f"warm-up (compile or cache load): {time.perf_counter() - t:.1f} s; "
          f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    print("lock-step mode (device + operator + controller + plant + sensor, one core):")
    for name, dur in (("ball-contact", 6.0), ("wall", 6.0), ("sweep", 10.0)):
        best = 0.0
        for _ in range(args.repeats):
            t = time.perf_counter()
            teleoperate(name, seed=0, duration=dur)
            wall = time.perf_counter() - t
            best = max(best, dur / wall)
        print(f"  {name:13s} {dur:5.1f} s simulated: {best:8.0f}× real time "
              f"(whole call incl. set-up and metrics, best of {args.repeats})")
    r = teleoperate("sweep", seed=0, duration=args.realtime_seconds, realtime=True)
    tm = r.metrics["timing"]
    print(f"real-time mode, {tm['ticks']} ticks at {tm['rate_hz']:.0f} Hz "
          f"(scheduler {tm['scheduler']}):")
    print(f"  tick start jitter p50 {tm['jitter_p50_us']:.1f} µs, p99 {tm['jitter_p99_us']:.1f} µs,"
          f" max {tm['jitter_max_us']:.1f} µs; deadline misses {tm['deadline_misses']}")
    print(f"  compute per tick p50 {tm['compute_p50_us']:.1f} µs, "
          f"p99 {tm['compute_p99_us']:.1f} µs")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
