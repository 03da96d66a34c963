"""The bilateral loop: determinism, the two paths, the §12.4 haptic and high-frequency tests,
known answers in static contact, calibration error -> haptic error, the passivity observer."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.optimize import brentq

from hydrolab._json import jsonable
from hydrolab.calibration.sensor import drifted, synthetic_omega160
from hydrolab.control import ControllerSpec
from hydrolab.errors import DataError, ParameterError
from hydrolab.haptics import teleop
from hydrolab.haptics.device import SimulatedPhantom
from hydrolab.haptics.results import WALL_CLOCK_KEYS, TeleopResult
from hydrolab.haptics.scenarios import get_scenario, teleoperate
from hydrolab.haptics.teleop import SensorSetup, TeleopSettings

SENSOR = synthetic_omega160(seed=0)


@pytest.fixture(scope="module")
def ball():
    return teleoperate("ball-contact", seed=1)


def test_same_seed_same_bytes(tmp_path, ball):
    again = teleoperate("ball-contact", seed=1)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    ball.save_csv(a)
    again.save_csv(b)
    assert a.read_bytes() == b.read_bytes()
    other = teleoperate("ball-contact", seed=2)
    assert not np.array_equal(other["Fsensor"], ball["Fsensor"])


def test_saved_run_loads_back_and_saves_the_same_bytes(tmp_path, ball):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    ball.save(a)
    back = TeleopResult.load(a)
    back.save(b)
    assert a.read_bytes() == b.read_bytes()
    # everything but the wall-clock figures comes back; columns to the file's 10 digits
    kept = {k: v for k, v in ball.metrics.items() if k not in WALL_CLOCK_KEYS}
    assert back.metrics == jsonable(kept)
    assert back.success and back.supervisor is None
    for name in ("xp", "Fsensor", "Fdev", "E"):
        np.testing.assert_allclose(back[name], ball[name], rtol=1e-9, atol=1e-300)
    assert back.meta["settings"] == ball.meta["settings"]
    assert back.summary() == "\n".join(line for line in ball.summary().splitlines()
                                        if "lock-step" not in line)
    with pytest.raises(dataclasses.FrozenInstanceError):
        ball.success = False


def test_load_refuses_a_log_that_is_not_a_teleoperation_run(tmp_path, ball):
    from hydrolab.io.logs import write_log

    path = tmp_path / "rig.csv"
    write_log(ball.to_log().with_meta(source="rig A, 2015-03-02"), path)
    with pytest.raises(DataError, match="not a hydrolab teleoperation run"):
        TeleopResult.load(path)


def test_lockstep_kernel_equals_the_protocol_path():
    # the compiled lock-step loop and the per-tick HapticDevice loop compute the same numbers
    sc = get_scenario("ball-contact")
    runs = []
    for mode in ("lockstep", "device"):
        dev = SimulatedPhantom(operator=sc.operator, duration=2.0)
        loop = teleop.prepare(1800, sc.settings, sc.environment, SensorSetup(true=SENSOR),
                              seed=3, xm0=float(dev.position()[0]))
        if mode == "lockstep":
            teleop.run_lockstep(loop, dev)
        else:
            teleop.run_device(loop, dev)
        runs.append(loop.rec)
    assert np.array_equal(runs[0], runs[1])


def _predicted_static_contact(sc, st):
    """Independent steady state: the hand spring balances the reflected ball force, with the
    slider at the mapped reference (exact tracking) — Hunt–Crossley static law, brentq."""
    op, env = sc.operator, sc.environment
    xh = op.amplitude
    xc = env.surface(st.slave_start)

    def balance(xm):
        delta = st.slave_start + st.position_scale * xm - xc
        f_ball = env.static_force(delta)
        return op.hand_stiffness * (xh - xm) - st.force_scale * f_ball

    xm = brentq(balance, (xc - st.slave_start) / st.position_scale, xh)
    delta = st.slave_start + st.position_scale * xm - xc
    return xm, delta, float(env.static_force(delta))


def test_static_contact_known_answer(ball):
    sc = get_scenario("ball-contact")
    st = sc.settings
    m = ball.metrics
    t = ball.t
    w = (t >= sc.steady[0]) & (t < sc.steady[1])
    assert m["steady_in_contact"]
    # (1) reflected force = Kf × ball force at the settled penetration (Hunt–Crossley static
    # law evaluated on the recorded slider position): sensor noise and ADC only -> 0.5 %
    delta = ball["xp_true"][w].mean() - sc.environment.surface(st.slave_start)
    f_law = float(sc.environment.static_force(delta))
    f_hand = -ball["Fdev"][w].mean()
    assert f_hand == pytest.approx(st.force_scale * f_law, rel=5e-3)
    # (2) the whole steady state predicted without simulation: the deadband lets the slider
    # settle up to Kx·d = 75 µm short of the mapped point, i.e. n k δ^½·75 µm ≈ 1.4 % of F
    _, _, f_pred = _predicted_static_contact(sc, st)
    assert -m["steady_contact_force_n"] == pytest.approx(f_pred, rel=0.02)


def test_position_and_force_errors_go_to_zero_in_contact_with_pi(ball):
    m = ball.metrics
    # PI: the steady position error vanishes (µm level: encoder quantum 1 µm, noise 5 µm)
    assert abs(m["steady_position_error_m"]) < 5e-6
    # force: with a perfect calibration only noise remains (< 0.3 % of the contact force)
    assert abs(m["steady_force_error_rel"]) < 3e-3
    # and the errors shrink through the hold (asymptotic, not instantaneous)
    t, e = ball.t, ball["xref"] - ball["xp_true"]
    early = np.abs(e[(t >= 1.2) & (t < 1.7)]).mean()
    late = np.abs(e[(t >= 3.7) & (t < 4.2)]).mean()
    assert late < 0.05 * early
    assert m["passive"] and m["stable"] and m["valve_saturation_share"] == 0.0


def test_p_control_keeps_a_steady_position_error_in_contact():
    # a P controller must hold the valve open to feed the leakage: e = u/Kp stays non-zero
    st = TeleopSettings(controller=ControllerSpec(kind="p"), gains=(200.0,))
    m = teleoperate("ball-contact", settings=st, seed=1).metrics
    assert m["steady_position_error_m"] > 1e-4


@pytest.mark.parametrize("eps", [-0.02, 0.01, 0.04])
def test_steady_force_error_scales_with_the_calibration_error(eps):
    # the calibration applied reads Fz (1 + eps) too high: steady e_F / F = eps
    C = SENSOR.matrix.copy()
    C[2] *= 1 + eps
    s = SensorSetup(true=SENSOR, matrix=C, label=f"Fz {eps:+.0%}")
    assert s.axial_gain_error() == pytest.approx(eps, abs=1e-12)
    m = teleoperate("ball-contact", sensor=s, seed=1).metrics
    # noise-level residue of the perfect case (< 0.3 %) bounds the difference
    assert m["steady_force_error_rel"] == pytest.approx(eps, abs=3e-3)


def test_drifted_sensor_with_factory_matrix_shows_the_predicted_haptic_error():
    true = drifted(SENSOR, 3.0, seed=7)
    s = SensorSetup(true=true, matrix=SENSOR.matrix, label="factory")
    pred = s.axial_gain_error()
    assert abs(pred) > 0.005          # the drift is visible at all
    m = teleoperate("ball-contact", sensor=s, seed=1).metrics
    # bias drift is removed by the tare; the matrix error remains: e_F / F ≈ predicted gain
    assert m["steady_force_error_rel"] == pytest.approx(pred, abs=3e-3)


def test_high_frequency_sweep():
    r = teleoperate("sweep", seed=1)
    m = r.metrics
    assert m["stable"] and m["passive"]
    t, e = r.t, r["xref"] - r["xp_true"]
    n = t.size
    first, last = np.abs(e[n // 8: n // 4]).mean(), np.abs(e[3 * n // 4:]).mean()
    assert last > 5 * first           # tracking degrades with frequency (rate limit, lag)
    assert m["sensor_error_rms_n"] < 1.0 and m["contact_share"] == 0.0
    assert 0.0 <= m["valve_saturation_share"] < 0.2
    # at 4 Hz the stylus speed 2π·4·10 mm ≈ 0.25 m/s maps to 0.63 m/s > the 0.3 m/s limit
    assert np.max(np.abs(np.diff(r["xref"]))) <= 0.3e-3 + 1e-12


def test_passivity_observer_known_answer_on_a_delayed_spring():
    # F = −K x(t − τ) on a sinusoidal stylus: E per cycle = −π K A² sin(ωτ) (active)
    st = TeleopSettings(virtual_damping=0.0, velocity_tau=1e-9)
    sc = get_scenario("free")
    dev = SimulatedPhantom(duration=0.1)
    loop = teleop.prepare(2, st, sc.environment, SensorSetup(true=SENSOR), seed=0, xm0=0.0)
    K, A, f, h, d = 500.0, 0.01, 2.0, 1e-3, 5
    n = int(round(5 / f / h))
    x = A * np.sin(2 * np.pi * f * h * np.arange(n + 1))
    ts, tp = loop.ts, loop.tp
    for k in range(n + 1):
        ts[teleop.TS.pend] = -K * x[k - d] if k >= d else 0.0
        teleop.master_side_py(x[k], ts, tp, h)
    # the backward-difference velocity is centred half a tick back, so the force leads it by
    # d − ½ ticks; 5 whole cycles, so only the first cycle's start-up differs (< 2 %)
    expect = -5 * np.pi * K * A ** 2 * np.sin(2 * np.pi * f * (d - 0.5) * h)
    assert ts[teleop.TS.e] < 0
    assert ts[teleop.TS.e] == pytest.approx(expect, rel=0.02)
    del dev


def test_supervisor_hands_over_gains():
    seen = []

    def sup(t, rec):
        seen.append(t)
        return (250.0, 2500.0) if len(seen) == 1 else None

    sc = get_scenario("free")
    dev = SimulatedPhantom(operator=sc.operator, duration=3.0)
    loop = teleop.prepare(2500, sc.settings, sc.environment, SensorSetup(true=SENSOR), seed=0,
                          xm0=0.0)
    teleop.run_lockstep(loop, dev, supervisor=sup, segment=1.0)
    assert seen == pytest.approx([1.0, 2.0])
    assert np.allclose(loop.g, [250.0, 2500.0])


def test_wall_contact_force_is_pressure_limited():
    m = teleoperate("wall", seed=1).metrics
    A1ps = 8.04e-4 * 3.5e6
    assert m["steady_in_contact"] and -m["steady_contact_force_n"] < A1ps
    assert m["stable"]


def test_settings_and_inputs_validation():
    with pytest.raises(ParameterError):
        TeleopSettings(position_scale=-1.0)
    with pytest.raises(ParameterError):
        TeleopSettings(gains=(1.0,))                  # PI needs two gains
    with pytest.raises(ParameterError):
        TeleopSettings(controller=ControllerSpec(kind="p", dt=2e-3))
    with pytest.raises(ParameterError):
        SensorSetup(true=SENSOR, matrix=np.eye(5))
    with pytest.raises(ParameterError):
        teleoperate("nope")
    with pytest.raises(ParameterError):
        teleoperate("free", duration=-1.0)
    assert dataclasses.replace(TeleopSettings(), force_scale=0.0).force_scale == 0.0


def test_free_space_reflects_no_contact_force():
    r = teleoperate("free", seed=1)
    m = r.metrics
    assert m["contact_share"] == 0 and abs(r["Frefl"]).max() < 0.01    # noise only (N)
    assert m["passive"] and m["passivity_energy_final_j"] > 0          # damping dissipates


def test_realtime_mode_reports_timing_and_computes_the_same_run():
    rt = teleoperate("step", duration=0.3, seed=4, realtime=True)
    ls = teleoperate("step", duration=0.3, seed=4)
    tm = rt.metrics["timing"]
    assert tm["ticks"] == 300 and tm["rate_hz"] == 1000.0
    assert {"jitter_p50_us", "jitter_p99_us", "jitter_max_us", "deadline_misses"} <= set(tm)
    # wall time is at least the 0.3 s the deadlines span (the loop never runs ahead)
    assert tm["wall_time_s"] >= 0.299
    for col in ("xm", "xref", "xp_true", "F", "Fsensor", "Fm", "E"):
        assert np.array_equal(rt[col], ls[col])
