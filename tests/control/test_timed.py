"""Timed hand-overs (``SearchSettings.hold``): the gate's prediction of "the candidate for D
samples, then back to the gains in use" against a sample-by-sample loop, and the switch's
hand-over, probation and hand-back."""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from hydrolab.control.closedloop import SUBSTEP_FACTOR, param_matrix, rest_state, valve_cache
from hydrolab.control.controllers import Controller, ControllerSpec
from hydrolab.control.costs import CostSettings
from hydrolab.control.law import blend_weight_py
from hydrolab.control.reference import Reference
from hydrolab.control.search import GateSettings, Proposal, SearchSettings, _timed
from hydrolab.control.switch import IntelligentSwitch, SwitchSettings
from hydrolab.errors import ParameterError
from hydrolab.plant import kernels as pk
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import ServoParams


def test_timed_schedule_prediction_equals_a_sample_by_sample_loop():
    """The gate predicts a timed hand-over with the kernel's recovery phase; the same
    schedule written out in Python — the co-simulation's own Controller object (the real
    loop's law), its gains set sample by sample, on the plant's one-sample step — must give
    the same horizon ISE (agreement to 1e-9 relative: the same arithmetic in another
    order of calls, no tolerance needed beyond rounding)."""
    dt, H, D, nb = 1e-3, 600, 250, 50
    sim = ServoParams()
    spec = ControllerSpec()
    ref = Reference("ramp", rate=0.1, span=0.2).sample(dt * np.arange(H))
    theta = np.array([68.6, 5810.0, 0.65])
    cand = np.array([50.0, 3000.0, 1.1])
    x0 = rest_state(sim, float(ref[0]))
    ctrl = Controller(spec, theta)
    c0 = ctrl.state.copy()
    req = SimpleNamespace(spec=spec, PP=param_matrix([sim]), gate=GateSettings(),
                          search=SearchSettings(window=0.1, horizon=H * dt, hold=(D * dt,)),
                          n_blend=nb, options=ModelOptions(), cost=CostSettings(), contact=None)
    ps, mass = np.full(H, sim.ps), np.full(H, sim.m)
    holds, Jh_t, Jt_hold, max_e = _timed(req, cand, theta, x0[None], c0[None], ref, ps,
                                         mass)
    assert holds.tolist() == [D] and Jh_t.shape == (1, 1)

    def loop(schedule):
        """ISE over the horizon and over the held samples of a gain schedule, sample by
        sample with the co-simulation's Controller on the plant's one-sample step."""
        c = Controller(spec, theta)
        x = x0.copy()
        J = J_hold = emax = 0.0
        for k in range(H):
            c.theta = schedule(k)
            u = c.step(float(ref[k]), float(x[0]))
            e = float(ref[k] - x[0])
            J += dt * e * e
            if k < D:
                emax = max(emax, abs(e))
                J_hold += dt * e * e
            assert pk.step_sample(x, u, sim.ps, sim.pt, sim.m, 0.0, P, O, dt, cache) >= 0
        return J, J_hold, emax

    P = sim.to_vector()
    O = pk.pack_options(ModelOptions(), None, SUBSTEP_FACTOR)
    cache = valve_cache(P, dt, O)

    def timed(k):  # blended in, held, handed back at once at sample D
        if k < nb:
            return theta + (cand - theta) * blend_weight_py(k, nb)
        return cand if k < D else theta

    J, J_hold, emax = loop(timed)
    assert Jh_t[0, 0] == pytest.approx(J, rel=1e-9)
    assert Jt_hold[0, 0] == pytest.approx(J_hold, rel=1e-9)
    assert max_e[0] == pytest.approx(emax, rel=1e-9)
    # holding the gains in use is keeping them: the schedule's ISE is the kept one's
    _, Jh_same, _, _ = _timed(req, theta, theta, x0[None], c0[None], ref, ps, mass)
    kept = SimpleNamespace(**{**req.__dict__, "search": SearchSettings(
        window=0.1, horizon=H * dt, hold=((H - 1) * dt,))})
    _, Jh_long, _, _ = _timed(kept, theta, theta, x0[None], c0[None], ref, ps, mass)
    assert Jh_same[0, 0] == pytest.approx(Jh_long[0, 0], rel=1e-12)


def test_hold_times_are_checked():
    with pytest.raises(ParameterError, match="hold"):
        SearchSettings(hold=(0.5,))  # shorter than the 1 s window
    with pytest.raises(ParameterError, match="horizon"):
        SearchSettings(hold=(4.0,))  # not shorter than the 4 s horizon
    with pytest.raises(ParameterError, match="tuple"):
        SearchSettings(hold=[1.0])


def _proposal(theta, W=100):
    return Proposal(round=0, k_snapshot=0, k_handover=0, version=0,
                    theta=np.array(theta, dtype=float), theta_base=np.zeros(3), source="test",
                    claimed_cost=0.0, J_c=np.array([1e-6]), J_b=np.array([2e-6]), reasons=(),
                    x_handover=np.array([0.5, 0, 0, 0, 0, 0, 0]),
                    cum_c=np.linspace(0, 1e-6, W), cum_b=np.linspace(0, 2e-6, W),
                    xs_c=np.full(W, 0.5), max_e_c=0.001, nfev=0,
                    Jh_c=np.array([5e-6]), Jh_b=np.array([4e-6]))


def test_a_timed_handover_is_held_then_handed_back():
    safe = (100.0, 5000.0, 1.0)
    sw = IntelligentSwitch(safe, SwitchSettings(), dt=1e-3, n_window=100, ps_nominal=14e6)
    # kept, the candidate loses the decision horizon (5e-6 vs 4e-6) and no timed schedule
    # is offered: refused
    assert not sw.consider(5000, _proposal([60.0, 3000.0, 0.5]), 0.5)
    assert "horizon" in sw.events[-1].reason
    # held 150 samples the schedule predicts 3e-6 over the horizon, 0.5e-6 of it held: after
    # the margin e^0.2 on the held part 3.11e-6, 22 % below the baseline's 4e-6 (more than
    # the 5 % hysteresis); held 200 it loses (0.9e-6 x 1.22 + 3.0e-6 = 4.1e-6): 150 is taken
    p = dataclasses.replace(_proposal([60.0, 3000.0, 0.5]), holds=np.array([150, 200]),
                            Jh_t=np.array([[3e-6], [3.9e-6]]),
                            Jt_hold=np.array([[0.5e-6], [0.9e-6]]),
                            max_e_t=np.array([1e-3, 1e-3]),
                            cum_c_t=np.linspace(0, 1.5e-6, 200),
                            cum_b_t=np.linspace(0, 3e-6, 200))
    assert sw.consider(5000, p, 0.5)
    assert "timed: held 0.15 s" in sw.events[-1].reason
    assert sw.probation.timed and sw.probation.cum_c.size == 150
    for k in range(5000, 5150):  # a quiet hold (|e| 0.5 mm): no revert, then the hand-back
        assert sw.monitor(k, 5e-4, 0.5, 5e6, 5e6, False) is None
    assert sw.events[-1].kind == "handback" and sw.probation is None
    assert np.array_equal(sw.trusted, safe)  # the baseline stays trusted, never committed
    assert np.allclose(sw.gains_at(5150 + 20), safe)
    assert sw.regions[-1].kind == "handback"
    # the dwell time runs from the hand-over (0.6 s ago), not from the planned hand-back
    assert not sw.consider(5600, dataclasses.replace(p, version=sw.version), 0.5)
    assert "dwell" in sw.events[-1].reason
    # a timed hand-over that goes wrong on the real system is reverted like any other
    sw2 = IntelligentSwitch(safe, SwitchSettings(), dt=1e-3, n_window=100, ps_nominal=14e6)
    assert sw2.consider(5000, p, 0.5)
    why = sw2.monitor(5010, 0.03, 0.5, 5e6, 5e6, False)  # 30 mm: beyond 2 x 1 mm + 10 mm
    assert why is not None and sw2.events[-1].kind == "revert"


def _timed_proposal(theta):
    return dataclasses.replace(_proposal(theta), holds=np.array([150]),
                               Jh_t=np.array([[3e-6]]), Jt_hold=np.array([[0.5e-6]]),
                               max_e_t=np.array([1e-3]), cum_c_t=np.linspace(0, 1.5e-6, 150),
                               cum_b_t=np.linspace(0, 3e-6, 150))


def test_a_hand_back_does_not_delay_a_restore():
    """The hand-back was decided with its hand-over, so the dwell time runs from the
    hand-over: 1.05 s after a timed hand-over from committed gains (held 0.15 s, so 0.9 s
    after its hand-back) a round that predicts the initial baseline better restores it; were
    the dwell restarted at the hand-back it would be refused."""
    safe = (100.0, 5000.0, 1.0)
    sw = IntelligentSwitch(safe, SwitchSettings(), dt=1e-3, n_window=100, ps_nominal=14e6)
    # a candidate that wins the window and the horizon is handed over and committed
    p0 = dataclasses.replace(_proposal([150.0, 4000.0, 2.0]), Jh_c=np.array([3e-6]))
    assert sw.consider(5000, p0, 0.5)
    for k in range(5000, 5100):
        assert sw.monitor(k, 5e-4, 0.5, 5e6, 5e6, False) is None
    assert sw.events[-1].kind == "commit" and not np.array_equal(sw.trusted, safe)
    # 1.2 s after the first hand-over, a timed one from the committed gains (held 0.15 s)
    p = dataclasses.replace(_timed_proposal([60.0, 3000.0, 0.5]), version=sw.version,
                            Jh_safe=np.array([5e-6]))
    assert sw.consider(6200, p, 0.5)
    for k in range(6200, 6350):
        assert sw.monitor(k, 5e-4, 0.5, 5e6, 5e6, False) is None
    assert sw.events[-1].kind == "handback" and sw.probation is None
    # 0.9 s after the hand-back the round predicts the initial baseline better (1e-6 vs
    # 4e-6 for the committed gains over the horizon): restored
    q = dataclasses.replace(_proposal([60.0, 3000.0, 0.5]), version=sw.version,
                            Jh_safe=np.array([1e-6]))
    assert not sw.consider(7250, q, 0.5)
    assert sw.events[-1].kind == "restore", sw.events[-1].reason
    assert np.array_equal(sw.trusted, safe)
    # the restore is a decided change: the dwell time runs from it again
    q2 = dataclasses.replace(q, version=sw.version)
    assert not sw.consider(7750, q2, 0.5)
    assert "dwell" in sw.events[-1].reason


def test_a_reference_step_widens_the_committed_gains_error_bound():
    """Gains committed on a quiet stretch (|e| 0.5 mm) fall back at once when |e| exceeds
    2 x 1 mm + 10 mm; a 2 cm reference step moves the error 2 cm under any gains, so with the
    reference given the bound is widened by the step for ``evidence`` seconds (measured on the
    reference-change scenario: the unwidened bound reverted good gains at the first step),
    while a ramp (no departure from its linear trend) leaves the bound as it was."""
    safe = (100.0, 5000.0, 1.0)

    def committed(ref=lambda k: 0.3):
        sw = IntelligentSwitch(safe, SwitchSettings(), dt=1e-3, n_window=100, ps_nominal=14e6)
        p = dataclasses.replace(_proposal([90.0, 4000.0, 0.8]), Jh_c=np.zeros(0),
                                Jh_b=np.zeros(0))  # no decision horizon
        assert sw.consider(5000, p, 0.5)
        for k in range(5000, 5100):
            sw.monitor(k, 5e-4, 0.5, 5e6, 5e6, False, r=ref(k))
        assert sw.events[-1].kind == "commit"
        return sw

    sw = committed()
    for k in range(7000, 7100):  # a 2 cm step at 7.05 s, smoothed over 10 ms
        r = 0.3 + 0.02 * min(max((k - 7050) / 10, 0.0), 1.0)
        e = r - 0.3 if k >= 7050 else 5e-4
        assert sw.monitor(k, e, 0.3, 5e6, 5e6, False, r=r) is None
    assert np.array_equal(sw.trusted, (90.0, 4000.0, 0.8))
    sw = committed()  # without the reference: the same error is a fallback
    assert sw.monitor(7000, 0.02, 0.3, 5e6, 5e6, False) is not None
    def ramp(k):
        return 0.3 + 1e-4 * (k - 5000)

    sw = committed(ramp)  # on a 0.1 m/s ramp the bound stays 12 mm: 30 mm falls back
    whys = [sw.monitor(k, 5e-4 if k < 7050 else 0.03, 0.5, 5e6, 5e6, False, r=ramp(k))
            for k in range(5100, 7060)]
    assert whys[-11] is None and whys[-10] is not None and "bound" in whys[-10]
