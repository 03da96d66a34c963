"""The search's horizon-aware final pick (``SearchSettings.pick``): on the mass scenario's
long ramp leg, between two reversals, the window's best gains lose over the decision horizon
while another personal best of the same swarm wins there; the pick hands the gate the latter,
and the gate's horizon predictions of it are the pick's own (one function, ``horizon_ise``).
And the round's stability bar: committed gains with more margin than the offline-tuned
controller do not bar candidates as robust as that controller."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydrolab.control import law
from hydrolab.control.closedloop import closed_loop, param_matrix, rest_state
from hydrolab.control.cosim import get_scenario
from hydrolab.control.search import (
    SearchRequest,
    SearchSettings,
    _horizon,
    _lead,
    _stability,
    _static_reasons,
    robust_radius,
    search_round,
)
from hydrolab.errors import ParameterError
from hydrolab.plant.options import ModelOptions

#: the mass scenario's offline-tuned PID (bench_switch prints it) and the hand-over time: 6.5 s,
#: on the 4 s leg 0.7 -> 0.3 m of the ramp (reversals at 6 and 10 s), so the 1 s window sees no
#: reversal and the 4 s horizon sees the one at 10 s
BASE = np.array([68.64, 5811.0, 0.647])
T_HANDOVER = 6.5


def _request(pick=None):
    sc = get_scenario("mass-disturbance")
    dt = sc.spec.dt
    sim = sc.sim.replace(m=238.0)  # the learned simulator after the mass step
    PP = param_matrix([sim, sim.replace(m=238.0 * 1.02, cs=sim.cs * 0.99),
                       sim.replace(m=238.0 * 0.98, cs=sim.cs * 1.01)])
    L = int(round(T_HANDOVER / dt))
    n = L + int(round(sc.search.horizon / dt)) + 2
    ref = sc.reference.sample(dt * np.arange(n))
    search = sc.search if pick is None else dataclasses.replace(sc.search, pick=pick)
    return SearchRequest(
        round=0, k_snapshot=0, n_lead=L, n_window=int(round(search.window / dt)),
        n_blend=int(round(sc.switch.blend / dt)),
        n_recovery=int(round(sc.switch.gate.recovery / dt)), spec=sc.spec, search=search,
        gate=sc.switch.gate, cost=sc.cost, PP=PP, options=ModelOptions(),
        x=rest_state(sim, float(ref[0])), c=np.zeros(law.N_STATE), theta=BASE,
        theta_best=None, ref=ref, ps=np.full(n, sim.ps), mass=np.full(n, sim.m),
        seed=(1, 7, 0))


@pytest.fixture(scope="module")
def rounds():
    default = SearchSettings().pick
    return _request(1), search_round(_request(1)), _request(default), search_round(
        _request(default))


def test_the_pick_hands_the_gate_a_candidate_that_wins_over_the_horizon(rounds):
    _, window_best, req, picked = rounds
    eta = 0.95  # the switch's default hysteresis (SwitchSettings.hysteresis 0.05)
    # the window's best (pick=1: what the round handed over before the pick) passes the gate's
    # checks but loses over the decision horizon under some draw: the switch would refuse it
    assert window_best.safe
    assert np.max(window_best.Jh_c / window_best.Jh_b) > eta
    # the pick: a different personal best, still better than the gains in use on the window,
    # that wins over the horizon under every draw by the hysteresis
    assert picked.safe and not np.array_equal(picked.theta, window_best.theta)
    assert np.max(picked.Jh_c / picked.Jh_b) < eta
    assert np.mean(picked.J_c) < np.mean(picked.J_b)
    # the window cost it claims is not below the window's best (it is not the window's best)
    assert picked.claimed_cost >= window_best.claimed_cost
    # the same swarm: the search itself is unchanged by the pick
    assert picked.nfev == window_best.nfev
    assert np.array_equal(picked.best_fun, window_best.best_fun)


def test_the_gate_horizon_is_the_picks_own_prediction_and_matches_closed_loop(rounds):
    _, _, req, picked = rounds
    theta = np.asarray(req.theta, dtype=float)
    XH, CH = _lead(req, theta)
    L = req.n_lead
    ref, ps, mass = req.ref[L:], req.ps[L:], req.mass[L:]
    jc, jb, _ = _horizon(req, picked.theta, theta, True, XH, CH, ref, ps, mass)
    assert np.array_equal(jc, picked.Jh_c) and np.array_equal(jb, picked.Jh_b)
    # against the single-loop simulation of the same horizon (closed_loop, its own packing)
    Hn = int(round(req.search.horizon / req.spec.dt))
    from hydrolab.plant.params import ServoParams

    lr = closed_loop(req.spec, picked.theta, ref[:Hn], n=Hn,
                     params=ServoParams.from_vector(req.PP[0]), x0=XH[0], c0=CH[0],
                     ps=ps[:Hn], mass=mass[:Hn], gains_from=theta,
                     blend=req.n_blend * req.spec.dt)
    assert lr.ise == pytest.approx(picked.Jh_c[0], rel=1e-9)


def test_pick_is_checked():
    with pytest.raises(ParameterError, match="pick"):
        SearchSettings(pick=0)


def test_committed_robust_gains_do_not_raise_the_stability_bar_above_the_offline_pid():
    # gains committed on the mass run (seed 4, 8.55 s) and a later personal best that wins
    # over the horizon against them (0.75x on the learned simulator and the truth, 9.75 s)
    committed = np.array([66.15, 4489.0, 0.872])
    cand = np.array([71.91, 4508.0, 1.53])
    req = dataclasses.replace(_request(), theta=committed)
    ref = req.ref[req.n_lead:]
    lin, _ = _stability(req, req.spec, committed, ref)
    rho = {k: robust_radius(lin, req.spec, v) for k, v in
           (("committed", committed), ("offline", BASE), ("candidate", cand))}
    # the candidate has less margin than the committed gains, more than the offline PID
    assert rho["committed"] < rho["candidate"] < rho["offline"]
    # without the initial baseline in the request the committed gains set the bar: refused
    _, bar = _stability(dataclasses.replace(req, theta_safe=None), req.spec, committed, ref)
    assert bar == rho["committed"]
    assert _static_reasons(req, req.spec, cand, lin, bar)
    # with it (what the switch sends every round) the bar is the offline PID's: passed
    r2 = dataclasses.replace(req, theta_safe=BASE)
    _, bar2 = _stability(r2, r2.spec, committed, ref)
    assert bar2 == rho["offline"]
    assert _static_reasons(r2, r2.spec, cand, lin, bar2) == []
    # and a candidate less robust than both is still refused
    assert _static_reasons(r2, r2.spec, np.array([68.64, 9000.0, 0.3]), lin, bar2)
