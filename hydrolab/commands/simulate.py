"""``hydrolab simulate``: replay a valve-command program on the simulator, write a log."""

from __future__ import annotations

from hydrolab.commands._common import (
    add_model_options,
    load_params,
    model_options,
    out_path,
    positive_float,
)

ORDER = 10


def register(sub):
    p = sub.add_parser(
        "simulate", help="replay an input's valve command u on the simulator",
        description="Replay the valve command u of an experiment log or an input file (columns "
                    "t, u) on the simulator and write the simulated log. Mass and pressures come "
                    "from the file's metadata unless given; the initial state from the first "
                    "row's xp, p1, p2, us when present (vp = dus = z = 0), rest otherwise.")
    p.add_argument("--input", required=True, help="experiment log or input CSV (t, u)")
    p.add_argument("--params", help="parameter file (TOML, [params] table); default Table 2")
    p.add_argument("--mass", type=positive_float, help="moving mass, kg")
    p.add_argument("--ps", type=positive_float, help="supply pressure, Pa")
    p.add_argument("--pt", type=positive_float, help="tank pressure, Pa")
    p.add_argument("--dt", type=positive_float,
                   help="sample period, s (default: the input's own; must match it)")
    p.add_argument("--out", required=True, type=out_path, help="output log (CSV)")
    add_model_options(p)
    p.set_defaults(func=run)


def plant_for(program, args):
    """ServoParams with mass/pressures from the arguments, else the file, else the params."""
    params = load_params(args.params)
    changes = {}
    for key, arg, meta in (("m", args.mass, "mass_kg"), ("ps", args.ps, "supply_pressure_pa"),
                           ("pt", args.pt, "tank_pressure_pa")):
        value = arg if arg is not None else program.meta_float(meta)
        if value is not None:
            changes[key] = value
    return params.replace(**changes)


def run(args) -> int:
    from hydrolab.errors import ParameterError
    from hydrolab.io.inputs import read_input
    from hydrolab.io.logs import write_log
    from hydrolab.plant.replay import initial_state_from
    from hydrolab.plant.simulate import simulate

    program = read_input(args.input)
    params = plant_for(program, args)
    dt = program.dt
    if args.dt is not None and abs(args.dt - dt) > 0.01 * dt:
        raise ParameterError(f"--dt {args.dt} s does not match the input's sample period "
                             f"{dt:g} s (the input is held per sample)")
    res = simulate(program.u, params, dt=dt, x0=initial_state_from(program.columns, params),
                   t0=float(program.t[0]), options=model_options(args, args.params))
    log = res.to_log(meta={"input": str(args.input)},
                     source=f"simulated (hydrolab simulate) from {args.input}")
    write_log(log, args.out)
    print(f"wrote {args.out}: {res.t.size} samples, {res.t[-1] - res.t[0]:g} s simulated; "
          f"xp in [{res.xp.min():.4f}, {res.xp.max():.4f}] m")
    if res.cavitation_time > 0:
        print(f"warning: a chamber pressure fell below zero for {res.cavitation_time:g} s "
              "(outside the model's validity: no cavitation model)")
    return 0
