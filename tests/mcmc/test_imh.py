"""The batched independence sampler (``sampler="imh"``): exactness on a closed-form posterior
from a deliberately wrong start proposal, batch use, stop on convergence, the cap, seeds and
bit-identical resume after an interruption and after SIGKILL."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

from hydrolab.errors import CheckpointWarning, ParameterError
from hydrolab.mcmc import (
    IMHSettings,
    LaplaceInit,
    ParameterSpace,
    RunOptions,
    SumOfSquaresModel,
    sample,
)
from hydrolab.mcmc.toy import LinearRegressionSS

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import _kill_run  # noqa: E402
from _resume import RUN_ARRAYS, CrashAfter, same_run  # noqa: E402


class BatchSS:
    """Row-by-row batch of a sum-of-squares callable, counting batch calls."""

    def __init__(self, inner):
        self.inner = inner
        self.calls = 0

    def __call__(self, thetas):
        self.calls += 1
        return np.array([self.inner(t) for t in thetas])


def _problem():
    rng = np.random.default_rng(2)
    X = np.column_stack([np.ones(60), np.linspace(-1, 1, 60), np.linspace(-1, 1, 60) ** 2])
    truth = np.array([1.0, -0.5, 0.3])
    s2 = (0.04, 0.25)
    ys = [X @ truth + rng.normal(0, np.sqrt(v), 60) for v in s2]
    inner = LinearRegressionSS(X, ys)
    # closed form: flat prior, fixed variances -> N(theta_hat, (sum_c X^T X / s2_c)^-1)
    prec = sum(X.T @ X / v for v in s2)
    cov = np.linalg.inv(prec)
    mean = cov @ sum(X.T @ y / v for y, v in zip(ys, s2, strict=True))
    return inner, s2, mean, cov


def _run(seed=4, n_draws=4000, settings=None, **kw):
    inner, s2, mean, cov = _problem()
    batch = BatchSS(inner)
    model = SumOfSquaresModel(inner, n_obs=(60, 60), sigma2=s2, update_sigma=False,
                              channel_names=("a", "b"), ss_batch=batch)
    space = ParameterSpace(names=("c0", "c1", "c2"), x0=mean, lower=[-10] * 3,
                           upper=[10] * 3, transform=("scale",) * 3, scale=[1.0] * 3)
    # a wrong start: mean off by 0.7 sd in each coordinate, covariance 1.7x too wide
    sd = np.sqrt(np.diag(cov))
    lap = LaplaceInit(theta=mean + 0.7 * sd, cov=1.7 * cov, cov_natural=1.7 * cov, sigma2=None,
                      n_evals=0, success=True, message="test")
    starts = mean + 2 * sd * np.array([[1, -1, 1], [-1, 1, -1], [1, 1, -1], [-1, -1, 1]])
    res = sample(model, space, sampler="imh", n_draws=n_draws, n_tune=65, n_chains=4,
                 seed=seed, init_cov=lap, initial_points=starts,
                 settings=settings or IMHSettings(ess_target=2000),
                 run=RunOptions(progress=False), **kw)
    return res, mean, cov, batch


def test_exact_posterior_from_a_wrong_proposal():
    res, mean, cov, batch = _run()
    assert res.success and "converged after" in res.message
    x = res.posterior.reshape(-1, 3)
    ess = np.array(list(res.ess().values()))
    sd = np.sqrt(np.diag(cov))
    # posterior mean within 4 Monte-Carlo standard errors (sd / sqrt(ESS))
    assert np.all(np.abs(x.mean(0) - mean) < 4 * sd / np.sqrt(ess))
    # sd within 4 of its standard errors (~ sd / sqrt(2 ESS))
    assert np.all(np.abs(x.std(0) / sd - 1) < 4 / np.sqrt(2 * ess))
    corr = np.corrcoef(x.T)
    ref = cov / np.outer(sd, sd)
    assert np.max(np.abs(corr - ref)) < 0.06  # ~4 standard errors of r at ESS >= 2000
    # every generation is one batch call of 32 proposals (4 chains x 8)
    assert res.info["per_generation"] == 8
    rows = res.draws.shape[1] - 1
    assert batch.calls == rows // 8 + 1  # + the start batch
    # ESS per evaluation far above a random walk's ~0.3/d: independence proposals
    assert min(res.ess_per_1000_evals().values()) > 100


def test_seed_determinism_and_cap():
    a, *_ = _run(seed=9, n_draws=600)
    b, *_ = _run(seed=9, n_draws=600)
    c, *_ = _run(seed=10, n_draws=600)
    assert np.array_equal(a.draws, b.draws) and np.array_equal(a.lp, b.lp)
    assert not np.array_equal(a.draws, c.draws)
    cap, *_ = _run(seed=9, n_draws=136, settings=IMHSettings(ess_target=1e6))
    assert not cap.success and cap.message.startswith("NOT CONVERGED")
    assert cap.posterior.shape[1] == 136


def same_imh(a, b):
    """Bit-for-bit equality of two IMH runs (the arrays this file compared before, without
    proposal_cov)."""
    same_run(a, b, RUN_ARRAYS[:-1])


def _gibbs(batch, directory=None, resume=False):
    inner, s2, mean, cov = _problem()
    model = SumOfSquaresModel(inner, n_obs=(60, 60), sigma2=s2, update_sigma=True,
                              channel_names=("a", "b"), ss_batch=batch)
    space = ParameterSpace(names=("c0", "c1", "c2"), x0=mean, lower=[-10] * 3,
                           upper=[10] * 3)
    lap = LaplaceInit(theta=mean, cov=cov, cov_natural=cov, sigma2=None, n_evals=0,
                      success=True, message="t")
    return sample(model, space, sampler="imh", n_draws=3000, n_tune=33, n_chains=2, seed=1,
                  init_cov=lap, settings=IMHSettings(lanes=16, check_every=32, ess_target=1500),
                  run=RunOptions(progress=False, checkpoint_dir=directory,
                                 checkpoint_interval=0.0, resume=resume))


def test_interruption_and_resume_bit_identical(tmp_path):
    inner = _problem()[0]
    ref = _gibbs(BatchSS(inner))
    assert ref.success
    n_gen = (ref.draws.shape[1] - 1) // 8
    assert n_gen > 16  # so that the crash below is mid-run, after some checkpoints
    with pytest.raises(KeyboardInterrupt):
        _gibbs(CrashAfter(inner, n_gen // 2, batch=True), tmp_path)
    meta = json.loads(str(np.load(tmp_path / "run.npz")["meta"][()]))
    assert 1 < meta["i"] and not meta["done"]
    with pytest.raises(ParameterError, match="resume=True"):
        _gibbs(BatchSS(inner), tmp_path)
    # a damaged latest generation: the previous one is used (reported), same draws
    run = tmp_path / "run.npz"
    run.write_bytes(run.read_bytes()[: run.stat().st_size // 2])
    with pytest.warns(CheckpointWarning, match="previous checkpoint generation"):
        same_imh(_gibbs(BatchSS(inner), tmp_path, resume=True), ref)


def test_sigkill_and_resume_is_bit_identical(tmp_path, sigkill_midway, checkpoint_meta):
    ck = tmp_path / "ck"
    ref = _kill_run.run_imh(None, slow=False, resume=False)

    def ready():
        meta = checkpoint_meta(ck / "run.npz")
        return meta is not None and meta["i"] > 200

    sigkill_midway([sys.executable, HERE / "_kill_run.py", ck, "imh"], ready, path=[HERE])
    assert not checkpoint_meta(ck / "run.npz")["done"]
    same_imh(_kill_run.run_imh(ck, slow=False, resume=True), ref)


class LogNormalRidgeSS:
    """``-2 log pi`` of a log-normal ridge and a log-normal as two "sums of squares"
    (sigma2 = 1): with ``a = (log t1 + log t2) / 2 ~ N(0, S_A^2)`` (the product ``t1 t2``
    tightly identified), ``b = (log t1 - log t2) / 2 ~ N(0, S_B^2)`` and
    ``log t3 ~ N(0, S_C^2)``, the density of ``(t1, t2, t3)`` is
    ``phi(a) phi(b) phi(log t3) / (2 t1 t2 t3)``: a hyperbola-shaped ridge on the natural
    scale, straight in ``log``, and a right-skewed third parameter. Closed form:
    ``log t1, log t2 ~ N(0, S_A^2 + S_B^2)``, ``log t3 ~ N(0, S_C^2)``."""

    S_A, S_B, S_C = 0.02, 0.25, 0.3

    def __call__(self, theta):
        l1, l2, l3 = np.log(theta)
        a, b = 0.5 * (l1 + l2), 0.5 * (l1 - l2)
        # + 60 keeps the second channel >= 0 inside the bounds (t >= 1e-4)
        return np.array([(a / self.S_A) ** 2 + (b / self.S_B) ** 2 + (l3 / self.S_C) ** 2,
                         2.0 * (l1 + l2 + l3) + 60.0])


def _ridge(settings, seed=3, n_draws=20000):
    inner = LogNormalRidgeSS()
    model = SumOfSquaresModel(inner, n_obs=(1, 1), sigma2=(1.0, 1.0), update_sigma=False,
                              channel_names=("a", "b"), ss_batch=BatchSS(inner))
    space = ParameterSpace(names=("t1", "t2", "t3"), x0=[1.0] * 3, lower=[1e-4] * 3,
                           upper=[1e4] * 3, transform=("scale",) * 3, scale=[1.0] * 3)
    # the Laplace fit at the mode (natural scale: the curvature there)
    r = LogNormalRidgeSS
    cov = np.diag([r.S_A ** 2 + r.S_B ** 2] * 2 + [r.S_C ** 2])
    cov[0, 1] = cov[1, 0] = r.S_A ** 2 - r.S_B ** 2
    lap = LaplaceInit(theta=np.ones(3), cov=cov, cov_natural=cov, sigma2=None, n_evals=0,
                      success=True, message="test")
    starts = np.exp(0.3 * np.array([[1.0, -1.0, 1.0], [-1.0, 1.0, -1.0], [0.5, -0.5, -1.0],
                                    [-0.5, 0.5, 1.0]]))
    return sample(model, space, sampler="imh", n_draws=n_draws, n_tune=65, n_chains=4,
                  seed=seed, init_cov=lap, initial_points=starts, settings=settings,
                  run=RunOptions(progress=False))


@pytest.mark.parametrize("lanes", [32, 4])
def test_log_proposal_exact_on_a_lognormal_ridge(lanes):
    """The log-scale proposal samples the closed-form log-normal quantiles: with 32 lanes
    (8 proposals per chain and generation, the first a random-walk step) mostly through the
    independence proposal and its Jacobian ``1/u``; with 4 lanes every step is a random-walk
    step (symmetric in ``log u``), which needs the Hastings ratio ``prod y/x``. The log scale
    straightens the ridge: far more independence proposals are accepted than on the natural
    scale."""
    import arviz as az
    from scipy.stats import norm

    res = _ridge(IMHSettings(log_proposal=True, ess_target=1500, rw_steps=1, lanes=lanes))
    assert res.success
    r = LogNormalRidgeSS
    for i, sd in enumerate((math.hypot(r.S_A, r.S_B),) * 2 + (r.S_C,)):
        x = res.posterior[..., i]
        for q in (0.05, 0.5, 0.95):
            exact = math.exp(sd * norm.ppf(q))
            se = float(az.mcse(x, method="quantile", prob=q))
            # 5 Monte-Carlo standard errors: a false alarm over these 9 checks has p ~ 5e-6,
            # while a missing Jacobian 1/u in the proposal density, or a missing Hastings
            # ratio of the random-walk step, shifts the quantiles of t3 by ~S_C^2 = 9 %
            # (dozens of standard errors at ESS 1500)
            assert abs(np.quantile(x, q) - exact) < 5 * se, (i, q)
    # the product: log t1 + log t2 ~ N(0, (2 S_A)^2)
    a = np.log(res.posterior[..., :2]).sum(axis=-1)
    assert abs(a.std() / (2 * r.S_A) - 1) < 0.06
    if lanes == 32:
        # the same run with the proposal on the natural scale (fixed length, for its
        # acceptance rate); measured (seed 3): 0.72 against 0.31
        lin = _ridge(IMHSettings(rw_steps=1, stop_on_convergence=False), n_draws=1024)
        acc_log = res.dr_stage[:, res.n_tune:].mean()
        acc_lin = lin.dr_stage[:, lin.n_tune:].mean()
        assert acc_log > 0.62 and acc_lin < 0.45, (acc_log, acc_lin)


class NarrowBananaSS:
    """``-2 log pi`` of a narrow curved ridge in 4-D (sigma2 = 1): ``y1 ~ N(0, 1)``,
    ``y2 = -B (y1^2 - 1) + S e`` with ``e ~ N(0, 1)``, ``y3, y4 ~ N(0, R^2)``. Closed form:
    ``E y2 = 0``, ``Var y2 = 2 B^2 + S^2`` (the tightest direction, and curved)."""

    B, S, R = 0.2, 0.1, 0.6

    def __call__(self, y):
        t = (y[1] + self.B * (y[0] ** 2 - 1.0)) / self.S
        return np.array([y[0] ** 2 + t * t, (y[2] ** 2 + y[3] ** 2) / self.R ** 2])


class GaussianSS(NarrowBananaSS):
    """The same target without the curvature: Gaussian, ``Var y2 = S^2``."""

    B = 0.0


def _banana(settings, n_draws=20000, batch=None, run=None, seed=5, target=None):
    inner = NarrowBananaSS() if target is None else target
    model = SumOfSquaresModel(inner, n_obs=(1, 1), sigma2=(1.0, 1.0), update_sigma=False,
                              channel_names=("a", "b"),
                              ss_batch=BatchSS(inner) if batch is None else batch)
    space = ParameterSpace(names=("y1", "y2", "y3", "y4"), x0=np.zeros(4), lower=[-20] * 4,
                           upper=[20] * 4)
    # the Laplace fit at the mode (y1 = 0, y2 = B): the curvature there
    r = type(inner)
    lap = LaplaceInit(theta=np.array([0.0, r.B, 0, 0]),
                      cov=np.diag([1.0, r.S ** 2, r.R ** 2, r.R ** 2]),
                      cov_natural=None, sigma2=None, n_evals=0, success=True, message="test")
    starts = np.array([[1.0, 0, 1, -1], [-1.0, 0, -1, 1], [0.5, 0.2, 0, 0], [-0.5, 0.2, 0, 0]])
    return sample(model, space, sampler="imh", n_draws=n_draws, n_tune=65, n_chains=4, seed=seed,
                  init_cov=lap, initial_points=starts, settings=settings,
                  run=run or RunOptions(progress=False))


def test_shear_round_trip_and_unit_jacobian():
    from hydrolab.mcmc.shear import QuadraticShear

    rng = np.random.default_rng(0)
    x = rng.standard_normal((2000, 4))
    x[:, 1] = -0.3 * (x[:, 0] ** 2 - 1) + 0.1 * x[:, 1]
    sh = QuadraticShear(x.mean(0), np.cov(x.T), x, 1, 3)
    v = rng.standard_normal((5, 4))
    assert np.allclose(sh.inverse(sh.forward(v)), v, atol=1e-12)
    # |det d y'/d v| = |det W| at any point (central differences)
    h = 1e-6
    J = np.column_stack([(sh.forward(v[:1] + h * e) - sh.forward(v[:1] - h * e))[0] / (2 * h)
                         for e in np.eye(4)])
    assert math.isclose(math.log(abs(np.linalg.det(J))), sh.log_det, rel_tol=1e-6)
    # the shear removes the curvature: the sheared tightest coordinate is ~ N(0, 0.1^2)
    assert abs(sh.forward(x)[:, 0].std() * np.sqrt(np.linalg.eigvalsh(np.cov(x.T))[0])
               / 0.1 - 1) < 0.1


def test_sheared_proposal_exact_on_a_narrow_banana(checker):
    """The default proposal takes the shear on a narrow curved ridge (its held-out score
    beats the plain Gaussian's) and samples it to its closed-form moments, where the plain
    Gaussian proposal fitted to the same kind of draws stays far too narrow: its chains
    agree (they share the proposal) but miss the ridge's arms. Measured Var y2 / exact over
    seeds 5, 6, 7 (8192 draws per chain): 0.92, 1.10, 0.90 with the choice (the shear from
    the second refit on), 0.54, 0.67, 0.28 without the shear; at twice the curvature
    (B = 0.3) the shear measured 0.76, 0.56, 0.52 against 0.24-0.28: a stronger curvature
    than a quadratic fitted to the draws can follow still leaves a short run too narrow.
    On the same target without its curvature (a Gaussian) the plain component is kept."""
    r = NarrowBananaSS
    exact = np.diag([1.0, 2 * r.B ** 2 + r.S ** 2, r.R ** 2, r.R ** 2])
    # fixed length (checks rarely: they cost more than this cheap target)
    fixed = dict(stop_on_convergence=False, check_every=2048)
    res = _banana(IMHSettings(**fixed), n_draws=8192)
    checker(res, np.zeros(4), exact, k=5.0, min_ess=1000)
    choices = res.info["shear_choices"]
    assert choices[-1][3] is True and choices[-1][1] > 5 * choices[-1][2], choices
    plain = _banana(IMHSettings(shear=False, gauss_scale=1.0, **fixed), n_draws=8192)
    assert plain.posterior[..., 1].var() < 0.75 * exact[1, 1]
    flat = _banana(IMHSettings(stop_on_convergence=False, check_every=512), n_draws=2048,
                   target=GaussianSS())
    assert flat.info["shear_choices"] and not any(c[3] for c in flat.info["shear_choices"])
    checker(flat, np.zeros(4), np.diag([1.0, r.S ** 2, r.R ** 2, r.R ** 2]), k=5.0,
            min_ess=500)


def test_sheared_run_resumes_bit_identical(tmp_path):
    """The shear is not stored, only the choice to use it: a resumed run refits it from the
    same rows (the last adaptation's), so the draws are the same bit for bit."""
    st = IMHSettings(stop_on_convergence=False, check_every=64)
    ref = _banana(st, n_draws=768)
    n_gen = (ref.draws.shape[1] - 1) // 8
    run = dict(progress=False, checkpoint_dir=tmp_path, checkpoint_interval=0.0)
    with pytest.raises(KeyboardInterrupt):
        _banana(st, n_draws=768, batch=CrashAfter(NarrowBananaSS(), 2 * n_gen // 3, batch=True),
                run=RunOptions(**run))
    meta = json.loads(str(np.load(tmp_path / "run.npz")["meta"][()]))
    # interrupted after a refit that took the shear
    assert meta["shear_rows"] > 1 and meta["use_shear"] and not meta["done"]
    same_imh(_banana(st, n_draws=768, run=RunOptions(resume=True, **run)), ref)
