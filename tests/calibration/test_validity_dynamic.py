"""Validity tests (docs/model.md §9.6): noise control, resolution, Fig. 30, repetition, dynamic
test."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydrolab.calibration.designs import random_design, scale_into_envelope, standard_loadings
from hydrolab.calibration.dynamic import BallContact, dynamic_inputs, dynamic_test
from hydrolab.calibration.recalibrate import recalibrate
from hydrolab.calibration.sensor import drifted, synthetic_omega160
from hydrolab.calibration.validity import (
    applied_vs_measured,
    noise_control,
    raw_record,
    repetition_test,
    resolution_table,
)
from hydrolab.errors import ParameterError


@pytest.fixture(scope="module")
def sensor():
    return synthetic_omega160(seed=0)


def test_noise_control_removes_hum_and_bias(sensor):
    rec = raw_record(sensor, np.zeros(6), duration=2.0, seed=1, hum_volts=5e-3)
    F = noise_control(rec.voltages, rec.sample_rate, cutoff_hz=20.0, bias_samples=2000)
    raw_std = (rec.voltages - rec.voltages.mean(0)).std(0)
    # raw: hum 5 mV/√2 ⊕ 1 mV noise ≈ 3.7 mV; a 2nd-order 20 Hz low-pass leaves the 50 Hz hum
    # at ~(20/50)² = 16 % and the white noise at √(20·π/2 / 500) ≈ 25 %: well under half
    assert np.all(raw_std > 3e-3)
    assert np.all(F.std(0) < 0.5 * raw_std)
    np.testing.assert_allclose(F.mean(0), 0, atol=1e-12)
    with pytest.raises(ParameterError):
        noise_control(rec.voltages, 1000.0, cutoff_hz=600)


def test_resolution_table(sensor):
    tab = resolution_table(sensor, seed=2, duration=1.0)
    # one ADC count through the largest entry of each row (known answer)
    np.testing.assert_allclose(tab.count, np.abs(sensor.matrix).max(1) * 20 / 2 ** 16)
    assert np.all(tab.noise_filtered < tab.noise_raw)
    assert tab.spec is not None and "unverified" in tab.summary()


def test_applied_vs_measured_exact_with_true_matrix(sensor):
    exact = dataclasses.replace(sensor, noise_std=0.0, adc_bits=None)
    U = scale_into_envelope(random_design(10, seed=1), sensor.ranges).physical
    r = applied_vs_measured(exact, exact.matrix, U)
    assert np.max(np.abs(r.error_pct_fs)) < 1e-9


def test_repetition_std_matches_noise(sensor):
    r = repetition_test(sensor, sensor.matrix, axis="Tz", level=0.5, cycles=30, seed=3)
    i = 5
    # per cycle the Tz error is ‖C_Tz‖·(1 mV noise of two readings ⊕ ADC rounding);
    # the 30-cycle std estimate is within ±40 % of that (χ² spread at 29 df is ±26 % at 2σ)
    expected = np.linalg.norm(sensor.matrix[i]) * np.sqrt(2 * (1e-3 ** 2 + sensor.lsb ** 2 / 12))
    assert r.std[i] == pytest.approx(expected, rel=0.4)
    assert r.pct_fs[i] < 0.1
    with pytest.raises(ParameterError):
        repetition_test(sensor, sensor.matrix, axis="Fw")


def test_dynamic_inputs():
    t = np.arange(0, 1, 1e-3)
    u = dynamic_inputs("step", t, amplitude=0.3, start=0.2)
    assert u[199] == 0 and u[200] == 0.3
    assert np.isclose(dynamic_inputs("sine", t, amplitude=0.3, frequency=1).max(), 0.3,
                      rtol=1e-4)


def test_dynamic_test_exact_sensor_reads_true_force(sensor):
    exact = dataclasses.replace(sensor, noise_std=0.0, adc_bits=None)
    r = dynamic_test(exact, {"true": exact.matrix}, kind="step", duration=1.0, cutoff_hz=None)
    assert -r.true_force.min() > 500          # the slider really squeezes the ball
    assert np.max(np.abs(r.error["true"])) < 1e-8 * r.full_scale


def test_dynamic_test_recalibration_beats_prior(sensor):
    true = drifted(sensor, 3.0, seed=4)
    ses = true.session(standard_loadings(6, sensor.ranges), seed=5)
    C = recalibrate(sensor.matrix, ses, "ridge", ranges=sensor.ranges).matrix
    r = dynamic_test(true, {"prior": sensor.matrix, "recalibrated": C}, kind="sine",
                     duration=2.5, seed=6, ball=BallContact())
    e_prior = np.max(np.abs(r.error_pct_fs("prior")))
    e_new = np.max(np.abs(r.error_pct_fs("recalibrated")))
    # the 3 % drift shows up as ~1-2 % FS in Fz on a ~1.9 kN squeeze; after re-calibration the
    # error is noise and filter lag (< 0.5 % FS for this seed)
    assert e_new < 0.5 < e_prior
    assert "dynamic test (sine)" in r.summary()
