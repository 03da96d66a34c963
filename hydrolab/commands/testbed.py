"""``hydrolab testbed``: record a named experiment on the virtual test bed."""

from __future__ import annotations

from hydrolab.commands._common import add_model_options, model_options, nonneg_int, out_path

ORDER = 20


def register(sub):
    p = sub.add_parser(
        "testbed", help="record a named experiment on the virtual test bed (synthetic log)",
        description="Run a named experiment on the virtual test bed (hidden true parameters, "
                    "sensor noise and quantisation, disturbances) and write its log. The log's "
                    "metadata record that it is synthetic, with the seed and the truth.")
    p.add_argument("--experiment", help="experiment name (see --list)")
    p.add_argument("--seed", type=nonneg_int, help="sensor-noise seed (default: the experiment's)")
    p.add_argument("--truth", help="true parameters (TOML); default Table 2")
    p.add_argument("--out", type=out_path, help="output log (CSV)")
    p.add_argument("--list", action="store_true", help="list the named experiments")
    add_model_options(p)
    p.set_defaults(func=run)


def run(args) -> int:
    from hydrolab.errors import ParameterError
    from hydrolab.io.logs import write_log
    from hydrolab.plant.params import ServoParams
    from hydrolab.plant.testbed import EXPERIMENTS, get_experiment

    if args.list:
        width = max(len(n) for n in EXPERIMENTS)
        for name, e in EXPERIMENTS.items():
            print(f"{name:<{width}}  {e.description} ({e.duration:g} s, seed {e.seed})")
        return 0
    if not args.experiment or args.out is None:
        raise ParameterError("testbed needs --experiment NAME and --out LOG.csv (or --list)")
    exp = get_experiment(args.experiment)
    truth = None if args.truth is None else ServoParams.load(args.truth)
    log = exp.run(truth, seed=args.seed, options=model_options(args, args.truth))
    write_log(log, args.out)
    print(f"wrote {args.out}: {exp.name}, {log.n} samples at {log.sample_rate:g} Hz, "
          f"seed {exp.seed if args.seed is None else args.seed} (synthetic)")
    return 0
