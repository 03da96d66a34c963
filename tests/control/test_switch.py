"""The intelligent switch in the co-simulation: zero unsafe hand-overs under an adversary, the
monitor catches what a wrong simulator lets through, determinism, logs, disturbances."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydrolab.control.closedloop import closed_loop
from hydrolab.control.cosim import CosimResult, cosimulate, counterfactual, get_scenario
from hydrolab.control.limits import SafetyLimits
from hydrolab.control.loop import METRIC_NAMES
from hydrolab.errors import ParameterError
from hydrolab.io.logs import read_log


@pytest.fixture(scope="module")
def adversarial():
    return cosimulate("adversarial", duration=6.0)


@pytest.fixture(scope="module")
def nominal():
    return cosimulate("nominal", duration=5.0)


def test_adversary_gets_no_unsafe_handover(adversarial):
    r = adversarial
    # every proposal was judged (one per round; the last may still be pending at the end);
    # none destabilising or saturating was applied, a random one only if the gate passed it
    assert r.rounds >= 15
    judged = r.count("reject") + r.count("stale") + r.count("switch") + r.count("late")
    assert judged >= r.rounds - 1
    sc = r.scenario
    for ho in r.handovers:  # any hand-over must be safe on the hidden truth
        lr = closed_loop(sc.spec, ho.theta_new, sc.reference.sample(
            1e-3 * np.arange(ho.k, ho.k + 1000)), n=1000, params=sc.truth,
            x0=ho.true_state, c0=ho.controller_state)
        met = np.array([lr.metrics[name] for name in METRIC_NAMES])
        assert SafetyLimits().feasible(met, sc.truth.ps, sc.truth.L)
    assert not [e for e in r.events if e.kind == "switch"
                and e.source in ("adversary:destabilising", "adversary:saturating")]
    # the real tracking error stays bounded: within 10 % of the baseline's own on the truth
    # (the P-only baseline lags the sine by ~5 cm at start-up; 10 % covers sensor noise)
    base = closed_loop(sc.spec, sc.baseline, sc.reference, duration=6.0, params=sc.truth)
    assert np.abs(r.error).max() <= 1.1 * np.abs(base.e).max()


def test_nominal_switch_improves_tracking_and_logs_events(nominal, tmp_path):
    r = nominal
    assert r.count("switch") >= 2
    # the ISE over the last 2 s is far below the baseline's over the first second
    first = r.ise_between(0.0, 1.0)
    last = r.ise_between(3.0, 5.0) / 2.0
    assert last < first / 5
    path = tmp_path / "run.csv"
    r.save_csv(path)
    log = read_log(path)
    for col in ("xref", "xp", "xs", "u", "g_Kp", "g_Ki", "g_Kd", "event"):
        assert log.has(col)
    ev = CosimResult.events_from_log(log)
    assert [e.kind for e in ev] == [e.kind for e in r.events]
    assert np.count_nonzero(log["event"]) == len({round(e.t * 1000) for e in r.events})


def test_lockstep_same_seed_same_bytes(tmp_path):
    a = cosimulate("nominal", duration=1.5, seed=9)
    b = cosimulate("nominal", duration=1.5, seed=9)
    a.save_csv(tmp_path / "a.csv")
    b.save_csv(tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def _without_probe(name):
    """The scenario with the gate's excitation probe off: the probe rejects most of the
    mismatched candidates before hand-over, and this test exercises the *monitor*, the second
    line of defence, on the hand-overs the first line lets through."""
    sc = get_scenario(name)
    gate = dataclasses.replace(sc.switch.gate, probe_step=0.0)
    return dataclasses.replace(sc, switch=dataclasses.replace(sc.switch, gate=gate))


def test_wrong_model_monitor_reverts_every_handover_worse_on_the_truth():
    r = cosimulate(_without_probe("wrong-model"))
    margin = r.scenario.switch.worse_margin  # the monitor's stated tolerance (25 %)
    worse = []
    for ho in r.handovers:
        j_new, j_old = counterfactual(r, ho)
        if j_new > (1.0 + margin) * j_old:
            worse.append(ho)
    # the wrong simulator does let worse candidates through (otherwise the test proves nothing)
    assert worse, "no hand-over turned out worse: the scenario no longer exercises the monitor"
    assert all(ho.reverted for ho in worse)


def test_bad_scenario_arguments():
    with pytest.raises(ParameterError, match="unknown scenario"):
        cosimulate("nope")
    with pytest.raises(ParameterError, match="duration"):
        cosimulate("nominal", duration=0.0)
    with pytest.raises(ParameterError, match="seed"):
        cosimulate("nominal", seed=-1)


@pytest.mark.slow
def test_realtime_mode_reports_timing():
    # wall clock: 1 kHz loop, search in a spawned worker; the numbers depend on the machine,
    # so only their presence and sanity are checked (the report quotes a measured run)
    r = cosimulate("nominal", duration=2.0, realtime=True)
    rt = r.realtime
    assert rt["ticks"] == 2000
    assert 0 <= rt["deadline_misses"] <= rt["ticks"]
    assert 0 <= rt["jitter_p50_us"] <= rt["jitter_p99_us"] <= rt["jitter_max_us"]
    assert r.rounds >= 1

