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
from hydrolab.mcmc.settings import (
    METHODS,
    DRAMSettings,
    EmceeSettings,
    IMHSettings,
    RunOptions,
)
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

@dataclass(frozen=True, eq=False)
class SampleRequest:
    """The checked arguments of one :func:`sample` call, handed to the sampler's steps."""

    model: object
    space: ParameterSpace
    post: Posterior
    sampler: str
    n_draws: int
    n_tune: int
    n_chains: int
    seed: object
    init_cov: object
    residuals: object
    starts: np.ndarray | None
    run: RunOptions

    @property
    def checkpoint_dir(self):
        """``run.checkpoint_dir``."""
        return self.run.checkpoint_dir

    def resume_seed(self) -> np.random.SeedSequence:
        """The run's SeedSequence; resuming without a seed takes the one stored in the
        checkpoint directory."""
        seed, d = self.seed, self.checkpoint_dir
        if d is not None and self.run.resume and seed is None and ckpt.has_checkpoint(d):
            try:
                entropy = ckpt.stored_fingerprint(d)["seed_entropy"]
            except (DataError, KeyError) as exc:
                raise DataError(f"cannot resume without a seed: the run's seed is stored in "
                                f"{ckpt.run_path(d)}, which is damaged ({exc}); pass the "
                                "original seed") from None
            seed = np.random.SeedSequence(int(entropy))
        return seed_sequence(seed)

    def refuse_other_run(self) -> bool:
        """Whether the checkpoint directory holds a run; one is refused unless resuming."""
        d = self.checkpoint_dir
        if d is None or not ckpt.has_checkpoint(d):
            return False
        if not self.run.resume:
            raise ParameterError(f"checkpoint directory {str(d)!r} already holds a run; pass "
                                 "resume=True to continue it or use another directory")
        return True

    def describe(self, ss, settings, **extra) -> dict:
        """The checkpoint fingerprint: what a resumed run must match."""
        return as_read_back({
            "format": ckpt.FORMAT_VERSION, **extra, "sampler": self.sampler,
            "settings": settings.to_dict(), "space": self.space.to_dict(),
            "model": _model_description(self.model), "n_tune": self.n_tune,
            "n_chains": self.n_chains, "seed_entropy": str(ss.entropy),
            "spawn_key": list(ss.spawn_key),
            "initial_points": None if self.starts is None else self.starts.tolist(),
        })

    def info(self, ss, settings, init_desc, **extra) -> dict:
        """``MCMCResult.info`` common to the samplers."""
        return {"settings": settings.to_dict(), "space": self.space.to_dict(),
                "model": _model_description(self.model), "seed_entropy": str(ss.entropy),
                "init_cov": init_desc, **extra}


def sample(model, space: ParameterSpace, *, sampler: str = "dram", n_draws: int = 5000,
           n_tune: int = 5000, n_chains: int = 4, seed=None,
           settings: DRAMSettings | IMHSettings | EmceeSettings | None = None,
           init_cov=None, residuals=None, initial_points=None,
           run: RunOptions | None = None) -> MCMCResult:
    """Sample a posterior with independent AM/DRAM chains, the batched independence sampler
    or the emcee comparison backend.

    Parameters
    ----------
    model : LogDensityModel or SumOfSquaresModel
        The target. With ``n_chains > 1`` and more than one worker its callable is sent to
        worker processes and must be picklable by reference (module-level function or
        module-level class instance).
    space : ParameterSpace
        Names, start, bounds, Gaussian priors and transforms.
    sampler : {"dram", "am", "dr", "mh", "emcee", "imh"}
        Algorithm. ``"imh"``: the batched adaptive independence sampler
        (:mod:`hydrolab.mcmc.imh`; sum-of-squares models with a Laplace ``init_cov``), which
        stops on convergence with ``n_draws`` as the cap.
    n_draws, n_tune : int
        Kept rows and warm-up rows per chain (the start is warm-up row 0). AM/DRAM adapt over
        the whole run unless ``settings.adapt_end`` says otherwise (mcmcstat default).
    n_chains : int
        Independent chains, seeded by ``SeedSequence(seed).spawn(n_chains)``.
    seed : None, int, SeedSequence or Generator
        Same seed, same draws (bit for bit), whatever the number of workers or interruptions.
    settings : DRAMSettings, IMHSettings or EmceeSettings, optional
        Settings of ``sampler`` (the type must match it; a DRAMSettings' ``method`` must be
        ``sampler``). Defaults are mcmcstat's for AM/DRAM.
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
    run : RunOptions, optional
        Workers or an executor, checkpoints and resume, progress bars (see
        :class:`~hydrolab.mcmc.settings.RunOptions`). On resume a damaged chain checkpoint is
        replaced by its previous generation or the chain restarts from its seed, and a
        damaged ``run.npz`` is recomputed (see :func:`~hydrolab.mcmc.checkpoint.repair_chain`);
        each repair is issued as a :class:`~hydrolab.errors.CheckpointWarning` naming the
        chain and the file, and listed in ``result.info["checkpoint_repairs"]``.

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
    run = RunOptions() if run is None else run
    if not isinstance(run, RunOptions):
        raise ParameterError(f"run must be a RunOptions, got {type(run).__name__}")
    starts = None
    if initial_points is not None:
        starts = np.asarray(initial_points, dtype=float)
        if starts.shape != (n_chains, space.dim):
            raise ParameterError(f"initial_points must have shape ({n_chains}, {space.dim}), "
                                 f"got {starts.shape}")
    req = SampleRequest(model, space, Posterior(model, space), sampler, int(n_draws),
                        int(n_tune), int(n_chains), seed, init_cov, residuals, starts, run)
    settings = _checked_settings(sampler, settings)
    if sampler == "emcee":
        from hydrolab.mcmc.emcee_backend import sample_emcee

        return sample_emcee(req.post, n_draws=req.n_draws, n_tune=req.n_tune,
                            seed=seed_sequence(seed), settings=settings, init_cov=init_cov,
                            residuals=residuals, progress=run.progress)
    if sampler == "imh":
        return _sample_imh(req, settings)
    return _sample_chains(req, settings)


def _checked_settings(sampler, settings):
    """``settings`` of the right type for ``sampler``, or that sampler's defaults."""
    kind = {"emcee": EmceeSettings, "imh": IMHSettings}.get(sampler, DRAMSettings)
    if settings is None:
        return DRAMSettings(method=sampler) if kind is DRAMSettings else kind()
    if not isinstance(settings, kind):
        raise ParameterError(f"sampler {sampler!r} takes settings of type {kind.__name__}, "
                             f"got {type(settings).__name__}")
    if kind is DRAMSettings and settings.method != sampler:
        raise ParameterError(f"sampler={sampler!r} disagrees with settings.method="
                             f"{settings.method!r}; pass the same method to both")
    return settings


def _sample_chains(req: SampleRequest, settings: DRAMSettings) -> MCMCResult:
    """The AM/DRAM branch of :func:`sample`: independent chains, one task each."""
    n_chains, starts = req.n_chains, req.starts
    spaces = [req.space if starts is None else dataclasses.replace(req.space, x0=starts[k])
              for k in range(n_chains)]
    for sp in spaces[1:] if starts is not None else []:
        Posterior(req.model, sp).check_start(sp.u0)  # counted below as initialisation calls
    ss = req.resume_seed()
    n_total = req.n_tune + req.n_draws
    fingerprint = req.describe(
        ss, settings, block_rows=BLOCK_ROWS, n_total=n_total,
        init_cov=req.init_cov if isinstance(req.init_cov, str) or req.init_cov is None
        else "given")
    stored, notes = _stored_run(req, fingerprint, settings)
    for note in notes:
        warnings.warn(note, CheckpointWarning, stacklevel=3)
    if stored is not None:
        r0, run_info = stored
        init_evals, init_desc = int(run_info["init_evals"]), run_info["init_desc"]
    else:
        r0, init_evals, init_desc = _initial_proposal(req, settings, fingerprint)
    init_weight = settings.init_weight
    if init_weight is None:
        init_weight = 20 * req.space.dim if init_desc.startswith("laplace") else 0
    children = ss.spawn(n_chains)
    run = req.run
    tasks = [ChainTask(req.model, spaces[k], settings, n_total, k, children[k], r0,
                       init_weight, fingerprint,
                       None if run.checkpoint_dir is None else str(run.checkpoint_dir),
                       float(run.checkpoint_interval), run.resume, run.progress)
             for k in range(n_chains)]
    outs = _execute(tasks, req.model, run.workers, run.executor)
    info = req.info(ss, settings, init_desc, block_rows=BLOCK_ROWS)
    if notes:
        info["checkpoint_repairs"] = notes
    return _assemble(outs, req.space, req.model, req.sampler, req.n_tune, init_evals, info,
                     True)


def _stored_run(req: SampleRequest, fingerprint, settings: DRAMSettings):
    """The stored initial proposal of a resumed run (None without one) and the notes of the
    checkpoint repairs made on the way."""
    stored, notes = None, []
    if req.refuse_other_run():
        stored, note = ckpt.load_or_set_aside_run(req.checkpoint_dir, fingerprint,
                                                  ("init_evals", "init_desc"))
        notes += [note] if note else []
    if req.checkpoint_dir is not None and req.run.resume:
        notes += [n for k in range(req.n_chains) if (n := ckpt.repair_chain(
            req.checkpoint_dir, k, fingerprint, settings.n_try, req.post.n_channels))]
    return stored, notes


def _initial_proposal(req: SampleRequest, settings: DRAMSettings, fingerprint):
    """Start check and initial covariance: ``(R0, init_evals, init_desc)``, stored in the
    checkpoint directory."""
    post, d = req.post, req.space.dim
    post.check_start(req.space.u0)
    cov, init_evals, init_desc = resolve_initial_cov(req.init_cov, req.residuals, post)
    # every call made here counts: the start checks, and the Laplace fit (which calls
    # either ``post`` or, for residual fits, the residual function)
    if req.residuals is None or not init_desc.startswith("laplace"):
        init_evals = 0
    init_evals += post.n_calls + (req.n_chains - 1 if req.starts is not None else 0)
    if init_desc.startswith("laplace"):
        # a Laplace covariance estimates the target; the proposal is 2.4^2/d times it
        cov = cov * settings.scale_for(d) ** 2
    r0 = _cholesky(cov, d)
    if req.checkpoint_dir is not None:
        ckpt.save_run(req.checkpoint_dir, fingerprint, r0,
                      {"init_evals": int(init_evals), "init_desc": init_desc})
    return r0, init_evals, init_desc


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


def _sample_imh(req: SampleRequest, settings: IMHSettings) -> MCMCResult:
    """The ``sampler="imh"`` branch of :func:`sample` (one task: all chains in lanes)."""
    from hydrolab.mcmc.imh import IMHTask, run_imh
    from hydrolab.mcmc.initial_cov import LaplaceInit

    model, space, post, run = req.model, req.space, req.post, req.run
    if not isinstance(model, SumOfSquaresModel):
        raise ParameterError("sampler 'imh' needs a SumOfSquaresModel")
    ss = req.resume_seed()
    req.refuse_other_run()
    post.check_start(space.u0)
    cov, init_evals, init_desc = resolve_initial_cov(req.init_cov, req.residuals, post)
    if req.residuals is None or not init_desc.startswith("laplace"):
        init_evals = 0
    init_evals += post.n_calls
    mu = space.to_internal(req.init_cov.theta) if isinstance(req.init_cov, LaplaceInit) else \
        np.array(space.u0, dtype=float)
    _cholesky(cov, space.dim)
    u_starts = (np.tile(space.u0, (req.n_chains, 1)) if req.starts is None
                else space.to_internal(req.starts))
    fingerprint = req.describe(
        ss, settings, n_draws=req.n_draws,
        init_cov=init_desc if not init_desc.startswith("laplace:") else "laplace")
    task = IMHTask(model, space, settings, u_starts, mu, cov, req.n_tune, req.n_draws, ss,
                   fingerprint, None if run.checkpoint_dir is None else str(run.checkpoint_dir),
                   float(run.checkpoint_interval), run.resume, run.progress)
    if run.executor is not None:
        _check_picklable(model)
        out = run.executor.submit(run_imh, task).result()
    else:
        out = run_imh(task)
    conv = bool(out["converged"])
    info = req.info(ss, settings, init_desc, checks=out["checks"], converged=conv,
                    per_generation=out["per_generation"], proposal_mean=out["mu"].tolist(),
                    shear_choices=out["shear_choices"])
    K = req.n_chains
    return MCMCResult(
        names=space.names, draws=out["draws"], n_tune=int(out["tune_rows"]), lp=out["lp"],
        dr_stage=out["acc"], evals=out["evals"].astype(np.int16), sigma2=out["sigma2"],
        ss=out["ss"], n_accept=out["n_accept"][:, None], n_evals=out["n_evals"],
        init_evals=int(init_evals), proposal_cov=np.repeat(out["cov"][None], K, axis=0),
        elapsed=np.full(K, out["elapsed"]), sampler="imh", chains_independent=True,
        info=as_read_back(info), channel_names=model.channel_names, success=conv,
        message=_imh_message(out, settings))


def _imh_message(out: dict, settings: IMHSettings) -> str:
    """The convergence verdict of an ``imh`` run (with a hint when acceptance collapsed)."""
    conv = out["converged"]
    last = out["checks"][-1] if out["checks"] else [0, float("nan"), float("nan")]
    kept = out["draws"].shape[1] - out["tune_rows"]
    if not settings.stop_on_convergence:
        return (f"fixed length {kept} draws per chain: max R-hat {last[1]:.4f}, min bulk ESS "
                f"{last[2]:.0f} ({'targets met' if conv else 'TARGETS NOT MET'})")
    if conv:
        return (f"converged after {kept} draws per chain: max R-hat {last[1]:.4f} <= "
                f"{settings.rhat_target}, min bulk ESS {last[2]:.0f} >= "
                f"{settings.ess_target:g}")
    msg = (f"NOT CONVERGED: budget of {kept} draws per chain used up with max R-hat "
           f"{last[1]:.4f} (target <= {settings.rhat_target}) and min bulk ESS {last[2]:.0f} "
           f"(target >= {settings.ess_target:g})")
    acc = float(out["acc"][:, out["tune_rows"]:].mean()) if kept > 0 else float("nan")
    if acc < LOW_ACCEPTANCE:
        # an independence proposal fitted at the least-squares optimum only works when the
        # posterior is close to Gaussian there; a misspecified model (or a multimodal or
        # strongly curved posterior) makes nearly every proposal fail
        msg += (f"; acceptance rate {acc:.3f}: the posterior is far from the Gaussian "
                "proposal (a model that cannot fit the data, or a strongly non-Gaussian "
                "posterior), where a random-walk sampler copes better: try sampler='am' "
                "(hydrolab identify --sampler am)")
    return msg
