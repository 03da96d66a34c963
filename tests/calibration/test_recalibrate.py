"""Online re-calibration (docs/model.md §9.5, §10.3): exact recovery, the ridge closed form, the CCD
loop,
gravity loadings, and the §10.3 acceptance test."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydrolab.calibration.designs import random_design, scale_into_envelope, standard_loadings
from hydrolab.calibration.fits import error_report
from hydrolab.calibration.recalibrate import (
    STANDARD_GRAVITY,
    RecalibrationSettings,
    gravity_loads,
    gravity_orientations,
    recalibrate,
    ridge_update,
    trust_region_step,
)
from hydrolab.calibration.sensor import drifted, synthetic_omega160
from hydrolab.errors import ParameterError
from hydrolab.io.calsession import CalibrationSession


@pytest.fixture(scope="module")
def pair():
    """A factory sensor (prior) and the same sensor drifted 3 % (truth)."""
    base = synthetic_omega160(seed=0)
    return base, drifted(base, 3.0, seed=7)


def _exact(s):
    return dataclasses.replace(s, noise_std=0.0, adc_bits=None)


@pytest.mark.parametrize("method, settings", [
    ("ccd", RecalibrationSettings(min_relative_sensitivity=0.0, selection_rtol=1e-9)),
    ("ridge", RecalibrationSettings(weighting="uniform", lam=0.0)),
])
def test_noise_free_six_loadings_recover_true_matrix(pair, method, settings):
    base, true = pair
    ses = _exact(true).session(standard_loadings(6, base.ranges))
    r = recalibrate(base.matrix, ses, method, model="full", ranges=base.ranges,
                    settings=settings)
    rel = np.max(np.abs(r.matrix - true.matrix)) / np.max(np.abs(true.matrix))
    assert rel < 1e-10
    np.testing.assert_allclose(r.bias, true.bias, atol=1e-15)
    assert r.final.worst_pct_fs < 1e-8 < r.initial.worst_pct_fs


def test_ridge_matches_closed_form(pair):
    base, true = pair
    ses = true.session(standard_loadings(3, base.ranges), seed=1)
    dV = (ses.loaded().voltages - ses.bias()).T
    dU = ses.loaded().loads.T
    lam = 0.7
    expect = (dU @ dV.T + lam * base.matrix) @ np.linalg.inv(dV @ dV.T + lam * np.eye(6))
    got = ridge_update(base.matrix, dU, dV, lam=lam, weighting="uniform")
    np.testing.assert_allclose(got, expect, rtol=1e-10)
    # λ → ∞ keeps the prior
    np.testing.assert_allclose(ridge_update(base.matrix, dU, dV, lam=1e12,
                                            weighting="uniform"), base.matrix, rtol=1e-6)


def test_trust_region_step_known_answers():
    B = np.diag([1.0, 2.0])
    b = np.array([-2.0, -4.0])                 # unconstrained minimum at (1, 1)
    x, inside = trust_region_step(b, B, 5.0)
    assert inside and np.allclose(x, [1, 1])
    x, inside = trust_region_step(b, B, 0.5)   # on the boundary, and better than any other
    assert not inside and np.isclose(np.linalg.norm(x), 0.5)
    ang = np.linspace(0, 2 * np.pi, 2001)
    ring = 0.5 * np.column_stack([np.cos(ang), np.sin(ang)])
    q = ring @ b + np.einsum("ni,ij,nj->n", ring, B, ring)
    assert b @ x + x @ B @ x <= q.min() + 1e-9
    x, inside = trust_region_step(np.array([0.0, 1.0]), np.diag([-1.0, 1.0]), 2.0)  # saddle
    assert not inside and np.isclose(np.linalg.norm(x), 2.0) and abs(x[0]) > 1.5


def test_ccd_loop_log_and_sensitivity(pair):
    base, true = pair
    ses = true.session(standard_loadings(3, base.ranges), seed=2)
    r = recalibrate(base.matrix, ses, "ccd", model="element", ranges=base.ranges)
    assert r.iterations and {d["row"] for d in r.iterations} == {f"row {a}" for a in
                                                                 "Fx Fy Fz Tx Ty Tz".split()}
    assert r.success and r.iterations[-1]["interior"]
    # sensitivity of element (i, j): RMS_k |c_ij ΔV_jk| / FS_i in % FS per 1 % change
    dV = (ses.loaded().voltages - ses.bias())
    S = np.abs(base.matrix) * np.sqrt(np.mean(dV ** 2, 0))[None, :] / base.ranges.vector[:, None]
    np.testing.assert_allclose(r.sensitivity, S)
    assert r.final.worst_pct_fs < r.initial.worst_pct_fs
    assert "CCD loop steps" in r.summary()


@pytest.mark.parametrize("method", ["ccd", "ridge"])
def test_spec_10_3_acceptance(pair, method):
    """docs/model.md §10.3: RMS validation error ~2 % FS -> < 0.5 % FS with a few loadings."""
    base, true = pair
    val = true.session(scale_into_envelope(random_design(60, seed=3), base.ranges).physical,
                       seed=4)
    before = error_report(base.matrix, val, ranges=base.ranges)
    ses = true.session(standard_loadings(6, base.ranges), seed=5)
    after = error_report(recalibrate(base.matrix, ses, method, ranges=base.ranges).matrix, val,
                         ranges=base.ranges)
    # seed-fixed drift of 3 %: prior RMS ≥ 0.8 % FS on some axis; after six loadings with 1 mV
    # noise the residual is a few 0.01 % FS, so the 0.5 % bound has a wide margin
    assert before.rms_pct_fs.max() > 0.8
    assert after.rms_pct_fs.max() < 0.5
    assert after.max_pct_fs.max() < 1.0


def test_gravity_loads_physics_and_rank():
    R = gravity_orientations(6)
    for Rk in R:
        np.testing.assert_allclose(Rk @ Rk.T, np.eye(3), atol=1e-12)
    U = gravity_loads([(10.0, (0.0, 0.0, 0.1))], R)
    np.testing.assert_allclose(np.linalg.norm(U[:, :3], axis=1), 10 * STANDARD_GRAVITY)
    np.testing.assert_allclose(U[0, :3], [0, 0, -10 * STANDARD_GRAVITY], atol=1e-12)
    np.testing.assert_allclose(U[:, 3:], np.cross([0, 0, 0.1], U[:, :3]))
    # one payload spans 3 load directions (T = r × F), a second adds the 2 of (r2 − r1) × F,
    # a third with a non-collinear centre of mass completes the 6
    assert np.linalg.matrix_rank(U - U.mean(0), tol=1e-6) == 3
    U2 = gravity_loads([(10.0, (0, 0, 0.1)), (25.0, (0.2, -0.1, 0.3))], R)
    assert np.linalg.matrix_rank(U2 - U2.mean(0), tol=1e-6) == 5
    U3 = gravity_loads([(10.0, (0, 0, 0.1)), (25.0, (0.2, -0.1, 0.3)), (5.0, (-0.1, 0.2, 0))], R)
    assert np.linalg.matrix_rank(U3 - U3.mean(0), tol=1e-6) == 6


def test_recalibrate_from_gravity_loadings_without_tare(pair):
    base, true = pair
    U = gravity_loads([(20.0, (0, 0, 0.15)), (30.0, (0.2, -0.1, 0.3)),
                       (15.0, (-0.15, 0.25, 0.1))], gravity_orientations(6), ranges=base.ranges)
    ses = true.session(U, seed=6, tare_rows=0)     # tool always attached: no tare
    assert ses.bias() is None
    val = true.session(scale_into_envelope(random_design(40, seed=8), base.ranges).physical,
                       seed=9)
    r = recalibrate(base.matrix, ses, "ridge", ranges=base.ranges)
    e0 = error_report(base.matrix, val, ranges=base.ranges).max_pct_fs.max()
    e1 = error_report(r.matrix, val, ranges=base.ranges).max_pct_fs.max()
    # gravity loads reach only ~20 % FS, so less is learnt than from full-range loads; still the
    # worst-axis error must at least halve for this seed-fixed sensor
    assert e1 < 0.5 * e0
    # the unknown bias was estimated from the centred data (to ~mV)
    assert np.max(np.abs(r.bias - true.bias)) < 0.05


def test_bad_inputs():
    C = np.eye(6)
    with pytest.raises(ParameterError):
        recalibrate(C, CalibrationSession(np.zeros((1, 6)), np.zeros((1, 6))), "ccd")
    with pytest.raises(ParameterError):
        recalibrate(C, CalibrationSession(np.ones((2, 6)), np.ones((2, 6))), "newton")
    with pytest.raises(ParameterError):
        RecalibrationSettings(step_pct=0)
