"""Closed-loop kernels: equal to the simulator driven by the recorded command, ISE by hand,
swarm rows equal single runs, parameter draws, blending and recovery phases."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.control import (
    ControllerSpec,
    CostSettings,
    Reference,
    SafetyLimits,
    SwarmEvaluator,
    closed_loop,
    ise,
)
from hydrolab.control.costs import iae, itae, overshoot, windowed_ise
from hydrolab.control.loop import M_COST, M_IAE, M_ISE, M_ITAE, M_RISE, M_SAT
from hydrolab.errors import ParameterError
from hydrolab.plant.params import ServoParams
from hydrolab.plant.simulate import simulate

SPEC = ControllerSpec("pid")
SINE = Reference("sine", amplitude=0.1, frequency=0.5)


def test_closed_loop_equals_simulate_driven_by_recorded_u():
    lr = closed_loop(SPEC, [120.0, 1500.0, 1.0], SINE, duration=1.0)
    sim = simulate(lr.u, ServoParams(), x0=np.array([lr.xp[0], lr.vp[0], lr.p1[0], lr.p2[0],
                                                      lr.us[0], lr.dus[0], lr.z[0]]))
    # the same sample step on the same held commands: bitwise the same trajectory
    assert np.array_equal(sim.xp, lr.xp)
    assert np.array_equal(sim.p2, lr.p2)


def test_ise_iae_itae_against_hand_computation():
    lr = closed_loop(SPEC, [80.0, 0.0, 0.0], SINE, duration=0.5)
    e = lr.xref - lr.xp
    assert lr.metrics["ise"] == pytest.approx(1e-3 * float(np.sum(e ** 2)), rel=1e-12)
    assert lr.metrics["ise"] == pytest.approx(ise(e, 1e-3), rel=1e-12)
    assert lr.metrics["iae"] == pytest.approx(iae(e, 1e-3), rel=1e-12)
    assert lr.metrics["itae"] == pytest.approx(itae(e, 1e-3), rel=1e-12)
    # hand computation of the definitions on a tiny error vector
    assert ise([0.1, -0.2], 0.5) == pytest.approx(0.5 * (0.01 + 0.04))
    assert itae([1.0, -1.0], 0.5) == pytest.approx(0.5 * (0.0 + 0.5))
    assert windowed_ise([1.0, 2.0, 3.0], 1.0, 2).tolist() == [1.0, 5.0, 13.0]
    assert overshoot([0.0, 1.2, 1.0], 1.0, 1.0) == pytest.approx(0.2)


def test_swarm_rows_equal_single_runs_and_cost_weights():
    X = np.array([[60.0, 0.0, 0.0], [150.0, 3000.0, 1.0], [900.0, 0.0, 0.0]])
    cost = CostSettings("ise", weight=2.0, saturation_weight=0.5)
    ev = SwarmEvaluator(SPEC, SINE, n=800, cost=cost)
    met = ev.metrics(X)
    for i, th in enumerate(X):
        lr = closed_loop(SPEC, th, SINE, n=800, cost=cost)
        assert met[i, 0, M_ISE] == lr.metrics["ise"]
        assert met[i, 0, M_IAE] == lr.metrics["iae"]
        assert met[i, 0, M_ITAE] == lr.metrics["itae"]
        assert met[i, 0, M_COST] == pytest.approx(2 * lr.metrics["ise"]
                                                  + 0.5 * lr.metrics["sat_penalty"])
    assert met[2, 0, M_SAT] > 0.2 > met[0, 0, M_SAT]  # Kp = 900 V/m lives in saturation


def test_parameter_draws_and_infeasible_penalty():
    p = ServoParams()
    draws = [p, p.replace(cs=p.cs * 0.8)]
    X = np.array([[100.0, 0.0, 0.0], [900.0, 0.0, 0.0]])
    ev = SwarmEvaluator(SPEC, SINE, n=500, params=draws, limits=SafetyLimits())
    met = ev.metrics(X)
    assert met.shape[:2] == (2, 2)
    assert met[0, 0, M_ISE] < met[0, 1, M_ISE]  # a weaker valve tracks worse
    J = ev.costs_from_metrics(met)
    assert J[0] == pytest.approx(met[0, :, M_ISE].mean())
    assert J[1] >= 1.0  # saturating and cavitating: behind every feasible row


def test_blend_and_recovery_phases():
    ev = SwarmEvaluator(SPEC, SINE, n=300, theta_from=[60.0, 0.0, 0.0], n_blend=100,
                        theta_recovery=[60.0, 0.0, 0.0], n_recovery=200)
    m_same = ev.metrics(np.array([[60.0, 0.0, 0.0]]))[0, 0]
    plain = closed_loop(SPEC, [60.0, 0.0, 0.0], SINE, n=500)
    e = plain.xref - plain.xp
    assert m_same[M_ISE] == pytest.approx(ise(e[:300], 1e-3), rel=1e-12)
    assert m_same[M_RISE] == pytest.approx(ise(e[300:], 1e-3), rel=1e-12)
    blended = closed_loop(SPEC, [150.0, 0.0, 0.0], SINE, n=300, gains_from=[60.0, 0.0, 0.0],
                          blend=0.1)
    m_bl = ev.metrics(np.array([[150.0, 0.0, 0.0]]))[0, 0]
    assert m_bl[M_ISE] == blended.metrics["ise"]


def test_bad_inputs():
    with pytest.raises(ParameterError):
        SwarmEvaluator(SPEC, SINE, n=1)
    ev = SwarmEvaluator(SPEC, SINE, n=10)
    with pytest.raises(ParameterError, match="shape"):
        ev.metrics(np.zeros((2, 2)))
    with pytest.raises(ParameterError):
        Reference.parse("sine:0.1")
    with pytest.raises(ParameterError, match="stroke|end stops"):
        Reference("sine", amplitude=0.6)
