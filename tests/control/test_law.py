"""The compiled controller laws against a pure-Python implementation of the same equations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrolab.control import Controller, ControllerSpec
from hydrolab.errors import ParameterError


class PyPID:
    """Parallel PID of hydrolab.control.law written out in plain Python (docstring equations)."""

    def __init__(self, kp, ki, kd, h, tf, umax, aw, tt=0.05):
        self.kp, self.ki, self.kd, self.h, self.tf, self.umax = kp, ki, kd, h, tf, umax
        self.aw, self.tt = aw, tt
        self.I = 0.0
        self.D = 0.0
        self.prev = None

    def step(self, e):
        if self.prev is None:
            self.prev = e
        self.D = (self.tf * self.D + self.kd * (e - self.prev)) / (self.tf + self.h)
        self.prev = e
        v = self.kp * e + self.I + self.D
        u = min(max(v, -self.umax), self.umax)
        if self.aw == "clamp":
            di = self.ki * self.h * e
            if (v > self.umax and di > 0) or (v < -self.umax and di < 0):
                di = 0.0
            self.I = min(max(self.I + di, -self.umax), self.umax)
        elif self.aw == "backcalc":
            self.I += self.h * (self.ki * e + (u - v) / self.tt)
        else:
            self.I += self.ki * self.h * e
        return v, u


class PyLeadLag:
    def __init__(self, k, t1, t2, h, umax):
        self.k, self.a, self.b, self.umax = k, 2 * t1 / h, 2 * t2 / h, umax
        self.prev = None
        self.w = None

    def step(self, e):
        if self.prev is None:
            self.prev, self.w = e, self.k * e
        v = (self.k * (self.a + 1) * e + self.k * (1 - self.a) * self.prev
             - (1 - self.b) * self.w) / (self.b + 1)
        u = min(max(v, -self.umax), self.umax)
        self.prev, self.w = e, u
        return v, u


ERRORS = 0.02 * np.sin(np.linspace(0, 6, 60)) + 0.01 * np.cos(np.linspace(0, 17, 60))


@pytest.mark.parametrize("aw", ["clamp", "backcalc", "none"])
def test_compiled_pid_equals_python(aw):
    spec = ControllerSpec("pid", antiwindup=aw)
    c = Controller(spec, [300.0, 2000.0, 2.0])
    ref = PyPID(300.0, 2000.0, 2.0, 1e-3, 0.005, 10.0, aw)
    for e in ERRORS * 3:  # large enough to saturate
        u = c.step(e, 0.0)
        v_py, u_py = ref.step(e)
        assert u == pytest.approx(u_py, abs=1e-12)
        assert c.raw == pytest.approx(v_py, abs=1e-12)


def test_compiled_leadlag_equals_python():
    c = Controller(ControllerSpec("leadlag"), [200.0, 0.02, 0.005])
    ref = PyLeadLag(200.0, 0.02, 0.005, 1e-3, 10.0)
    for e in ERRORS:
        assert c.step(e, 0.0) == pytest.approx(ref.step(e)[1], abs=1e-12)


def test_leadlag_dc_gain_is_K():
    # a constant error: the Tustin lead-lag settles at K e (C(0) = K), here below saturation
    c = Controller(ControllerSpec("leadlag"), [100.0, 0.05, 0.01])
    for _ in range(2000):
        u = c.step(0.01, 0.0)
    assert u == pytest.approx(1.0, rel=1e-9)


def test_clamp_antiwindup_integral_does_not_wind_up():
    # a long saturated spell: with 'none' the integral grows far beyond u_max; with 'clamp'
    # it is frozen, so when the error reverses the output leaves saturation at once
    out = {}
    for aw in ("none", "clamp"):
        c = Controller(ControllerSpec("pi", antiwindup=aw), [100.0, 500.0])
        for _ in range(2000):
            c.step(0.2, 0.0)  # v = 20 V + integral: saturated
        out[aw] = (c.state[0], [c.step(-0.05, 0.0) for _ in range(5)])
    assert out["none"][0] > 100.0           # 500 * 0.2 * 2 s = 200 V of integral
    assert abs(out["clamp"][0]) <= 10.0
    assert out["clamp"][1][0] < 10.0        # leaves saturation on the first reversed sample
    assert out["none"][1][-1] == 10.0       # still stuck at +10 V


def test_backcalc_integral_tracks_the_saturation():
    c = Controller(ControllerSpec("pi", antiwindup="backcalc", tracking_time=0.01),
                   [100.0, 500.0])
    for _ in range(3000):
        c.step(0.2, 0.0)
    # steady state of I' = Ki e + (u - v)/Tt with u = 10: I = 10 - Kp e + Tt Ki e
    assert c.state[0] == pytest.approx(10 - 20 + 0.01 * 500 * 0.2, rel=1e-6)


def test_integral_term_state_makes_ki_changes_bumpless():
    c = Controller(ControllerSpec("pi"), [50.0, 400.0])
    for _ in range(100):
        c.step(0.01, 0.0)
    u0 = c.step(0.01, 0.0)
    c.set_gains([50.0, 4000.0])  # ten times Ki: u continues without a jump
    u1 = c.step(0.01, 0.0)
    assert abs(u1 - u0) < 4000 * 1e-3 * 0.01 + 1e-12


def test_derivative_filter_step_response():
    # Kd s/(Tf s + 1) on a unit error step: first output Kd/(Tf + h), decaying by Tf/(Tf + h)
    c = Controller(ControllerSpec("pd"), [0.0, 1.0])
    c.step(0.0, 0.0)
    c.step(1.0, 0.0)
    d1 = c.raw
    c.step(1.0, 0.0)
    d2 = c.raw
    assert d1 == pytest.approx(1.0 / 0.006)
    assert d2 == pytest.approx(d1 * 0.005 / 0.006)


def test_spec_validation():
    with pytest.raises(ParameterError, match="kind"):
        ControllerSpec("pidd")
    with pytest.raises(ParameterError, match="antiwindup"):
        ControllerSpec("pi", antiwindup="magic")
    with pytest.raises(ParameterError, match="needs 3 gains"):
        ControllerSpec("pid").gains(1.0, 2.0)
    with pytest.raises(ParameterError, match="finite"):
        ControllerSpec("p").gains(math.inf)
    g = ControllerSpec("pid").gains(Kp=1, Ki=2, Kd=3)
    assert g.as_dict() == {"Kp": 1.0, "Ki": 2.0, "Kd": 3.0}
