"""``hydrolab validate``: replay a log on the simulator and report the error per channel."""

from __future__ import annotations

import numpy as np

from hydrolab.commands._common import load_params

ORDER = 25

CHANNELS = (("xp", "m", 1e3, "mm"), ("p1", "Pa", 1e-6, "MPa"), ("p2", "Pa", 1e-6, "MPa"),
            ("us", "V", 1.0, "V"))


def register(sub):
    p = sub.add_parser(
        "validate", help="replay a log on the simulator; RMS and max error per channel",
        description="Replay the valve command of an experiment log with the log's mass and "
                    "pressures, from the log's first-row state, and compare the simulated xp, "
                    "p1, p2, us with the logged ones (SPEC §2.5).")
    p.add_argument("log", help="experiment log (CSV or .mat)")
    p.add_argument("--params", help="parameter file (TOML); default Table 2")
    p.add_argument("--ps-column", action="store_true",
                   help="drive the model with the logged ps(t) instead of the metadata value")
    p.set_defaults(func=run)


def replay(log, params, *, ps_column=False):
    """Simulate ``log``'s input; returns (SimResult, {channel: (rms, max)})."""
    from hydrolab.commands.simulate import initial_state
    from hydrolab.plant.simulate import simulate

    params = params.replace(m=log.mass, ps=log.supply_pressure, pt=log.tank_pressure)
    res = simulate(log.u, params, dt=log.dt, x0=initial_state(log.data, params),
                   ps=np.asarray(log.ps) if ps_column else None, t0=float(log.t[0]))
    errors = {}
    for name, *_ in CHANNELS:
        e = getattr(res, name) - log[name]
        errors[name] = (float(np.sqrt(np.mean(e**2))), float(np.abs(e).max()))
    return res, errors


def run(args) -> int:
    from hydrolab.io.logs import read_log

    log = read_log(args.log)
    res, errors = replay(log, load_params(args.params), ps_column=args.ps_column)
    print(f"{args.log}: {log.n} samples, {log.mass:g} kg, ps {log.supply_pressure / 1e6:g} MPa"
          f"{' (synthetic)' if log.is_synthetic else ''}")
    print(f"{'channel':<8} {'RMS error':>14} {'max error':>14}  unit")
    for name, _unit, scale, shown in CHANNELS:
        rms, mx = errors[name]
        print(f"{name:<8} {rms * scale:>14.6g} {mx * scale:>14.6g}  {shown}")
    if res.cavitation_time > 0:
        print(f"note: simulated pressure below zero for {res.cavitation_time:g} s")
    return 0
