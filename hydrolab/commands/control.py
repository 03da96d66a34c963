"""CLI sub-commands of the intelligent controller (issue 4, docs/model.md §4, §8, §11).

``hydrolab tune``    tune a controller on the simulator with BF-PSO, PSO or BFO -> JSON
``hydrolab cosim``   co-simulate the real system, the simulator and the intelligent switch
                     for a named scenario -> experiment-log CSV (``--list`` shows them)
"""

from __future__ import annotations

import sys

from hydrolab.commands._common import add_model_options, model_options, nonneg_int, positive_int
from hydrolab.errors import ParameterError

ORDER = 40


def _progress_bar(total, desc, unit):
    from tqdm import tqdm

    return tqdm(total=total, desc=desc, unit=unit, leave=False, file=sys.stderr,
                disable=not sys.stderr.isatty())


def _cmd_tune(args) -> int:
    from hydrolab.control.controllers import ControllerSpec
    from hydrolab.control.costs import CostSettings
    from hydrolab.control.reference import Reference
    from hydrolab.control.tuning import TuningProblem, tune
    from hydrolab.plant.params import ServoParams

    if args.max_evals < 1:
        raise ParameterError(f"--max-evals must be a positive integer, got {args.max_evals}")
    if args.seed < 0:
        raise ParameterError(f"--seed must be a non-negative integer, got {args.seed}")
    if not 0.01 <= args.duration <= 60:
        raise ParameterError(f"--duration must be in [0.01, 60] s, got {args.duration}")
    reference = Reference.parse(args.reference)
    params = ServoParams.load(args.params) if args.params else ServoParams()
    problem = TuningProblem(spec=ControllerSpec(args.controller), reference=reference,
                            duration=args.duration, params=params,
                            cost=CostSettings(args.cost),
                            options=model_options(args, args.params))
    bar = _progress_bar(args.max_evals, f"tune {args.controller}/{args.method}", "eval")

    def cb(progress):
        bar.n = progress.nfev
        bar.refresh()

    try:
        res = tune(problem, args.method, max_evals=args.max_evals, seed=args.seed, callback=cb)
    finally:
        bar.close()
    res.save(args.out)
    print(res.summary())
    print(f"wrote {args.out}")
    return 0 if res.success else 1


def _cmd_cosim(args) -> int:
    from hydrolab.control.cosim import SCENARIOS, cosimulate, get_scenario

    if args.list:
        for name, sc in SCENARIOS.items():
            print(f"{name:<22} {sc.duration:5g} s  {sc.description}")
        return 0
    if args.scenario is None or args.out is None:
        raise ParameterError("cosim needs --scenario NAME and --out RUN.csv (or --list)")
    sc = get_scenario(args.scenario)
    if args.duration is not None and not 0.1 <= args.duration <= 3600:
        raise ParameterError(f"--duration must be in [0.1, 3600] s, got {args.duration}")
    if args.seed is not None and args.seed < 0:
        raise ParameterError(f"--seed must be a non-negative integer, got {args.seed}")
    duration = sc.duration if args.duration is None else args.duration
    bar = _progress_bar(int(round(duration / sc.spec.dt)), f"cosim {sc.name}", "tick")

    def progress(k, n):
        bar.n = k
        bar.refresh()

    try:
        res = cosimulate(sc, duration=duration, seed=args.seed, realtime=args.realtime,
                         progress=progress, options=model_options(args))
    finally:
        bar.close()
    res.save_csv(args.out)
    print(res.summary())
    print(f"wrote {args.out}")
    return 0


def register(subparsers) -> None:
    """Add ``tune`` and ``cosim``."""
    from hydrolab.control.controllers import KINDS
    from hydrolab.control.costs import CRITERIA

    p = subparsers.add_parser("tune", help="tune a controller on the simulator (BF-PSO, PSO, "
                              "BFO)", description=_cmd_tune.__doc__)
    p.add_argument("--controller", choices=sorted(KINDS), default="pid",
                   help="controller structure whose gains are tuned (default pid)")
    p.add_argument("--method", choices=("bfpso", "pso", "bfo"), default="bfpso",
                   help="optimizer: bfpso (bacterial foraging oriented by PSO, default), pso "
                   "or bfo")
    p.add_argument("--reference", default="sine:0.1,0.5",
                   help="sine:AMP,FREQ | step:SIZE | ramp:RATE | FILE.csv (default sine:0.1,0.5)")
    p.add_argument("--duration", type=float, default=1.0, help="window length in s (default 1)")
    p.add_argument("--params", help="plant parameters (TOML, [params] table)")
    p.add_argument("--cost", choices=CRITERIA, default="ise",
                   help="cost criterion over the window (default ise, thesis Eq. 12, m^2 s)")
    p.add_argument("--max-evals", type=positive_int, default=600, dest="max_evals",
                   help="budget of closed-loop simulations (default 600)")
    p.add_argument("--seed", type=nonneg_int, default=0,
                   help="optimizer seed (default 0; same seed, same bytes)")
    p.add_argument("--out", required=True, help="result JSON (best gains, cost, history)")
    add_model_options(p)
    p.set_defaults(func=_cmd_tune)

    c = subparsers.add_parser("cosim", help="co-simulate real system + simulator + intelligent "
                              "switch")
    c.add_argument("--scenario", help="scenario name (see --list)")
    c.add_argument("--list", action="store_true", help="list the scenarios and exit")
    c.add_argument("--duration", type=float, help="run length in s (default: the scenario's)")
    c.add_argument("--realtime", action="store_true",
                   help="1 kHz wall-clock loop, search in a worker process")
    c.add_argument("--seed", type=int, help="seed (default: the scenario's)")
    c.add_argument("--out", help="log CSV (experiment-log format)")
    add_model_options(c)
    c.set_defaults(func=_cmd_cosim)
