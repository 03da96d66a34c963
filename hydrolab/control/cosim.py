"""Co-simulation of Figs. 3-4: the real system under the linear controller, the real-time
simulator under the intelligent controller, and the intelligent switch between them.

The "real system" is a :class:`~hydrolab.plant.testbed.VirtualTestBed` whose hidden true
parameters differ from the simulator's and which suffers scheduled disturbances; it is run at
1 kHz under the gains in use. Each tick: measure, (maybe) decide a hand-over, control, watch
(the monitor), (maybe) start a search round from a snapshot of the measured state, log, and
advance the real plant and the shadow simulator (the simulator running in parallel under the
intelligent controller's best gains — the ``xs`` of the log, Ys of Fig. 3). Search rounds run
inline (lock-step, deterministic) or in a worker process on the wall clock (``realtime``);
see :mod:`hydrolab.control.realtime`. The switch is :class:`~hydrolab.control.switch.
IntelligentSwitch` (a Simplex run-time-assurance monitor).

Scenarios (:data:`SCENARIOS`, SPEC §11) [INFERRED: the thesis gives titles, not set-ups]:
``nominal``, ``pressure-disturbance`` (supply 14 → 11 MPa during a sine, Figs. 37-38),
``mass-disturbance`` (210 → 238 kg during a ramp, Fig. 39), ``adversarial`` (the optimizer
replaced by destabilising/saturating/random proposals), ``wrong-model`` (a simulator 30 % off
in the valve flow coefficient, cs).

References
----------
.. [1] L. Sha, "Using simplicity to control complexity", IEEE Software 18(4), 20-28, 2001.
.. [2] W. M. Korani, H. T. Dorrah, H. M. Emara, Proc. GECCO 2008.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from hydrolab.control import law
from hydrolab.control.closedloop import param_matrix, rest_state, valve_cache
from hydrolab.control.controllers import Controller, ControllerSpec
from hydrolab.control.costs import CostSettings, windowed_ise
from hydrolab.control.estimator import StateEstimator
from hydrolab.control.realtime import LockStepRunner, ProcessRunner, TickClock
from hydrolab.control.reference import Reference
from hydrolab.control.search import SearchRequest, SearchSettings
from hydrolab.control.switch import EVENT_CODES, IntelligentSwitch, SwitchEvent, SwitchSettings
from hydrolab.errors import ParameterError
from hydrolab.io.logs import ExperimentLog, write_log
from hydrolab.plant import kernels as pk
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import ServoParams
from hydrolab.plant.testbed import Disturbance, SensorModel, VirtualTestBed


def perturbed(params: ServoParams, **factors) -> ServoParams:
    """``params`` with some fields multiplied by factors (``perturbed(p, cs=0.7)``)."""
    return params.replace(**{k: getattr(params, k) * float(f) for k, f in factors.items()})


#: The real system's hidden truth in every scenario: the simulator's (identified) values with
#: the mismatch SPEC §11 suggests (±10 % on bulk modulus, valve coefficient, friction,
#: leakage) [INFERRED].
TRUTH_MISMATCH = {"Emax": 0.92, "cs": 1.06, "Fc": 1.1, "Fs": 0.9, "Li": 1.1, "sigma1": 1.08}


@dataclass(frozen=True)
class Scenario:
    """A co-simulation set-up.

    Parameters
    ----------
    name, description : str
    reference : Reference
    duration : float
        Default run length (s).
    sim : ServoParams
        The simulator's parameters (what the intelligent controller believes).
    truth : ServoParams
        The real system's hidden parameters.
    draws : tuple of ServoParams
        Posterior draws the gate checks every candidate under (besides ``sim`` they count
        model uncertainty); empty: ``sim`` only.
    disturbances : tuple of Disturbance
    spec : ControllerSpec
    baseline : tuple of float
        The linear controller's initial gains.
    switch : SwitchSettings
    search : SearchSettings
    cost : CostSettings
    adversary : bool
        Replace the optimizer by the adversary of :func:`hydrolab.control.search.
        adversarial_candidate`.
    seed : int
        Default seed.
    """

    name: str
    description: str
    reference: Reference = field(default_factory=Reference)
    duration: float = 10.0
    sim: ServoParams = field(default_factory=ServoParams)
    truth: ServoParams = field(default_factory=lambda: perturbed(ServoParams(),
                                                                  **TRUTH_MISMATCH))
    draws: tuple = ()
    disturbances: tuple = ()
    spec: ControllerSpec = field(default_factory=ControllerSpec)
    baseline: tuple = (60.0, 0.0, 0.0)
    switch: SwitchSettings = field(default_factory=SwitchSettings)
    search: SearchSettings = field(default_factory=SearchSettings)
    cost: CostSettings = field(default_factory=CostSettings)
    adversary: bool = False
    seed: int = 0

    def __post_init__(self):
        if not (isinstance(self.duration, (int, float)) and 0.1 <= self.duration <= 3600):
            raise ParameterError(f"scenario duration must be in [0.1, 3600] s, got "
                                 f"{self.duration!r}")
        self.spec.gains(*self.baseline)  # validates the length
        for d in self.disturbances:
            if not isinstance(d, Disturbance):
                raise ParameterError("disturbances must be Disturbance objects")
        if not all(isinstance(p, ServoParams) for p in self.draws):
            raise ParameterError("draws must be ServoParams")

    def with_(self, **changes) -> Scenario:
        """A variant (``dataclasses.replace``)."""
        return replace(self, **changes)


def _wrong_model_sim() -> ServoParams:
    return perturbed(ServoParams(), cs=1.3)


SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("nominal", "sine 0.1 m, 0.5 Hz; real system 6-10 % off the simulator",
             duration=10.0, seed=1),
    Scenario("pressure-disturbance",
             "sine 0.1 m, 0.5 Hz; supply pressure 14 -> 11 MPa at 6 s (Figs. 37-38)",
             duration=14.0, disturbances=(Disturbance("supply_pressure", 6.0, 11e6),), seed=2),
    Scenario("mass-disturbance",
             "ramp 0.1 m/s between 0.3 and 0.7 m; mass 210 -> 238 kg at 6 s (Fig. 39)",
             reference=Reference("ramp", rate=0.1, span=0.2), duration=14.0,
             disturbances=(Disturbance("mass", 6.0, 238.0),), seed=3),
    Scenario("adversarial",
             "sine; the optimizer replaced by destabilising, saturating and random proposals "
             "that claim zero cost", duration=10.0, adversary=True, seed=4),
    Scenario("wrong-model",
             "sine; the simulator's valve flow coefficient cs is 30 % high: the real valve is "
             "weaker than the model believes", duration=12.0,
             sim=_wrong_model_sim(), truth=ServoParams(), seed=5),
)}


def get_scenario(name: str) -> Scenario:
    """A scenario of :data:`SCENARIOS` by name."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ParameterError(f"unknown scenario {name!r}; available: "
                             f"{', '.join(SCENARIOS)}") from None


@dataclass(frozen=True)
class Handover:
    """Record of one hand-over, for after-the-fact checks against the hidden truth."""

    k: int
    theta_old: np.ndarray
    theta_new: np.ndarray
    true_state: np.ndarray
    controller_state: np.ndarray
    source: str
    reverted: bool


@dataclass(frozen=True)
class CosimResult:
    """A co-simulation run.

    Attributes
    ----------
    scenario : Scenario
    seed : int
    columns : dict of ndarray
        Per sample: ``t``, ``xref``, ``xp`` (measured real position), ``xp_true``, ``xs``
        (shadow simulator), ``u``, ``v`` (raw command), ``us``, ``p1``, ``p2``, ``ps``,
        ``pt`` (measured), ``g_<name>`` (gains applied), ``event`` (0 none, else
        :data:`~hydrolab.control.switch.EVENT_CODES`).
    events : tuple of SwitchEvent
    handovers : tuple of Handover
    realtime : dict or None
        Timing statistics of a wall-clock run (deadline misses, tick jitter p50/p99/max).
    rounds : int
        Search rounds started.
    """

    scenario: Scenario
    seed: int
    columns: dict
    events: tuple
    handovers: tuple
    realtime: dict | None
    rounds: int
    convergence: tuple = ()

    @property
    def t(self) -> np.ndarray:
        return self.columns["t"]

    @property
    def error(self) -> np.ndarray:
        """Real tracking error ``xref − xp_true`` (m)."""
        return self.columns["xref"] - self.columns["xp_true"]

    def count(self, kind: str) -> int:
        return sum(1 for e in self.events if e.kind == kind)

    def windowed_ise(self, window: float = 1.0) -> np.ndarray:
        """Realised moving-window ISE of the real system (m² s)."""
        dt = self.scenario.spec.dt
        return windowed_ise(self.error, dt, int(round(window / dt)))

    def ise_between(self, t0: float, t1: float) -> float:
        """Realised ISE of the real system over ``[t0, t1)`` (m² s)."""
        m = (self.t >= t0) & (self.t < t1)
        return float(self.scenario.spec.dt * np.sum(self.error[m] ** 2))

    def summary(self) -> str:
        s = self.scenario
        lines = [f"[[hydrolab cosim: {s.name}]] {s.description}",
                 f"    duration {self.t[-1] + s.spec.dt:g} s, seed {self.seed}, "
                 f"{self.rounds} search rounds",
                 f"    switches {self.count('switch')}, reverts {self.count('revert')}, "
                 f"commits {self.count('commit')}, refused {self.count('reject')}, "
                 f"stale {self.count('stale')}, late {self.count('late')}",
                 f"    real ISE {self.ise_between(0, 1e9):.4g} m^2 s, max |e| "
                 f"{np.abs(self.error).max() * 1e3:.2f} mm",
                 "    gains at the end: " + ", ".join(
                     f"{n}={self.columns['g_' + n][-1]:.4g}" for n in s.spec.gain_names)]
        if self.realtime:
            r = self.realtime
            lines.append(f"    real time: {r['ticks']} ticks, {r['deadline_misses']} deadline "
                         f"misses, jitter p50 {r['jitter_p50_us']:.0f} us, p99 "
                         f"{r['jitter_p99_us']:.0f} us, max {r['jitter_max_us']:.0f} us")
        for e in self.events:
            if e.kind in ("switch", "revert", "commit"):
                lines.append(f"    t={e.t:7.3f} {e.kind:<6} {e.source:<22} "
                             f"{_fmt(e.old)} -> {_fmt(e.new)}  pred {e.predicted_ise:.3g} "
                             f"real {e.realised_ise:.3g}  {e.reason}")
        return "\n".join(lines)

    def to_log(self) -> ExperimentLog:
        """The run in the experiment-log format (events in the metadata too)."""
        s = self.scenario
        c = self.columns
        meta = {"hydrolab-log": 1, "mass_kg": s.truth.m, "supply_pressure_pa": s.truth.ps,
                "tank_pressure_pa": s.truth.pt, "sample_rate_hz": 1.0 / s.spec.dt,
                "source": "synthetic (hydrolab cosim: VirtualTestBed + simulator + switch)",
                "scenario": s.name, "description": s.description, "seed": self.seed,
                "reference": s.reference.describe(),
                "controller": json.dumps(s.spec.to_dict()),
                "baseline": json.dumps(list(s.baseline)),
                "search": json.dumps(_jsonable(asdict(s.search))),
                "disturbances": json.dumps([asdict(d) for d in s.disturbances]),
                "truth": json.dumps(s.truth.to_dict()), "simulator": json.dumps(s.sim.to_dict()),
                "events": json.dumps([e.to_dict() for e in self.events]),
                "event_codes": json.dumps(EVENT_CODES),
                "counts": json.dumps({k: self.count(k) for k in EVENT_CODES}),
                "mode": "realtime" if self.realtime else "lockstep"}
        if self.realtime:
            meta["realtime"] = json.dumps(self.realtime)
        names = ["t", "u", "us", "xp", "p1", "p2", "ps", "pt", "xref", "xs", "xp_true", "v"]
        names += [f"g_{n}" for n in s.spec.gain_names] + ["event"]
        return ExperimentLog.from_arrays(meta=meta, **{n: c[n] for n in names})

    def save_csv(self, path) -> None:
        """Write :meth:`to_log` as CSV, atomically."""
        write_log(self.to_log(), path)

    @staticmethod
    def events_from_log(log) -> list[SwitchEvent]:
        """Read the events back from a written log's metadata."""
        return [SwitchEvent.from_dict(d) for d in json.loads(log.meta["events"])]


def _fmt(v):
    return "(" + ", ".join(f"{x:.4g}" for x in v) + ")"


def _jsonable(v):
    if isinstance(v, dict):
        return {k: _jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_jsonable(x) for x in v]
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def cosimulate(scenario: Scenario | str, *, duration: float | None = None, seed: int | None = None,
               realtime: bool = False, progress=None) -> CosimResult:
    """Run a scenario: real system + switch + intelligent controller on the simulator.

    Parameters
    ----------
    scenario : Scenario or str
        A scenario or the name of one in :data:`SCENARIOS`.
    duration : float, optional
        Run length (s); default the scenario's.
    seed : int, optional
        Seed of the sensor noise and of every search round; default the scenario's. In
        lock-step mode the same seed gives the same bytes.
    realtime : bool
        Pace the loop at 1 kHz on the wall clock with the search in a worker process; the
        result's ``realtime`` holds the deadline misses and the tick jitter.
    progress : callable, optional
        ``progress(k, n)`` every 100 ticks (e.g. a tqdm update).

    Returns
    -------
    CosimResult
    """
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(sc, Scenario):
        raise ParameterError("scenario must be a Scenario or a scenario name")
    T = sc.duration if duration is None else duration
    if not (isinstance(T, (int, float)) and 0.1 <= T <= 3600):
        raise ParameterError(f"duration must be in [0.1, 3600] s, got {T!r}")
    seed = sc.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"seed must be a non-negative int, got {seed!r}")
    spec, sw, se = sc.spec, sc.switch, sc.search
    dt = spec.dt
    n = int(round(T / dt))
    W = int(round(se.window / dt))
    n_lead = int(round(se.lead / dt))
    n_rec = int(round(sw.gate.recovery / dt))
    n_blend = int(round(sw.blend / dt))
    n_gap = max(1, int(round(se.round_gap / dt)))
    horizon = n + n_lead + W + n_rec + 2
    t_all = dt * np.arange(horizon)
    ref_all = sc.reference.sample(t_all)
    PP = param_matrix([sc.sim, *sc.draws])
    options = ModelOptions()
    ss = np.random.SeedSequence(seed)
    tb_seed = int(ss.generate_state(1)[0])
    tb = VirtualTestBed(sc.truth, sensors=SensorModel(), disturbances=sc.disturbances,
                        seed=tb_seed)
    meas = tb.reset(rest_state(sc.truth, float(ref_all[0])))
    est = StateEstimator(sc.sim, dt)
    est.reset(meas)
    ctrl = Controller(spec, sc.baseline)
    switch = IntelligentSwitch(sc.baseline, sw, dt=dt, n_window=W, ps_nominal=sc.sim.ps,
                               L=sc.sim.L)
    # shadow simulator under the intelligent controller's best gains
    shadow_x = rest_state(sc.sim, float(ref_all[0]))
    shadow_ctrl = Controller(spec, sc.baseline)
    P_sim = sc.sim.to_vector()
    O_sim = pk.pack_options(options, None, 0.5)
    cache_sim = valve_cache(P_sim, dt, O_sim)
    runner = ProcessRunner() if realtime else LockStepRunner()
    clock = TickClock(dt, n) if realtime else None
    names = ["t", "xref", "xp", "xp_true", "xs", "u", "v", "us", "p1", "p2", "ps", "pt",
             "event"] + [f"g_{g}" for g in spec.gain_names]
    cols = {k: np.zeros(n) for k in names}
    handovers = []
    convergence = []
    rounds = 0
    k_next_round = 0
    theta_best = None
    try:
        for k in range(n):
            if clock is not None:
                clock.wait(k)
            r = float(ref_all[k])
            # 1. a proposal due now?
            got = runner.poll(k)
            if got == "late":
                switch._log(k, "late", switch.gains_at(k), switch.gains_at(k), np.inf, np.inf,
                            switch.realised_window_ise, "search round missed its deadline",
                            se.method)
            elif got is not None:
                if got.safe and not sc.adversary:
                    theta_best = got.theta.copy()
                    shadow_ctrl.set_gains(got.theta)
                convergence.append((k * dt, got.best_fun))
                if switch.consider(k, got, meas.xp):
                    handovers.append([k, switch._from.copy(), got.theta.copy(),
                                      tb.true_state, ctrl.state.copy(), got.source, False])
            # 2. control
            g = switch.gains_at(k)
            ctrl.theta = g
            u = ctrl.step(r, meas.xp)
            # 3. monitor
            reason = switch.monitor(k, r - meas.xp, meas.xp, meas.p1, meas.p2,
                                    abs(ctrl.raw) >= spec.u_max, ps=est.ps)
            if reason is not None and handovers:
                handovers[-1][6] = True
            # 4. a new search round?
            if (not runner.busy() and switch.idle(k) and k >= k_next_round
                    and k + n_lead + W + n_rec < horizon):
                sl = slice(k, k + n_lead + W + n_rec)
                req = SearchRequest(
                    round=rounds, k_snapshot=k, n_lead=n_lead, n_window=W, n_blend=n_blend,
                    n_recovery=n_rec, spec=spec, search=se, gate=sw.gate, cost=sc.cost, PP=PP,
                    options=options, x=est.state(), c=ctrl.state.copy(), theta=g.copy(),
                    theta_best=theta_best, ref=ref_all[sl].copy(),
                    ps=np.full(sl.stop - sl.start, est.ps), mass=np.full(sl.stop - sl.start,
                                                                         sc.sim.m),
                    seed=(seed, 7, rounds), adversary=sc.adversary, version=switch.version)
                runner.submit(req)
                rounds += 1
                k_next_round = k + n_gap
            # 5. log
            xt = tb.true_state
            cols["t"][k] = k * dt
            cols["xref"][k] = r
            cols["xp"][k] = meas.xp
            cols["xp_true"][k] = xt[0]
            cols["xs"][k] = shadow_x[0]
            cols["u"][k] = u
            cols["v"][k] = ctrl.raw
            cols["us"][k] = meas.us
            cols["p1"][k] = meas.p1
            cols["p2"][k] = meas.p2
            cols["ps"][k] = meas.ps
            cols["pt"][k] = meas.pt
            for i, gname in enumerate(spec.gain_names):
                cols[f"g_{gname}"][k] = g[i]
            # 6. advance the shadow simulator and the real plant
            us_ = shadow_ctrl.step(r, shadow_x[0])
            rs = pk.step_sample(shadow_x, us_, est.ps, sc.sim.pt, sc.sim.m, 0.0, P_sim, O_sim,
                                dt, cache_sim)
            if rs < 0:  # the shadow never drives anything; restart it from the real state
                shadow_x = est.state()
                shadow_ctrl.reset()
            meas = tb.step(u)
            est.update(meas)
            if clock is not None:
                clock.done(k)
            if progress is not None and (k % 100 == 99 or k == n - 1):
                progress(k + 1, n)
    finally:
        runner.close()
    for k, code in switch.event_at.items():
        if k < n:
            cols["event"][k] = code
    hos = tuple(Handover(k=h[0], theta_old=h[1], theta_new=h[2], true_state=h[3],
                         controller_state=h[4], source=h[5], reverted=h[6]) for h in handovers)
    return CosimResult(scenario=sc, seed=seed, columns=cols, events=tuple(switch.events),
                       handovers=hos, realtime=None if clock is None else clock.stats(),
                       rounds=rounds, convergence=tuple(convergence))


def counterfactual(result: CosimResult, ho: Handover, *, window: float | None = None):
    """Realised-on-the-truth ISE of a hand-over's new gains and of the old ones, over the
    probation window, from the true state at the hand-over (noise-free, the true plant with
    the scheduled disturbances). Returns ``(J_new, J_old)``.

    This is an after-the-fact check that needs the hidden truth — only a test can do it; the
    monitor has to decide without it.
    """
    from hydrolab.control.closedloop import closed_loop

    sc = result.scenario
    dt = sc.spec.dt
    W = int(round((window or sc.search.window) / dt))
    k = ho.k
    t = dt * np.arange(k, k + W)
    tb = VirtualTestBed(sc.truth, disturbances=sc.disturbances)
    ps, m, f = tb.schedule(t)
    ref = sc.reference.sample(t)
    out = []
    for th, frm in ((ho.theta_new, ho.theta_old), (ho.theta_old, ho.theta_old)):
        lr = closed_loop(sc.spec, th, ref, n=W, params=sc.truth, x0=ho.true_state,
                         c0=ho.controller_state, ps=ps, mass=m, f_ext=f, gains_from=frm,
                         blend=sc.switch.blend if th is ho.theta_new else 0.0)
        out.append(lr.ise if lr.success else np.inf)
    return out[0], out[1]


__all__ = ["SCENARIOS", "CosimResult", "Handover", "Scenario", "cosimulate", "counterfactual",
           "get_scenario", "perturbed", "law"]
