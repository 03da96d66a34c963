"""Sensor model, synthetic Omega160 and the compound-load envelope (docs/model.md §9.2–9.4, §10)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydrolab.calibration import sensor as sensor_mod
from hydrolab.calibration.envelope import (
    SensorRanges,
    check_compound_load,
    compound_utilisation,
    envelope_boundary,
)
from hydrolab.calibration.sensor import (
    OMEGA160_RANGES,
    ati_pattern,
    drift_matrix,
    synthetic_omega160,
    tool_transform,
    worst_case_gauge_volts,
)
from hydrolab.errors import ParameterError

R = SensorRanges(100, 100, 200, 10, 10, 20)


@pytest.mark.parametrize("load, ok", [
    ((100, 0, 0, 0, 0, 0), True),             # single axis at FS: 1.0
    ((105, 0, 0, 0, 0, 0), True),             # exactly the 105 % limit
    ((106, 0, 0, 0, 0, 0), False),
    ((60, 0, 0, 0, 0, 10), False),            # 0.6 + 0.5 = 1.1 > 1.05
    ((36, 48, 0, 0, 0, 10), False),           # |Fxy| = 60: 0.6 + 0.5 = 1.1
    ((0, 0, 100, 3, 4, 0), True),             # 0.5 + 5/10 = 1.0
    ((0, 0, 100, 3.3, 4.4, 0), True),         # 0.5 + 0.55 = 1.05, on the limit
    ((0, 0, 100, 3.31, 4.4, 0), False),
    ((75, 75, 0, 0, 0, 0), False),            # |Fxy| = 106 N
])
def test_compound_load_rule(load, ok):
    U = np.array(load, float)
    assert check_compound_load(U, R).all_ok == ok
    a = np.hypot(U[0], U[1]) / 100 + abs(U[5]) / 20       # ATI's rule written out
    b = abs(U[2]) / 200 + np.hypot(U[3], U[4]) / 10
    np.testing.assert_allclose(compound_utilisation(U, R)[0], [a, b])


def test_compound_rule_known_cases_by_hand():
    assert check_compound_load((60, 0, 0, 0, 0, 9), R).all_ok            # 0.6 + 0.45
    assert not check_compound_load((60, 0, 0, 0, 0, 9.2), R).all_ok      # 0.6 + 0.46
    assert not check_compound_load((0, 0, -150, 6, 0, 0), R).all_ok      # 0.75 + 0.6


def test_utilisation_is_homogeneous_and_boundary_is_on_the_limit():
    U = np.random.default_rng(1).normal(size=(20, 6)) * R.vector
    np.testing.assert_allclose(compound_utilisation(3 * U, R), 3 * compound_utilisation(U, R))
    x, y = envelope_boundary(R, "fxy-tz")
    assert np.isclose(x.max(), 1.05 * 100) and np.isclose(y.max(), 1.05 * 20)
    x, y = envelope_boundary(R, "fz-txy")
    assert np.isclose(x.max(), 1.05 * 10) and np.isclose(y.max(), 1.05 * 200)


def test_omega160_marked_unverified_and_pattern():
    assert sensor_mod.SPEC_UNVERIFIED is True
    assert OMEGA160_RANGES["SI-2500-400"].vector.tolist() == [2500, 2500, 6250, 400, 400, 400]
    s = synthetic_omega160(seed=3, off_pattern=0.0)
    P = ati_pattern()
    # without off-pattern entries the matrix has exactly ATI's sparsity pattern
    assert np.all(s.matrix[P == 0] == pytest.approx(0, abs=1e-9 * np.abs(s.matrix).max()))
    assert np.all(np.sign(s.matrix[P != 0]) == np.sign(P[P != 0]))
    # worst gauge over the whole envelope is exactly the headroom (9 V)
    assert worst_case_gauge_volts(s.sensitivity, s.ranges).max() == pytest.approx(9.0)


def test_worst_case_gauge_is_an_upper_bound_reached():
    s = synthetic_omega160(seed=0)
    rng = np.random.default_rng(2)
    U = rng.normal(size=(4000, 6)) * s.ranges.vector
    U *= (1.05 / compound_utilisation(U, s.ranges).max(1))[:, None]   # on the boundary
    dv = np.abs(U @ s.sensitivity.T).max(0)
    wc = worst_case_gauge_volts(s.sensitivity, s.ranges)
    assert np.all(dv <= wc * (1 + 1e-12))
    assert np.all(dv > 0.6 * wc)   # random boundary points come close (not a vacuous bound)


def test_voltages_noise_free_invert_and_quantise():
    s = dataclasses.replace(synthetic_omega160(seed=0), noise_std=0.0, adc_bits=None)
    U = np.array([[100, -50, 300, 5, -3, 2.0]])
    V = s.voltages(U)
    np.testing.assert_allclose(s.read_loads(V), U, rtol=1e-12, atol=1e-9)
    q = dataclasses.replace(s, adc_bits=16)
    Vq = q.voltages(U)
    assert q.lsb == pytest.approx(20 / 65536)
    np.testing.assert_allclose(Vq / q.lsb, np.round(Vq / q.lsb), atol=1e-9)
    assert np.max(np.abs(Vq - V)) <= q.lsb / 2 + 1e-15


def test_noise_has_stated_std():
    s = dataclasses.replace(synthetic_omega160(seed=0), adc_bits=None)
    V = s.voltages(np.zeros((4000, 6)), seed=1)
    # 24000 samples: the std estimate is within ~1.5 % (4.6 σ of its sampling error) of 1 mV
    assert np.std(V - s.bias) == pytest.approx(1e-3, rel=0.03)


def test_envelope_refused_and_second_order_and_drift():
    s = synthetic_omega160(seed=0)
    with pytest.raises(ParameterError, match="envelope"):
        s.voltages(np.array([s.ranges.fx * 1.2, 0, 0, 0, 0, 0]))
    s2 = synthetic_omega160(seed=0, second_order=0.01)
    U = np.array([[500.0, 0, 0, 0, 0, 0]])
    lin = dataclasses.replace(s2, second_order=None)
    d = s2.ideal_voltages(U) - lin.ideal_voltages(U)
    Q = s2.second_order
    np.testing.assert_allclose(d[0], Q[:, 0] * (500 / 1500) ** 2)   # only the Fx² term
    C = s.matrix
    G = drift_matrix(C, 3, mode="gauge", seed=1) / C
    assert np.allclose(G, G[0])                    # one factor per gauge (column)
    E = drift_matrix(C, 3, mode="element", seed=1) / C - 1
    assert 0.015 < E.std() < 0.045                 # 36 draws of N(0, 0.03²)
    with pytest.raises(ParameterError):
        drift_matrix(C, -1)


def test_tool_transform_moment_about_point():
    T = tool_transform((0.0, 0.0, 0.1))
    w = T @ np.array([10.0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(w, [10, 0, 0, 0, -1.0, 0])   # M' = M − D×F
