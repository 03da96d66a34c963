"""CLI sub-commands of the Bayesian identification (issue 3, docs/model.md §3).

``hydrolab identify LOG.csv [LOG.csv ...] --out POST.nc``  posterior of the servo parameters
``hydrolab posterior POST.nc``                              the summary table of a saved run
``hydrolab study LOG.csv [...] --out-dir DIR``             N datasets x M chains, merged

Inputs are checked before any sampling; outputs are written atomically (a failed or
interrupted command leaves no partial file; ``--checkpoint DIR --resume`` continues a killed
run to the same draws, bit for bit).
"""

from __future__ import annotations

import sys
from pathlib import Path

from hydrolab.commands import _common
from hydrolab.commands._common import nonneg_int, positive_int
from hydrolab.errors import ParameterError

ORDER = 30




def _hdi(text):
    try:
        v = float(text)
    except ValueError:
        raise ParameterError(f"--hdi must be a probability, got {text!r}") from None
    if not 0 < v < 1:
        raise ParameterError(f"--hdi must be in (0, 1), got {v}")
    return v


def _add_sampling(p):
    p.add_argument("--free", help="comma-separated canonical parameter names to sample "
                   "(default: the Table 2 parameters of the printed leakage model)")
    p.add_argument("--channels", default="xp,p1,p2",
                   help="observed channels, from xp,p1,p2,us (default xp,p1,p2)")
    p.add_argument("--priors", metavar="PRIORS.toml", help="prior file (bounds, Gaussian "
                   "terms, fixed values; see hydrolab.ident.priors)")
    p.add_argument("--sampler", default="imh", choices=("imh", "am", "dram", "emcee"),
                   help="imh (default): batched independence sampler in the simulator's "
                   "vector lanes, stops on convergence; am/dram: mcmcstat chains of fixed "
                   "length; emcee: comparison")
    p.add_argument("--chains", type=positive_int, default=4,
                   help="independent chains (default 4; R-hat needs at least 2)")
    p.add_argument("--draws", type=positive_int, default=5000,
                   help="kept draws per chain (default 5000; imh: the cap, it stops when "
                   "converged)")
    p.add_argument("--tune", type=nonneg_int, default=None,
                   help="warm-up rows per chain (default: imh 129, am/dram 5000)")
    p.add_argument("--allow-unconverged", action="store_true",
                   help="exit 0 even when R-hat/ESS targets are not met (default: exit 3)")
    p.add_argument("--seed", type=nonneg_int, default=None,
                   help="seed of the chains (default: fresh entropy, recorded in the "
                   "posterior; give one to reproduce the same bytes)")
    p.add_argument("--initial-state", default="estimate", choices=("estimate", "first-row"),
                   help="estimate (default): also sample xp, p1, p2, us at t0 of each log "
                   "(a noisy first row biases the posterior), or first-row")
    p.add_argument("--supply", default="nominal", choices=("nominal", "measured"),
                   help="constant supply/tank pressure from the metadata, or the logged "
                   "ps/pt columns (default nominal)")
    p.add_argument("--predictive", type=nonneg_int, default=0, metavar="N",
                   help="posterior-predictive simulations to store (default 0)")
    p.add_argument("--workers", type=positive_int, default=None,
                   help="local processes for the am/dram chains (default min(chains, "
                   "cores); imh runs all chains in one process on the simulator's threads)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the chains on a Dask cluster (tcp://HOST:PORT)")
    p.add_argument("--no-progress", action="store_true", help="no progress bars")
    _common.add_model_options(p)


def _config(args):
    from hydrolab.ident.identify import IdentConfig

    kw = dict(channels=args.channels, sampler=args.sampler, n_chains=args.chains,
              n_draws=args.draws, n_tune=args.tune, initial_state=args.initial_state,
              supply=args.supply, n_predictive=args.predictive)
    if args.free:
        kw["free"] = tuple(n.strip() for n in args.free.split(",") if n.strip())
    kw["channels"] = tuple(c.strip() for c in args.channels.split(",") if c.strip())
    return IdentConfig(**kw, options=_common.model_options(args))


def _check_logs(logs):
    for p in logs:
        path = Path(p)
        if not path.is_file():
            raise ParameterError(f"{p}: log file not found")


def cmd_identify(args) -> int:
    """``hydrolab identify``."""
    from hydrolab.ident.executors import RunOptions
    from hydrolab.ident.identify import identify
    from hydrolab.ident.priors import load_priors
    from hydrolab.ident.summary import summary

    _check_logs(args.logs)
    if Path(args.out).is_dir():
        raise ParameterError(f"--out {args.out} is a directory; give a .nc file name")
    if not args.checkpoint_interval >= 0:
        raise ParameterError(f"--checkpoint-interval must be >= 0, got {args.checkpoint_interval}")
    if args.resume and not args.checkpoint:
        raise ParameterError("--resume needs --checkpoint DIR")
    cfg = _config(args)
    from hydrolab.io.logs import read_log
    _common.warn_recorded_options(map(read_log, args.logs), cfg.options)
    priors = args.priors
    if priors is not None:  # --free restricts the file's free list
        priors = load_priors(priors, free=cfg.free if args.free else None,
                             default_free=cfg.free)
    run = RunOptions(checkpoint_dir=args.checkpoint, resume=args.resume,
                     checkpoint_interval=args.checkpoint_interval, workers=args.workers,
                     scheduler=args.scheduler, progress=not args.no_progress)
    idata = identify(args.logs, cfg, priors=priors, seed=args.seed, run=run, out=args.out)
    print(summary(idata))
    print(f"wrote {args.out}")
    return _verdict(idata, args)


def _verdict(idata, args) -> int:
    """3 (and one loud line on stderr) when the run did not converge, unless allowed."""
    from hydrolab.ident.summary import provenance

    conv = provenance(idata).get("convergence") or {}
    if conv and not conv.get("converged", True):
        print(f"hydrolab: {conv['message']}"
              + ("" if args.allow_unconverged else " (exit 3; --allow-unconverged to accept)"),
              file=sys.stderr)
        return 0 if args.allow_unconverged else 3
    return 0


def cmd_posterior(args) -> int:
    """``hydrolab posterior``."""
    from hydrolab.ident.identify import load
    from hydrolab.ident.summary import summary, weakly_determined

    idata = load(args.posterior)
    print(summary(idata, hdi_prob=args.hdi, include_x0=args.x0))
    pairs = weakly_determined(idata, 0.9)
    if pairs:
        print("strongly correlated pairs (|r| >= 0.9; the data fix a combination): "
              + ", ".join(f"{a}-{b} {r:+.3f}" for a, b, r in pairs[:8]))
    return 0


def cmd_study(args) -> int:
    """``hydrolab study``."""
    from hydrolab.ident.priors import load_priors
    from hydrolab.ident.study import (
        merge_study,
        prior_sweep,
        run_study,
        separate_and_joint,
        study_table,
    )
    from hydrolab.io.logs import read_log

    _check_logs(args.logs)
    cfg = _config(args)
    seed = 0 if args.seed is None else args.seed
    # every input is read here first, so a damaged file stops the study before any task runs
    for log in args.logs:
        read_log(log)
    if args.priors:
        load_priors(args.priors, default_free=cfg.free)
    if args.prior_sweep:
        files = [p.strip() for p in args.prior_sweep.split(",") if p.strip()]
        for f in files:
            if not Path(f).is_file():
                raise ParameterError(f"{f}: prior file not found")
            load_priors(f, default_free=cfg.free)
        tasks = prior_sweep(args.logs, files, config=cfg, seed=seed)
    elif args.design == "joint":
        tasks = separate_and_joint(args.logs, config=cfg, seed=seed, priors=args.priors)[-1:]
    else:
        tasks = separate_and_joint(args.logs, config=cfg, seed=seed, priors=args.priors)
    res = run_study(tasks, args.out_dir, scheduler=args.scheduler, workers=args.workers,
                    progress=not args.no_progress)
    print(res.summary())
    if res.failed:
        for n, msg in res.failed.items():
            print(f"hydrolab: task {n} failed: {msg}", file=sys.stderr)
    ok = [p for n, p in res.paths.items() if n not in res.failed]
    if ok:
        merged = merge_study(ok, out=Path(args.out_dir) / "study.nc")
        print(study_table(merged))
        print(f"wrote {Path(args.out_dir) / 'study.nc'}")
    return 1 if res.failed else 0


def register(subparsers) -> None:
    """Add ``identify``, ``posterior`` and ``study``."""
    p = subparsers.add_parser("identify", help="Bayesian identification (imh/AM/DRAM) of the "
                              "servo parameters from experiment logs")
    p.add_argument("logs", nargs="+", metavar="LOG", help="experiment logs (.csv or .mat)")
    p.add_argument("--out", required=True, metavar="POST.nc", help="posterior netCDF")
    _add_sampling(p)
    p.add_argument("--checkpoint", metavar="DIR", help="checkpoint directory")
    p.add_argument("--resume", action="store_true", help="continue the run in --checkpoint")
    p.add_argument("--checkpoint-interval", type=float, default=30.0, metavar="SECONDS",
                   help="seconds between checkpoints of a chain (default 30)")
    p.set_defaults(func=cmd_identify)

    p = subparsers.add_parser("posterior", help="summary table of a saved identification")
    p.add_argument("posterior", metavar="POST.nc",
                   help="posterior netCDF written by hydrolab identify")
    p.add_argument("--hdi", type=_hdi, default=0.94, help="HDI probability (default 0.94)")
    p.add_argument("--x0", action="store_true", help="also list estimated initial states")
    p.set_defaults(func=cmd_posterior)

    p = subparsers.add_parser("study", help="posterior study: datasets x chains on local "
                              "processes or a Dask cluster, one netCDF per task, merged")
    p.add_argument("logs", nargs="+", metavar="LOG", help="experiment logs (.csv or .mat)")
    p.add_argument("--out-dir", required=True, metavar="DIR",
                   help="folder for one posterior netCDF per task and the merged study")
    p.add_argument("--design", default="separate-and-joint",
                   choices=("separate-and-joint", "joint"),
                   help="each log separately and all jointly (default), or only jointly")
    p.add_argument("--prior-sweep", metavar="A.toml,B.toml",
                   help="instead: all logs jointly under each prior file")
    _add_sampling(p)
    p.set_defaults(func=cmd_study)
