"""The virtual test bed: reproducible, honest about being synthetic, physically consistent."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydrolab.errors import ParameterError
from hydrolab.io.logs import read_log, write_log
from hydrolab.plant.params import ServoParams
from hydrolab.plant.simulate import simulate
from hydrolab.plant.testbed import (
    EXPERIMENTS,
    Disturbance,
    SensorModel,
    VirtualTestBed,
    get_experiment,
)


def test_same_seed_same_bytes(tmp_path):
    a = get_experiment("fig2-case1").run(seed=11)
    b = get_experiment("fig2-case1").run(seed=11)
    c = get_experiment("fig2-case1").run(seed=12)
    write_log(a, tmp_path / "a.csv")
    write_log(b, tmp_path / "b.csv")
    write_log(c, tmp_path / "c.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    assert (tmp_path / "a.csv").read_bytes() != (tmp_path / "c.csv").read_bytes()
    back = read_log(tmp_path / "a.csv")
    assert back.is_synthetic
    assert json.loads(back.meta["truth"])["cs"] == ServoParams().cs
    assert json.loads(back.meta["seed"]) == 11


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_named_experiments_stay_in_the_valid_regime(name):
    e = get_experiment(name)
    log = e.run()
    assert log.mass == e.mass and log.supply_pressure == e.ps
    assert 0.05 < log.xp.min() and log.xp.max() < 0.95  # away from the end stops
    assert log.p1.min() > 0.3e6 and log.p2.min() > 0.3e6  # no cavitation
    assert float(log.meta["time_at_stop_s"]) == 0.0


def test_sensor_noise_and_quantisation_statistics():
    """Noise-free truth vs measurement: residual std equals the configured noise (5 %, n=5000:
    the std of a sample std is σ/√(2n) ≈ 1 %), pressures land on the 16-bit grid."""
    s = SensorModel()
    rng = np.random.default_rng(0)
    p = np.full(5000, 7.123456e6)
    meas = s.pressure(p, rng)
    q = 25e6 / 65535
    np.testing.assert_allclose(np.round(meas / q) * q, meas, rtol=0, atol=1e-6)
    assert np.std(meas - p) == pytest.approx(np.hypot(s.pressure_noise, q / np.sqrt(12)),
                                             rel=0.05)
    x = s.position(np.full(5000, 0.5), rng)
    assert np.std(x - 0.5) == pytest.approx(np.hypot(5e-6, 1e-6 / np.sqrt(12)), rel=0.05)
    assert s.pressure(np.array([-1e5, 30e6]), rng).tolist() == [0.0, 25e6]  # clipped


def test_step_by_step_equals_whole_program():
    u = 1.2 * np.sin(np.linspace(0, 8, 800))
    e = get_experiment("steps")
    tb = VirtualTestBed(e.testbed().truth, seed=1)
    x0 = e.initial_state(tb.truth)
    tb.reset(x0)
    states = [tb.true_state]
    for uk in u[:-1]:
        tb.step(uk)
        states.append(tb.true_state)
    ref = simulate(u, tb.truth, x0=x0)
    np.testing.assert_allclose(np.array(states), ref.state, rtol=0, atol=1e-9)


def test_disturbances_act_on_the_true_plant():
    u = np.full(3000, 0.8)
    x0 = get_experiment("steps").initial_state(ServoParams())
    plain = VirtualTestBed(seed=0).run(u, x0=x0)
    drop = VirtualTestBed(disturbances=[Disturbance("supply_pressure", 1.0, 11e6)],
                          seed=0).run(u, x0=x0)
    heavy = VirtualTestBed(disturbances=[Disturbance("mass", 1.0, 238.0)], seed=0).run(u, x0=x0)
    push = VirtualTestBed(disturbances=[Disturbance("force", 1.0, -2000.0, 2.0)],
                          seed=0).run(u, x0=x0)
    assert np.median(drop.ps[-500:]) == pytest.approx(11e6, rel=2e-3)
    assert drop.xp[-1] < plain.xp[-1]  # less supply, slower
    assert heavy.xp[-1] != plain.xp[-1]
    assert push.has("F") and push["F"][1500] == -2000.0 and push["F"][2500] == 0.0
    assert push.xp[-1] < plain.xp[-1]


def test_bad_configuration():
    with pytest.raises(ParameterError, match="unknown experiment"):
        get_experiment("nope")
    with pytest.raises(ParameterError, match="kind"):
        Disturbance("temperature", 1.0, 3.0)
    with pytest.raises(ParameterError, match="bits"):
        SensorModel(bits=3)
