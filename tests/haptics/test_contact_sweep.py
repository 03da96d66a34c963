"""The §7.8 high-frequency test in contact (Fig. 45): the operator presses into the ball, then
sweeps around the held position; the slider must stay in contact throughout the sweep."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.errors import ParameterError
from hydrolab.haptics import TestBall, teleoperate
from hydrolab.haptics.device import ScriptedOperator


def test_profile_presses_then_sweeps_around_the_hold():
    op = ScriptedOperator(kind="contact-sweep", amplitude=0.014, t_start=0.2, ramp=1.0,
                          f0=0.5, f1=4.0, sweep_amplitude=0.002)
    t = np.arange(8001) * 1e-3
    x, v = op.profile(t)
    x, v = x[:, 0], v[:, 0]
    assert x[t < 0.2].max() == 0 and x[(t > 1.2) & (t < 1.7)] == pytest.approx(0.014)
    late = x[t > 2.5]
    assert late.max() == pytest.approx(0.016, abs=1e-4) and late.min() == pytest.approx(
        0.012, abs=1e-4)
    # the velocity is the derivative of the position (central differences, O(h²))
    np.testing.assert_allclose(v[1:-1], (x[2:] - x[:-2]) / 2e-3, atol=2e-5)
    with pytest.raises(ParameterError, match="sweep_amplitude"):
        ScriptedOperator(kind="contact-sweep", sweep_amplitude=-1e-3)


def test_run_stays_in_contact_during_the_sweep():
    r = teleoperate("contact-sweep", seed=1)
    assert r.success and r.metrics["stable"]
    xc = TestBall().surface(r.meta["settings"]["slave_start"])
    sweep = r.t > 1.7
    pen = r["xp_true"][sweep] - xc
    assert pen.min() > 1e-3                  # never leaves the ball (≥ 1 mm penetration)
    F = -r["F"][sweep]
    assert F.min() > 0 and F.max() > 1.5 * F.min()   # the force follows the sweep
