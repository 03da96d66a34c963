"""``identify()``: Bayesian identification of the servo parameters from experiment logs.

Pipeline (docs/model.md §3): logs -> :class:`~hydrolab.ident.likelihood.HydraulicLikelihood` (one
sum of squares per channel) -> weighted least-squares fit with batched Jacobians
(:func:`~hydrolab.ident.fit.least_squares_fit`: start, error variances, Laplace proposal
covariance) -> over-dispersed chain starts -> :func:`hydrolab.mcmc.sample` (AM/DRAM chains with
Gibbs-sampled error variances, or emcee) -> :class:`arviz.InferenceData` with provenance, saved
as netCDF.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import platform
import warnings
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path

import numpy as np

from hydrolab._checks import check_int
from hydrolab._files import read_with
from hydrolab._imports import arviz
from hydrolab._version import __version__
from hydrolab.errors import CheckpointWarning, DataError, HydrolabWarning, ParameterError
from hydrolab.ident.checks import predictive_check
from hydrolab.ident.executors import RunOptions, chain_executor
from hydrolab.ident.experiment import ObservedExperiment, check_channels
from hydrolab.ident.fit import chain_starts, least_squares_fit
from hydrolab.ident.likelihood import INITIAL_STATES, SUPPLY_MODES, HydraulicLikelihood
from hydrolab.ident.priors import TABLE2_PRINTED, PriorSet, load_priors, make_priors
from hydrolab.io.atomic import atomic_path
from hydrolab.mcmc import (
    DRAMSettings,
    EmceeSettings,
    IMHSettings,
    LaplaceInit,
    ParameterSpace,
    SumOfSquaresModel,
    sample,
    seed_sequence,
)
from hydrolab.mcmc import checkpoint as ckpt
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import THESIS_VALUES

SAMPLERS = ("imh", "dram", "am", "emcee")
#: Warm-up rows per chain when ``n_tune`` is not given: AM/DRAM (mcmcstat-style long
#: adaptation) and the independence sampler (only the adaptation of its proposal).
DEFAULT_TUNE = {"dram": 5000, "am": 5000, "emcee": 5000, "imh": 129}
INIT_FILE = "ident_init.npz"
INIT_FORMAT = 1


@dataclass(frozen=True)
class IdentConfig:
    """What to identify and how to sample it (everything but the data, priors and seed).

    Parameters
    ----------
    free : tuple of str
        Free parameters (canonical names); default the Table 2 parameters of the printed
        leakage model. Ignored when a :class:`PriorSet` is given to :func:`identify`.
    channels : tuple of str
        Observed channels, subset of ``xp, p1, p2, us``; default ``xp, p1, p2``.
    initial_state : {"estimate", "first-row"}
        ``"estimate"`` (default: also sample each experiment's ``xp, p1, p2, us`` at ``t0``;
        see :mod:`hydrolab.ident.likelihood`) or ``"first-row"`` (start each replay from the
        log's first row). The default was ``"first-row"`` until measured on the bundled
        ``data/fig2_case1.csv``: one noisy first row moved Fc 28 posterior sd away from the
        truth (110.5 ± 1.25 N against 74.81 N) with nothing warning; estimated, 75.5 ± 1.2.
    supply : {"nominal", "measured"}
        Constant supply/tank pressures from the metadata, or the logged columns.
    sampler : {"imh", "dram", "am", "emcee"}
        ``"imh"`` (default): the batched adaptive independence sampler
        (:mod:`hydrolab.mcmc.imh`), which evaluates all chains' proposals in the batch
        simulator's vector lanes and stops on convergence; ``"am"``/``"dram"``: mcmcstat
        adaptive Metropolis / DRAM chains of fixed length; ``"emcee"``: comparison backend.
        Chosen by ``benchmarks/bench_identification.py`` (12 physical + 12 initial-state
        parameters, 4 chains): imh reached max R-hat <= 1.01 and min bulk ESS >= 400 with
        10 800-14 200 likelihood evaluations (3 seeds), 65-66 ESS per 1000 evaluations on
        the worst parameter, against AM's 5.96 (262 000 evaluations for ESS 1563) and DRAM
        below AM, with its physical posterior within 3.4 Monte-Carlo standard errors of
        AM's (5 %, 50 %, 95 % quantiles).
    n_chains, n_draws, n_tune : int
        Independent chains (emcee: ignored, the ensemble has its own walkers), kept draws
        (``imh``: the cap; the run stops earlier when converged) and warm-up rows per chain
        (default :data:`DEFAULT_TUNE` of the sampler).
    adapt_interval : int
        mcmcstat ``adaptint`` of AM/DRAM.
    start_spread : float
        Chain starts ``spread`` Laplace standard deviations around the LS optimum (0: all at
        the optimum).
    n_predictive : int
        Posterior draws (thinned evenly) simulated for ``posterior_predictive`` (0: none).
    max_predictive_points : int
        Time points kept per experiment in ``posterior_predictive`` (evenly thinned).
    fit_rounds : int
        Reweighting rounds of the least-squares fit.
    options : ModelOptions
        Plant model options.
    """

    free: tuple = TABLE2_PRINTED
    channels: tuple = ("xp", "p1", "p2")
    initial_state: str = "estimate"
    supply: str = "nominal"
    sampler: str = "imh"
    n_chains: int = 4
    n_draws: int = 5000
    n_tune: int | None = None
    adapt_interval: int = 100
    start_spread: float = 2.0
    n_predictive: int = 0
    max_predictive_points: int = 1000
    fit_rounds: int = 2
    options: ModelOptions = dataclasses.field(default_factory=ModelOptions)

    def __post_init__(self):
        from hydrolab.plant.params import check_names

        set_ = object.__setattr__
        set_(self, "free", check_names(self.free))
        set_(self, "channels", check_channels(self.channels))
        if self.initial_state not in INITIAL_STATES:
            raise ParameterError(f"initial_state must be one of {INITIAL_STATES}, "
                                 f"got {self.initial_state!r}")
        if self.supply not in SUPPLY_MODES:
            raise ParameterError(f"supply must be one of {SUPPLY_MODES}, got {self.supply!r}")
        if self.sampler not in SAMPLERS:
            raise ParameterError(f"sampler must be one of {SAMPLERS}, got {self.sampler!r}")
        check_int("n_chains", self.n_chains, minimum=1)
        check_int("n_draws", self.n_draws, minimum=1)
        if self.n_tune is not None:
            check_int("n_tune", self.n_tune, minimum=0)
        check_int("adapt_interval", self.adapt_interval, minimum=1)
        check_int("n_predictive", self.n_predictive, minimum=0)
        check_int("max_predictive_points", self.max_predictive_points, minimum=2)
        check_int("fit_rounds", self.fit_rounds, minimum=1)
        if not (isinstance(self.start_spread, (int, float)) and math.isfinite(self.start_spread)
                and self.start_spread >= 0):
            raise ParameterError(f"start_spread must be >= 0, got {self.start_spread!r}")
        if not isinstance(self.options, ModelOptions):
            raise ParameterError("options must be a ModelOptions")

    @property
    def tune_rows(self) -> int:
        """``n_tune``, or the sampler's default when it is None."""
        return DEFAULT_TUNE[self.sampler] if self.n_tune is None else int(self.n_tune)

    def to_dict(self) -> dict:
        """JSON-ready dict."""
        d = dataclasses.asdict(self)
        d["free"] = list(self.free)
        d["channels"] = list(self.channels)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> IdentConfig:
        """Inverse of :meth:`to_dict`."""
        d = dict(d)
        d["options"] = ModelOptions(**d.get("options", {}))
        d["free"] = tuple(d.get("free", TABLE2_PRINTED))
        d["channels"] = tuple(d.get("channels", ("xp", "p1", "p2")))
        return cls(**d)


def versions() -> dict:
    """Versions of hydrolab and the numerical stack (provenance)."""
    out = {"hydrolab": __version__, "python": platform.python_version()}
    for pkg in ("numpy", "scipy", "numba", "arviz", "emcee", "xarray", "netCDF4"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = "absent"
    return out


def prepare_experiments(logs) -> tuple:
    """:class:`ObservedExperiment` (all four channels) for each log (paths or
    ExperimentLogs); labels made unique."""
    if isinstance(logs, (str, os.PathLike, ObservedExperiment)) or hasattr(logs, "meta"):
        logs = [logs]
    logs = list(logs)
    if not logs:
        raise ParameterError("at least one experiment log is needed")
    exps = [lg if isinstance(lg, ObservedExperiment) else
            ObservedExperiment.from_log(lg) for lg in logs]
    labels = [e.label for e in exps]
    if len(set(labels)) != len(labels):
        exps = [dataclasses.replace(e, label=f"{e.label}#{i}") for i, e in enumerate(exps)]
    return tuple(exps)


def build_space(lik: HydraulicLikelihood, start=None) -> ParameterSpace:
    """The sampler's :class:`ParameterSpace`: priors of the free parameters and, with an
    estimated initial state, uniform priors of width :data:`X0_HALF_WIDTH` around the first
    rows (``scale`` transform with that width)."""
    pr = lik.priors
    x0 = np.array(pr.start, dtype=float)
    lo = np.array(pr.lower, dtype=float)
    hi = np.array(pr.upper, dtype=float)
    mu = np.array(pr.mean, dtype=float)
    sd = np.array(pr.sd, dtype=float)
    tr = list(pr.transform)
    # the scale is fixed by the priors' start, not by ``start``: internal coordinates (and so
    # a covariance expressed in them) do not depend on where a chain starts
    scale = list(np.where(x0 == 0, 1.0, np.abs(x0)))
    if lik.estimate_x0:
        s0, l0, h0 = lik.x0_bounds()
        x0 = np.concatenate([x0, s0])
        lo = np.concatenate([lo, l0])
        hi = np.concatenate([hi, h0])
        mu = np.concatenate([mu, np.zeros(s0.size)])
        sd = np.concatenate([sd, np.full(s0.size, np.inf)])
        tr += ["scale"] * s0.size
        scale += list(0.5 * (h0 - l0))
    if start is not None:
        x0 = np.asarray(start, dtype=float)
    return ParameterSpace(names=lik.names, x0=x0, lower=lo, upper=hi, transform=tuple(tr),
                          scale=np.array(scale), prior_mean=mu, prior_sd=sd)


def _inside(space: ParameterSpace, theta):
    """Nudge ``theta`` strictly inside the bounds (a fit may end on a bound)."""
    u = space.to_internal(theta)
    span = np.where(np.isfinite(space.u_upper - space.u_lower),
                    space.u_upper - space.u_lower, 1.0)
    eps = 1e-9 * span
    u = np.clip(u, space.u_lower + eps, space.u_upper - eps)
    return space.to_natural(u)


# ----------------------------------------------------------------------- init file
def _init_description(lik, cfg, root):
    """What a checkpoint must match to be resumed (file paths excluded: data by sha256)."""
    like = lik.describe()
    for e in like["experiments"]:
        e.pop("source", None)
    return json.loads(json.dumps({
        "format": INIT_FORMAT, "likelihood": like, "config": cfg.to_dict(),
        "seed_entropy": str(root.entropy), "spawn_key": list(root.spawn_key)}))


def _save_init(directory, desc, lap, starts, start_evals):
    path = Path(directory) / INIT_FILE
    meta = dict(desc, n_evals=int(lap.n_evals), success=bool(lap.success), message=lap.message,
                start_evals=int(start_evals))
    with atomic_path(path, suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps(meta)), theta=lap.theta, cov=lap.cov,
                     cov_natural=lap.cov_natural, sigma2=lap.sigma2, starts=starts)
            fh.flush()
            os.fsync(fh.fileno())


def _load_init(directory, desc):
    """The stored initialisation, None if there is none; a damaged file is moved aside (and
    reported) so that the deterministic initialisation is computed again."""
    path = Path(directory) / INIT_FILE
    if not path.exists():
        return None
    what = "identification checkpoint"
    try:
        arrays = ckpt.read_npz(path, what)
        meta = json.loads(str(arrays["meta"][()]))
        stored = {k: meta.get(k) for k in desc}
    except (DataError, KeyError, ValueError, TypeError, AttributeError, IndexError) as exc:
        return _set_aside(path, exc, what)
    if stored != desc:
        diff = sorted(k for k in desc if stored.get(k) != desc[k])
        raise ParameterError(f"checkpoint directory {str(directory)!r} holds an identification "
                             f"of other data or settings (differs in: {', '.join(diff)}); use "
                             "another directory or the same inputs")
    try:
        theta = np.asarray(arrays["theta"], dtype=float)
        d = theta.shape[0]
        shapes = {"theta": (d,), "cov": (d, d), "cov_natural": (d, d)}
        for key, shape in shapes.items():
            if arrays[key].shape != shape or not np.all(np.isfinite(arrays[key])):
                raise ValueError(f"{key} has shape {arrays[key].shape}, expected {shape}")
        if arrays["starts"].ndim != 2 or arrays["starts"].shape[1] != d:
            raise ValueError(f"starts has shape {arrays['starts'].shape}")
        lap = LaplaceInit(theta=theta, cov=arrays["cov"], cov_natural=arrays["cov_natural"],
                          sigma2=arrays["sigma2"], n_evals=int(meta["n_evals"]),
                          success=bool(meta["success"]), message=str(meta["message"]))
        return lap, arrays["starts"], int(meta["start_evals"]), meta
    except (KeyError, ValueError, TypeError, IndexError) as exc:
        return _set_aside(path, exc, what)


def _set_aside(path, exc, what):
    problem = str(exc) if isinstance(exc, DataError) else f"{path}: damaged {what} ({exc})"
    aside = path.with_name(path.name + ".damaged")
    os.replace(path, aside)
    warnings.warn(f"{problem} (moved aside to {aside}); computing the initialisation again "
                  "(deterministic: the same starts)", CheckpointWarning, stacklevel=3)
    return None


def _stored_entropy(directory):
    path = Path(directory) / INIT_FILE
    if not path.exists():
        return None
    try:
        meta = json.loads(str(ckpt.read_npz(path, "identification checkpoint")["meta"][()]))
        return int(meta["seed_entropy"])
    except (DataError, KeyError, ValueError, TypeError, IndexError) as exc:
        raise DataError(f"cannot resume without a seed: the run's seed is stored in {path}, "
                        f"which is damaged ({exc}); pass the original seed (--seed)") from None


# ------------------------------------------------------------------------ identify
def identify(logs, config: IdentConfig | None = None, *, priors=None, base=None, seed=None,
             settings: DRAMSettings | IMHSettings | EmceeSettings | None = None,
             run: RunOptions | None = None, out=None):
    """Identify the servo parameters from experiment logs; return the posterior.

    Steps: priors (:func:`resolve_priors`) -> likelihood and parameter space -> seeds and the
    initialisation (least-squares fit and chain starts, :func:`_initialise`, reused on resume)
    -> the sampler (:func:`_run_sampler`) -> provenance, convergence verdict and
    posterior-predictive check (:func:`_provenance`) -> InferenceData
    (:func:`to_inference_data`).

    Parameters
    ----------
    logs : path, ExperimentLog or ObservedExperiment, or a sequence of them
        The experiments; each brings its own mass, supply and tank pressure (metadata) and
        initial state (first row).
    config : IdentConfig, optional
        What to identify and how to sample it (free parameters, channels, initial state,
        supply, sampler, chain counts, ...); default ``IdentConfig()``. Variants:
        ``IdentConfig(free="cs,zeta,wn", n_chains=2)`` or ``dataclasses.replace(config, ...)``.
    priors : PriorSet or path of a TOML prior file, optional
        Default: uniform :func:`~hydrolab.plant.params.default_bounds` around ``base`` for
        ``config.free``. A PriorSet (or the file's ``free`` list) decides the free parameters
        (``config.free`` is then replaced by them; a file without a ``free`` list uses
        ``config.free``). To restrict a prior file to other names, pass
        ``load_priors(path, free=...)``.
    base : ServoParams, optional
        Values of the fixed parameters (default Table 2).
    seed : None, int or SeedSequence
        Seeds the chain starts, the chains (``SeedSequence.spawn``) and the predictive noise.
        The same seed gives the same draws, bit for bit, with any number of workers and
        across a kill and ``resume``.
    settings : DRAMSettings, IMHSettings or EmceeSettings, optional
        Settings of ``config.sampler`` (the type must match it). Default: mcmcstat's AM/DRAM
        settings with ``config.adapt_interval``, ``IMHSettings()`` (convergence targets,
        lanes, proposal tails) or ``EmceeSettings()``.
    run : RunOptions, optional
        Where and how the run executes: checkpoints and resume, worker processes, an
        executor or Dask scheduler, progress bars (see :class:`RunOptions`; none of it
        changes the draws).
    out : path, optional
        Write the InferenceData as netCDF there (atomically).

    Returns
    -------
    arviz.InferenceData
        ``posterior``: one variable per free parameter (canonical names, SI units), the
        initial-state parameters ``x0_<state>[e]`` when estimated, and ``sigma2[channel]``;
        ``sample_stats``: ``lp``, ``accepted``, ``dr_stage``, ``n_evals``, ``ss``;
        ``warmup_*`` groups; ``observed_data`` (``<channel>[e]`` over ``t[e]``);
        ``constant_data`` (``u[e]``); ``posterior_predictive`` when
        ``config.n_predictive > 0`` (``<channel>[e]`` with noise, ``<channel>_model[e]``
        without, on a thinned time base ``tp[e]``). ``posterior.attrs["ident"]`` is the
        provenance (JSON): data files and sha256, seeds, versions, config, priors, sampler
        settings, LS fit, evaluation and divergence counts.

    Raises
    ------
    ParameterError
        For invalid arguments (unknown names, bad bounds or priors, a checkpoint of another
        run, a start at which the simulation diverges).
    DataError
        For unreadable or invalid logs or prior files.

    References
    ----------
    H. Haario, M. Laine, A. Mira, E. Saksman (2006), DRAM, Statistics and Computing 16.
    M. Laine, mcmcstat ``mcmcrun.m``.
    A. Vehtari et al. (2021), rank-normalised R-hat, Bayesian Analysis 16(2).
    """
    cfg = IdentConfig() if config is None else config
    if not isinstance(cfg, IdentConfig):
        raise ParameterError(f"config must be an IdentConfig, got {type(cfg).__name__}")
    run = RunOptions() if run is None else run
    if not isinstance(run, RunOptions):
        raise ParameterError(f"run must be a RunOptions, got {type(run).__name__}")
    settings = sampler_settings(cfg, settings)
    pset, cfg = resolve_priors(priors, cfg, base)
    exps = prepare_experiments(logs)
    lik = HydraulicLikelihood(exps, pset, cfg.channels, initial_state=cfg.initial_state,
                              supply=cfg.supply, options=cfg.options)
    # -- seeds and the initialisation (LS fit, starts), reused on resume
    has_ck = _check_checkpoint_dir(run)
    if seed is None and run.resume and has_ck:
        seed = _stored_entropy(run.checkpoint_dir)
    root = seed_sequence(seed)
    ss_sampler, ss_starts, ss_pred = root.spawn(3)
    lap, starts, start_evals = _initialise(lik, cfg, root, ss_starts, run, has_ck)
    space = build_space(lik, start=lap.theta)
    model = SumOfSquaresModel(ss=lik, n_obs=lik.n_obs, sigma2=tuple(lap.sigma2),
                              update_sigma=True, channel_names=cfg.channels,
                              ss_batch=lik.ss_batch if cfg.sampler == "imh" else None)
    result, chain_stats = _run_sampler(model, space, cfg, settings, lap, starts, ss_sampler,
                                       run)
    result = dataclasses.replace(result, init_evals=int(result.init_evals + lap.n_evals
                                                        + start_evals))
    prov = _provenance(result, lik, exps, cfg, settings, lap, starts, start_evals,
                       chain_stats, seed=seed, entropy=root.entropy,
                       resumed=bool(run.resume and has_ck))
    if not prov["predictive_check"]["ok"]:
        warnings.warn(prov["predictive_check"]["message"], ModelMisfitWarning, stacklevel=2)
    idata = to_inference_data(result, lik, prov, pred_seed=ss_pred,
                              n_predictive=cfg.n_predictive,
                              max_points=cfg.max_predictive_points)
    idata.posterior.attrs["model_options"] = cfg.options.to_json()  # as logs record them
    if out is not None:
        save(idata, out)
    return idata


#: The settings class of each sampler (:func:`sampler_settings`).
SETTINGS_TYPES = {"dram": DRAMSettings, "am": DRAMSettings, "imh": IMHSettings,
                  "emcee": EmceeSettings}


def sampler_settings(cfg: IdentConfig, settings=None):
    """``settings`` checked against ``cfg.sampler``, or that sampler's defaults (AM/DRAM:
    mcmcstat's with ``cfg.adapt_interval``)."""
    kind = SETTINGS_TYPES[cfg.sampler]
    if settings is None:
        if kind is DRAMSettings:
            return DRAMSettings(method=cfg.sampler, adapt_interval=cfg.adapt_interval)
        return kind()
    if not isinstance(settings, kind):
        raise ParameterError(f"sampler {cfg.sampler!r} takes settings of type {kind.__name__}, "
                             f"got {type(settings).__name__}")
    return settings


def resolve_priors(priors, cfg: IdentConfig, base=None) -> tuple[PriorSet, IdentConfig]:
    """The :class:`PriorSet` of a run and ``cfg`` with ``free`` set to its names.

    ``priors``: a PriorSet (used as given), a TOML path (read with ``config.free`` as the
    default free list) or None (:func:`make_priors` of ``cfg.free`` around ``base``).
    """
    if isinstance(priors, PriorSet):
        pset = priors
    elif priors is not None:
        pset = load_priors(priors, default_free=cfg.free, base=base)
    else:
        pset = make_priors(cfg.free, base=base)
    return pset, dataclasses.replace(cfg, free=tuple(pset.names))


def _check_checkpoint_dir(run: RunOptions) -> bool:
    """Whether ``run.checkpoint_dir`` holds an initialisation; a directory holding a run is
    refused unless resuming."""
    d = run.checkpoint_dir
    if d is None:
        return False
    has_ck = (Path(d) / INIT_FILE).exists()
    if not run.resume and (has_ck or (Path(d) / "run.npz").exists()):
        raise ParameterError(f"checkpoint directory {str(d)!r} already holds a run; pass "
                             "resume=True (--resume) to continue it or use another directory")
    return has_ck


def _initialise(lik, cfg: IdentConfig, root, ss_starts, run: RunOptions, has_ck: bool):
    """Least-squares fit (nudged inside the bounds) and over-dispersed chain starts, or the
    ones stored in the checkpoint directory when resuming; ``(lap, starts, start_evals)``."""
    desc = _init_description(lik, cfg, root)
    loaded = _load_init(run.checkpoint_dir, desc) if (run.resume and has_ck) else None
    if loaded is not None:
        lap, starts, start_evals, _ = loaded
        return lap, starts, start_evals
    space0 = build_space(lik)
    lap = least_squares_fit(lik, space0, rounds=cfg.fit_rounds)
    theta_hat = _inside(space0, lap.theta)
    lap = dataclasses.replace(lap, theta=theta_hat)
    space_hat = build_space(lik, start=theta_hat)
    n_st = 1 if cfg.sampler == "emcee" else cfg.n_chains
    starts, start_evals = chain_starts(lik, space_hat, lap, n_st, ss_starts,
                                       spread=cfg.start_spread)
    if run.checkpoint_dir is not None:
        _save_init(run.checkpoint_dir, desc, lap, starts, start_evals)
    return lap, starts, start_evals


def _run_sampler(model, space, cfg: IdentConfig, settings, lap, starts, seed,
                 run: RunOptions):
    """:func:`hydrolab.mcmc.sample` with ``cfg``'s sampler; ``(result, chain_stats)``
    (per-chain likelihood counters, None for emcee)."""
    common = dict(sampler=cfg.sampler, n_draws=cfg.n_draws, n_tune=cfg.tune_rows, seed=seed,
                  settings=settings, init_cov=lap)
    if cfg.sampler == "emcee":
        return sample(model, space, run=run.for_sampler(None), **common), None
    # imh: one task, every chain's proposals in the batch simulator's lanes and threads of
    # one process (or of one Dask worker); AM/DRAM: one task per chain
    with chain_executor(run, cfg.n_chains, local_pool=cfg.sampler != "imh") as counting:
        result = sample(model, space, n_chains=cfg.n_chains, initial_points=starts,
                        run=run.for_sampler(counting), **common)
        return result, counting.chain_stats()


def _provenance(result, lik, exps, cfg: IdentConfig, settings, lap, starts, start_evals,
                chain_stats, *, seed, entropy, resumed: bool) -> dict:
    """The ``ident`` attribute of the posterior (JSON-ready), with the convergence verdict
    and the posterior-predictive check."""
    prov = {
        "format": 1, "config": cfg.to_dict(), "likelihood": lik.describe(),
        "experiments": [e.describe() for e in exps],
        "seed": None if seed is None else str(seed) if not isinstance(
            seed, np.random.SeedSequence) else str(seed.entropy),
        "seed_entropy": str(entropy),
        "versions": versions(),
        "sampler_settings": settings.to_dict(),
        "fit": {"theta": [float(v) for v in lap.theta], "sigma2": [float(v) for v in
                                                                   lap.sigma2],
                "n_evals": int(lap.n_evals), "success": bool(lap.success),
                "message": lap.message, "start_evals": int(start_evals)},
        "starts": np.asarray(starts).tolist(),
        "chain_counts": chain_stats,
        "n_diverged": (None if chain_stats is None or any(c is None for c in chain_stats)
                       else int(sum(c["n_diverged"] for c in chain_stats))),
        "resumed": resumed,
        "truth": [e.truth for e in exps],
        "true_x0": [e.true_x0 for e in exps],
    }
    targets = settings if isinstance(settings, IMHSettings) else IMHSettings()
    prov["convergence"] = convergence(result, targets)
    prov["predictive_check"] = _check(result, lik)
    return prov


def convergence(result, targets: IMHSettings) -> dict:
    """Convergence verdict of a run over every sampled parameter (free and initial-state):
    max rank-normalised R-hat and min bulk ESS against ``targets.rhat_target`` /
    ``ess_target``. For ``imh`` the sampler's own stopping verdict and message."""
    from hydrolab.mcmc.diagnostics import diagnostics

    mr, me, _, _ = diagnostics(result.posterior)
    ok = bool(mr <= targets.rhat_target and me >= targets.ess_target)
    if result.sampler == "imh":
        ok = bool(result.success and ok)
        msg = result.message
    else:
        msg = (f"{'converged' if ok else 'NOT CONVERGED'}: {result.n_draws} draws per chain "
               f"(fixed length), max R-hat {mr:.4f} (target <= {targets.rhat_target}), "
               f"min bulk ESS {me:.0f} (target >= {targets.ess_target:g})")
    return {"converged": ok, "max_rhat": mr, "min_ess_bulk": me,
            "rhat_target": targets.rhat_target, "ess_target": targets.ess_target,
            "message": msg}


class ModelMisfitWarning(HydrolabWarning):
    """The posterior-predictive check found systematic residuals (see
    :mod:`hydrolab.ident.checks`)."""


def _check(result, lik: HydraulicLikelihood) -> dict:
    """Posterior-predictive check at the posterior median (parameters) and the posterior mean
    (error variances); one likelihood evaluation, not counted in the sampler's totals."""
    post = result.posterior
    theta = np.median(post.reshape(-1, post.shape[-1]), axis=0)
    s2 = result.sigma2[:, result.n_tune:].reshape(-1, result.sigma2.shape[-1]).mean(axis=0)
    return predictive_check(lik, theta, s2)


def to_inference_data(result, lik: HydraulicLikelihood, provenance: dict, *, pred_seed=None,
                      n_predictive=0, max_points=1000):
    """Assemble the InferenceData of an identification (see :func:`identify`)."""
    az = arviz()
    idata = result.to_inference_data(warmup=True)
    obs, obs_dims, obs_coords = {}, {}, {}
    const, const_dims = {}, {}
    for e, ex in enumerate(lik.experiments):
        tname = f"t[{e}]"
        obs_coords[tname] = ex.t
        for c in lik.channels:
            obs[f"{c}[{e}]"] = ex.observed[c]
            obs_dims[f"{c}[{e}]"] = [tname]
        const[f"u[{e}]"] = ex.u
        const_dims[f"u[{e}]"] = [tname]
    extra = az.from_dict(observed_data=obs, constant_data=const, coords=obs_coords,
                         dims={**obs_dims, **const_dims})
    idata.extend(extra)
    if n_predictive:
        pp = posterior_predictive(result, lik, n_draws=n_predictive, seed=pred_seed,
                                  max_points=max_points)
        idata.extend(pp)
    idata.posterior.attrs["ident"] = json.dumps(provenance)
    idata.posterior.attrs["thesis_values"] = json.dumps(
        {n: THESIS_VALUES[n] for n in lik.priors.names})
    return idata


def posterior_predictive(result, lik: HydraulicLikelihood, *, n_draws=100, seed=None,
                         max_points=1000):
    """Posterior-predictive simulations of every experiment (batched).

    ``n_draws`` kept draws, spread evenly over chains and iterations, are simulated with
    :meth:`HydraulicLikelihood.simulate_batch`; ``<channel>_model[e]`` is the model output,
    ``<channel>[e]`` adds ``N(0, sigma2_c)`` noise with the draw's error variance (seeded).
    Time is thinned to at most ``max_points`` per experiment (coordinate ``tp[e]``).

    Returns
    -------
    arviz.InferenceData with one group ``posterior_predictive`` (chain = 1, draw = n_draws)
    """
    az = arviz()
    rng = np.random.Generator(np.random.PCG64(seed_sequence(seed)))
    post = result.posterior
    n_chains, n_kept, d = post.shape
    total = n_chains * n_kept
    k = min(int(n_draws), total)
    idx = np.linspace(0, total - 1, k).round().astype(int)
    flat = post.reshape(-1, d)[idx]
    s2 = result.sigma2[:, result.n_tune:].reshape(total, -1)[idx]
    states, ok = lik.simulate_batch(flat)
    pp, dims, coords = {}, {}, {}
    for e, (ex, st) in enumerate(zip(lik.experiments, states, strict=True)):
        stride = max(1, math.ceil(ex.n / max_points))
        sl = slice(0, None, stride)
        tname = f"tp[{e}]"
        coords[tname] = ex.t[sl]
        for c, ch in enumerate(lik.channels):
            from hydrolab.plant.model import STATE_NAMES

            y = st[:, sl, STATE_NAMES.index(ch)].copy()
            y[~ok] = np.nan
            noisy = y + np.sqrt(s2[:, c])[:, None] * rng.standard_normal(y.shape)
            pp[f"{ch}_model[{e}]"] = y[None]
            pp[f"{ch}[{e}]"] = noisy[None]
            dims[f"{ch}_model[{e}]"] = [tname]
            dims[f"{ch}[{e}]"] = [tname]
    return az.from_dict(posterior_predictive=pp, coords=coords, dims=dims)


def save(idata, path) -> None:
    """Write an identification InferenceData as netCDF, atomically."""
    with atomic_path(path, suffix=".nc") as tmp:
        idata.to_netcdf(str(tmp))


def load(path):
    """Read an identification netCDF written by :func:`identify`/:func:`save`.

    Raises
    ------
    DataError
        If the file is missing or not a hydrolab identification posterior.
    """
    az = arviz()
    path = Path(path)
    if not path.is_file():
        raise DataError("posterior file not found", path=path)
    idata = read_with(lambda: az.from_netcdf(str(path)), path,
                      "netCDF posterior (expected a hydrolab identification posterior)")
    problem = _posterior_problem(idata)
    if problem:
        raise DataError(f"not a hydrolab posterior: {problem}", path=path)
    return idata


def _posterior_problem(idata) -> str | None:
    """What keeps ``idata`` from being a posterior :func:`identify` wrote, or None."""
    if not hasattr(idata, "posterior"):
        return "no posterior group"
    attrs = idata.posterior.attrs
    if "names" not in attrs:
        return "no 'names' attribute in the posterior group"
    try:
        names = json.loads(attrs["names"])
        ident = json.loads(attrs.get("ident", "{}"))
        elapsed = json.loads(attrs.get("elapsed_s", "[0]"))
        int(attrs.get("total_evals", 1))
    except (TypeError, ValueError) as exc:
        return f"unreadable attributes ({exc})"
    if not (isinstance(names, list) and names and all(isinstance(n, str) for n in names)):
        return "the 'names' attribute is not a list of parameter names"
    if not isinstance(ident, dict) or not isinstance(elapsed, list) or not elapsed:
        return "unreadable 'ident' or 'elapsed_s' attribute"
    for n in names:
        if n not in idata.posterior or idata.posterior[n].dims[:2] != ("chain", "draw"):
            return f"parameter {n!r} is not a (chain, draw) variable of the posterior"
    if "sigma2" in idata.posterior and "channel" not in idata.posterior["sigma2"].dims:
        return "sigma2 has no channel dimension"
    if not hasattr(idata, "sample_stats"):
        return "no sample_stats group"
    return None
