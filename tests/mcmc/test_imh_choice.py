"""The sheared/plain choice of the ``imh`` proposal (:func:`hydrolab.mcmc.imh._choose_shear`):
the held-out holding spread against its closed form, and the choice on exact draws of a
narrow banana (where the shear must be taken) and of a Gaussian (where it must not)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np

from hydrolab.mcmc import IMHSettings, ParameterSpace, imh


def test_holding_spread_closed_form():
    """For log-normal weights ``log w ~ N(m, s^2)``: ``E w E 1/w = exp(s^2)``, whatever
    ``m`` (the normalisation). Tolerance: the estimate's relative sampling error is
    ``sqrt((exp(s^2) - 1) / n) = 0.002`` for ``s = 0.8``, ``n = 2e5``; 0.02 is ten of them."""
    rng = np.random.default_rng(3)
    lw = rng.normal(0.0, 0.8, 200_000)
    h = imh.holding_spread(lw)
    assert abs(h - 0.64) < 0.02, h
    assert math.isclose(imh.holding_spread(lw + 123.4), h, rel_tol=1e-12)
    # a few very large weights (a point where q is far too light) dominate it, unlike the
    # variance of log w: 0.1 % of the rows 8 nats up add ~ log(1 + 1e-3 e^8) = 1.3
    lw2 = lw.copy()
    lw2[:200] += 8.0
    assert imh.holding_spread(lw2) - h > 1.0 and lw2.var() - lw.var() < 0.1


def _state(draws, log_post, d):
    """An IMH state holding exact draws ``(K, n, d)`` of a target (error variance 1, sums of
    squares ``-2 log pi``, as a sum-of-squares model stores them)."""
    K, n, _ = draws.shape
    st = imh.IMHState.empty(K, d, 1, n, np.random.default_rng(0))
    st.chain[:] = draws
    st.ss_chain[..., 0] = -2.0 * log_post
    st.lp_chain[:] = log_post
    st.s2_chain[:] = 1.0
    st.mu, st.cov = draws[:, 1:].reshape(-1, d).mean(0), np.cov(draws[:, 1:].reshape(-1, d).T)
    return st


def _banana_draws(B, rng, K=4, n=1500, S=0.1, R=0.6):
    """Exact draws and log-density of ``y1 ~ N(0, 1)``, ``y2 = -B (y1^2 - 1) + S e``,
    ``y3, y4 ~ N(0, R^2)`` (B = 0: a Gaussian)."""
    y = rng.standard_normal((K, n, 4))
    y[..., 1] = -B * (y[..., 0] ** 2 - 1) + S * y[..., 1]
    y[..., 2:] *= R
    t = (y[..., 1] + B * (y[..., 0] ** 2 - 1)) / S
    return y, -0.5 * (y[..., 0] ** 2 + t * t + (y[..., 2] ** 2 + y[..., 3] ** 2) / R ** 2)


def _task(st, d):
    space = ParameterSpace(names=tuple(f"y{i}" for i in range(d)), x0=np.zeros(d),
                           lower=[-20] * d, upper=[20] * d)
    return SimpleNamespace(space=space, settings=IMHSettings(), mu=st.mu, cov=st.cov)


def test_choice_takes_the_shear_on_a_banana_and_not_on_a_gaussian():
    """Exact draws (4 chains x 1500), the scores as the sampler computes them at a refit.
    The banana's plain Gaussian is far too light on the ridge's arms: measured over seeds
    0-5 its score is 1.30-1.92 against the shear's 0.13-0.18 (9.7-10.6x), asserted > 5x. On
    the Gaussian the fitted shear is nearly the identity and the scores differ by < 0.8 %
    (0.12-0.17 both), asserted < 3 %: under the 10 % margin, so the plain component stays."""
    for seed in range(3):
        rng = np.random.default_rng(seed)
        for B, want in ((0.2, True), (0.0, False)):
            draws, lp = _banana_draws(B, rng)
            st = _state(draws, lp, 4)
            imh._choose_shear(st, _task(st, 4), draws.shape[1], np.zeros(4, dtype=bool))
            plain, sheared = st.choices[-1][1:3]
            assert st.use_shear is want, (seed, B, plain, sheared)
            if want:
                assert plain > 5 * sheared, (seed, plain, sheared)
            else:
                assert abs(plain - sheared) < 0.03 * plain, (seed, plain, sheared)


def test_choice_changes_are_capped():
    """After ``MAX_CHOICE_CHANGES`` changes the choice stays (the adaptation settles), even
    where the scores would change it."""
    draws, lp = _banana_draws(0.2, np.random.default_rng(1))
    st = _state(draws, lp, 4)
    st.choice_changes = imh.MAX_CHOICE_CHANGES
    imh._choose_shear(st, _task(st, 4), draws.shape[1], np.zeros(4, dtype=bool))
    assert st.use_shear is False and st.choices[-1][1] > 5 * st.choices[-1][2]


def test_choice_changes_only_by_the_margin():
    """Hysteresis: on the Gaussian, where the two scores are within 3 % (above), a run
    already using the shear keeps it; on the banana one using the shear keeps it too, and
    one that started plain takes it."""
    for B, start, want in ((0.0, True, True), (0.2, True, True), (0.2, False, True)):
        draws, lp = _banana_draws(B, np.random.default_rng(4))
        st = _state(draws, lp, 4)
        st.use_shear = start
        imh._choose_shear(st, _task(st, 4), draws.shape[1], np.zeros(4, dtype=bool))
        assert st.use_shear is want and st.choice_changes == int(start != want), (B, start)
