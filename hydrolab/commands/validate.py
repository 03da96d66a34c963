"""``hydrolab validate``: replay a log on the simulator and report the error per channel."""

from __future__ import annotations

from hydrolab.commands._common import (
    add_model_options,
    load_params,
    model_options,
    warn_recorded_options,
)

ORDER = 25


def register(sub):
    p = sub.add_parser(
        "validate", help="replay a log on the simulator; RMS and max error per channel",
        description="Replay the valve command of an experiment log with the log's mass and "
                    "pressures, from the log's first-row state, and compare the simulated xp, "
                    "p1, p2, us with the logged ones (docs/model.md §2.5).")
    p.add_argument("log", help="experiment log (CSV or .mat)")
    p.add_argument("--params", help="parameter file (TOML); default Table 2")
    p.add_argument("--ps-column", action="store_true",
                   help="drive the model with the logged ps(t) instead of the metadata value")
    add_model_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from hydrolab.io.logs import read_log
    from hydrolab.plant.replay import replay

    log = read_log(args.log)
    options = model_options(args, args.params)
    warn_recorded_options([log], options)
    result = replay(log, load_params(args.params), ps_column=args.ps_column, options=options)
    print(f"{args.log}: {log.n} samples, {log.mass:g} kg, ps {log.supply_pressure / 1e6:g} MPa"
          f"{' (synthetic)' if log.is_synthetic else ''}")
    print(result.summary())
    if result.sim.cavitation_time > 0:
        print(f"note: simulated pressure below zero for {result.sim.cavitation_time:g} s")
    return 0
