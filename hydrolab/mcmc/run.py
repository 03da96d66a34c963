"""``sample()``: independent AM/DRAM chains, in parallel, checkpointed and resumable."""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import multiprocessing
import os
import pickle
import time
import warnings
from dataclasses import dataclass

import numpy as np

from hydrolab._checks import check_int
from hydrolab._json import as_read_back
from hydrolab.errors import CheckpointWarning, DataError, ParameterError
from hydrolab.mcmc import checkpoint as ckpt
from hydrolab.mcmc.chain import BLOCK_ROWS, advance, initial_state
from hydrolab.mcmc.initial_cov import resolve_initial_cov
from hydrolab.mcmc.models import SumOfSquaresModel
from hydrolab.mcmc.posterior import Posterior
from hydrolab.mcmc.result import MCMCResult
from hydrolab.mcmc.settings import METHODS, DRAMSettings, EmceeSettings, IMHSettings
from hydrolab.mcmc.space import ParameterSpace

SAMPLERS = (*METHODS, "emcee", "imh")


def seed_sequence(seed) -> np.random.SeedSequence:
    """A :class:`numpy.random.SeedSequence` from ``None``, an int, a SeedSequence or a Generator.

    A Generator contributes one 63-bit integer drawn from it (so the call advances it).
    """
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if seed is None:
        return np.random.SeedSequence()
    if isinstance(seed, np.random.Generator):
        return np.random.SeedSequence(int(seed.integers(0, 2**63)))
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool) and seed >= 0:
        return np.random.SeedSequence(int(seed))
    raise ParameterError(f"seed must be None, a non-negative int, a SeedSequence or a Generator, "
                         f"got {seed!r}")


def _model_description(model) -> dict:
    if isinstance(model, SumOfSquaresModel):
        return {"kind": "sum_of_squares", "n_obs": list(model.n_obs),
                "sigma2": list(model.sigma2), "update_sigma": model.update_sigma,
                "n0": list(model.n0), "s20": list(model.s20),
                "channel_names": list(model.channel_names)}
    return {"kind": "log_density"}


@dataclass(frozen=True, eq=False)
class ChainTask:
    """Everything one worker needs to run (or resume) one chain; picklable."""

    model: object
    space: ParameterSpace
    settings: DRAMSettings
    n_total: int
    index: int
    seed: np.random.SeedSequence
    r0: np.ndarray
    init_weight: int
    fingerprint: dict
    checkpoint_dir: str | None
    checkpoint_interval: float
    resume: bool
    progress: bool


def run_chain(task: ChainTask) -> dict:
    """Run one chain to the end (resuming from its checkpoint if asked); module level so that
    process pools can call it. Returns plain arrays (internal coordinates mapped to natural)."""
    post = Posterior(task.model, task.space)
    settings = task.settings
    t0 = time.perf_counter()
    path = None if task.checkpoint_dir is None else ckpt.chain_path(task.checkpoint_dir, task.index)
    st = None
    if path is not None and task.resume:
        st = ckpt.load_chain(path, task.fingerprint, settings.n_try, post.n_channels)
    if st is None:
        rng = np.random.Generator(np.random.PCG64(task.seed))
        st = initial_state(post, settings, task.r0, task.n_total, rng, task.init_weight)
    bar = None
    if task.progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=task.n_total, initial=st.i, desc=f"chain {task.index}",
                   position=task.index, leave=True, mininterval=0.5)
    last = [time.monotonic()]

    def callback(state, n_new):
        if bar is not None:
            bar.update(n_new)
        if path is not None:
            now = time.monotonic()
            if state.done or now - last[0] >= task.checkpoint_interval:
                ckpt.save_chain(path, state, task.fingerprint)
                last[0] = now

    try:
        if not st.done:
            advance(st, post, settings, callback)
    finally:
        if bar is not None:
            bar.close()
    return {
        "draws": task.space.to_natural(st.chain), "lp": st.lp_chain.copy(),
        "stage": st.stage.copy(), "evals": st.evals.copy(),
        "sigma2": st.s2_chain.copy(), "ss": st.ss_chain.copy(),
        "n_accept": st.n_accept.copy(), "n_evals": st.n_evals,
        "cov": st.R.T @ st.R, "elapsed": time.perf_counter() - t0,
    }


def _cholesky(cov, d):
    cov = np.asarray(cov, dtype=float)
    if cov.shape != (d, d) or not np.all(np.isfinite(cov)):
        raise ParameterError(f"the initial proposal covariance must be a finite ({d}, {d}) "
                             f"matrix, got shape {cov.shape}")
    try:
        return np.ascontiguousarray(np.linalg.cholesky(0.5 * (cov + cov.T)).T)
    except np.linalg.LinAlgError:
        raise ParameterError("the initial proposal covariance is not positive definite") from None


def _check_picklable(model):
    try:
        pickle.dumps(model)
    except Exception as exc:
        raise ParameterError(
            "chains run in worker processes, so the model's function must be picklable by "
            "reference (a module-level function or an instance of a module-level class, not a "
            f"lambda or closure); pass workers=1 to run in this process ({exc})"
        ) from exc


def sample(model, space: ParameterSpace, *, sampler: str = "dram", n_draws: int = 5000,
           n_tune: int = 5000, n_chains: int = 4, seed=None, settings: DRAMSettings | None = None,
           init_cov=None, residuals=None, initial_points=None, workers: int | None = None,
           executor: cf.Executor | None = None, checkpoint_dir=None,
           checkpoint_interval: float = 30.0, resume: bool = False, progress: bool = True,
           emcee_settings: EmceeSettings | None = None,
           imh_settings: IMHSettings | None = None) -> MCMCResult:
    """Sample a posterior with independent AM/DRAM chains (or the emcee comparison backend).

    Parameters
    ----------
    model : LogDensityModel or SumOfSquaresModel
        The target. With ``n_chains > 1`` and more than one worker its callable is sent to
        worker processes and must be picklable by reference (module-level function or
        module-level class instance).
    space : ParameterSpace
        Names, start, bounds, Gaussian priors and transforms.
    sampler : {"dram", "am", "dr", "mh", "emcee", "imh"}
        Algorithm; overrides ``settings.method``. ``"imh"``: the batched adaptive
        independence sampler (:mod:`hydrolab.mcmc.imh`; sum-of-squares models with a
        Laplace ``init_cov``), which stops on convergence with ``n_draws`` as the cap.
    n_draws, n_tune : int
        Kept rows and warm-up rows per chain (the start is warm-up row 0). AM/DRAM adapt over
        the whole run unless ``settings.adapt_end`` says otherwise (mcmcstat default).
    n_chains : int
        Independent chains, seeded by ``SeedSequence(seed).spawn(n_chains)``.
    seed : None, int, SeedSequence or Generator
        Same seed, same draws (bit for bit), whatever the number of workers or interruptions.
    settings : DRAMSettings, optional
        Defaults are mcmcstat's.
    init_cov : None, "diag", "laplace", LaplaceInit or array_like
        Initial proposal covariance. ``None``: a Laplace fit when ``residuals`` is given, else
        mcmcstat's 5 % diagonal. ``"laplace"`` without residuals: Laplace approximation of the
        log-posterior (:func:`~hydrolab.mcmc.initial_cov.laplace_from_log_density`). An array
        is a natural-scale covariance (or variances), linearised at ``x0``. The model calls of
        a Laplace fit (and the start checks made before the chains run) are counted in
        :attr:`MCMCResult.init_evals`.
    residuals : callable, optional
        ``residuals(theta)`` for the least-squares Laplace initialisation.
    initial_points : array_like (n_chains, d), optional
        Natural-scale start of each chain; default ``space.x0`` for all.
    workers : int, optional
        Processes for the chains (default ``min(n_chains, os.cpu_count())``); 1 runs them one
        after another in this process. Worker processes are *spawned*, so a script calling
        ``sample`` with workers must guard its top level with ``if __name__ == "__main__":``.
    executor : concurrent.futures.Executor, optional
        Run the chains on this executor instead (e.g. ``dask.distributed.Client(...)
        .get_executor()``); it is not shut down.
    checkpoint_dir : path, optional
        Directory for checkpoints of the whole sampler state, written atomically at block
        boundaries at most every ``checkpoint_interval`` seconds and at the end.
    checkpoint_interval : float, default 30
        Seconds between checkpoints of a chain (0: at every block boundary).
    resume : bool
        Continue from ``checkpoint_dir``; the result equals an uninterrupted run bit for bit.
        Without a checkpoint there, start afresh. A damaged chain checkpoint is replaced by its
        previous generation or the chain restarts from its seed, and a damaged ``run.npz`` is
        recomputed (see :func:`~hydrolab.mcmc.checkpoint.repair_chain`); each repair is issued
        as a :class:`~hydrolab.errors.CheckpointWarning` naming the chain and the file, and
        listed in ``result.info["checkpoint_repairs"]``.
    progress : bool
        One tqdm bar per chain.
    emcee_settings : EmceeSettings, optional
        For ``sampler="emcee"``.
    imh_settings : IMHSettings, optional
        For ``sampler="imh"``.

    Returns
    -------
    MCMCResult

    Raises
    ------
    ParameterError
        On invalid arguments, an unusable start (non-finite log-density, wrong SS shape),
        an unpicklable model with worker processes, or a checkpoint directory holding another
        run (or, without ``resume``, any run).
    DataError
        On resume without a seed when ``run.npz``, which stores it, is damaged.

    References
    ----------
    H. Haario, E. Saksman, J. Tamminen (2001), Bernoulli 7(2), 223-242.
    H. Haario, M. Laine, A. Mira, E. Saksman (2006), Statistics and Computing 16, 339-354.
    M. Laine, mcmcstat, ``mcmcrun.m``.
    """
    if sampler not in SAMPLERS:
        raise ParameterError(f"sampler must be one of {SAMPLERS}, got {sampler!r}")
    for name, value, minimum in (("n_draws", n_draws, 1), ("n_tune", n_tune, 0),
                                 ("n_chains", n_chains, 1)):
        check_int(name, value, minimum=minimum)
    check_int("workers", workers, minimum=1, optional=True)
    if checkpoint_interval < 0:  # may be inf (never between blocks)
        raise ParameterError(f"checkpoint_interval must be >= 0, got {checkpoint_interval!r}")
    post = Posterior(model, space)
    d = space.dim
    n_total = int(n_tune) + int(n_draws)
    starts = None
    if initial_points is not None:
        starts = np.asarray(initial_points, dtype=float)
        if starts.shape != (n_chains, d):
            raise ParameterError(f"initial_points must have shape ({n_chains}, {d}), "
                                 f"got {starts.shape}")
    if sampler == "emcee":
        from hydrolab.mcmc.emcee_backend import sample_emcee

        return sample_emcee(post, n_draws=n_draws, n_tune=n_tune, seed=seed_sequence(seed),
                            settings=emcee_settings or EmceeSettings(), init_cov=init_cov,
                            residuals=residuals, progress=progress)
    if sampler == "imh":
        return _sample_imh(model, space, post, n_draws=int(n_draws), n_tune=int(n_tune),
                           n_chains=int(n_chains), seed=seed, settings=imh_settings,
                           init_cov=init_cov, residuals=residuals, starts=starts,
                           executor=executor, checkpoint_dir=checkpoint_dir,
                           checkpoint_interval=checkpoint_interval, resume=resume,
                           progress=progress)
    if settings is None:
        settings = DRAMSettings(method=sampler)
    elif not isinstance(settings, DRAMSettings):
        raise ParameterError(f"settings must be a DRAMSettings, got {type(settings).__name__}")
    elif settings.method != sampler:
        raise ParameterError(f"sampler={sampler!r} disagrees with settings.method="
                             f"{settings.method!r}; pass the same method to both")
    spaces = [space if starts is None else dataclasses.replace(space, x0=starts[k])
              for k in range(n_chains)]
    for sp in spaces[1:] if starts is not None else []:
        Posterior(model, sp).check_start(sp.u0)  # counted below as initialisation calls
    if checkpoint_dir is not None and resume and seed is None and ckpt.has_checkpoint(
            checkpoint_dir):
        try:
            entropy = ckpt.stored_fingerprint(checkpoint_dir)["seed_entropy"]
        except (DataError, KeyError) as exc:
            raise DataError(f"cannot resume without a seed: the run's seed is stored in "
                            f"{ckpt.run_path(checkpoint_dir)}, which is damaged ({exc}); pass "
                            "the original seed") from None
        seed = np.random.SeedSequence(int(entropy))
    ss = seed_sequence(seed)
    fingerprint = as_read_back({
        "format": ckpt.FORMAT_VERSION, "block_rows": BLOCK_ROWS, "sampler": sampler,
        "settings": settings.to_dict(), "space": space.to_dict(),
        "model": _model_description(model), "n_total": n_total, "n_tune": int(n_tune),
        "n_chains": int(n_chains), "seed_entropy": str(ss.entropy),
        "spawn_key": list(ss.spawn_key),
        "initial_points": None if starts is None else starts.tolist(),
        "init_cov": init_cov if isinstance(init_cov, str) or init_cov is None else "given",
    })
    stored = None
    notes = []
    if checkpoint_dir is not None and ckpt.has_checkpoint(checkpoint_dir):
        if not resume:
            raise ParameterError(f"checkpoint directory {str(checkpoint_dir)!r} already holds a "
                                 "run; pass resume=True to continue it or use another directory")
        stored, note = ckpt.load_or_set_aside_run(checkpoint_dir, fingerprint,
                                                  ("init_evals", "init_desc"))
        notes += [note] if note else []
    if checkpoint_dir is not None and resume:
        notes += [n for k in range(n_chains) if (n := ckpt.repair_chain(
            checkpoint_dir, k, fingerprint, settings.n_try, post.n_channels))]
    for note in notes:
        warnings.warn(note, CheckpointWarning, stacklevel=2)
    if stored is not None:
        r0, run_info = stored
        init_evals, init_desc = int(run_info["init_evals"]), run_info["init_desc"]
    else:
        post.check_start(space.u0)
        cov, init_evals, init_desc = resolve_initial_cov(init_cov, residuals, post)
        # every call made here counts: the start checks, and the Laplace fit (which calls
        # either ``post`` or, for residual fits, the residual function)
        if residuals is None or not init_desc.startswith("laplace"):
            init_evals = 0
        init_evals += post.n_calls + (n_chains - 1 if starts is not None else 0)
        if init_desc.startswith("laplace"):
            # a Laplace covariance estimates the target; the proposal is 2.4^2/d times it
            cov = cov * settings.scale_for(d) ** 2
        r0 = _cholesky(cov, d)
        if checkpoint_dir is not None:
            ckpt.save_run(checkpoint_dir, fingerprint, r0,
                          {"init_evals": int(init_evals), "init_desc": init_desc})
    init_weight = settings.init_weight
    if init_weight is None:
        init_weight = 20 * d if init_desc.startswith("laplace") else 0
    children = ss.spawn(n_chains)
    tasks = [ChainTask(model, spaces[k], settings, n_total, k, children[k], r0, init_weight,
                       fingerprint,
                       None if checkpoint_dir is None else str(checkpoint_dir),
                       float(checkpoint_interval), bool(resume), bool(progress))
             for k in range(n_chains)]
    outs = _execute(tasks, model, workers, executor)
    info = {"settings": settings.to_dict(), "space": space.to_dict(),
            "model": _model_description(model), "seed_entropy": str(ss.entropy),
            "init_cov": init_desc, "block_rows": BLOCK_ROWS}
    if notes:
        info["checkpoint_repairs"] = notes
    return _assemble(outs, space, model, sampler, int(n_tune), init_evals, info, True)


def _execute(tasks, model, workers, executor):
    n = len(tasks)
    if executor is not None:
        _check_picklable(model)
        return [f.result() for f in [executor.submit(run_chain, t) for t in tasks]]
    n_workers = min(n, workers or os.cpu_count() or 1)
    if n == 1 or n_workers == 1:
        return [run_chain(t) for t in tasks]
    _check_picklable(model)
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx) as pool:
        futures = [pool.submit(run_chain, t) for t in tasks]
        return [f.result() for f in futures]


def _assemble(outs, space, model, sampler, n_tune, init_evals, info, independent):
    is_ss = isinstance(model, SumOfSquaresModel)
    stack = {k: np.stack([o[k] for o in outs]) for k in
             ("draws", "lp", "stage", "evals", "sigma2", "ss", "n_accept", "cov", "elapsed")}
    return MCMCResult(
        names=space.names, draws=stack["draws"], n_tune=n_tune, lp=stack["lp"],
        dr_stage=stack["stage"], evals=stack["evals"].astype(np.int16),
        sigma2=stack["sigma2"] if is_ss else None, ss=stack["ss"] if is_ss else None,
        n_accept=stack["n_accept"], n_evals=np.array([o["n_evals"] for o in outs]),
        init_evals=int(init_evals), proposal_cov=stack["cov"], elapsed=stack["elapsed"],
        sampler=sampler, chains_independent=independent, info=as_read_back(info),
        channel_names=model.channel_names if is_ss else (),
    )




#: Post-warm-up acceptance rate of the ``imh`` sampler below which an unconverged run's
#: message points to the random-walk samplers [INFERRED from measurements: converged runs
#: accepted 0.28-0.70 (issue 13's command on the bundled Fig. 2 logs 0.47, the 2 s SBC
#: datasets 0.28); with Fs fixed 30 % below the truth (tests/ident/test_checks.py) 0.029].
LOW_ACCEPTANCE = 0.05


def _sample_imh(model, space, post, *, n_draws, n_tune, n_chains, seed, settings, init_cov,
                residuals, starts, executor, checkpoint_dir, checkpoint_interval, resume,
                progress):
    """The ``sampler="imh"`` branch of :func:`sample` (one task: all chains in lanes)."""
    from hydrolab.mcmc.imh import IMHTask, run_imh
    from hydrolab.mcmc.initial_cov import LaplaceInit

    if not isinstance(model, SumOfSquaresModel):
        raise ParameterError("sampler 'imh' needs a SumOfSquaresModel")
    if settings is None:
        settings = IMHSettings()
    elif not isinstance(settings, IMHSettings):
        raise ParameterError(f"imh_settings must be an IMHSettings, got "
                             f"{type(settings).__name__}")
    d = space.dim
    if checkpoint_dir is not None and resume and seed is None and ckpt.has_checkpoint(
            checkpoint_dir):
        seed = np.random.SeedSequence(int(ckpt.stored_fingerprint(checkpoint_dir)
                                          ["seed_entropy"]))
    ss = seed_sequence(seed)
    if checkpoint_dir is not None and ckpt.has_checkpoint(checkpoint_dir) and not resume:
        raise ParameterError(f"checkpoint directory {str(checkpoint_dir)!r} already holds a "
                             "run; pass resume=True to continue it or use another directory")
    post.check_start(space.u0)
    cov, init_evals, init_desc = resolve_initial_cov(init_cov, residuals, post)
    if residuals is None or not init_desc.startswith("laplace"):
        init_evals = 0
    init_evals += post.n_calls
    mu = space.to_internal(init_cov.theta) if isinstance(init_cov, LaplaceInit) else \
        np.array(space.u0, dtype=float)
    _cholesky(cov, d)
    u_starts = (np.tile(space.u0, (n_chains, 1)) if starts is None
                else space.to_internal(starts))
    fingerprint = as_read_back({
        "format": ckpt.FORMAT_VERSION, "sampler": "imh", "settings": settings.to_dict(),
        "space": space.to_dict(), "model": _model_description(model),
        "n_tune": n_tune, "n_draws": n_draws, "n_chains": n_chains,
        "seed_entropy": str(ss.entropy), "spawn_key": list(ss.spawn_key),
        "initial_points": None if starts is None else starts.tolist(),
        "init_cov": init_desc if not init_desc.startswith("laplace:") else "laplace",
    })
    task = IMHTask(model, space, settings, u_starts, mu, cov, n_tune, n_draws, ss,
                   fingerprint, None if checkpoint_dir is None else str(checkpoint_dir),
                   float(checkpoint_interval), bool(resume), bool(progress))
    if executor is not None:
        _check_picklable(model)
        out = executor.submit(run_imh, task).result()
    else:
        out = run_imh(task)
    K = n_chains
    conv = out["converged"]
    last = out["checks"][-1] if out["checks"] else [0, float("nan"), float("nan")]
    kept = out["draws"].shape[1] - out["tune_rows"]
    msg = (f"converged after {kept} draws per chain: max R-hat {last[1]:.4f} <= "
           f"{settings.rhat_target}, min bulk ESS {last[2]:.0f} >= {settings.ess_target:g}"
           if conv else
           f"NOT CONVERGED: budget of {kept} draws per chain used up with max R-hat "
           f"{last[1]:.4f} (target <= {settings.rhat_target}) and min bulk ESS {last[2]:.0f} "
           f"(target >= {settings.ess_target:g})")
    acc = float(out["acc"][:, out["tune_rows"]:].mean()) if kept > 0 else float("nan")
    if not conv and acc < LOW_ACCEPTANCE:
        # an independence proposal fitted at the least-squares optimum only works when the
        # posterior is close to Gaussian there; a misspecified model (or a multimodal or
        # strongly curved posterior) makes nearly every proposal fail
        msg += (f"; acceptance rate {acc:.3f}: the posterior is far from the Gaussian "
                "proposal (a model that cannot fit the data, or a strongly non-Gaussian "
                "posterior), where a random-walk sampler copes better: try sampler='am' "
                "(hydrolab identify --sampler am)")
    if not settings.stop_on_convergence:
        msg = f"fixed length {kept} draws per chain: max R-hat {last[1]:.4f}, min bulk ESS " \
              f"{last[2]:.0f} ({'targets met' if conv else 'TARGETS NOT MET'})"
    info = {"settings": settings.to_dict(), "space": space.to_dict(),
            "model": _model_description(model), "seed_entropy": str(ss.entropy),
            "init_cov": init_desc, "checks": out["checks"], "converged": bool(conv),
            "per_generation": out["per_generation"], "proposal_mean": out["mu"].tolist()}
    return MCMCResult(
        names=space.names, draws=out["draws"], n_tune=int(out["tune_rows"]), lp=out["lp"],
        dr_stage=out["acc"], evals=out["evals"].astype(np.int16), sigma2=out["sigma2"],
        ss=out["ss"], n_accept=out["n_accept"][:, None], n_evals=out["n_evals"],
        init_evals=int(init_evals), proposal_cov=np.repeat(out["cov"][None], K, axis=0),
        elapsed=np.full(K, out["elapsed"]), sampler="imh", chains_independent=True,
        info=as_read_back(info), channel_names=model.channel_names, success=bool(conv),
        message=msg)
