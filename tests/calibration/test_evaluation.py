"""Evaluation of loadings needed (Table 9): the counting logic on a hand-made result, and a
small real run."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.calibration.evaluation import (
    EvaluationResult,
    EvaluationSettings,
    evaluate_methods,
    table11,
)
from hydrolab.errors import ParameterError


def test_needed_counts_first_n_within_tolerance():
    st = EvaluationSettings(n_sensors=3, max_online=3, max_traditional=8)
    e_on = np.array([
        [[2.0] * 6, [0.9] * 6, [0.5] * 6],       # sensor 0: 2 loadings
        [[0.8] * 6, [0.7] * 6, [0.6] * 6],       # sensor 1: prior fine -> 0
        [[3.0] * 6, [2.0] * 6, [1.5] * 6],       # sensor 2: never
    ])
    e_tr = np.ones((3, 2, 6)) * 0.5
    e_tr[0, 0, 2] = 1.2                          # one axis out at n = 7 -> 8
    res = EvaluationResult(settings=st, drift_pct=np.array([3.0, 1.0, 5.0]),
                           prior_error=np.array([[2.5] * 6, [0.9] * 6, [4.0] * 6]),
                           loadings={"ridge": np.array([1, 2, 3]),
                                     "traditional": np.array([7, 8])},
                           errors={"ridge": e_on, "traditional": e_tr})
    np.testing.assert_array_equal(res.needed("ridge"), [2, 0, np.nan])
    np.testing.assert_array_equal(res.needed("traditional"), [8, 7, 7])
    np.testing.assert_allclose(res.final_error("ridge"), [0.9, 0.9, 1.5])
    assert "2/3" in res.table9()
    assert "loadings per cycle" in table11(res)


def test_small_evaluation_runs_and_online_helps():
    st = EvaluationSettings(n_sensors=2, max_online=6, max_traditional=9, n_validation=20,
                            drift_pct=(3.0, 4.0))
    res = evaluate_methods(st, seed=0)
    assert res.errors["ccd"].shape == (2, 6, 6)
    assert res.errors["traditional"].shape == (2, 3, 6)
    # with a 3–4 % drift the prior is off by > 1 % FS; six loadings bring both online methods
    # under 1 % FS on every axis for this seed (the full benchmark measures the spread)
    assert np.all(res.prior_error.max(1) > 1.0)
    for m in ("ccd", "ridge"):
        assert np.all(res.errors[m][:, -1].max(1) < 1.0)
    with pytest.raises(ParameterError):
        EvaluationSettings(max_traditional=5)
