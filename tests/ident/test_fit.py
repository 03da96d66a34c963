"""Least-squares fit: noise-free recovery, and a Laplace covariance that matches the chains."""

from __future__ import annotations

import numpy as np

from hydrolab.ident import HydraulicLikelihood, build_space, least_squares_fit, make_priors
from hydrolab.ident.identify import prepare_experiments
from tests.ident.conftest import THESIS_START, TRUTH

FREE = ("cs", "k", "zeta", "wn", "kv", "Li")


def test_noise_free_recovery_from_the_thesis_values(clean_logs):
    # noise-free logs, correct model, start at the thesis values (4-20 % away): the
    # minimum is the truth, so the fit must land on it to the precision of the forward
    # differences and of the logs' 10-digit values (1e-6 relative is ~1e3 times looser)
    pri = make_priors(FREE, base=TRUTH, start={n: THESIS_START[n] for n in FREE})
    lik = HydraulicLikelihood(prepare_experiments(clean_logs), pri, ("xp", "p1", "p2", "us"))
    lap = least_squares_fit(lik, build_space(lik))
    truth = TRUTH.to_vector(FREE)
    np.testing.assert_allclose(lap.theta, truth, rtol=1e-6)
    assert lap.success and lap.n_evals > 0
    # a noise-free fit leaves (almost) nothing: residual variances far below sensor noise
    assert np.all(lap.sigma2 < np.array([1e-16, 1.0, 1.0, 1e-12]))
