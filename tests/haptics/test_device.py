"""The simulated PHANTOM, the scripted operators, kinematics and the OpenHaptics adapter."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from hydrolab.errors import HydrolabError, ParameterError
from hydrolab.haptics import device as dv
from hydrolab.haptics.device import (
    PHANTOM_PREMIUM_15_6DOF,
    HapticDevice,
    OpenHapticsDevice,
    PhantomSpec,
    ScriptedOperator,
    SimulatedPhantom,
    forward_kinematics,
    inverse_kinematics,
)


def test_table4_figures_are_spec_12_1_and_flagged_unverified():
    s = PHANTOM_PREMIUM_15_6DOF
    assert dv.SPEC_UNVERIFIED is True
    assert s.workspace == (0.381, 0.267, 0.191)
    assert (s.peak_force, s.continuous_force, s.stiffness) == (8.5, 1.4, 3500.0)
    assert s.resolution == pytest.approx(0.03e-3)
    rows = dict(s.table())
    assert rows["Maximum exertable force"] == "8.5 N" and "3.5 N/mm" == rows["Stiffness"]


@pytest.mark.parametrize("bad", [dict(peak_force=-1.0), dict(continuous_force=9.0),
                                 dict(workspace=(0.1, 0.2)), dict(thermal_release=1.5),
                                 dict(friction=float("nan"))])
def test_spec_validation(bad):
    with pytest.raises(ParameterError):
        PhantomSpec(**bad)


def test_kinematics_round_trip_known_answer():
    # home position is the origin; IK(FK(q)) = q on reachable joint angles
    assert np.allclose(forward_kinematics([0, 0, 0]), 0.0)
    rng = np.random.default_rng(0)
    q = np.column_stack([rng.uniform(-0.8, 0.8, 50), rng.uniform(-0.5, 0.6, 50),
                         rng.uniform(-0.4, 0.7, 50)])
    p = forward_kinematics(q)
    assert np.allclose(inverse_kinematics(p), q, atol=1e-9)


def _held_device(kind="hold", **kw):
    op = ScriptedOperator(kind=kind, **kw)
    return SimulatedPhantom(operator=op, duration=5.0)


def _tick(dev, f):
    dev.begin_frame()
    dev.set_force(f)
    dev.end_frame()


def test_force_saturation_at_peak():
    dev = _held_device()
    _tick(dev, [20.0, 0.0, 0.0])
    assert np.allclose(dev.force_output, [8.5, 0, 0])
    _tick(dev, [3.0, 4.0, 0.0])     # 5 N: inside the peak, passed through
    assert np.allclose(dev.force_output, [3.0, 4.0, 0.0])


def test_i2t_limit_engages_at_the_analytic_time_and_holds_continuous_force():
    # q' = (F² − q)/τ from q = 0 reaches F_cont² at t = −τ ln(1 − (F_cont/F)²)
    dev = _held_device()
    spec = dev.spec
    t_lim = spec.peak_duration()
    n = int(np.ceil(t_lim / dev.h)) + 5
    k_first = None
    for k in range(n):
        _tick(dev, [8.5, 0, 0])
        if dev.thermally_limited and k_first is None:
            k_first = k
    # forward-Euler q_k = F²(1 − (1 − h/τ)^k): within a tick of the exponential's time
    assert k_first is not None and abs(k_first * dev.h - t_lim) < 2 * dev.h
    _tick(dev, [8.5, 0, 0])
    assert dev.force_output[0] == pytest.approx(1.4)
    # release below (0.8·F_cont)² after cooling with no force
    for _ in range(20000):
        _tick(dev, [0.0, 0, 0])
        if not dev.thermally_limited:
            break
    assert not dev.thermally_limited


def test_static_deflection_against_the_hand_spring():
    # steady state: hand spring balances a constant force: x = F/Kh (tanh friction is 0 at rest)
    dev = _held_device(hand_stiffness=300.0, hand_damping=3.0)
    for _ in range(3000):
        _tick(dev, [0.6, 0, 0])
    assert dev.true_position[0] == pytest.approx(0.6 / 300.0, rel=1e-4)
    assert np.allclose(dev.position()[0] / dev.spec.resolution,
                       np.round(dev.position()[0] / dev.spec.resolution))


def test_protocol_and_frame_discipline():
    dev = _held_device()
    assert isinstance(dev, HapticDevice)
    dev.begin_frame()
    with pytest.raises(HydrolabError):
        dev.begin_frame()
    with pytest.raises(ParameterError):
        dev.set_force([1.0, 2.0])
    dev.end_frame()
    with pytest.raises(HydrolabError):
        dev.end_frame()
    assert dev.joint_angles().shape == (3,) and np.allclose(dev.gimbal_angles(), 0)


@pytest.mark.parametrize("kind", ["contact", "sweep", "step"])
def test_operator_velocity_is_the_derivative_of_the_profile(kind):
    op = ScriptedOperator(kind=kind, amplitude=0.01)
    t = np.arange(0, 4.0, 1e-4)
    x, v = op.profile(t)
    dxdt = np.gradient(x[:, 0], t)
    # central differences: O(h²) except at the kinks of the clipped ramps
    assert np.max(np.abs(dxdt - v[:, 0])) < 0.02 * max(np.max(np.abs(v[:, 0])), 1e-9)
    assert np.all(x[:, 1:] == 0)


def test_operator_validation():
    with pytest.raises(ParameterError):
        ScriptedOperator(kind="wave")
    with pytest.raises(ParameterError):
        ScriptedOperator(amplitude=0.5)
    with pytest.raises(ParameterError):
        ScriptedOperator(kind="sweep", f0=4.0, f1=1.0)


class _FakeHD(types.ModuleType):
    """A fake ``pyopenhaptics.hd``: HDAPI units (mm, N), records the calls."""

    def __init__(self):
        super().__init__("pyopenhaptics.hd")
        self.calls = []
        self.forces = []
        self.pos_mm = (12.0, -3.0, 40.0)

    def init_device(self, name):
        self.calls.append(("init", name))
        return 7

    def enable_force(self):
        self.calls.append("enable")

    def start_scheduler(self):
        self.calls.append("start")

    def stop_scheduler(self):
        self.calls.append("stop")

    def close_device(self, i):
        self.calls.append(("close", i))

    def begin_frame(self, i):
        self.calls.append(("begin", i))

    def end_frame(self, i):
        self.calls.append(("end", i))

    def get_transform(self):
        T = [[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [*self.pos_mm, 1]]
        return T

    def get_joints(self):
        return (0.1, 0.2, 0.3)

    def get_gimbals(self):
        return (0.4, 0.5, 0.6)

    def set_force(self, f):
        self.forces.append(list(f))


@pytest.fixture
def fake_openhaptics(monkeypatch):
    pkg = types.ModuleType("pyopenhaptics")
    hd = _FakeHD()
    pkg.hd = hd
    monkeypatch.delitem(sys.modules, "pyOpenHaptics", raising=False)
    monkeypatch.setitem(sys.modules, "pyopenhaptics", pkg)
    monkeypatch.setitem(sys.modules, "pyopenhaptics.hd", hd)
    return hd


def test_openhaptics_adapter_against_a_fake_module(fake_openhaptics):
    hd = fake_openhaptics
    dev = OpenHapticsDevice()          # finds the injected module by import
    assert dev.hd is hd and isinstance(dev, HapticDevice)
    assert hd.calls[:3] == [("init", "Default Device"), "enable", "start"]
    dev.begin_frame()
    assert np.allclose(dev.position(), [0.012, -0.003, 0.040])     # mm -> m
    assert np.allclose(dev.joint_angles(), [0.1, 0.2, 0.3])
    assert np.allclose(dev.gimbal_angles(), [0.4, 0.5, 0.6])
    dev.set_force([1.0, 0.0, -2.0])
    dev.set_force([30.0, 40.0, 0.0])                              # 50 N -> clipped to 8.5 N
    dev.end_frame()
    assert hd.forces[0] == [1.0, 0.0, -2.0]
    assert np.allclose(hd.forces[1], [5.1, 6.8, 0.0])
    assert ("begin", 7) in hd.calls and ("end", 7) in hd.calls
    dev.close()
    assert hd.calls[-2:] == ["stop", ("close", 7)]


def test_openhaptics_adapter_without_the_package(monkeypatch):
    monkeypatch.setattr(dv, "_import_openhaptics", lambda: None)
    with pytest.raises(HydrolabError, match="pyopenhaptics"):
        OpenHapticsDevice()
