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


class ChainState:
    """Complete state of one chain (everything a checkpoint must hold).

    Attributes
    ----------
    i : int
        Rows filled so far (row 0 is the start).
    x, lp, rest, ss, sigma2
        Current point (internal coordinates), its log-posterior, the non-likelihood part of it,
        its per-channel sums of squares and the current error variances.
    R : ndarray (d, d)
        Upper Cholesky factor of the stage-1 proposal covariance (``y = x + z R``).
    mean, cov, weight, last_adapt
        Running adaptation statistics (``covupd``) and the row of the last update.
    rej_since, n_since
        Rejections and iterations since the last adaptation point (burn-in scaling).
    n_accept : ndarray (n_try,)
        Acceptances per DR stage. ``n_evals``, ``n_outbound``: model calls, proposals rejected
        by the bounds without a call.
    chain, lp_chain, stage, evals, s2_chain, ss_chain
        Per-row records: draws (internal), log-posterior, accepting DR stage (0 = rejected),
        model calls in that iteration, error variances and sums of squares.
    rng : numpy.random.Generator
    """

    def __init__(self, d, n_total, n_try, n_channels, rng):
        self.d = d
        self.n_total = n_total
        self.i = 0
        self.x = None
        self.lp = NEG_INF
        self.rest = NEG_INF
        self.ss = None
        self.sigma2 = None
        self.R = None
        self.mean = None
        self.cov = None
        self.weight = 0.0
        self.last_adapt = 0
        self.rej_since = 0
        self.n_since = 0
        self.n_accept = np.zeros(n_try, dtype=np.int64)
        self.n_evals = 0
        self.n_outbound = 0
        self.chain = np.zeros((n_total, d))
        self.lp_chain = np.full(n_total, np.nan)
        self.stage = np.zeros(n_total, dtype=np.int8)
        self.evals = np.zeros(n_total, dtype=np.int8)
        ny = max(n_channels, 0)
        self.s2_chain = np.zeros((n_total, ny))
        self.ss_chain = np.zeros((n_total, ny))
        self.rng = rng

    @property
    def done(self) -> bool:
        """True when every row is filled."""
        return self.i >= self.n_total


def initial_state(post: Posterior, settings: DRAMSettings, R0, n_total, rng,
                  init_weight: int = 0) -> ChainState:
    """Start a chain at the space's ``u0`` with proposal factor ``R0`` (internal units).

    With ``init_weight > 0`` the adaptation recursion starts from mean ``u0`` and covariance
    ``R0^T R0 / scale^2`` carrying that weight (mcmcstat ``initqcovn``).
    """
    space = post.space
    st = ChainState(space.dim, n_total, settings.n_try, post.n_channels, rng)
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


def _run_block(st: ChainState, post: Posterior, settings: DRAMSettings, n: int):  # noqa: C901
    rng = st.rng
    d = st.d
    ntry = settings.n_try
    is_ss = post.is_ss
    gibbs = is_ss and post.model.update_sigma
    ny = post.n_channels
    # ---- random numbers of the whole block (fixed amount per iteration)
    z = rng.standard_normal((n, ntry, d))
    logu = np.log1p(-rng.random((n, ntry)))  # log of a uniform on (0, 1]
    if gibbs:
        arr = post.model.arrays()
        gam = rng.standard_gamma(arr["shape"], size=(n, ny))
        n0s20 = arr["n0s20"]
    R = st.R
    divs = settings.stage_divisors()
    steps = [z[:, 0, :] @ R]
    for k in range(1, ntry):
        steps.append((z[:, k, :] @ R) / divs[k])
    s1 = steps[0]
    if ntry >= 2:
        s2 = steps[1]
    if ntry == 2:
        z1 = z[:, 0, :]
        w = z1 - z[:, 1, :] / divs[1]
        qlog = -0.5 * (np.einsum("ij,ij->i", w, w) - np.einsum("ij,ij->i", z1, z1))
        qlog = qlog.tolist()
    if ntry > 2:
        factors = [R / divs[k] for k in range(ntry)]
    logu1 = logu[:, 0].tolist()
    # ---- loop state in locals
    evaluate = post.evaluate
    bounded = post.space.is_bounded
    lo = np.ascontiguousarray(post.space.u_lower)
    hi = np.ascontiguousarray(post.space.u_upper)
    x, lp, rest, ss = st.x, st.lp, st.rest, st.ss
    inv_s2 = 1.0 / st.sigma2 if is_ss else None
    chain, lpc, stg, evc = st.chain, st.lp_chain, st.stage, st.evals
    s2c, ssc = st.s2_chain, st.ss_chain
    acc = [0] * ntry
    n_evals = 0
    n_out = 0
    rej = 0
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
                a = alpha_recursive([x, y, y2], [lp, lp1, lp2], factors)
            if a > 0.0 and logu[j, 1] <= log(a):
                stage = 2
                x, lp, rest, ss = y2, lp2, r2, ss2
            elif ntry > 2:
                path, lps = [x, y, y2], [lp, lp1, lp2]
                for k in range(2, ntry):
                    yk = x + steps[k][j]
                    if bounded and not inside(yk, lo, hi):
                        lpk, rk, ssk = NEG_INF, NEG_INF, None
                        n_out += 1
                    else:
                        rk, ssk = evaluate(yk)
                        nev += 1
                        lpk = rk - 0.5 * float(ssk @ inv_s2) if (is_ss and rk > NEG_INF) else rk
                    path.append(yk)
                    lps.append(lpk)
                    a = alpha_recursive(path, lps, factors) if lpk > NEG_INF else 0.0
                    if a > 0.0 and logu[j, k] <= log(a):
                        stage = k + 1
                        x, lp, rest, ss = yk, lpk, rk, ssk
                        break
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
    st.n_accept += np.asarray(acc, dtype=np.int64)
    st.n_evals += n_evals
    st.n_outbound += n_out
    st.rej_since += rej
    st.n_since += n
