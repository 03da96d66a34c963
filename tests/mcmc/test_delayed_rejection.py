"""Delayed rejection: the stage-2 acceptance probability against its closed form, and
invariance of DR/DRAM on a 1-D Gaussian."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from hydrolab.mcmc import (
    DRAMSettings,
    LogDensityModel,
    ParameterSpace,
    RunOptions,
    alpha2,
    alpha_recursive,
    sample,
)
from hydrolab.mcmc.toy import GaussianTarget


def closed_form_alpha2(x, y1, z, s1):
    """alpha2 for pi = N(0, 1), stage-1 proposal N(x, s1^2), from the textbook formula
    (Mira 2001): pi(z) q1(z,y1) (1 - a1(z,y1)) / [pi(x) q1(x,y1) (1 - a1(x,y1))]."""
    pi = stats.norm.pdf

    def a1(a, b):
        return min(1.0, pi(b) / pi(a))

    num = pi(z) * stats.norm.pdf(y1, loc=z, scale=s1) * (1 - a1(z, y1))
    den = pi(x) * stats.norm.pdf(y1, loc=x, scale=s1) * (1 - a1(x, y1))
    return min(1.0, num / den)


CASES = [(0.3, 2.5, -0.4, 2.0), (0.0, 3.0, 0.2, 1.0), (1.2, -2.0, 1.1, 0.5),
         (-0.5, 4.0, 0.9, 3.0), (0.1, 0.15, 2.0, 1.0), (2.0, 3.5, 0.0, 1.5)]


@pytest.mark.parametrize(("x", "y1", "z", "s1"), CASES)
def test_alpha2_closed_form(x, y1, z, s1):
    lp = stats.norm.logpdf
    lq = stats.norm.logpdf(y1, loc=z, scale=s1) - stats.norm.logpdf(y1, loc=x, scale=s1)
    got = alpha2(lp(x), lp(y1), lp(z), lq)
    # rounding only: both sides are a handful of exp/log operations
    assert got == pytest.approx(closed_form_alpha2(x, y1, z, s1), rel=1e-12, abs=1e-15)


@pytest.mark.parametrize(("x", "y1", "z", "s1"), CASES)
def test_recursive_alphafun_matches_closed_form(x, y1, z, s1):
    lp = stats.norm.logpdf
    r1 = np.array([[s1]])
    got = alpha_recursive([np.array([x]), np.array([y1]), np.array([z])],
                          [lp(x), lp(y1), lp(z)], [r1, r1 / 5.0])
    assert got == pytest.approx(closed_form_alpha2(x, y1, z, s1), rel=1e-12, abs=1e-15)


def test_alpha2_out_of_bounds_first_stage():
    # a first proposal outside the bounds has lp = -inf: alpha1 terms vanish, alpha2 reduces to
    # the plain Metropolis ratio times the proposal ratio
    got = alpha2(0.0, -math.inf, -0.5, 0.1)
    assert got == pytest.approx(math.exp(-0.4))
    assert alpha2(0.0, -1.0, -math.inf, 0.0) == 0.0


@pytest.mark.parametrize(("method", "n_try"), [("dr", 2), ("dr", 3), ("dram", 2)])
def test_dr_leaves_gaussian_invariant(method, n_try):
    """Run DR with a deliberately too-wide first stage (sd 6, stage 2 sd 1.2) on N(0, 1) and
    compare thinned draws with N(0, 1) by a KS test and moment bands."""
    target = GaussianTarget([0.0], [[1.0]])
    space = ParameterSpace(names=("x",), x0=[0.3])
    settings = DRAMSettings(method=method, n_try=n_try, adapt_interval=100)
    res = sample(LogDensityModel(target), space, sampler=method, settings=settings,
                 n_draws=40000, n_tune=1000, n_chains=1, seed=11, init_cov=[[36.0]],
                 run=RunOptions(progress=False))
    x = res.posterior[0, :, 0]
    # stage 2 must have been used, or the test would not test DR
    assert res.acceptance()[1] > 0.05
    thin = x[::20]  # 2000 nearly independent draws (integrated autocorrelation << 20)
    p = stats.kstest(thin, "norm").pvalue
    assert p > 1e-3, p  # fixed seed; a wrong alpha2 (e.g. without the q ratio) gives p ~ 1e-10
    # 40000 draws with ESS > 4000: 5-sigma bands on mean (5/sqrt(4000) ~ 0.08) and variance
    assert abs(x.mean()) < 0.08
    assert abs(x.var() - 1.0) < 0.12
