"""The teleoperation slave under the intelligent switch: every hand-over passed the gate, no
gate-refused candidate is ever applied (adversarial proposals), the loop stays stable and
passive within the unsupervised loop's tolerances, the events are logged, same seed same bytes.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydrolab.cli import main
from hydrolab.control.search import search_round
from hydrolab.errors import ParameterError
from hydrolab.haptics.results import TeleopResult
from hydrolab.haptics.scenarios import teleoperate
from hydrolab.haptics.supervised import TeleopSwitchSettings, predict_reference
from hydrolab.io.logs import read_log


@pytest.fixture(scope="module")
def switched():
    return teleoperate("ball-contact", seed=1, switch=True)


@pytest.fixture(scope="module")
def adversarial():
    return teleoperate("ball-contact", seed=4, switch=TeleopSwitchSettings(adversary=True))


def _applied(res):
    """(n, d) gains applied at every tick."""
    names = res.supervisor.spec.gain_names
    return np.column_stack([res[f"g_{n}"] for n in names])


def _ever_applied(res, theta):
    return bool(np.any(np.all(np.isclose(_applied(res), theta, rtol=1e-12, atol=0), axis=1)))


def _rejudge(res, prop):
    """The gate's verdict again, from the round's own request (a round is deterministic)."""
    req = next(r for r in res.supervisor.requests if r.round == prop.round)
    again = search_round(req)
    assert np.array_equal(again.theta, prop.theta)
    return again


def test_every_handover_passed_the_gate(switched):
    sup = switched.supervisor
    assert switched.count("switch") >= 1 and sup.rounds >= 5
    assert len(sup.handovers) == switched.count("switch")
    for _, prop in sup.handovers:
        assert prop.safe
        assert _rejudge(switched, prop).reasons == ()
    # the loop applied exactly the gains on the switch's books (bumpless blends included)
    G = _applied(switched)
    assert np.array_equal(G, sup.books)
    # and every gain target is the baseline or a handed-over candidate
    targets = [np.array(switched.meta["switch"]["baseline"])] + [p.theta for _, p in
                                                                 sup.handovers]
    final = G[-1]
    assert any(np.allclose(final, t) for t in targets)


def test_adversary_no_gate_refused_candidate_is_ever_applied(adversarial):
    sup = adversarial.supervisor
    refused = [p for p in sup.proposals if not p.safe]
    kinds = {p.source for p in refused}
    # the gate caught destabilising and saturating proposals (the adversary's cycle)
    assert {"adversary:destabilising", "adversary:saturating"} <= kinds
    for p in refused:
        assert not _ever_applied(adversarial, p.theta)
    for _, p in sup.handovers:      # a random proposal may pass — only if the gate passed it
        assert p.source == "adversary:random" and p.safe
        assert _rejudge(adversarial, p).reasons == ()
    assert not [e for e in adversarial.events if e.kind == "switch"
                and e.source in ("adversary:destabilising", "adversary:saturating")]
    m = adversarial.metrics
    assert m["stable"] and m["passive"] and m["valve_saturation_share"] == 0.0


def test_switched_loop_stays_stable_passive_and_exact_in_contact(switched):
    # the tolerances of the unsupervised loop (tests/haptics/test_teleop.py)
    m = switched.metrics
    assert m["passive"] and m["stable"] and m["valve_saturation_share"] == 0.0
    assert m["steady_in_contact"]
    assert abs(m["steady_position_error_m"]) < 5e-6
    assert abs(m["steady_force_error_rel"]) < 3e-3
    base = teleoperate("ball-contact", seed=1).metrics
    # the switch does not make tracking worse than the baseline gains (10 %: noise)
    assert m["position_error_rms_m"] <= 1.1 * base["position_error_rms_m"]
    assert m["peak_contact_force_n"] == pytest.approx(base["peak_contact_force_n"], rel=0.02)


def test_events_in_result_csv_and_json(switched, tmp_path):
    path, js = tmp_path / "run.csv", tmp_path / "run.json"
    switched.save_csv(path)
    switched.save_json(js)
    log = read_log(path)
    for col in ("g_Kp", "g_Ki", "event"):
        assert log.has(col)
    ev = TeleopResult.events_from_log(log)
    assert [e.to_dict() for e in ev] == [e.to_dict() for e in switched.events]
    assert json.loads(log.meta["switch_counts"])["switch"] == switched.count("switch")
    assert np.count_nonzero(log["event"]) == len({round(e.t * 1000) for e in ev})
    meta = json.loads(js.read_text())["meta"]["switch"]
    assert len(meta["events"]) == len(switched.events)
    kinds = {e.kind for e in switched.events}
    assert "switch" in kinds
    assert "switch" in switched.summary() and "hand-overs" in switched.summary()


def test_switched_run_loads_back_with_its_events(switched, tmp_path):
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    switched.save(a)
    back = TeleopResult.load(a)
    back.save(b)
    assert a.read_bytes() == b.read_bytes()
    assert [e.to_dict() for e in back.events] == [e.to_dict() for e in switched.events]
    assert back.count("switch") == switched.count("switch")
    assert "hand-overs" in back.summary()


def test_same_seed_same_bytes(switched, tmp_path):
    again = teleoperate("ball-contact", seed=1, switch=True)
    a, b = tmp_path / "a.csv", tmp_path / "b.csv"
    switched.save_csv(a)
    again.save_csv(b)
    assert a.read_bytes() == b.read_bytes()
    assert switched.metrics_json() != ""      # JSON without wall-clock keys is equal too
    ja = json.loads(switched.metrics_json())
    jb = json.loads(again.metrics_json())
    for d in (ja, jb):
        d["metrics"].pop("speed_x_realtime")
    assert ja == jb


def test_predict_reference_known_answers():
    dt = 1e-3
    ramp = 0.4 + 0.05 * dt * np.arange(100)              # 50 mm/s
    r0 = ramp[-1]
    hold = predict_reference(ramp, 500, dt=dt, mode="hold")
    assert np.all(hold == r0)
    ex = predict_reference(ramp, 5000, dt=dt, tau=0.25)
    assert ex[0] == pytest.approx(r0)
    assert (ex[1] - ex[0]) / dt == pytest.approx(0.05, rel=5e-3)   # initial slope v0
    assert ex[-1] == pytest.approx(r0 + 0.05 * 0.25, rel=1e-6)     # travel bounded by v0 τ
    clipped = predict_reference(ramp, 5000, dt=dt, tau=10.0, hi=0.42)
    assert clipped.max() == 0.42


def test_bad_switch_options():
    with pytest.raises(ParameterError, match="prediction"):
        TeleopSwitchSettings(prediction="guess")
    with pytest.raises(ParameterError, match="lock-step"):
        teleoperate("free", duration=0.1, switch=True, realtime=True)
    with pytest.raises(ParameterError, match="switch must be"):
        teleoperate("free", duration=0.1, switch="yes")


def test_cli_switch(tmp_path, capsys):
    out = tmp_path / "run.csv"
    rc = main(["teleop", "--scenario", "ball-contact", "--duration", "2", "--seed", "2",
               "--switch", "--out", str(out)])
    assert rc == 0
    assert "search rounds" in capsys.readouterr().out
    log = read_log(out)
    assert log.has("g_Kp") and "switch_events" in log.meta


def test_gate_probe_catches_a_destabilising_candidate_at_rest(adversarial):
    """At the start the slave rests and the reference is flat, so nothing in the predicted
    window excites a destabilising candidate; the gate's excitation probe (a simulated 5 mm
    step, GateSettings.probe_step) must reject it — before the probe, only the ISE
    comparison happened to stop it."""
    first = next(p for p in adversarial.supervisor.proposals
                 if p.source == "adversary:destabilising")
    assert not first.safe
    assert any("probe" in r for r in first.reasons)


def test_search_simulates_the_contact_and_gates_free_space_too(adversarial):
    """The rounds' simulator includes the ball (the same Hunt–Crossley law as the slave), and
    the gate also checks free space: a high-gain candidate that is harmless while the slider
    rests on the ball, but saturates once the operator pulls away, must not pass (it did
    when only the contact case was checked)."""
    sup = adversarial.supervisor
    assert all(r.contact is not None for r in sup.requests)
    refused = [p for p in sup.proposals if not p.safe]
    assert any(r.startswith("free space: ") for p in refused for r in p.reasons)
    assert all(p.source == "adversary:random" for _, p in sup.handovers)
