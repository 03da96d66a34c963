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


def test_axes_protocol_counts_order_and_exact_recovery():
    from hydrolab.calibration import fit_traditional, synthetic_omega160
    from hydrolab.calibration.axes_protocol import axes_protocol, axes_protocol_loadings

    s = synthetic_omega160(seed=0, noise_std=0.0)
    r = s.ranges
    loads, ids = axes_protocol(3, r, fill=0.9)
    loaded = np.any(loads != 0, axis=1)
    # 6 axes x 2 signs x (3 up + 2 down) readings, one zero reading closing each branch
    assert loaded.sum() == axes_protocol_loadings(3) == 60
    assert (~loaded).sum() == 12
    # every row loads one axis only, at k/3 of 0.9 of its range, stepping 1,2,3,2,1 then zero
    assert np.all(np.count_nonzero(loads, axis=1) <= 1)
    fz_up = loads[[i for i, t in enumerate(ids) if t.startswith("Fz+")], 2]
    np.testing.assert_allclose(fz_up / (0.9 * r.fz), [1 / 3, 2 / 3, 1, 2 / 3, 1 / 3])
    assert axes_protocol_loadings(1, signs=1) == 6 and axes_protocol_loadings(2, unload=False) == 24
    # a linear sensor without noise is recovered from the smallest protocol (6 one-sided
    # loadings + zero readings) up to the 16-bit ADC's rounding (0.15 mV of ~7 V signals, so
    # ~2e-5 of the largest element; band 1e-4)
    assert s.second_order is None
    L, _ = axes_protocol(1, r, signs=1)
    fit = fit_traditional(s.session(L, seed=0), ranges=r)
    np.testing.assert_allclose(fit.matrix, s.matrix, atol=1e-4 * np.abs(s.matrix).max())
    with pytest.raises(ParameterError):
        axes_protocol(0, r)
    with pytest.raises(ParameterError):
        axes_protocol(1, r, signs=3)


def test_axes_method_leaves_other_methods_unchanged_and_improves_with_levels():
    st = EvaluationSettings(n_sensors=2, max_online=4, max_traditional=8, n_validation=20,
                            drift_pct=(3.0, 4.0))
    a = evaluate_methods(st, seed=3, methods=("ridge",))
    b = evaluate_methods(st, seed=3, methods=("ridge", "axes", "auto"))
    np.testing.assert_array_equal(a.errors["ridge"], b.errors["ridge"])
    np.testing.assert_array_equal(b.loadings["axes"], [6, 12, 18, 36, 60])
    w = b.errors["axes"].max(axis=2)
    # without a prior the lab protocol still beats the 3-4 % drifted prior by far, and 60
    # readings average the 1 mV noise and 0.1 % FS load errors below the 6-reading protocol
    assert np.all(w < 0.5 * b.prior_error.max(1)[:, None])
    assert np.all(w[:, -1] < w[:, 0])
    assert np.isfinite(b.needed("axes")).all()
    hdr, rows = b.table9_rows()
    assert [r[0] for r in rows] == ["auto", "ridge", "axes"] and len(hdr) == len(rows[0])
    assert "traditional (axes)" in table11(b, online="auto", traditional="axes")
    with pytest.raises(ParameterError):
        EvaluationSettings(axes_sweep=((2, 2, True), (2, 1, True)))
