"""The position-sensor check: an offset step the piston cannot make is found and removed; real
motion and sub-threshold offsets are left alone."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.control.sensorcheck import SensorCheckSettings, SensorJumpCheck
from hydrolab.errors import ParameterError
from hydrolab.plant.params import ServoParams
from hydrolab.plant.testbed import SensorModel

DT = 1e-3


def _readings(x, seed=1):
    """The test bed's position sensor (5 um noise, 1 um encoder) on the true positions x."""
    return SensorModel().position(x, np.random.default_rng(seed))


def _check(y, settings=None):
    chk = SensorJumpCheck(ServoParams(), DT, settings)
    return np.array([chk.correct(float(v), k * DT) for k, v in enumerate(y)]), chk


def test_threshold_is_the_acceleration_bound_plus_the_noise_allowance():
    p = ServoParams()
    chk = SensorJumpCheck(p, DT)
    # Eq. 2 with the chambers at 0 and ps: |a| <= ps A1 / m = 53.6 m/s^2 -> 54 um per sample^2;
    # 10 sigma of a second difference of 5 um white noise (sqrt 6 x 5 um) = 122 um
    assert chk.threshold == pytest.approx(p.ps * p.A1 / p.m * DT**2 + 10 * 6**0.5 * 5e-6)
    assert 1.7e-4 < chk.threshold < 1.8e-4


def test_an_offset_step_is_found_at_once_and_removed():
    t = DT * np.arange(8000)
    x = 0.5 + 0.1 * np.sin(np.pi * t)  # the scenarios' 0.1 m, 0.5 Hz sine
    bias = np.where(t >= 6.0, 0.002, 0.0)
    y, chk = _check(_readings(x) + bias)
    assert len(chk.faults) == 1 and chk.faults[0][0] == pytest.approx(6.0)
    # the estimate is one second difference of the noise away from the injected 2 mm:
    # sqrt(6) x 5 um = 12 um standard deviation; 50 um is 4 of them
    assert chk.offset == pytest.approx(0.002, abs=5e-5)
    late = t > 6.0
    assert abs(np.mean(y[late] - x[late])) < 5e-5
    # before the step the readings pass unchanged
    assert np.array_equal(y[t < 6.0], _readings(x)[t < 6.0])


def test_real_motion_and_small_offsets_are_left_alone():
    # the hardest motion the supply allows: |a| = 0.9 a_max, switching sign every 50 ms
    p = ServoParams()
    a_max = p.ps * p.A1 / p.m
    a = 0.9 * a_max * np.sign(np.sin(2 * np.pi * 10 * DT * np.arange(4000)) + 1e-9)
    v = np.cumsum(a) * DT
    x = 0.5 + np.cumsum(v - v.mean()) * DT
    _, chk = _check(_readings(x))
    assert chk.faults == [] and chk.offset == 0.0
    # an offset step below the threshold is invisible (unobservable: said in the docstring)
    t = DT * np.arange(4000)
    xs = 0.5 + 0.1 * np.sin(np.pi * t)
    _, small = _check(_readings(xs) + np.where(t >= 2.0, 1e-4, 0.0))
    assert small.faults == []


def test_disabled_check_passes_readings_and_bad_settings():
    y = np.r_[np.zeros(10), np.full(10, 0.01)]
    out, chk = _check(y, SensorCheckSettings(enabled=False))
    assert np.array_equal(out, y) and not chk.faults
    with pytest.raises(ParameterError, match="noise"):
        SensorCheckSettings(noise=0.0)
