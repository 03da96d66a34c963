"""The intelligent switch in the co-simulation: zero unsafe hand-overs under an adversary, the
monitor catches what a wrong simulator lets through, determinism, logs, disturbances."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from hydrolab.control.closedloop import closed_loop
from hydrolab.control.cosim import (
    CosimResult,
    cosimulate,
    counterfactual,
    get_scenario,
    offline_tuned,
)
from hydrolab.control.limits import SafetyLimits
from hydrolab.control.loop import METRIC_NAMES
from hydrolab.control.search import Proposal
from hydrolab.control.switch import IntelligentSwitch, Region, SwitchSettings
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
    # (the offline-tuned baseline's start-up transient sets max |e|; 10 % covers sensor noise)
    base = closed_loop(sc.spec, r.gains0, sc.reference, duration=6.0, params=sc.truth)
    assert np.abs(r.error).max() <= 1.1 * np.abs(base.e).max()


def test_nominal_switch_starts_from_the_offline_tuned_controller_and_logs_events(nominal,
                                                                                   tmp_path):
    r = nominal
    tuned = offline_tuned(r.scenario)
    assert r.gains0 == tuned.gains.values
    assert r.columns["g_Kp"][0] == tuned.gains.values[0]
    # against the same controller kept fixed (same seed, same noise): the switch may not do
    # worse than 1.0x over 2-5 s (the issue's "never above 1.0x"); it hands over at least once
    fixed = cosimulate(r.scenario.fixed(), duration=5.0)
    assert fixed.rounds <= 1 and fixed.count("switch") == 0
    assert r.count("switch") >= 1
    assert r.ise_between(2.0, 5.0) <= fixed.ise_between(2.0, 5.0)
    path = tmp_path / "run.csv"
    r.save_csv(path)
    log = read_log(path)
    for col in ("xref", "xp", "xs", "u", "g_Kp", "g_Ki", "g_Kd", "event"):
        assert log.has(col)
    ev = CosimResult.events_from_log(log)
    assert [e.kind for e in ev] == [e.kind for e in r.events]
    assert np.count_nonzero(log["event"]) == len({round(e.t * 1000) for e in r.events})
    # the learned simulator's estimates are logged every 0.1 s
    t, v, sd = r.estimate("cs")
    assert t.size == 50 and np.all(np.isfinite(v)) and np.all(sd >= 0)
    # the real oil is 8 % softer than the simulator's (TRUTH_MISMATCH): the learned Emax must
    # find it (measured within 1 % of the hidden truth from 1 s on, seed 1; band 3 %)
    t, v, _ = r.estimate("Emax")
    assert r.scenario.sim.Emax / r.true_value("Emax", t[0]) > 1.08
    assert np.all(np.abs(v[t >= 1.0] / r.true_value("Emax", t[t >= 1.0]) - 1.0) < 0.03)


ISSUE_PID = (120.0, 5000.0, 0.3)  # fixed gains for the scenario checks (no tuning needed)


def _proposal(theta, version=0):
    W = 100
    return Proposal(round=0, k_snapshot=0, k_handover=0, version=version,
                    theta=np.array(theta, dtype=float), theta_base=np.zeros(3), source="test",
                    claimed_cost=0.0, J_c=np.array([1e-6]), J_b=np.array([2e-6]), reasons=(),
                    x_handover=np.array([0.5, 0, 0, 0, 0, 0, 0]),
                    cum_c=np.linspace(0, 1e-6, W), cum_b=np.linspace(0, 2e-6, W),
                    xs_c=np.full(W, 0.5), max_e_c=0.001, nfev=0)


def test_a_revert_bars_the_same_kind_of_gains_until_the_model_changes():
    sw = IntelligentSwitch((100.0, 5000.0, 1.0), SwitchSettings(), dt=1e-3, n_window=100,
                           ps_nominal=14e6)
    k = 5000
    # a reverted hand-over of (150, 6000, 1.5) under model version 0
    sw.regions.append(Region(np.array([150.0, 6000.0, 1.5]), 5.0, "revert", 0, 1.0))
    assert not sw.consider(k, _proposal([160.0, 6200.0, 1.6]), 0.5)
    assert "reverted" in sw.events[-1].reason
    # different gains are judged on their merits: predicted 2x better -> hand-over
    assert sw.consider(k, _proposal([60.0, 3000.0, 0.5]), 0.5)
    sw2 = IntelligentSwitch((100.0, 5000.0, 1.0), SwitchSettings(), dt=1e-3, n_window=100,
                            ps_nominal=14e6)
    sw2.regions.append(Region(np.array([150.0, 6000.0, 1.5]), 5.0, "revert", 0, 1.0))
    sw2.model_version = 1  # the learned simulator changed since the revert
    assert sw2.consider(k, _proposal([160.0, 6200.0, 1.6]), 0.5)


def test_the_model_gap_correction_can_veto_a_predicted_gain():
    # earlier hand-overs of this kind realised 3x their prediction: a candidate predicted
    # 2x better is then predicted 1.5x worse after the correction, and refused
    sw = IntelligentSwitch((100.0, 5000.0, 1.0), SwitchSettings(), dt=1e-3, n_window=100,
                           ps_nominal=14e6)
    sw.regions.append(Region(np.array([150.0, 6000.0, 1.5]), 3.0, "commit", 0, 1.0))
    assert sw.region_ratio([155.0, 6100.0, 1.5]) == pytest.approx(3.0)
    assert not sw.consider(5000, _proposal([155.0, 6100.0, 1.5]), 0.5)
    assert "correction" in sw.events[-1].reason
    off = IntelligentSwitch((100.0, 5000.0, 1.0), SwitchSettings(correct=False), dt=1e-3,
                            n_window=100, ps_nominal=14e6)
    off.regions.append(Region(np.array([150.0, 6000.0, 1.5]), 3.0, "commit", 0, 1.0))
    assert off.consider(5000, _proposal([155.0, 6100.0, 1.5]), 0.5)


def test_new_scenarios_and_fixed_variants():
    for name in ("friction-increase", "sensor-bias", "reference-change"):
        sc = get_scenario(name)
        assert sc.disturbance_time is not None
    r = cosimulate(get_scenario("friction-increase").fixed(ISSUE_PID), duration=6.0)
    # a fixed run never starts a search round and never changes its gains
    assert r.rounds == 0 and not r.events and np.all(r.columns["g_Kp"] == ISSUE_PID[0])
    t = np.array([3.0, 6.5, 10.0])
    assert np.allclose(r.true_value("Fc", t) / r.scenario.truth.Fc, [1.0, 1.5, 2.0])
    b = cosimulate(get_scenario("sensor-bias").fixed(ISSUE_PID), duration=7.0)
    # after 6 s the measured position reads 2 mm high (noise 5 um): the controller holds the
    # biased reading on the reference, so the true position sits ~2 mm low
    late = b.t > 6.5
    assert np.mean(b.columns["xp"][late] - b.columns["xp_true"][late]) == pytest.approx(
        0.002, abs=2e-4)
    assert b.sensor_faults == ()
    # with the supervisor's sensor check the 2 mm step is found at 6 s and removed: the true
    # position tracks again (same noise stream); the log's xp keeps the sensor's reading
    c = cosimulate(get_scenario("sensor-bias").fixed(ISSUE_PID, sensor_check=True),
                   duration=7.0)
    (t_f, off), = c.sensor_faults
    assert t_f == pytest.approx(6.0, abs=2e-3)
    assert off == pytest.approx(0.002, abs=5e-5)  # 4 sigma of one noise second difference
    assert np.mean(c.columns["xp"][late] - c.columns["xp_true"][late]) == pytest.approx(
        0.002, abs=2e-4)
    # the second after the fault: with the check the ISE is that of the second before
    # (measured 2.1e-6 vs 1.7e-6 m^2 s: the sine's own tracking error); without it the
    # controller drives the true piston 2 mm off (1.0e-5)
    assert c.ise_between(6.0, 7.0) < 1.5 * c.ise_between(5.0, 6.0)
    assert b.ise_between(6.0, 7.0) > 4.0 * c.ise_between(6.0, 7.0)


def test_lockstep_same_seed_same_bytes(tmp_path):
    a = cosimulate("nominal", duration=1.5, seed=9)
    b = cosimulate("nominal", duration=1.5, seed=9)
    a.save_csv(tmp_path / "a.csv")
    b.save_csv(tmp_path / "b.csv")
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()


def _first_line_off(name):
    """The scenario with the switch's first lines of defence off — the gate's excitation
    probe, its linear-stability check, the search box around the gains in use, the learned
    simulator, the model-gap correction with its uncertainty margin, the every-draw rule and
    the decision horizon — so that the mismatched simulator lets worse
    candidates through: this test exercises the *monitor*, the last line of defence, on the
    hand-overs the first lines would have stopped. It starts from the untuned P baseline
    (Kp = 60 V/m), as the monitor's test always has: from the offline-tuned controller the
    candidates differ from it by a few per cent, where the monitor's model-based estimate of
    the baseline's counterfactual ISE is no finer than the model error (measured: one
    hand-over 1.8x worse on the truth was committed, its realised ISE matching the
    prediction while the model over-estimated the baseline's by 3.4x)."""
    sc = get_scenario(name).with_(baseline=(60.0, 0.0, 0.0))
    gate = dataclasses.replace(sc.switch.gate, probe_step=0.0)
    return dataclasses.replace(
        sc, switch=dataclasses.replace(sc.switch, gate=gate, correct=False, every_draw=False),
        search=dataclasses.replace(sc.search, stable=False, refine=1.0, horizon=0.0),
        learner=dataclasses.replace(sc.learner, enabled=False))


def test_wrong_model_monitor_reverts_every_handover_worse_on_the_truth():
    r = cosimulate(_first_line_off("wrong-model"))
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



def test_a_candidate_must_win_under_every_draw_and_over_the_horizon():
    sw = IntelligentSwitch((100.0, 5000.0, 1.0), SwitchSettings(), dt=1e-3, n_window=100,
                           ps_nominal=14e6)
    # far better on the mean of the draws (1.3e-6 vs 4e-6) but worse under one draw
    p = dataclasses.replace(_proposal([90.0, 4000.0, 0.8]), J_c=np.array([0.5e-6, 2.1e-6]),
                            J_b=np.array([6e-6, 2e-6]))
    assert not sw.consider(5000, p, 0.5)
    assert "every parameter draw" in sw.events[-1].reason
    # better in the window under every draw, but worse over the decision horizon
    p = dataclasses.replace(_proposal([90.0, 4000.0, 0.8]), Jh_c=np.array([5e-6]),
                            Jh_b=np.array([4e-6]))
    assert not sw.consider(5000, p, 0.5)
    assert "horizon" in sw.events[-1].reason
    # the uncertainty margin: a 10 % predicted win is not enough once the ratios seen so far
    # scatter by a factor e^0.3
    sw.bias_log.extend([1.0, 1.35, 0.74])
    p = dataclasses.replace(_proposal([90.0, 4000.0, 0.8]), J_c=np.array([1.8e-6]))
    assert sw.ratio_spread == pytest.approx(np.std(np.log([1.0, 1.35, 0.74]), ddof=1))
    assert not sw.consider(5000, p, 0.5)
    assert "uncertainty" in sw.events[-1].reason
    assert sw.consider(5000, _proposal([90.0, 4000.0, 0.8]), 0.5)  # a 2x win passes


def test_committed_gains_fall_back_at_once_when_the_error_outgrows_their_probation():
    safe = (100.0, 5000.0, 1.0)
    sw = IntelligentSwitch(safe, SwitchSettings(), dt=1e-3, n_window=100, ps_nominal=14e6)
    assert sw.consider(5000, _proposal([90.0, 4000.0, 0.8]), 0.5)
    for k in range(5000, 5100):  # a quiet probation: |e| 0.5 mm, then commit
        sw.monitor(k, 5e-4, 0.5, 5e6, 5e6, False)
    assert sw.events[-1].kind == "commit" and not np.array_equal(sw.trusted, safe)
    k = 7000
    assert sw.monitor(k, 0.005, 0.5, 5e6, 5e6, False) is None  # within 2 x 1 mm + 10 mm
    why = sw.monitor(k + 1, 0.03, 0.5, 5e6, 5e6, False)  # a 30 mm excursion: limit cycle
    assert why is not None and "bound" in why
    assert np.allclose(sw.target, safe) and sw.events[-1].kind == "revert"


def test_committed_gains_go_back_to_the_offline_baseline_when_it_is_predicted_better():
    safe = (100.0, 5000.0, 1.0)
    sw = IntelligentSwitch(safe, SwitchSettings(), dt=1e-3, n_window=100, ps_nominal=14e6)
    assert sw.consider(5000, _proposal([60.0, 3000.0, 0.5]), 0.5)
    for k in range(5000, 5100):
        sw.monitor(k, 5e-4, 0.5, 5e6, 5e6, False)
    assert sw.events[-1].kind == "commit"
    # a later round on a changed model predicts the offline baseline better than the committed
    # gains by more than the 5 % hysteresis over the decision horizon (mean 3.25e-6 vs 3.5e-6):
    # back to it, blended, not a revert
    p = dataclasses.replace(_proposal([62.0, 3100.0, 0.5], version=sw.version),
                            Jh_b=np.array([3e-6, 4e-6]), Jh_safe=np.array([2.5e-6, 4e-6]))
    assert not sw.consider(8000, p, 0.5)
    assert sw.events[-1].kind == "restore" and not [e for e in sw.events if e.kind == "revert"]
    assert np.array_equal(sw.trusted, safe) and np.allclose(sw.gains_at(8000 + 200), safe)
    # the gains it left are barred until the learned model changes
    assert not sw.consider(9500, _proposal([61.0, 3050.0, 0.5], version=sw.version), 0.5)
    assert "reverted" in sw.events[-1].reason
    sw.model_version += 1
    assert sw.consider(9500, _proposal([61.0, 3050.0, 0.5], version=sw.version), 0.5)
    # committed gains predicted better than the baseline stay, and so do gains it ties with
    # (within the hysteresis: a tie is no evidence)
    for jh_safe in (3.1e-6, 2.9e-6):
        sw2 = IntelligentSwitch(safe, SwitchSettings(), dt=1e-3, n_window=100, ps_nominal=14e6)
        sw2.consider(5000, _proposal([60.0, 3000.0, 0.5]), 0.5)
        for k in range(5000, 5100):
            sw2.monitor(k, 5e-4, 0.5, 5e6, 5e6, False)
        assert sw2.events[-1].kind == "commit"
        p = dataclasses.replace(_proposal([62.0, 3100.0, 0.5], version=sw2.version),
                                Jh_b=np.array([3e-6]), Jh_safe=np.array([jh_safe]))
        sw2.consider(8000, p, 0.5)
        assert sw2.events[-1].kind != "restore" and not np.array_equal(sw2.trusted, safe)


class _OneProposal:
    """A runner that hands the co-simulation one given proposal at its hand-over sample."""

    realtime = False

    def __init__(self, prop, k):
        self.prop, self.k = prop, k

    def busy(self):
        return True

    def poll(self, k):
        return self.prop if k == self.k else None

    def close(self):
        pass


def test_a_cosimulation_records_every_restore_with_the_true_state_for_the_truth_check():
    from hydrolab.control.cosim import _CosimRun
    from hydrolab.control.experiments import restore_verdicts
    from hydrolab.plant.options import ModelOptions

    safe, committed = (120.0, 5000.0, 0.3), np.array([90.0, 4000.0, 0.8])
    sc = get_scenario("nominal").with_(baseline=safe, handovers=False)
    run = _CosimRun(sc, 0.6, 3, ModelOptions(), False)
    run.switch._change(0, committed, 0)  # committed gains in use from the start
    run.switch.trusted = committed.copy()
    run.switch.k_last_change = -(10**9)  # past the dwell time
    k = 300
    run.runner = _OneProposal(None, k)
    for i in range(run.n):
        if i == k:  # the round predicts the offline baseline 1/3 better over the decision
            # horizon than the committed gains, from the measured state: a restore
            run.runner.prop = dataclasses.replace(
                _proposal([91.0, 4100.0, 0.8], version=run.switch.version),
                x_handover=np.array([run.meas.xp] + [0.0] * 6),
                Jh_b=np.array([3e-6]), Jh_safe=np.array([2e-6]))
            x_true, c_state = run.tb.true_state, run.ctrl.state.copy()
        run.tick(i)
    r = run.result()
    assert [e.kind for e in r.events] == ["restore"] and not r.handovers
    (ho,) = r.restores
    assert ho.k == k and ho.source == "recheck"
    assert np.array_equal(ho.theta_old, committed) and np.array_equal(ho.theta_new, safe)
    assert np.array_equal(ho.true_state, x_true) and np.array_equal(ho.controller_state, c_state)
    # the verdict: the truth over the decision horizon from that state, restored (blended in
    # over the switch's blend) and kept, as a direct closed loop on the hidden plant
    H = int(round(sc.search.horizon / sc.spec.dt))
    ref = sc.reference.sample(sc.spec.dt * np.arange(k, k + H))
    j = [closed_loop(sc.spec, th, ref, n=H, params=sc.truth, x0=x_true, c0=c_state,
                     gains_from=committed, blend=b).ise
         for th, b in ((safe, sc.switch.blend), (committed, 0.0))]
    ((t, j_restored, j_kept),) = restore_verdicts(r)
    assert t == pytest.approx(0.3) and j_restored == pytest.approx(j[0], rel=1e-12)
    assert j_kept == pytest.approx(j[1], rel=1e-12) and j[0] != j[1]


@pytest.mark.slow
def test_the_restore_before_the_mass_step_is_right_on_the_truth():
    """Mass scenario, seed 4 (measured): gains committed at 2.45 s (Kd 1.18) are restored to
    the offline-tuned controller at 5.90 s, on a predicted win of only 7 % (7.42e-6 vs
    7.97e-6 m^2 s over the decision horizon, before the step at 6 s is known). On the
    truth, keeping them would have cost 5.8x the restored controller's ISE over the horizon
    (5.93e-5 vs 1.03e-5 m^2 s): a re-check that asked the restore for more evidence (a
    one-sigma margin, tried) delays it to 6.15 s and the run's ratio to the fixed controller
    goes 0.75 -> 0.81."""
    from hydrolab.control.experiments import restore_verdicts

    sc = get_scenario("mass-disturbance")
    r = cosimulate(sc.with_(baseline=offline_tuned(sc).gains.values), seed=4, duration=6.5)
    v = restore_verdicts(r)
    assert v and all(jr < jk for _, jr, jk in v)
    # the band: the measured 0.17 with room for numeric drift, well clear of a tie
    assert v[0][1] < 0.5 * v[0][2]


def test_the_test_bed_drifts_a_true_parameter_through_its_public_setter():
    """The friction ramp of the co-simulation sets the test bed's true Fc sample by sample
    (``VirtualTestBed.set_true_value``): a bed whose Fc is set to 2 Fc before the run must
    follow, bit for bit, a bed built with 2 Fc as its truth (same noise seed, same inputs)."""
    from hydrolab.errors import ParameterError
    from hydrolab.plant.params import ServoParams
    from hydrolab.plant.testbed import VirtualTestBed

    p = ServoParams()
    a = VirtualTestBed(p, seed=3)
    a.set_true_value("Fc", 2.0 * p.Fc)
    b = VirtualTestBed(p.replace(Fc=2.0 * p.Fc), seed=3)
    c = VirtualTestBed(p, seed=3)
    u = 0.8 * np.sin(np.linspace(0.0, 6.0, 400))
    xa, xb, xc = [], [], []
    for v in u:
        for bed, out in ((a, xa), (b, xb), (c, xc)):
            bed.step(v)
            out.append(bed.true_state)
    assert np.array_equal(xa, xb)
    assert a.truth.Fc == p.Fc  # truth keeps the starting value
    # the friction matters: chamber pressures differ by ~150 Pa from the bed left at Fc
    assert np.max(np.abs(np.array(xa)[:, 2] - np.array(xc)[:, 2])) > 50.0
    with pytest.raises(ParameterError, match="unknown parameter"):
        a.set_true_value("Fcc", 1.0)
    with pytest.raises(ParameterError, match="finite"):
        a.set_true_value("Fc", float("nan"))


def test_a_reference_step_widens_the_committed_gains_error_bound():
    """Gains committed on a quiet stretch (|e| 0.5 mm) fall back at once when |e| exceeds
    2 x 1 mm + 10 mm; a 2 cm reference step moves the error 2 cm under any gains, so with the
    reference given the bound is widened by the step for ``evidence`` seconds (measured on the
    reference-change scenario: the unwidened bound reverted good gains at the first step),
    while a ramp (no departure from its linear trend) leaves the bound as it was."""
    safe = (100.0, 5000.0, 1.0)

    def committed(ref=lambda k: 0.3):
        sw = IntelligentSwitch(safe, SwitchSettings(), dt=1e-3, n_window=100, ps_nominal=14e6)
        p = _proposal([90.0, 4000.0, 0.8])  # no decision horizon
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
