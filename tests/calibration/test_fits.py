"""Fits (docs/model.md §9.4–9.5): exact recovery, response surface algebra, lack of fit, engine
pinning."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from statsmodels.formula import options as sm_formula_options

from hydrolab.calibration.designs import ccd, scale_into_envelope
from hydrolab.calibration.fits import (
    FORMULA_ENGINE,
    error_report,
    fit_response_surface,
    fit_traditional,
)
from hydrolab.calibration.sensor import synthetic_omega160
from hydrolab.errors import ParameterError


@pytest.fixture(scope="module")
def exact_sensor():
    return dataclasses.replace(synthetic_omega160(seed=0), noise_std=0.0, adc_bits=None)


@pytest.mark.parametrize("method", ["mvls", "ols"])
def test_traditional_noise_free_recovered_exactly(exact_sensor, method):
    d = scale_into_envelope(ccd(6, seed=1), exact_sensor.ranges)
    fit = fit_traditional(exact_sensor.session(d.physical), method=method,
                          ranges=exact_sensor.ranges)
    C = exact_sensor.matrix
    assert np.max(np.abs(fit.matrix - C)) / np.max(np.abs(C)) < 1e-10
    np.testing.assert_allclose(fit.bias, exact_sensor.bias, atol=1e-10)
    assert np.all(fit.r_squared > 1 - 1e-12)
    assert fit.residual.worst_pct_fs < 1e-8
    assert "R²" in fit.summary()


def test_traditional_noisy_standard_errors_cover_truth():
    s = synthetic_omega160(seed=0)
    d = scale_into_envelope(ccd(6, seed=1), s.ranges)
    fit = fit_traditional(s.session(d.physical, seed=5), ranges=s.ranges)
    z = (fit.matrix - s.matrix) / fit.std_errors
    # 36 approximately standard-normal z-scores (1 mV noise + ADC rounding): all within ±5
    # and their RMS near 1 (0.6–1.6 allows for the 36-sample spread and the quantisation part)
    assert np.all(np.abs(z) < 5)
    assert 0.6 < np.sqrt(np.mean(z ** 2)) < 1.6


def test_traditional_needs_enough_rows(exact_sensor):
    with pytest.raises(ParameterError, match="at least 8 rows"):
        fit_traditional(exact_sensor.session(np.eye(6)[:5] * 100))
    loads = np.tile(np.array([[100.0, 0, 0, 0, 0, 0]]), (9, 1)) * np.arange(1, 10)[:, None]
    with pytest.raises(ParameterError, match="span only"):
        fit_traditional(exact_sensor.session(loads))


def test_error_report_known_answer(exact_sensor):
    ses = exact_sensor.session(np.array([[150.0, 0, 0, 0, 0, 0], [0, 0, 375, 0, 0, 0]]))
    C = exact_sensor.matrix.copy()
    C[0] *= 1.02     # Fx row 2 % too large -> Fx reads 3 N high on the 150 N load: 0.2 % FS
    rep = error_report(C, ses, ranges=exact_sensor.ranges)
    assert rep.max_pct_fs[0] == pytest.approx(0.2, rel=1e-9)
    assert rep.max_pct_fs[1:].max() < 1e-9


def test_response_surface_stationary_point_of_known_quadratic():
    # y = 3 + bᵀx + xᵀBx, B positive definite: x* = −½B⁻¹b
    B = np.array([[2.0, 0.5, 0.0], [0.5, 1.0, -0.3], [0.0, -0.3, 1.5]])
    b = np.array([1.0, -2.0, 0.5])
    X = ccd(3, center=(2, 2)).coded
    y = 3 + X @ b + np.einsum("ni,ij,nj->n", X, B, X)
    rs = fit_response_surface(X, y)
    np.testing.assert_allclose(rs.B, B, atol=1e-10)
    np.testing.assert_allclose(rs.b, b, atol=1e-10)
    np.testing.assert_allclose(rs.stationary_point, -0.5 * np.linalg.solve(B, b), atol=1e-10)
    assert rs.nature == "minimum"
    assert rs.engine == FORMULA_ENGINE == "formulaic"
    assert "not possible" in rs.lack_of_fit["message"]     # deterministic: zero pure error
    rs2 = fit_response_surface(X, -y)
    assert rs2.nature == "maximum"
    y3 = X[:, 0] ** 2 - X[:, 1] ** 2 + X[:, 2] ** 2
    assert fit_response_surface(X, y3).nature == "saddle"


def test_formula_engine_pinned_and_restored():
    before = sm_formula_options.formula_engine
    other = "patsy" if before == "formulaic" else "formulaic"
    sm_formula_options.formula_engine = other
    try:
        X = ccd(2, center=(1, 1)).coded
        fit_response_surface(X + 0.123, X[:, 0] ** 2)    # a new design: not cached
        assert sm_formula_options.formula_engine == other
    finally:
        sm_formula_options.formula_engine = before


def test_lack_of_fit_detects_cubic_and_accepts_quadratic():
    rng = np.random.default_rng(11)
    X = ccd(2, center=(4, 4)).coded                       # 8 centre replicates: pure error df 7
    quad = 1 + X[:, 0] + 0.5 * X[:, 1] ** 2
    noise = 0.05 * rng.standard_normal(len(X))
    lof_cubic = fit_response_surface(X, quad + 2 * X[:, 0] ** 3 + noise).lack_of_fit
    lof_quad = fit_response_surface(X, quad + noise).lack_of_fit
    # a cubic term 40× the noise is detected with overwhelming evidence; pure quadratic data
    # give p ≥ 0.01 for this seed (under H0, p is uniform: a 1 % chance of a false alarm)
    assert lof_cubic["p_value"] < 1e-6
    assert lof_quad["p_value"] > 0.01
    assert lof_quad["df_pe"] == 7


def test_response_surface_needs_estimable_design():
    with pytest.raises(ParameterError, match="cannot estimate"):
        fit_response_surface(np.random.default_rng(0).normal(size=(5, 3)), np.ones(5))
