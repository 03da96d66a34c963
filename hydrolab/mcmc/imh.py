"""Batched adaptive independence Metropolis-Hastings: many proposals per model call.

Why this sampler. The identification posterior (thousands of observations per channel, a
few dozen parameters) is close to Gaussian around the least-squares optimum, and the batch
simulator evaluates a block of 16 parameter sets for the price of about 6 single runs. A
random-walk chain (AM/DRAM) cannot use that: each proposal depends on the previous outcome,
and its efficiency falls as ``~0.3/d``. An *independence* proposal does not depend on the
chain's state, so every proposal of a generation — ``lanes // n_chains`` per chain, all
chains together — is drawn first and evaluated in one batch call; the Metropolis-Hastings
decisions are then taken in order, each exactly as in a sequential sampler (Tierney 1994).
When the proposal matches the posterior the acceptance rate is high and successive draws are
nearly independent, whatever the dimension or the correlations (the friction ridge, the
initial states).

Algorithm (``K`` chains, ``M = lanes // K`` proposals per chain and generation):

1. Proposal ``q = (1 - w) G + w t_nu(mu0, s^2 C0)`` in internal coordinates, ``mu0`` and
   ``C0`` the least-squares fit and its Laplace covariance; the heavy-tailed component
   (weight ``w``) keeps ``pi/q`` bounded in the tails (defensive mixture, Hesterberg 1995).
   ``G`` is the adapted Gaussian ``N(mu, c^2 C)`` (``c = gauss_scale``, slightly
   over-dispersed), with ``shear`` (default) taken, when the last adaptation chose it
   (step 3, the choice), in the coordinates of a quadratic shear fitted to the draws
   (:mod:`hydrolab.mcmc.shear`): a "banana" Gaussian that follows the narrow curved ridges
   of the posterior. With ``log_proposal`` the mixture is defined on
   the logarithm of the positive coordinates (log-normal there, Jacobian in its density).
2. Each generation draws ``K M`` proposals (a fixed amount of random numbers per proposal),
   evaluates the in-bounds ones in one call of the model's ``ss_batch`` (out-of-bounds ones
   are rejected without a call), then for each chain in turn and each of its ``M`` proposals
   ``y``: accept with probability ``min(1, pi(y) q(x) / (pi(x) q(y)))`` given the current
   error variances, then Gibbs-sample ``sigma2_c ~ IG((N0 + N_c)/2, (N0 S0_c^2 + SS_c)/2)``
   (the same conjugate step as AM/DRAM, mcmcstat ``updatesigma``).
3. Adaptation: at the end of the warm-up (``n_tune`` rows per chain) and, with
   ``adapt_continuously`` (default), at every convergence check, ``mu`` and ``C`` are refit
   to every row so far (all chains pooled) merged with the Laplace fit (weight
   ``adapt_weight`` draws); the heavy-tailed component stays at the Laplace fit. The change
   per refit shrinks as ``1/n`` (diminishing adaptation) and the fixed component bounds the
   kernels below (containment): the conditions under which adaptive MCMC keeps the target
   (Roberts & Rosenthal 2007; the same construction as Giordani & Kohn 2010). Measured on the
   benchmark problem (12 physical + 12 initial-state parameters): adapting once only, 3 of
   12 short runs had a chain stuck for hundreds of rows (the friction parameters' posterior is
   skewed and truncated by the Fc bound, so a Gaussian fitted once is too light somewhere);
   with the refits, 0 of 6. The shear is refit at the same points, to the same rows, and
   used or not as the held-out choice below decides.

   Why the shear and the over-dispersion (measured on the same problem against a long AM
   run, 4 x 60 000 draws): the plain Gaussian, fitted to the posterior, is far too light
   across its narrowest directions (the tightest whitened direction, a ``kv + sigma1`` /
   friction combination, has kurtosis 3.2: the ridge is curved), so ``pi/q`` has a Pareto
   tail index k = 5.7 there and a stopped-on-convergence run under-covers the tails: the
   95 % quantiles came out below AM's in 28 of 36 parameter-seed pairs, up to 4.3 combined
   Monte-Carlo standard errors off. The chains agree with each other all the same (they share
   the proposal), so R-hat cannot see it. With the shear k = 1.2 (sd of log(pi/q) 1.84 ->
   0.85); with the shear and ``gauss_scale = 1.15`` the three benchmark seeds are within
   3.4 standard errors of AM everywhere and the q95 signs balanced (21 of 36 below), at
   1.3-1.9x the evaluations. Tried and not taken: random-walk steps, a heavier defensive
   component (weight 0.3) and two consecutive converged checks (together: 6.5 s.e. off);
   multivariate-t or 2-8 component Gaussian-mixture main components (Pareto k 1.6
   or more); the log scale for
   all twelve physical parameters (k 4.7: the friction ridges are sums, which the log
   bends).

   The choice between the sheared and the plain component [INFERRED; ``shear_select``]. The
   shear that fixes the thesis-scale tails stalled the 2 s SBC posteriors of
   ``benchmarks/bench_identification.py --sbc``: 18 of 20 runs at the 5000-draw cap. Measured
   on SBC datasets 1 and 16 (stored draws, no model evaluation): with the shear the
   acceptance rate was 0.097 / 0.139 with rejection runs of up to 81-98 rows (cap, R-hat
   1.014 / 1.027), with the plain component 0.278 / 0.307 (converged after 4864 / 3968
   draws). Fitting both components on two chains of the plain run and scoring them on the
   other two, the shear is worse at every row count (sd of ``log pi/q`` 1.80 against 1.06 at
   2048 rows per chain; 1.23 against 1.05 and 1.21 against 1.13 with every row), although
   in-sample it looks as good: it overfits. Its ``d/4`` quadratics of 91 coefficients each
   are fitted to rows that an independence chain repeats (acceptance 0.1-0.3), and the 2 s
   posterior's curvature is too small for the fit to pay for its noise. Not the cause: the
   chains do not fit different shears (one pooled fit), and ``gauss_scale = 1.15`` lowers
   the plain component's held-out spread there (2.69 against 3.15 at the warm-up fit).
   So the adaptations at which the rows per chain have grown by :data:`CHOICE_GROWTH` since
   the last choice score both candidates, fitted as the sampler fits them to the rows of
   half the chains, on the later rows of the other half with the log-posterior the rows
   carry (:func:`holding_spread`: ``log(E w E 1/w)``, ``w = pi/q``, i.e.
   ``log(1 + chi^2(pi || q))``, the log of an independence chain's mean holding time) and
   changes to the other candidate when it scores 10 % lower (:data:`SHEAR_MARGIN`), at most
   :data:`MAX_CHOICE_CHANGES` changes per run (between choices the chosen component is
   refit at every adaptation, as before). The score, not the spread of ``log w``,
   because the thesis-scale gain is in the upper tail of the weights: on a sheared
   thesis-scale run (seed 1) the sd of ``log pi/q`` was 1.27 plain against 1.24 sheared at
   the end, the score 2.8 against 2.0 (7.0 against 3.2-3.5 at 1024-1792 rows per chain);
   on SBC datasets 1 / 16 the score was 1.21 / 1.35 plain against 1.65 / 1.50 sheared, and
   the shear never scored lower. Measured with the choice (2 cores, shared):

   - ``--sbc 20``: 205 of 240 90 % intervals cover the truth (99 % band [203, 227]), 3 runs
     at the 5000-draw cap (max R-hat 1.013-1.015), rank chi-square p = 0.25, 218 064
     evaluations, 680 s loaded (the shear whenever it could be fitted: 199 / 240, 18 at the
     cap, p = 0.031, 303 119 evaluations, 1029 s); 16 runs stayed plain throughout, 4 took
     the shear at the first choice (513 rows per chain) and dropped it at the next (705);
   - the thesis-scale benchmark, three seeds against the same AM run: plain throughout
     (the shear did not win by the margin before convergence), 2048 / 2048 / 2496 draws per
     chain, 8073 / 8128 / 9817 evaluations (the shear always: 10767 / 13783 / 14247),
     largest quantile difference 1.84 / 3.54 / 2.94 Monte-Carlo standard errors (the plain
     component at ``gauss_scale = 1`` measured 2.83 / 3.48 / 4.31), q95 below AM's in 22
     of 36, worst ESS per 1000 evaluations 69.9 (11.7x AM's). So there the over-dispersion,
     not the shear, keeps the tails: the shear stays for posteriors whose held-out score
     it lowers by the margin (the narrow banana of the tests).

4. Every ``check_every`` kept rows the rank-normalised split R-hat and the bulk ESS of every
   parameter are computed (Vehtari et al. 2021); the run stops as soon as both targets hold
   (``stop_on_convergence``; at ``confirm_checks`` consecutive checks), or at ``n_draws``
   kept rows per chain, unconverged — the result then says so (``success = False``).

Chains start at over-dispersed points (the caller's ``initial_points``), so R-hat compares
chains that started apart; the proposal is shared (adapted on the chains' pooled draws, so
the chains are not strictly independent once it has been refit), which is the limitation to
keep in mind: a posterior mode the proposal never reaches is missed by every
chain alike, and a posterior far from Gaussian (e.g. a model that cannot fit the data) gives a
low acceptance rate; the run then stops at its cap, unconverged, and says so. The
posterior-predictive check of the workflow and the agreement with a long AM
run in ``benchmarks/bench_identification.py`` are the guards against that.

Determinism and resume: the random numbers of a generation depend only on the generation
index (one :class:`numpy.random.Generator` for the run), the convergence checks are
deterministic functions of the draws, and the complete state is checkpointed atomically at
check points, so a run killed at any moment and resumed gives the same draws bit for bit.

References
----------
L. Tierney, "Markov chains for exploring posterior distributions", Ann. Statist. 22(4),
1701-1728, 1994.
T. Hesterberg, "Weighted average importance sampling and defensive mixture distributions",
Technometrics 37(2), 185-194, 1995.
H. Haario, E. Saksman, J. Tamminen, "Adaptive proposal distribution for random walk
Metropolis algorithm", Computational Statistics 14, 375-395, 1999 (the banana twist).
G. O. Roberts, J. S. Rosenthal, "Coupling and ergodicity of adaptive Markov chain Monte Carlo
algorithms", J. Appl. Prob. 44, 458-475, 2007.
P. Giordani, R. Kohn, "Adaptive independent Metropolis-Hastings by fast estimation of mixtures
of normals", J. Comput. Graph. Stat. 19(2), 243-259, 2010.
A. Vehtari, A. Gelman, D. Simpson, B. Carpenter, P.-C. Bürkner, "Rank-normalization,
folding, and localization: an improved R-hat", Bayesian Analysis 16(2), 2021.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import solve_triangular
from scipy.special import gammaln, logsumexp

from hydrolab.errors import CheckpointWarning, ParameterError
from hydrolab.mcmc import checkpoint as ckpt
from hydrolab.mcmc.diagnostics import diagnostics
from hydrolab.mcmc.posterior import Posterior
from hydrolab.mcmc.settings import IMHSettings
from hydrolab.mcmc.shear import ROWS_PER_COEF, QuadraticShear, default_sizes, n_features
from hydrolab.mcmc.space import ParameterSpace

NEG_INF = -math.inf
STATE_FORMAT = 1
#: Changes of the sheared/plain choice allowed in a run (:func:`_choose_shear`): after
#: them the choice stays, so the adaptation diminishes whatever the held-out scores do
#: [INFERRED: 4 covers the sequences measured on the benchmark problems, where the
#: choice settles after 0-3 changes].
MAX_CHOICE_CHANGES = 4
#: Relative margin by which a candidate's held-out score must beat the one in use before the
#: choice changes (either way) [INFERRED: on a Gaussian target in 4-D the two scores differ
#: by up to 6 % on noise alone; where the shear helps (a narrow banana, the thesis-scale
#: identification) it lowers the score by 20-90 %; on the thesis-scale draws the plain
#: component came within 4 % of the shear late in a run].
SHEAR_MARGIN = 0.1
#: The choice is revisited when the rows per chain have grown by this factor since it was
#: last made (a geometric schedule: a handful of choices per run, each on clearly more
#: data; scoring both candidates costs two shear fits, 0.4-1.8 s at 1000-5000 rows per
#: chain with 24 parameters on a loaded 2-core machine) [INFERRED].
CHOICE_GROWTH = 1.25


class MixtureProposal:
    """``(1 - w) N(mu, C) + w t_nu(mu0, s^2 C0)`` in ``d`` dimensions: draws and log-density.

    The Gaussian component is the adapted one; the heavy-tailed component stays at the
    initial (Laplace) mean and covariance ``mu0, C0`` (default: the Gaussian's), so the
    proposal keeps a fixed lower bound whatever the adaptation does (containment).

    With ``log_mask`` the mixture is defined on ``v``: ``v_i = log(u_i)`` where the mask is
    set, ``v_i = u_i`` elsewhere; ``mu``, ``C``, ``mu0``, ``C0`` are in ``v``, draws are
    returned in ``u`` and :meth:`log_density` is the density of ``u``, i.e. of ``v`` plus
    the log-Jacobian ``-sum_i log(u_i)`` over the masked coordinates (a log-normal
    proposal for those: right-skewed, and straight along a ridge ``u_i u_j = const``).
    """

    def __init__(self, mu, cov, settings: IMHSettings, mu0=None, cov0=None, log_mask=None,
                 shear: QuadraticShear | None = None):
        self.mu = np.array(mu, dtype=float)
        cov = 0.5 * (np.asarray(cov, dtype=float) + np.asarray(cov, dtype=float).T)
        self.L = np.linalg.cholesky(cov)
        self.mu0 = self.mu.copy() if mu0 is None else np.array(mu0, dtype=float)
        cov0 = cov if cov0 is None else 0.5 * (np.asarray(cov0) + np.asarray(cov0).T)
        self.L0 = np.linalg.cholesky(cov0)
        self.d = self.mu.size
        self.log_mask = (np.zeros(self.d, dtype=bool) if log_mask is None
                         else np.asarray(log_mask, dtype=bool))
        self.w = float(settings.tail_weight)
        self.nu = float(settings.tail_df)
        self.s = float(settings.tail_scale)
        # the Gaussian component: N(mu, c^2 C), or, with a shear, N(mean', c^2 C') of the
        # sheared coordinates y' (its density in v carries the constant |det W|)
        c = float(settings.gauss_scale)
        self.shear = shear
        if shear is None:
            self.Lg = self.L if c == 1.0 else c * self.L
            log_det = 0.0
        else:
            self.Lg = shear.chol if c == 1.0 else c * shear.chol
            log_det = shear.log_det
        # explicit inverses of the triangular factors: the density is then two small
        # matrix products (LAPACK's triangular solve on 32 columns was measured at 7-30 ms
        # a call on a loaded machine, against microseconds for the product)
        self._Lg_inv = solve_triangular(self.Lg, np.eye(self.d), lower=True)
        self._L0_inv = solve_triangular(self.L0, np.eye(self.d), lower=True)
        d = self.d
        self._cn = (-float(np.sum(np.log(np.diag(self.Lg)))) - 0.5 * d * math.log(2 * math.pi)
                    + log_det)
        nu = self.nu
        self._ct = (gammaln(0.5 * (nu + d)) - gammaln(0.5 * nu) - 0.5 * d * math.log(nu * math.pi)
                    - d * math.log(self.s) - float(np.sum(np.log(np.diag(self.L0)))))

    @property
    def cov(self):
        """The Gaussian component's covariance ``C`` (in ``v``)."""
        return self.L @ self.L.T

    def to_v(self, U):
        """Proposal coordinates ``v`` of internal points ``U`` (n, d) (a new array)."""
        V = np.array(U, dtype=float, ndmin=2)
        if self.log_mask.any():
            with np.errstate(divide="ignore", invalid="ignore"):
                V[:, self.log_mask] = np.log(V[:, self.log_mask])
        return V

    def to_u(self, V):
        """Internal points of proposal coordinates ``V`` (n, d), in place."""
        if self.log_mask.any():
            with np.errstate(over="ignore"):
                V[:, self.log_mask] = np.exp(V[:, self.log_mask])
        return V

    def draw_v(self, comp_u, z, chi2):
        """Proposals in ``v`` from fixed random numbers: ``comp_u`` uniforms (n,), ``z``
        normals (n, d), ``chi2`` chi-square(nu) variates (n,)."""
        tail = comp_u < self.w
        scale = self.s * np.sqrt(self.nu / np.maximum(chi2, 1e-300))
        if self.shear is None:
            out = self.mu + z @ self.Lg.T
        else:
            out = self.shear.inverse(self.shear.mean + z @ self.Lg.T)
        if tail.any():
            out[tail] = self.mu0 + (z[tail] @ self.L0.T) * scale[tail, None]
        return out

    def draw(self, comp_u, z, chi2):
        """Proposals in ``u`` (:meth:`draw_v` mapped back)."""
        return self.to_u(self.draw_v(comp_u, z, chi2))

    def log_jacobian(self, U):
        """``log |dv/du|`` at the rows of ``U`` (n,)."""
        U = np.atleast_2d(U)
        if not self.log_mask.any():
            return np.zeros(U.shape[0])
        with np.errstate(divide="ignore", invalid="ignore"):
            return -np.sum(np.log(U[:, self.log_mask]), axis=1)

    def log_density(self, U):
        """Log-density of ``u`` at the rows of ``U`` (n, d)."""
        U = np.atleast_2d(U)
        V = self.to_v(U)
        if self.shear is None:
            r = self._Lg_inv @ (V - self.mu).T
        else:
            r = self._Lg_inv @ (self.shear.forward(V) - self.shear.mean).T
        ln = self._cn - 0.5 * np.einsum("ij,ij->j", r, r)
        if self.w > 0:
            r0 = self._L0_inv @ (V - self.mu0).T
            m0 = np.einsum("ij,ij->j", r0, r0)
            lt = self._ct - 0.5 * (self.nu + self.d) * np.log1p(m0 / (self.nu * self.s ** 2))
            ln = np.logaddexp(math.log1p(-self.w) + ln, math.log(self.w) + lt)
        return ln + self.log_jacobian(U)


@dataclass(frozen=True, eq=False)
class IMHTask:
    """Everything :func:`run_imh` needs (picklable: it may run on a Dask worker)."""

    model: object
    space: ParameterSpace
    settings: IMHSettings
    starts: np.ndarray          # (K, d) internal
    mu: np.ndarray
    cov: np.ndarray
    n_tune: int
    n_draws: int
    seed: np.random.SeedSequence
    fingerprint: dict
    checkpoint_dir: str | None
    checkpoint_interval: float
    resume: bool
    progress: bool


@dataclass(slots=True, eq=False)
class IMHState:
    """The complete state of a run (what a checkpoint holds); made by :meth:`empty`.

    ``chain``, ``lp_chain``, ``acc``, ``evals``, ``s2_chain``, ``ss_chain``: per-chain rows
    (``i`` filled); ``x``, ``rest``, ``ss``, ``inv_s2``, ``lp``, ``logq``: each chain's current
    point (internal), the non-likelihood log-density, sums of squares, inverse error variances,
    log-posterior and proposal log-density; ``mu``, ``cov``: the Gaussian component of the
    proposal; ``use_shear``, ``choice_changes``, ``choice_rows``, ``choices``: the sheared/plain
    choice in use, how often it changed, the rows per chain when it was last made, and
    ``[rows, plain score, sheared score, use_shear]`` of each (:func:`_choose_shear`);
    ``checks``: ``[kept, max R-hat, min ESS]`` of each convergence check.
    """

    rng: np.random.Generator
    chain: np.ndarray
    lp_chain: np.ndarray
    acc: np.ndarray
    evals: np.ndarray
    s2_chain: np.ndarray
    ss_chain: np.ndarray
    x: np.ndarray
    rest: np.ndarray
    ss: np.ndarray
    inv_s2: np.ndarray
    lp: np.ndarray
    logq: np.ndarray
    n_evals: np.ndarray
    n_accept: np.ndarray
    i: int = 0
    mu: np.ndarray | None = None
    cov: np.ndarray | None = None
    adapted: bool = False
    shear_rows: int = 0
    use_shear: bool = False
    choice_changes: int = 0
    choice_rows: int = 0
    choices: list = field(default_factory=list)
    checks: list = field(default_factory=list)
    converged: bool = False
    done: bool = False

    @classmethod
    def empty(cls, K: int, d: int, nc: int, cap: int, rng) -> IMHState:
        """No row filled: ``K`` chains of ``cap`` rows, dimension ``d``, ``nc`` channels."""
        return cls(rng=rng, chain=np.zeros((K, cap, d)), lp_chain=np.full((K, cap), np.nan),
                   acc=np.zeros((K, cap), dtype=np.int8),
                   evals=np.zeros((K, cap), dtype=np.int8), s2_chain=np.zeros((K, cap, nc)),
                   ss_chain=np.zeros((K, cap, nc)), x=np.zeros((K, d)), rest=np.zeros(K),
                   ss=np.zeros((K, nc)), inv_s2=np.ones((K, nc)), lp=np.zeros(K),
                   logq=np.zeros(K), n_evals=np.zeros(K, dtype=np.int64),
                   n_accept=np.zeros(K, dtype=np.int64))


def _layout(n_chains, n_tune, n_draws, settings: IMHSettings):
    m = max(1, settings.lanes // n_chains)
    tune_rows = 1 + m * math.ceil(max(n_tune - 1, 0) / m)
    cap = tune_rows + m * math.ceil(n_draws / m)
    check = m * math.ceil(settings.check_every / m)
    first = m * math.ceil(max(settings.min_draws, 1) / m)
    return m, tune_rows, cap, check, first


def _start(task: IMHTask, post: Posterior) -> IMHState:
    K, d = task.starts.shape
    nc = post.n_channels
    _, _, cap, _, _ = _layout(K, task.n_tune, task.n_draws, task.settings)
    st = IMHState.empty(K, d, nc, cap, np.random.Generator(np.random.PCG64(task.seed)))
    st.mu, st.cov = _laplace_v(task, log_mask(task.space, task.settings))
    prop = _proposal(st, task)
    rest, ss, ok = post.evaluate_batch(task.starts)
    if not np.all(ok) or not np.all(rest > NEG_INF):
        raise ParameterError("a chain start is outside the bounds or its model evaluation "
                             "failed")
    s2 = post.model.arrays()["sigma2"]
    st.x = task.starts.copy()
    st.rest = rest
    st.ss = ss
    st.inv_s2 = np.tile(1.0 / s2, (K, 1))
    st.lp = rest - 0.5 * np.einsum("kc,kc->k", ss, st.inv_s2)
    st.logq = prop.log_density(st.x)
    st.n_evals += 1
    st.chain[:, 0] = st.x
    st.lp_chain[:, 0] = st.lp
    st.evals[:, 0] = 1
    st.s2_chain[:, 0] = 1.0 / st.inv_s2
    st.ss_chain[:, 0] = ss
    st.i = 1
    return st


def _generation(st: IMHState, post: Posterior, prop: MixtureProposal, m: int,
                rw_steps: int = 0, rw_scale: float = 0.0):
    """One generation: ``K m`` proposals, one batch evaluation, sequential MH + Gibbs."""
    K, d = st.x.shape
    rng = st.rng
    n = K * m
    nu = prop.nu
    comp = rng.random(n)
    z = rng.standard_normal((n, d))
    chi2 = 2.0 * rng.standard_gamma(0.5 * nu, size=n)
    logu = np.log1p(-rng.random(n))
    gibbs = post.model.update_sigma
    arr = post.model.arrays()
    gam = rng.standard_gamma(arr["shape"], size=(n, post.n_channels))
    V = prop.draw_v(comp, z, chi2)
    n_rw = min(rw_steps, m)
    if n_rw:
        # the first n_rw rows of each chain's generation are random-walk steps (symmetric in
        # the proposal coordinates v) from its state at the start of the generation (known
        # now: they come first)
        rw = np.zeros(n, dtype=bool)
        for k in range(K):
            rw[k * m:k * m + n_rw] = True
        V[rw] = (prop.to_v(np.repeat(st.x, m, axis=0)[rw])
                 + rw_scale * (z[rw] @ prop.L.T))
    Y = prop.to_u(V)
    lq = prop.log_density(Y)
    # a random walk symmetric in v has the Hastings ratio |du/dv|(y) / |du/dv|(x)
    ljac_y = -prop.log_jacobian(Y) if n_rw else None
    rest, ss, inb = post.evaluate_batch(Y)
    n0s20 = arr["n0s20"]
    i0 = st.i
    for k in range(K):
        x, r, s, inv, lp, lqx = st.x[k], st.rest[k], st.ss[k], st.inv_s2[k], st.lp[k], st.logq[k]
        ljac_x = -float(prop.log_jacobian(x)[0]) if n_rw else 0.0
        nacc = 0
        for j in range(m):
            q = k * m + j
            acc = 0
            if rest[q] > NEG_INF:
                lpy = rest[q] - 0.5 * float(ss[q] @ inv)
                ratio = ((lpy - lp) + (ljac_y[q] - ljac_x) if j < n_rw
                         else (lpy - lp) + (lqx - lq[q]))
                if logu[q] <= ratio:
                    x, r, s, lp, lqx = Y[q], rest[q], ss[q], lpy, lq[q]
                    acc = 1
            if gibbs:
                inv = 2.0 * gam[q] / (n0s20 + s)
                lp = r - 0.5 * float(s @ inv)
            row = i0 + j
            st.chain[k, row] = x
            st.lp_chain[k, row] = lp
            st.acc[k, row] = acc
            st.evals[k, row] = int(inb[q])
            st.s2_chain[k, row] = 1.0 / inv
            st.ss_chain[k, row] = s
            nacc += acc
        st.x[k], st.rest[k], st.ss[k], st.inv_s2[k], st.lp[k], st.logq[k] = x, r, s, inv, lp, lqx
        st.n_accept[k] += nacc
        st.n_evals[k] += int(inb[k * m:(k + 1) * m].sum())
    st.i = i0 + m


def _adapt(st: IMHState, task: IMHTask, upto: int):
    """Refit the Gaussian component to every row so far (all chains pooled, start rows
    excluded), merged with the Laplace mean/covariance carrying ``adapt_weight`` draws; in
    the proposal coordinates ``v`` (:func:`log_mask`). With ``shear``, also decide whether
    the component is sheared (:func:`_choose_shear`)."""
    mask = log_mask(task.space, task.settings)
    X = _rows_v(st.chain[:, 1:upto], mask)
    if X.shape[0] >= 2:
        mu, cov = _merge_laplace(task, mask, X)
        try:
            np.linalg.cholesky(cov)
            st.mu, st.cov = mu, cov
            st.shear_rows = upto
        except np.linalg.LinAlgError:
            pass
    if task.settings.shear and st.shear_rows > 1:
        if task.settings.shear_select:
            if st.shear_rows >= CHOICE_GROWTH * st.choice_rows:
                _choose_shear(st, task, st.shear_rows, mask)
        else:
            st.use_shear = True
    st.adapted = True
    return _proposal(st, task)


def _rows_v(rows, mask):
    """Rows ``(..., d)`` of internal points as a ``(n, d)`` array in the proposal coordinates."""
    X = np.asarray(rows, dtype=float).reshape(-1, rows.shape[-1])
    if mask.any():
        X = X.copy()
        X[:, mask] = np.log(X[:, mask])
    return X


def _merge_laplace(task: IMHTask, mask, X):
    """Mean and covariance of the rows ``X`` (in ``v``) merged with the Laplace fit carrying
    ``adapt_weight`` draws (default ``20 d``)."""
    n, d = X.shape
    w0 = 20 * d if task.settings.adapt_weight is None else task.settings.adapt_weight
    mu0, cov0 = _laplace_v(task, mask)
    mu = (w0 * mu0 + n * X.mean(axis=0)) / (w0 + n)
    cov = (w0 * cov0 + (n - 1) * np.cov(X.T)) / (w0 + n - 1)
    return mu, cov


def holding_spread(log_w) -> float:
    """``log(mean(w) mean(1/w))`` of importance weights ``w = pi/q`` given as ``log_w`` at
    draws of ``pi`` (any normalisation: the value does not depend on it).

    With ``q`` normalised and inside the support, ``E_pi[1/w] = 1`` and ``E_pi[w] =
    1 + chi^2(pi || q)``: an independence sampler holds a point of normalised weight ``w``
    for about ``w`` rows (its acceptance probability from there is about ``1/w`` when ``w``
    is large), so ``E_pi[w]`` is its mean holding time, and its spectral gap is
    ``1/sup w`` (Mengersen & Tweedie 1996; Liu 1996). For log-normal weights the value is
    ``Var log w``; unlike the variance it counts the heavy upper tail of ``w`` in full.
    """
    lw = np.asarray(log_w, dtype=float)
    lw = lw - lw.mean()
    n = lw.size
    return float(logsumexp(lw) + logsumexp(-lw) - 2.0 * math.log(n))


def _choose_shear(st: IMHState, task: IMHTask, upto: int, mask):
    """Choose the sheared or the plain Gaussian component by :func:`holding_spread` on
    held-out rows (the choice is stored in ``st.use_shear``; ``st.choices`` records it).

    Both candidates are fitted as the sampler fits them (:func:`_merge_laplace`, then the
    shear) to the rows ``1 .. upto`` of half the chains (even-numbered, then odd-numbered)
    and scored on the later rows ``upto // 2 .. upto`` of the other half, against the
    log-posterior the rows already carry (at the pooled mean error variances): no model
    evaluation. With one chain, fitted on the first half of its rows and scored on the
    second. The choice changes when the other candidate's score is lower than that of the
    one in use by the relative margin ``SHEAR_MARGIN`` (a run starts plain); it changes at most
    ``MAX_CHOICE_CHANGES`` times in a run, so that the adaptation settles. The caller makes
    it at the adaptations where the rows have grown by ``CHOICE_GROWTH`` since the last one
    (``st.choice_rows``).
    """
    K, _, d = st.chain.shape
    lp = _rows_log_post(st, upto)
    if K >= 2:
        folds = [([k for k in range(K) if k % 2 == f], [k for k in range(K) if k % 2 != f])
                 for f in (0, 1)]
        splits = [(st.chain[a, 1:upto], st.chain[b, upto // 2:upto], lp[b, upto // 2:upto])
                  for a, b in folds]
    else:
        mid = max(2, upto // 2)
        splits = [(st.chain[:, 1:mid], st.chain[:, mid:upto], lp[:, mid:upto])]
    mu0, cov0 = _laplace_v(task, mask)
    score = {}
    for sheared in (False, True):
        vals = []
        for fit_rows, ev_rows, ev_lp in splits:
            X = _rows_v(fit_rows, mask)
            if X.shape[0] < 2 or ev_lp.size < 2:
                return
            mu, cov = _merge_laplace(task, mask, X)
            sh = _fit_shear(mu, cov, X) if sheared else None
            if sheared and sh is None:
                return  # too few rows in a half to fit the shear: keep the choice
            try:
                q = MixtureProposal(mu, cov, task.settings, mu0, cov0, log_mask=mask,
                                    shear=sh)
            except np.linalg.LinAlgError:
                return
            E = ev_rows.reshape(-1, d)
            vals.append(holding_spread(ev_lp.ravel() - q.log_density(E)))
        score[sheared] = float(np.mean(vals))
    # change only when the other candidate scores lower by the margin (hysteresis)
    if st.use_shear:
        want = not score[False] < (1.0 - SHEAR_MARGIN) * score[True]
    else:
        want = score[True] < (1.0 - SHEAR_MARGIN) * score[False]
    if want != st.use_shear and st.choice_changes < MAX_CHOICE_CHANGES:
        st.use_shear = want
        st.choice_changes += 1
    st.choice_rows = int(upto)
    st.choices.append([int(upto), score[False], score[True], bool(st.use_shear)])


def _rows_log_post(st: IMHState, upto: int):
    """The log-posterior of the rows ``0 .. upto`` (K, upto) at one set of error variances
    (the inverse variances averaged over those rows): the rows store it at each row's own
    Gibbs draw, ``lp = rest - SS . inv_s2 / 2``."""
    inv = 1.0 / st.s2_chain[:, :upto]
    ss = st.ss_chain[:, :upto]
    rest = st.lp_chain[:, :upto] + 0.5 * np.einsum("knc,knc->kn", ss, inv)
    inv_bar = inv[:, 1:].reshape(-1, inv.shape[-1]).mean(axis=0)
    return rest - 0.5 * ss @ inv_bar


def log_mask(space: ParameterSpace, settings: IMHSettings) -> np.ndarray:
    """Coordinates proposed on the log scale: with ``settings.log_proposal``, those with a
    positive lower bound that the space does not already sample on the log scale."""
    if not settings.log_proposal:
        return np.zeros(space.dim, dtype=bool)
    kinds = np.array(space.kinds)
    return (kinds != "log") & (np.asarray(space.u_lower) > 0)


def _laplace_v(task: IMHTask, mask):
    """The Laplace mean and covariance in the proposal coordinates (the covariance of
    ``log u`` by the delta method, ``C_ij / (mu_i mu_j)`` on the log coordinates)."""
    mu = np.array(task.mu, dtype=float)
    cov = np.array(task.cov, dtype=float)
    if mask.any():
        g = np.where(mask, 1.0 / np.where(mask, mu, 1.0), 1.0)
        cov = cov * np.outer(g, g)
        mu[mask] = np.log(mu[mask])
    return mu, cov


def _proposal(st, task):
    mask = log_mask(task.space, task.settings)
    mu0, cov0 = _laplace_v(task, mask)
    return MixtureProposal(st.mu, st.cov, task.settings, mu0, cov0, log_mask=mask,
                           shear=_shear(st, task, mask))


def _shear(st, task, mask):
    """The quadratic shear of the Gaussian component (:mod:`hydrolab.mcmc.shear`), fitted
    to the rows ``1 .. st.shear_rows`` of every chain (the same rows as the last refit of
    ``mu``/``C``, so a resumed run rebuilds the same one) when the last adaptation chose it
    (``st.use_shear``); None otherwise or without enough rows."""
    if not task.settings.shear or not st.use_shear or st.shear_rows <= 1:
        return None
    return _fit_shear(st.mu, st.cov, _rows_v(st.chain[:, 1:st.shear_rows], mask))


def _fit_shear(mu, cov, X):
    """:class:`~hydrolab.mcmc.shear.QuadraticShear` of the rows ``X`` (in ``v``) whitened by
    ``mu``, ``cov``; None with fewer than ``ROWS_PER_COEF`` rows per coefficient."""
    n, d = X.shape
    m, p = default_sizes(d)
    if m < 1 or n < ROWS_PER_COEF * n_features(p):
        return None
    try:
        return QuadraticShear(mu, cov, X, m, p)
    except np.linalg.LinAlgError:
        return None


# ----------------------------------------------------------------------- checkpoint
def _save(path, st: IMHState, fingerprint):
    i = st.i
    meta = {"format": STATE_FORMAT, "fingerprint": fingerprint, "i": i,
            "adapted": st.adapted, "shear_rows": st.shear_rows, "use_shear": st.use_shear,
            "choice_changes": st.choice_changes, "choice_rows": st.choice_rows,
            "choices": st.choices, "checks": st.checks,
            "converged": st.converged,
            "done": st.done, "rng": st.rng.bit_generator.state}
    ckpt.write_npz_atomic(path, keep_previous=True, arrays={
        "meta": np.array(json.dumps(meta)), "chain": st.chain[:, :i],
        "lp_chain": st.lp_chain[:, :i], "acc": st.acc[:, :i], "evals": st.evals[:, :i],
        "s2_chain": st.s2_chain[:, :i], "ss_chain": st.ss_chain[:, :i], "x": st.x,
        "rest": st.rest, "ss": st.ss, "inv_s2": st.inv_s2, "lp": st.lp, "logq": st.logq,
        "n_evals": st.n_evals, "n_accept": st.n_accept, "mu": st.mu, "cov": st.cov})


def _load(path, task: IMHTask, post: Posterior):
    arrays = ckpt.read_npz(path, "imh checkpoint")
    meta = json.loads(str(arrays["meta"][()]))
    if meta.get("format") != STATE_FORMAT or meta.get("fingerprint") != task.fingerprint:
        fp = meta.get("fingerprint") or {}
        diff = sorted(k for k in set(fp) | set(task.fingerprint)
                      if fp.get(k) != task.fingerprint.get(k))
        raise ParameterError(f"checkpoint {str(path)!r} belongs to a different run (differs "
                             f"in: {', '.join(diff) or 'format'})")
    K, d = task.starts.shape
    _, _, cap, _, _ = _layout(K, task.n_tune, task.n_draws, task.settings)
    bit_gen = getattr(np.random, meta["rng"]["bit_generator"])()
    bit_gen.state = meta["rng"]
    st = IMHState.empty(K, d, post.n_channels, cap, np.random.Generator(bit_gen))
    i = int(meta["i"])
    st.i = i
    for name in ("chain", "lp_chain", "acc", "evals", "s2_chain", "ss_chain"):
        getattr(st, name)[:, :i] = arrays[name]
    for name in ("x", "rest", "ss", "inv_s2", "lp", "logq", "mu", "cov"):
        setattr(st, name, arrays[name].copy())
    st.n_evals = arrays["n_evals"].astype(np.int64)
    st.n_accept = arrays["n_accept"].astype(np.int64)
    st.adapted = bool(meta["adapted"])
    st.shear_rows = int(meta.get("shear_rows", 0))
    # a checkpoint written before the sheared/plain choice existed used the shear whenever
    # it could be fitted
    st.use_shear = bool(meta.get("use_shear", task.settings.shear))
    st.choice_changes = int(meta.get("choice_changes", 0))
    st.choice_rows = int(meta.get("choice_rows", 0))
    st.choices = meta.get("choices", [])
    st.checks = meta["checks"]
    st.converged = bool(meta["converged"])
    st.done = bool(meta["done"])
    return st


# ------------------------------------------------------------------------------ run
def _streak(checks, s: IMHSettings) -> int:
    """How many of the latest convergence checks in a row met both targets."""
    n = 0
    for _, mr, me in reversed(checks):
        if not (mr <= s.rhat_target and me >= s.ess_target):
            break
        n += 1
    return n


def _resume_or_start(task: IMHTask, post: Posterior, path) -> IMHState:
    """The state in the checkpoint ``path`` when resuming (a damaged latest generation falls
    back to the previous one, or the run restarts from its seed: the same draws, reported by
    name, :func:`~hydrolab.mcmc.checkpoint.repair_generations`), else a fresh start (saved
    at once when checkpointing)."""
    if path is not None and task.resume:
        note = ckpt.repair_generations(path, lambda p: _load(p, task, post), "imh run",
                                       lambda st_: f"row {st_.i}")
        if note:
            warnings.warn(note, CheckpointWarning, stacklevel=3)
        if path.exists():
            return _load(path, task, post)
    st = _start(task, post)
    if path is not None:
        _save(path, st, task.fingerprint)
    return st


def run_imh(task: IMHTask) -> dict:
    """Run (or resume) a batched independence sampler; module level for executors."""
    post = Posterior(task.model, task.space)
    s = task.settings
    K = task.starts.shape[0]
    m, tune_rows, cap, check, first = _layout(K, task.n_tune, task.n_draws, s)
    t0 = time.perf_counter()
    path = None if task.checkpoint_dir is None else ckpt.run_path(task.checkpoint_dir)
    st = _resume_or_start(task, post, path)
    prop = _proposal(st, task)
    bar = None
    if task.progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=cap, initial=st.i, desc=f"imh {K} chains", leave=True,
                   mininterval=0.5)
    last = time.monotonic()
    try:
        while not st.done:
            _generation(st, post, prop, m, s.rw_steps,
                        s.rw_scale * 2.4 / math.sqrt(st.x.shape[1]))
            if bar is not None:
                bar.update(m)
            if st.i == tune_rows and not st.adapted and task.n_tune > 1:
                prop = _adapt(st, task, tune_rows)
                st.logq = prop.log_density(st.x)
            kept = st.i - tune_rows
            at_check = kept >= first and (kept - first) % check == 0
            if at_check or st.i >= cap:
                mr, me, _, _ = diagnostics(st.chain[:, tune_rows:st.i])
                st.checks.append([int(kept), mr, me])
                ok = mr <= s.rhat_target and me >= s.ess_target
                if ok and s.stop_on_convergence and _streak(st.checks, s) >= s.confirm_checks:
                    st.converged, st.done = True, True
                elif st.i >= cap:
                    st.converged, st.done = ok, True
                elif s.adapt_continuously:
                    prop = _adapt(st, task, st.i)
                    st.logq = prop.log_density(st.x)
                now = time.monotonic()
                if path is not None and (st.done or now - last >= task.checkpoint_interval):
                    _save(path, st, task.fingerprint)
                    last = now
    finally:
        if bar is not None:
            bar.close()
    i = st.i
    return {"draws": task.space.to_natural(st.chain[:, :i]), "lp": st.lp_chain[:, :i].copy(),
            "acc": st.acc[:, :i].copy(), "evals": st.evals[:, :i].copy(),
            "sigma2": st.s2_chain[:, :i].copy(), "ss": st.ss_chain[:, :i].copy(),
            "n_accept": st.n_accept.copy(), "n_evals": st.n_evals.copy(),
            "cov": st.cov.copy(), "mu": st.mu.copy(), "tune_rows": tune_rows,
            "checks": list(st.checks), "converged": st.converged,
            "shear_choices": list(st.choices),
            "elapsed": time.perf_counter() - t0, "per_generation": m}
