"""The simulator that learns the plant: streaming estimates against the test bed's hidden truth."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.control import Controller, ControllerSpec, Reference, rest_state
from hydrolab.control.cosim import TRUTH_MISMATCH, perturbed
from hydrolab.control.learning import LearnerSettings, PlantLearner
from hydrolab.errors import ParameterError
from hydrolab.plant.params import ServoParams
from hydrolab.plant.testbed import Disturbance, SensorModel, VirtualTestBed


def _run(sim, truth, disturbances=(), T=4.0, seed=1, settings=None):
    ref = Reference()
    tb = VirtualTestBed(truth, sensors=SensorModel(), disturbances=disturbances, seed=seed)
    meas = tb.reset(rest_state(truth, 0.5))
    ctrl = Controller(ControllerSpec(), (120.0, 5000.0, 0.3))
    learner = PlantLearner(sim, 1e-3, settings)
    for k in range(int(T * 1000)):
        meas = tb.step(ctrl.step(float(ref.sample(k * 1e-3)), meas.xp))
        learner.update(meas)
        if k % 100 == 99:
            learner.record((k + 1) * 1e-3)
    return np.array(learner.history), learner


def test_valve_coefficient_converges_to_the_truth_within_2_s():
    # the simulator's cs is 30 % high (the wrong-model scenario); the truth is Table 2. The
    # RLS on the chamber flow balances must be within 5 % of the truth 2 s into the run and
    # stay there (measured: 0.1-0.5 % from 1 s on; 5 % is the target)
    truth = ServoParams()
    h, learner = _run(perturbed(truth, cs=1.3), truth)
    t, cs = h[:, 0], h[:, 5]
    late = t >= 2.0
    assert np.all(np.abs(cs[late] / truth.cs - 1.0) < 0.05)
    sd = learner.std()[4]
    assert 0.0 < sd < 0.05 * truth.cs
    assert learner.version >= 1  # a 30 % move makes a new model version


def test_supply_pressure_step_is_tracked_within_2_s():
    truth = ServoParams()
    h, _ = _run(truth, truth, (Disturbance("supply_pressure", 2.0, 11e6),), T=4.5)
    t, ps = h[:, 0], h[:, 1]
    after = t >= 2.5
    assert np.all(np.abs(ps[after] / 11e6 - 1.0) < 0.05)
    assert np.all(np.abs(ps[(t > 0.5) & (t < 2.0)] / 14e6 - 1.0) < 0.05)
    # the valve coefficient is not disturbed by the supply drop (the flow law takes ps in)
    assert np.all(np.abs(h[after, 5] / truth.cs - 1.0) < 0.05)


def test_disabled_learner_keeps_the_simulator_and_settings_are_checked():
    sim = perturbed(ServoParams(), cs=1.3)
    h, learner = _run(sim, ServoParams(), T=1.0, settings=LearnerSettings(enabled=False))
    assert learner.params() == sim
    assert learner.draws() == []
    with pytest.raises(ParameterError, match="memory"):
        LearnerSettings(memory=0.0)
    with pytest.raises(ParameterError, match="used"):
        LearnerSettings(used=("bogus",))


def test_mass_and_viscous_friction_are_unbiased_when_the_model_matches_the_truth():
    # the simulator equals the truth (Table 2), sensors noisy (seed 1), 0.5 Hz sine: the
    # filtered equation of motion must give m and kv back. Measured: m within 0.5 % and kv
    # within 6 % from 1 s on (the second-order filter's inconsistent d²y gave m +8 %, kv x5).
    # Bands: m 2 % (Table 2's m carries 210 kg exactly), kv 10 % (kv v is ~27 N against a
    # bristle damping σ1 v of ~265 N at the sine's peak speed: kv is the weak direction)
    truth = ServoParams()
    h, _ = _run(truth, truth, T=4.0)
    t, m, kv = h[:, 0], h[:, 2], h[:, 4]
    late = t >= 1.5
    assert np.all(np.abs(m[late] / truth.m - 1.0) < 0.02)
    assert np.all(np.abs(kv[late] / truth.kv - 1.0) < 0.10)


def test_mass_step_is_tracked_within_2_s():
    # 210 -> 238 kg at 2 s (the mass scenario's +13 %): within 5 % of the new mass from 4 s
    # (the target; measured within 1 % 0.5 s after the step with the model = truth)
    truth = ServoParams()
    h, _ = _run(truth, truth, (Disturbance("mass", 2.0, 238.0),), T=5.0)
    t, m = h[:, 0], h[:, 2]
    assert np.all(np.abs(m[(t > 1.0) & (t < 2.0)] / 210.0 - 1.0) < 0.05)
    assert np.all(np.abs(m[t >= 4.0] / 238.0 - 1.0) < 0.05)


@pytest.mark.parametrize("factor", [0.92, 1.1])
def test_bulk_modulus_converges_to_the_truth(factor):
    # the real oil is 8 % softer (the scenarios' TRUTH_MISMATCH) or 10 % stiffer than the
    # simulator believes; everything else matches. The flow-balance RLS must give the hidden
    # Emax back: measured within 0.2 % from 1.5 s on (seeds 1-2; with β taken at the
    # filtered pressures instead of the measured ones it was -1.3 % to +4.5 %), band 1 %;
    # cs and m stay where they were (measured within 0.02 % and 1.2 %)
    truth = perturbed(ServoParams(), Emax=factor)
    h, learner = _run(ServoParams(), truth, T=4.0)
    t, m, cs, emax = h[:, 0], h[:, 2], h[:, 5], h[:, 6]
    late = t >= 1.5
    assert np.all(np.abs(emax[late] / truth.Emax - 1.0) < 0.01)
    assert np.all(np.abs(cs[late] / truth.cs - 1.0) < 0.01)
    assert np.all(np.abs(m[late] / truth.m - 1.0) < 0.02)
    assert learner.params().Emax == pytest.approx(h[-1, 6])
    assert 0.0 < learner.std()[5] < 0.01 * truth.Emax


def test_bulk_modulus_under_the_scenarios_mismatch_and_a_mass_step():
    # the co-simulation's real system (TRUTH_MISMATCH: Emax, cs, Fc, Fs, Li, σ1 6-10 % off)
    # on the mass scenario's ramp with its 210 -> 238 kg step at 6 s: the Emax estimate must
    # stay near the hidden truth through the step and the reversals (measured within 1.4 %
    # from 1 s on, seed 1; the simulator's own value is 8.7 % off), band 3 %
    truth = perturbed(ServoParams(), **TRUTH_MISMATCH)
    ref = Reference("ramp", rate=0.1, span=0.2)
    tb = VirtualTestBed(truth, sensors=SensorModel(), seed=1,
                        disturbances=(Disturbance("mass", 6.0, 238.0),))
    meas = tb.reset(rest_state(truth, float(ref.sample(0.0))))
    ctrl = Controller(ControllerSpec(), (68.6, 5810.0, 0.65))  # the scenario's tuned PID
    learner = PlantLearner(ServoParams(), 1e-3)
    out = []
    for k in range(9000):
        meas = tb.step(ctrl.step(float(ref.sample(k * 1e-3)), meas.xp))
        learner.update(meas)
        if k >= 1000 and k % 100 == 99:
            out.append(learner.params().Emax / truth.Emax)
    assert np.all(np.abs(np.array(out) - 1.0) < 0.03)
