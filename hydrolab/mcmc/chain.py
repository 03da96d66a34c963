"""One AM/DRAM chain: its state and the sampler loop (mcmcstat ``mcmcrun.m``, docs/model.md §3.4).

The loop runs in *blocks* of iterations over which the proposal factor ``R`` is constant:
a block ends at every adaptation point (each ``adapt_interval`` rows), every
:data:`BLOCK_ROWS` rows and at the end of the run. At the start of a block all the random
numbers the block can use are drawn at once, a fixed amount per iteration whether or not it
is used (``n_try`` normal vectors and ``n_try`` uniforms, plus one standard-gamma variate per
channel when the error variances are Gibbs-sampled). The proposal steps ``z R_k`` and the
Gaussian DR ratio are computed for the block with one matrix product, so the Python loop
does only scalar work, one vector add and the model call. Because the stream consumed per
block depends on nothing but the iteration index, the state at a block boundary (which is
where checkpoints are written) determines all later draws: a resumed run is bit-identical.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydrolab.mcmc._bounds import inside
from hydrolab.mcmc.adaptation import covariance_update, scaled_cholesky
from hydrolab.mcmc.delayed_rejection import alpha2, alpha_recursive
from hydrolab.mcmc.posterior import Posterior
from hydrolab.mcmc.settings import DRAMSettings

#: Longest block of iterations sharing one batch of random numbers. Part of the definition of
#: the random stream: changing it changes the draws for a given seed.
BLOCK_ROWS = 500

NEG_INF = -math.inf


@dataclass(slots=True, eq=False)
class ChainState:
    """Complete state of one chain (everything a checkpoint must hold); made by
    :meth:`empty`, filled by :func:`initial_state`, advanced in place by :func:`advance`.

    Attributes
    ----------
    d, n_total : int
        Dimension and rows of the whole run (warm-up included).
    rng : numpy.random.Generator
    n_accept : ndarray (n_try,)
        Acceptances per DR stage.
    chain, lp_chain, stage, evals, s2_chain, ss_chain : ndarray
        Per-row records: draws (internal), log-posterior, accepting DR stage (0 = rejected),
        model calls in that iteration, error variances and sums of squares.
    i : int
        Rows filled so far (row 0 is the start).
    x, lp, rest, ss, sigma2
        Current point (internal coordinates), its log-posterior, the non-likelihood part of it,
        its per-channel sums of squares and the current error variances.
    R : ndarray (d, d)
        Upper Cholesky factor of the stage-1 proposal covariance (``y = x + z R``).
    mean, cov, weight, last_adapt
        Running adaptation statistics (``covupd``) and the row of the last update.
    rej_since, n_since : int
        Rejections and iterations since the last adaptation point (burn-in scaling).
    n_evals, n_outbound : int
        Model calls, and proposals rejected by the bounds without a call.
    """

    d: int
    n_total: int
    rng: np.random.Generator
    n_accept: np.ndarray
    chain: np.ndarray
    lp_chain: np.ndarray
    stage: np.ndarray
    evals: np.ndarray
    s2_chain: np.ndarray
    ss_chain: np.ndarray
    i: int = 0
    x: np.ndarray | None = None
    lp: float = NEG_INF
    rest: float = NEG_INF
    ss: np.ndarray | None = None
    sigma2: np.ndarray | None = None
    R: np.ndarray | None = None
    mean: np.ndarray | None = None
    cov: np.ndarray | None = None
    weight: float = 0.0
    last_adapt: int = 0
    rej_since: int = 0
    n_since: int = 0
    n_evals: int = 0
    n_outbound: int = 0

    @classmethod
    def empty(cls, d: int, n_total: int, n_try: int, n_channels: int, rng) -> ChainState:
        """A state with no row filled: zeroed records for ``n_total`` rows of dimension ``d``,
        ``n_try`` DR stages and ``n_channels`` error variances (0 for a log-density)."""
        ny = max(n_channels, 0)
        return cls(d=d, n_total=n_total, rng=rng, n_accept=np.zeros(n_try, dtype=np.int64),
                   chain=np.zeros((n_total, d)), lp_chain=np.full(n_total, np.nan),
                   stage=np.zeros(n_total, dtype=np.int8),
                   evals=np.zeros(n_total, dtype=np.int8), s2_chain=np.zeros((n_total, ny)),
                   ss_chain=np.zeros((n_total, ny)))

    @property
    def done(self) -> bool:
        """True when every row is filled."""
        return self.i >= self.n_total

    def count_block(self, accepted, n_evals: int, n_outbound: int, rejected: int, n: int):
        """Add one block's counts: acceptances per DR stage, model calls, proposals out of
        bounds, rejections and iterations (``n``; also since the last adaptation point)."""
        self.n_accept += np.asarray(accepted, dtype=np.int64)
        self.n_evals += n_evals
        self.n_outbound += n_outbound
        self.rej_since += rejected
        self.n_since += n


def initial_state(post: Posterior, settings: DRAMSettings, R0, n_total, rng,
                  init_weight: int = 0) -> ChainState:
    """Start a chain at the space's ``u0`` with proposal factor ``R0`` (internal units).

    With ``init_weight > 0`` the adaptation recursion starts from mean ``u0`` and covariance
    ``R0^T R0 / scale^2`` carrying that weight (mcmcstat ``initqcovn``).
    """
    space = post.space
    st = ChainState.empty(space.dim, n_total, settings.n_try, post.n_channels, rng)
    u0 = np.array(space.u0, dtype=float)
    rest, ss = post.check_start(u0)
    st.x = u0
    st.rest = rest
    st.R = np.array(R0, dtype=float)
    if init_weight > 0:
        st.mean = u0.copy()
        st.cov = (st.R.T @ st.R) / settings.scale_for(space.dim) ** 2
        st.weight = float(init_weight)
    st.n_evals = 1
    if post.is_ss:
        st.ss = ss
        st.sigma2 = post.model.arrays()["sigma2"].copy()
        st.lp = rest - 0.5 * float(np.dot(ss, 1.0 / st.sigma2))
        st.s2_chain[0] = st.sigma2
        st.ss_chain[0] = ss
    else:
        st.lp = rest
    st.chain[0] = u0
    st.lp_chain[0] = st.lp
    st.evals[0] = 1
    st.i = 1
    st.n_since = 1
    return st


def next_boundary(i, n_total, settings: DRAMSettings) -> int:
    """Row count at which the block starting with ``i`` rows filled ends."""
    end = min(n_total, (i // BLOCK_ROWS + 1) * BLOCK_ROWS)
    if settings.adaptive:
        a = settings.adapt_interval
        end = min(end, (i // a + 1) * a)
    return end


def advance(st: ChainState, post: Posterior, settings: DRAMSettings, callback=None):
    """Run the chain until all ``n_total`` rows are filled.

    Parameters
    ----------
    st : ChainState
        Modified in place.
    post : Posterior
    settings : DRAMSettings
    callback : callable, optional
        ``callback(st, n_new)`` after every block (state consistent: a checkpoint may be taken).
    """
    scale = settings.scale_for(st.d)
    adapt_end = st.n_total if settings.adapt_end is None else settings.adapt_end
    while st.i < st.n_total:
        end = next_boundary(st.i, st.n_total, settings)
        n = end - st.i
        _run_block(st, post, settings, n)
        if (settings.adaptive and st.i % settings.adapt_interval == 0 and st.i <= adapt_end):
            _adapt(st, settings, scale)
        if callback is not None:
            callback(st, n)


def _adapt(st: ChainState, settings: DRAMSettings, scale: float):
    """mcmcstat adaptation step at an adaptation point (docs/model.md §3.4 items 6-7)."""
    if st.i < settings.burnin_time:
        rate = st.rej_since / max(st.n_since, 1)
        if rate > 0.95:
            st.R = st.R / settings.burnin_scale
        elif rate < 0.05:
            st.R = st.R * settings.burnin_scale
    else:
        st.mean, st.cov, st.weight = covariance_update(
            st.chain[st.last_adapt:st.i], st.mean, st.cov, st.weight
        )
        new_r = scaled_cholesky(st.cov, scale, settings.qcov_adjust)
        if new_r is not None:
            st.R = new_r
        st.last_adapt = st.i
    st.rej_since = 0
    st.n_since = 0


@dataclass(frozen=True, slots=True)
class BlockDraws:
    """The random numbers of one block and what the proposals need of them (see the module
    docstring: a fixed amount per iteration whether or not it is used)."""

    steps: list            # per DR stage k: (n, d) proposal steps z_k R / dr_scale
    logu: np.ndarray       # (n, n_try) log of uniforms on (0, 1]
    logu1: list            # logu[:, 0] as floats
    qlog: list | None      # n_try == 2: log Gaussian ratio of the stage-2 DR acceptance
    factors: list | None   # n_try > 2: Cholesky factor of each stage
    gam: np.ndarray | None       # Gibbs: (n, n_channels) standard-gamma variates
    n0s20: np.ndarray | None     # Gibbs: N0 S0^2 per channel


def block_draws(st: ChainState, post: Posterior, settings: DRAMSettings, n: int,
                gibbs: bool) -> BlockDraws:
    """Draw the block's random numbers from ``st.rng`` (normals, then uniforms, then, with
    Gibbs-sampled error variances, gammas: the order is part of the random stream)."""
    rng = st.rng
    ntry = settings.n_try
    z = rng.standard_normal((n, ntry, st.d))
    logu = np.log1p(-rng.random((n, ntry)))  # log of a uniform on (0, 1]
    gam = n0s20 = None
    if gibbs:
        arr = post.model.arrays()
        gam = rng.standard_gamma(arr["shape"], size=(n, post.n_channels))
        n0s20 = arr["n0s20"]
    R = st.R
    divs = settings.stage_divisors()
    steps = [z[:, 0, :] @ R]
    for k in range(1, ntry):
        steps.append((z[:, k, :] @ R) / divs[k])
    qlog = factors = None
    if ntry == 2:
        z1 = z[:, 0, :]
        w = z1 - z[:, 1, :] / divs[1]
        qlog = (-0.5 * (np.einsum("ij,ij->i", w, w) - np.einsum("ij,ij->i", z1, z1))).tolist()
    if ntry > 2:
        factors = [R / divs[k] for k in range(ntry)]
    return BlockDraws(steps, logu, logu[:, 0].tolist(), qlog, factors, gam, n0s20)


def _later_stages(post: Posterior, draws: BlockDraws, j: int, path: list, lps: list,
                  inv_s2):
    """DR stages 3.. of iteration ``j`` after stage 2 was rejected (``n_try > 2``): the first
    accepted stage as ``(stage, y, lp, rest, ss)`` (stage 0: none) and the counts
    ``(calls, out of bounds)``."""
    x = path[0]
    space = post.space
    lo, hi = np.ascontiguousarray(space.u_lower), np.ascontiguousarray(space.u_upper)
    is_ss = post.is_ss
    nev = n_out = 0
    for k in range(2, len(draws.steps)):
        yk = x + draws.steps[k][j]
        if space.is_bounded and not inside(yk, lo, hi):
            lpk, rk, ssk = NEG_INF, NEG_INF, None
            n_out += 1
        else:
            rk, ssk = post.evaluate(yk)
            nev += 1
            lpk = rk - 0.5 * float(ssk @ inv_s2) if (is_ss and rk > NEG_INF) else rk
        path.append(yk)
        lps.append(lpk)
        a = alpha_recursive(path, lps, draws.factors) if lpk > NEG_INF else 0.0
        if a > 0.0 and draws.logu[j, k] <= math.log(a):
            return (k + 1, yk, lpk, rk, ssk), (nev, n_out)
    return (0, None, None, None, None), (nev, n_out)


def _run_block(st: ChainState, post: Posterior, settings: DRAMSettings, n: int):
    """Run ``n`` iterations with the proposal factor ``st.R`` (the hot loop: scalar work, one
    vector add and the model call per stage; the random numbers are drawn up front)."""
    ntry = settings.n_try
    is_ss = post.is_ss
    gibbs = is_ss and post.model.update_sigma
    draws = block_draws(st, post, settings, n, gibbs)
    s1 = draws.steps[0]
    s2 = draws.steps[1] if ntry >= 2 else None
    qlog, logu, logu1, gam, n0s20 = draws.qlog, draws.logu, draws.logu1, draws.gam, draws.n0s20
    # ---- loop state in locals
    evaluate, bounded = post.evaluate, post.space.is_bounded
    lo, hi = np.ascontiguousarray(post.space.u_lower), np.ascontiguousarray(post.space.u_upper)
    x, lp, rest, ss = st.x, st.lp, st.rest, st.ss
    inv_s2 = 1.0 / st.sigma2 if is_ss else None
    chain, lpc, stg, evc = st.chain, st.lp_chain, st.stage, st.evals
    s2c, ssc = st.s2_chain, st.ss_chain
    acc = [0] * ntry
    n_evals = n_out = rej = 0
    i = st.i
    log = math.log
    for j in range(n):
        nev = 0
        stage = 0
        y = x + s1[j]
        if bounded and not inside(y, lo, hi):
            lp1 = NEG_INF
            n_out += 1
        else:
            r1, ss1 = evaluate(y)
            nev = 1
            lp1 = r1 - 0.5 * float(ss1 @ inv_s2) if (is_ss and r1 > NEG_INF) else r1
            if logu1[j] <= lp1 - lp:
                stage = 1
                x, lp, rest, ss = y, lp1, r1, ss1
        if stage == 0 and ntry >= 2:
            y2 = x + s2[j]
            if bounded and not inside(y2, lo, hi):
                lp2 = NEG_INF
                n_out += 1
            else:
                r2, ss2 = evaluate(y2)
                nev += 1
                lp2 = r2 - 0.5 * float(ss2 @ inv_s2) if (is_ss and r2 > NEG_INF) else r2
            if ntry == 2:
                a = alpha2(lp, lp1, lp2, qlog[j])
            else:
                a = alpha_recursive([x, y, y2], [lp, lp1, lp2], draws.factors)
            if a > 0.0 and logu[j, 1] <= log(a):
                stage = 2
                x, lp, rest, ss = y2, lp2, r2, ss2
            elif ntry > 2:
                (stage, yk, lpk, rk, ssk), (dn, do) = _later_stages(
                    post, draws, j, [x, y, y2], [lp, lp1, lp2], inv_s2)
                nev += dn
                n_out += do
                if stage:
                    x, lp, rest, ss = yk, lpk, rk, ssk
        if stage:
            acc[stage - 1] += 1
        else:
            rej += 1
        n_evals += nev
        if gibbs:
            # sigma2_c ~ IG((N0+N_c)/2, (N0 S0^2 + SS_c)/2) = (N0 S0^2 + SS_c) / (2 Gamma(shape))
            inv_s2 = 2.0 * gam[j] / (n0s20 + ss)
            lp = rest - 0.5 * float(ss @ inv_s2)
            s2c[i] = 1.0 / inv_s2
        elif is_ss:
            s2c[i] = st.sigma2
        if is_ss:
            ssc[i] = ss
        chain[i] = x
        lpc[i] = lp
        stg[i] = stage
        evc[i] = nev
        i += 1
    # ---- write back
    st.x, st.lp, st.rest, st.ss = x, lp, rest, ss
    if gibbs:
        st.sigma2 = 1.0 / inv_s2
    st.i = i
    st.count_block(acc, n_evals, n_out, rej, n)
