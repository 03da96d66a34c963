"""Frozen, validated settings of the samplers (defaults are mcmcstat's, docs/model.md §3.4)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from hydrolab._checks import check_int, check_real
from hydrolab.errors import ParameterError

METHODS = ("dram", "am", "dr", "mh")


@dataclass(frozen=True)
class DRAMSettings:
    """Settings of the adaptive Metropolis / delayed-rejection sampler.

    Parameters
    ----------
    method : {"dram", "am", "dr", "mh"}
        ``"dram"`` (default): adaptation and delayed rejection; ``"am"``: adaptation only;
        ``"dr"``: delayed rejection only; ``"mh"``: plain random-walk Metropolis.
    adapt_interval : int, default 100
        mcmcstat ``adaptint``: the covariance is updated after every ``adapt_interval``
        chain rows (the start counts as row 1).
    n_try : int, optional
        Number of delayed-rejection stages including the first (mcmcstat ``ntry``); default 2
        for ``dram``/``dr``, forced to 1 for ``am``/``mh``.
    dr_scale : tuple of float, default (5, 4, 3)
        Stage ``k+1`` Cholesky factor is stage ``k``'s divided by ``dr_scale[k-1]``.
    adapt_scale : float, optional
        Factor applied to the Cholesky factor of the chain covariance; default
        ``2.4 / sqrt(d)`` (covariance scaled by 2.4^2/d, Haario et al. 2001).
    qcov_adjust : float, default 1e-8
        Added to the covariance diagonal (internal units) when its Cholesky factorisation
        fails; if it fails again the adaptation step is skipped.
    adapt_end : int, optional
        Last row at which adaptation happens (mcmcstat ``adaptend``); default: the whole run.
    burnin_time : int, default 0
        Rows before which, instead of adapting, the proposal is scaled down by
        ``burnin_scale`` when more than 95 % of the proposals since the last adaptation point
        were rejected, and up when fewer than 5 % were.
    burnin_scale : float, default 10
        The factor of the burn-in scaling.
    init_weight : int, optional
        mcmcstat ``initqcovn``: weight, in chain rows, of the initial covariance in the
        adaptation recursion (the running covariance starts at ``qcov / adapt_scale^2`` with
        weight ``init_weight``, mean ``x0``). Default: 0 (mcmcstat), except when the initial
        covariance comes from a Laplace fit, where ``sample`` uses ``20 d``: a good initial
        covariance is then not thrown away for the noisy covariance of the first 100 rows.

    References
    ----------
    H. Haario, E. Saksman, J. Tamminen, "An adaptive Metropolis algorithm", Bernoulli 7(2),
    223-242, 2001.
    H. Haario, M. Laine, A. Mira, E. Saksman, "DRAM: Efficient adaptive MCMC", Statistics and
    Computing 16, 339-354, 2006.
    M. Laine, mcmcstat toolbox, ``mcmcrun.m`` and ``covupd.m``.
    """

    method: str = "dram"
    adapt_interval: int = 100
    n_try: int | None = None
    dr_scale: tuple = (5.0, 4.0, 3.0)
    adapt_scale: float | None = None
    qcov_adjust: float = 1e-8
    adapt_end: int | None = None
    burnin_time: int = 0
    burnin_scale: float = 10.0
    init_weight: int | None = None

    def __post_init__(self):
        if self.method not in METHODS:
            raise ParameterError(f"method must be one of {METHODS}, got {self.method!r}")
        check_int("adapt_interval", self.adapt_interval, minimum=1)
        if self.n_try is None:
            object.__setattr__(self, "n_try", 2 if self.method in ("dram", "dr") else 1)
        check_int("n_try", self.n_try, minimum=1)
        if self.method in ("am", "mh") and self.n_try != 1:
            raise ParameterError(f"n_try must be 1 for method {self.method!r}, got {self.n_try}")
        if self.method in ("dram", "dr") and self.n_try < 2:
            raise ParameterError(f"n_try must be >= 2 for method {self.method!r}")
        scales = tuple(float(s) for s in self.dr_scale)
        if not scales or any(not math.isfinite(s) or s <= 0 for s in scales):
            raise ParameterError(f"dr_scale must be positive numbers, got {self.dr_scale!r}")
        object.__setattr__(self, "dr_scale", scales)
        if self.adapt_scale is not None and not (
            math.isfinite(self.adapt_scale) and self.adapt_scale > 0
        ):
            raise ParameterError(f"adapt_scale must be > 0, got {self.adapt_scale!r}")
        if not (math.isfinite(self.qcov_adjust) and self.qcov_adjust > 0):
            raise ParameterError(f"qcov_adjust must be > 0, got {self.qcov_adjust!r}")
        if self.adapt_end is not None:
            check_int("adapt_end", self.adapt_end, minimum=0)
        check_int("burnin_time", self.burnin_time, minimum=0)
        if not (math.isfinite(self.burnin_scale) and self.burnin_scale > 1):
            raise ParameterError(f"burnin_scale must be > 1, got {self.burnin_scale!r}")
        if self.init_weight is not None:
            check_int("init_weight", self.init_weight, minimum=0)

    def scale_for(self, d: int) -> float:
        """The factor applied to the Cholesky factor: ``adapt_scale`` or ``2.4/sqrt(d)``."""
        return self.adapt_scale if self.adapt_scale is not None else 2.4 / math.sqrt(d)

    @property
    def adaptive(self) -> bool:
        """True for ``dram`` and ``am``."""
        return self.method in ("dram", "am")

    def stage_divisors(self) -> tuple:
        """Cumulative divisors of the Cholesky factor per DR stage (stage 1 -> 1.0)."""
        out = [1.0]
        for k in range(1, self.n_try):
            out.append(out[-1] * self.dr_scale[min(k - 1, len(self.dr_scale) - 1)])
        return tuple(out)

    def to_dict(self) -> dict:
        """Plain dict (JSON-ready)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class EmceeSettings:
    """Settings of the emcee comparison backend.

    Parameters
    ----------
    n_walkers : int, optional
        Walkers of the ensemble; default ``max(2 d, 8)`` rounded up to even.
    moves : {"stretch", "de", "de-snooker"}
        ``"stretch"`` (Goodman & Weare 2010, emcee's default), ``"de"`` (``DEMove``,
        ter Braak 2006) or ``"de-snooker"`` (0.8 DE + 0.2 DE-snooker, emcee docs).
    init_spread : float, default 1.0
        Walkers start at ``u0 + init_spread * sd * N(0, 1)`` where ``sd`` is the initial
        proposal standard deviation (internal coordinates).

    References
    ----------
    D. Foreman-Mackey et al., "emcee: The MCMC Hammer", PASP 125, 306, 2013.
    """

    n_walkers: int | None = None
    moves: str = "stretch"
    init_spread: float = 1.0

    def __post_init__(self):
        if self.n_walkers is not None:
            check_int("n_walkers", self.n_walkers, minimum=4)
            if self.n_walkers % 2:
                raise ParameterError(f"n_walkers must be even, got {self.n_walkers}")
        if self.moves not in ("stretch", "de", "de-snooker"):
            raise ParameterError(
                f"moves must be 'stretch', 'de' or 'de-snooker', got {self.moves!r}"
            )
        if not (math.isfinite(self.init_spread) and self.init_spread > 0):
            raise ParameterError(f"init_spread must be > 0, got {self.init_spread!r}")

    def walkers_for(self, d: int) -> int:
        """Number of walkers for dimension ``d``."""
        if self.n_walkers is not None:
            if self.n_walkers < 2 * d:
                raise ParameterError(f"n_walkers must be >= 2 d = {2 * d}, got {self.n_walkers}")
            return self.n_walkers
        n = max(2 * d, 8)
        return n + (n % 2)

    def to_dict(self) -> dict:
        """Plain dict (JSON-ready)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class IMHSettings:
    """Settings of the batched independence sampler (``sampler="imh"``,
    :mod:`hydrolab.mcmc.imh`).

    Parameters
    ----------
    lanes : int, default 32
        Proposals evaluated per model batch call, split evenly over the chains (each chain
        gets ``lanes // n_chains`` per generation). 32 = two 16-set vector blocks of the
        batch simulator, one per core of a 2-core machine.
    tail_weight, tail_df, tail_scale : float, default 0.1, 4, 1.5
        The proposal is ``(1 - w) N(mu, C) + w t_df(mu, tail_scale^2 C)``: a Gaussian fitted
        to the posterior plus a heavy-tailed defensive component, so that the importance
        ratio target/proposal stays bounded in the tails (Hesterberg 1995).
    gauss_scale : float, default 1.15
        The Gaussian component's covariance is ``gauss_scale^2`` times the fitted one (> 1:
        over-dispersed, so that target/proposal stays bounded where the posterior is heavier
        than Gaussian, at the cost of some acceptance). 1.15 measured against 1 on the
        benchmark identification (with the shear, 3 seeds): largest quantile difference from
        a long AM run 3.4 against 3.6 Monte-Carlo standard errors, 95 % quantiles below AM's
        in 21 against 25 of 36, worst ESS per 1000 evaluations 65 against 50.
    shear : bool, default True
        Allow the Gaussian component in quadratically sheared coordinates
        (:mod:`hydrolab.mcmc.shear`): the ``d // 4`` tightest whitened directions minus a
        quadratic in the ``d // 2`` widest, fitted at an adaptation once there are 10 rows
        per coefficient. A "banana" proposal that follows narrow curved ridges; measured in
        :mod:`hydrolab.mcmc.imh` (why the shear, and when).
    shear_select : bool, default True
        Take the sheared component only when it beats the plain one on held-out rows (the
        chains' halves cross-fitted; score ``log(E w E 1/w)`` of the weights ``w = pi/q``
        at the stored log-posteriors, no model evaluation) by a 10 % margin (and drop it
        when the plain one wins by the same margin), the choice
        revisited whenever the rows have grown by 1.25x, with at most 4 changes in a run
        [INFERRED, measured in
        :mod:`hydrolab.mcmc.imh`]. False: the shear whenever it can be fitted (the
        behaviour before the choice existed).
    adapt_weight : int, optional
        Weight, in draws, of the initial (Laplace) mean and covariance when they are merged
        with the pooled warm-up draws at the end of the warm-up; default ``20 d``.
    rw_steps : {0, 1}, default 0
        Of each chain's proposals per generation, the first ``rw_steps`` are random-walk
        Metropolis steps ``x + rw_scale (2.4/sqrt(d)) L z`` from the chain's state at the
        start of the generation (``L L^T = C``), the rest independence proposals: a
        deterministic-scan composition of two valid kernels. The local steps let a chain
        leave a point where target/proposal is large (curved or truncated posteriors).
    rw_scale : float, default 1
    log_proposal : bool, default False
        Propose every coordinate with a positive lower bound (a positive physical quantity)
        on the log scale: the mixture is Gaussian/t in ``log u`` there, i.e. log-normal in
        ``u`` (its density carries the Jacobian ``1/u``; random-walk steps are symmetric in
        ``log u`` and carry the Hastings ratio ``prod y/x``). A posterior skewed to the
        right, or a ridge along which only a product ``u_i u_j`` is identified (the valve's
        ``cs k``), is closer to Gaussian in these coordinates. The target is unchanged.
    adapt_continuously : bool, default True
        Also refit the Gaussian component at every convergence check (diminishing
        adaptation: each refit uses every row so far, so the change shrinks as ``1/n``; the
        fixed heavy-tailed Laplace component keeps the kernels uniformly bounded below —
        the two conditions of Roberts & Rosenthal 2007 for adaptive MCMC to stay valid).
        A chain stuck where the proposal is too light adds its point to the refit and so
        raises the proposal there. False: adapt once, at the end of the warm-up.
    rhat_target, ess_target : float, default 1.01, 400
        Convergence: max rank-normalised split R-hat and min bulk ESS over all parameters.
    check_every : int, default 64
        Kept rows per chain between convergence checks (rounded up to whole generations).
    min_draws : int, default 128
        Kept rows per chain before the first check.
    stop_on_convergence : bool, default True
        Stop at the first check that meets both targets (the ``confirm_checks``-th such
        check in a row); else run ``n_draws`` rows.
    confirm_checks : int, default 1
        Consecutive convergence checks that must meet both targets before the run stops.

    References
    ----------
    L. Tierney, "Markov chains for exploring posterior distributions", Ann. Statist. 22,
    1994 (independence Metropolis-Hastings).
    T. Hesterberg, "Weighted average importance sampling and defensive mixture
    distributions", Technometrics 37, 1995.
    A. Vehtari et al., "Rank-normalization, folding, and localization: an improved R-hat",
    Bayesian Analysis 16, 2021.
    G. O. Roberts, J. S. Rosenthal, "Coupling and ergodicity of adaptive Markov chain Monte
    Carlo algorithms", J. Appl. Prob. 44, 2007.
    P. Giordani, R. Kohn, "Adaptive independent Metropolis-Hastings by fast estimation of
    mixtures of normals", J. Comput. Graph. Stat. 19, 2010.
    """

    lanes: int = 32
    tail_weight: float = 0.1
    tail_df: float = 4.0
    tail_scale: float = 1.5
    adapt_weight: int | None = None
    rw_steps: int = 0
    rw_scale: float = 1.0
    log_proposal: bool = False
    gauss_scale: float = 1.15
    shear: bool = True
    shear_select: bool = True
    adapt_continuously: bool = True
    rhat_target: float = 1.01
    ess_target: float = 400.0
    check_every: int = 64
    min_draws: int = 128
    stop_on_convergence: bool = True
    confirm_checks: int = 1

    def __post_init__(self):
        check_int("lanes", self.lanes, minimum=1)
        for name, lo in (("tail_weight", 0.0), ("tail_df", 0.0), ("tail_scale", 0.0),
                         ("ess_target", 0.0)):
            check_real(name, getattr(self, name), low=lo)
        if not self.tail_weight < 1:
            raise ParameterError(f"tail_weight must be < 1, got {self.tail_weight!r}")
        if self.tail_df <= 0 or self.tail_scale <= 0:
            raise ParameterError("tail_df and tail_scale must be > 0")
        if not (math.isfinite(self.rhat_target) and self.rhat_target > 1):
            raise ParameterError(f"rhat_target must be > 1, got {self.rhat_target!r}")
        if self.adapt_weight is not None:
            check_int("adapt_weight", self.adapt_weight, minimum=0)
        check_int("check_every", self.check_every, minimum=1)
        check_int("min_draws", self.min_draws, minimum=1)
        check_int("confirm_checks", self.confirm_checks, minimum=1)
        check_int("rw_steps", self.rw_steps, minimum=0)
        if self.rw_steps > 1:
            raise ParameterError("rw_steps must be 0 or 1 (a random-walk step is proposed from "
                                 "the state at the start of the generation, so only the first "
                                 f"step of a generation can be one), got {self.rw_steps}")
        if not (math.isfinite(self.gauss_scale) and self.gauss_scale > 0):
            raise ParameterError(f"gauss_scale must be > 0, got {self.gauss_scale!r}")
        if not (math.isfinite(self.rw_scale) and self.rw_scale > 0):
            raise ParameterError(f"rw_scale must be > 0, got {self.rw_scale!r}")
        object.__setattr__(self, "stop_on_convergence", bool(self.stop_on_convergence))
        object.__setattr__(self, "adapt_continuously", bool(self.adapt_continuously))
        object.__setattr__(self, "log_proposal", bool(self.log_proposal))
        object.__setattr__(self, "shear", bool(self.shear))
        object.__setattr__(self, "shear_select", bool(self.shear_select))

    def to_dict(self) -> dict:
        """Plain dict (JSON-ready)."""
        return dataclasses.asdict(self)


@dataclass(frozen=True)
class RunOptions:
    """Where and how the chains of :func:`~hydrolab.mcmc.sample` run. Nothing here changes
    the draws: the same seed gives the same bytes with any workers or executor and across an
    interruption and ``resume``.

    Parameters
    ----------
    workers : int, optional
        Processes for the AM/DRAM chains (default ``min(n_chains, os.cpu_count())``); 1 runs
        them one after another in this process. Worker processes are *spawned*, so a script
        that uses them must guard its top level with ``if __name__ == "__main__":``.
    executor : concurrent.futures.Executor, optional
        Run the chains on this executor instead (e.g. ``dask.distributed.Client(...)
        .get_executor()``); it is not shut down.
    checkpoint_dir : path, optional
        Directory for checkpoints of the whole sampler state, written atomically at block
        boundaries at most every ``checkpoint_interval`` seconds and at the end.
    checkpoint_interval : float, default 30
        Seconds between checkpoints of a chain (0: at every block boundary; may be inf).
    resume : bool
        Continue from ``checkpoint_dir``; the result equals an uninterrupted run bit for bit.
        Without a checkpoint there, start afresh.
    progress : bool
        One tqdm bar per chain.
    """

    workers: int | None = None
    executor: object = None
    checkpoint_dir: object = None
    checkpoint_interval: float = 30.0
    resume: bool = False
    progress: bool = True

    def __post_init__(self):
        check_int("workers", self.workers, minimum=1, optional=True)
        ci = self.checkpoint_interval
        if isinstance(ci, bool) or not isinstance(ci, (int, float)) or math.isnan(ci) or ci < 0:
            raise ParameterError(f"checkpoint_interval must be >= 0, got {ci!r}")
        if self.executor is not None and not hasattr(self.executor, "submit"):
            raise ParameterError(f"executor must be a concurrent.futures.Executor, got "
                                 f"{type(self.executor).__name__}")
        object.__setattr__(self, "resume", bool(self.resume))
        object.__setattr__(self, "progress", bool(self.progress))
