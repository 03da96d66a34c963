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

Scenarios (:data:`SCENARIOS`, docs/model.md §11) [INFERRED: the thesis gives titles, not set-ups]:
``nominal``, ``pressure-disturbance`` (supply 14 → 11 MPa during a sine, Figs. 37-38),
``mass-disturbance`` (210 → 238 kg during a ramp, Fig. 39), ``adversarial`` (the optimizer
replaced by destabilising/saturating/random proposals), ``wrong-model`` (a simulator 30 % off
in the valve flow coefficient, cs), ``friction-increase`` (Fc doubling over 5 s),
``sensor-bias`` (the position sensor reading 2 mm high from 6 s) and ``reference-change``
(sine, ramp, steps).

In a switched run the supervisor also checks the position sensor
(:mod:`hydrolab.control.sensorcheck`): an offset step the piston cannot make is found and
removed from the reading before the controller, the estimator, the learner and the monitor see
it (``CosimResult.sensor_faults``); the ``xp`` column keeps the sensor's reading. A fixed-gain
run (:meth:`Scenario.fixed`) has no supervisor, so no check unless asked for.

References
----------
.. [1] L. Sha, "Using simplicity to control complexity", IEEE Software 18(4), 20-28, 2001.
.. [2] W. M. Korani, H. T. Dorrah, H. M. Emara, Proc. GECCO 2008.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from hydrolab._checks import lookup
from hydrolab._json import jsonable
from hydrolab.control import law
from hydrolab.control.closedloop import param_matrix, rest_state, valve_cache
from hydrolab.control.controllers import Controller, ControllerSpec
from hydrolab.control.costs import CostSettings, windowed_ise
from hydrolab.control.estimator import StateEstimator
from hydrolab.control.learning import LearnerSettings, PlantLearner
from hydrolab.control.realtime import LockStepRunner, ProcessRunner, TickClock
from hydrolab.control.reference import Reference
from hydrolab.control.search import SearchRequest, SearchSettings
from hydrolab.control.sensorcheck import SensorCheckSettings, SensorJumpCheck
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
#: the mismatch docs/model.md §11 suggests (±10 % on bulk modulus, valve coefficient, friction,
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
    learner : LearnerSettings
        The simulator that learns the plant as it runs (:mod:`hydrolab.control.learning`).
    friction_ramp : tuple (t0, t1, factor), optional
        The real plant's Coulomb friction Fc grows linearly by ``factor`` from ``t0`` to
        ``t1`` (a seal warming up) and stays there.
    sensor_bias : tuple (t0, bias), optional
        From ``t0`` the position sensor reads ``bias`` (m) too much (a sensor fault: the
        controller, the estimator and the learner all see the biased reading).
    t_disturbance : float, optional
        When the disturbance acts (s), for the recovery metrics; default the first
        disturbance's start.
    handovers : bool
        ``False``: no search round is started and the gains never change (the fixed-gain
        comparison of :meth:`fixed`).
    sensor_check : SensorCheckSettings
        The supervisor's position-sensor check (:mod:`hydrolab.control.sensorcheck`): an
        offset step of the reading is found and removed before the controller, the
        estimator, the learner and the monitor see it. Off in :meth:`fixed`.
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
    baseline: tuple | str = "tuned"
    switch: SwitchSettings = field(default_factory=SwitchSettings)
    search: SearchSettings = field(default_factory=SearchSettings)
    cost: CostSettings = field(default_factory=CostSettings)
    adversary: bool = False
    seed: int = 0
    learner: LearnerSettings = field(default_factory=LearnerSettings)
    friction_ramp: tuple | None = None
    sensor_bias: tuple | None = None
    t_disturbance: float | None = None
    handovers: bool = True
    sensor_check: SensorCheckSettings = field(default_factory=SensorCheckSettings)

    def __post_init__(self):
        if not (isinstance(self.duration, (int, float)) and 0.1 <= self.duration <= 3600):
            raise ParameterError(f"scenario duration must be in [0.1, 3600] s, got "
                                 f"{self.duration!r}")
        if isinstance(self.baseline, str):
            if self.baseline != "tuned":
                raise ParameterError(f"scenario baseline must be gains or 'tuned', got "
                                     f"{self.baseline!r}")
        else:
            self.spec.gains(*self.baseline)  # validates the length
        if self.friction_ramp is not None and not (
                len(self.friction_ramp) == 3 and self.friction_ramp[1] > self.friction_ramp[0]
                and self.friction_ramp[2] > 0):
            raise ParameterError("friction_ramp must be (t0, t1 > t0, factor > 0)")
        if self.sensor_bias is not None and len(self.sensor_bias) != 2:
            raise ParameterError("sensor_bias must be (t0, bias)")
        for d in self.disturbances:
            if not isinstance(d, Disturbance):
                raise ParameterError("disturbances must be Disturbance objects")
        if not all(isinstance(p, ServoParams) for p in self.draws):
            raise ParameterError("draws must be ServoParams")

    def with_(self, **changes) -> Scenario:
        """A variant (``dataclasses.replace``)."""
        return replace(self, **changes)

    @property
    def gains0(self) -> tuple:
        """The baseline gains in force: the given ones, or the offline-tuned controller."""
        if isinstance(self.baseline, str):
            return offline_tuned(self).gains.values
        return tuple(float(v) for v in self.baseline)

    @property
    def disturbance_time(self) -> float | None:
        """When the disturbance acts (s), or None."""
        if self.t_disturbance is not None:
            return float(self.t_disturbance)
        ts = [d.t_start for d in self.disturbances]
        if self.friction_ramp is not None:
            ts.append(self.friction_ramp[0])
        if self.sensor_bias is not None:
            ts.append(self.sensor_bias[0])
        return min(ts) if ts else None

    def fixed(self, gains=None, *, sensor_check: bool = False) -> Scenario:
        """The scenario with hand-overs disabled (no search round, no learning: neither can
        touch the real plant's loop then), under ``gains`` (default the baseline): the
        fixed-gain comparison, on the same sensor-noise stream for the same seed. The
        supervisor's sensor check is off too unless ``sensor_check``."""
        return replace(self, baseline=self.baseline if gains is None else tuple(gains),
                       handovers=False, adversary=False,
                       learner=replace(self.learner, enabled=False),
                       sensor_check=replace(self.sensor_check, enabled=sensor_check))


def tuning_problem(sc: Scenario):
    """The offline tuning problem of a scenario: its controller on its *simulator* (not the
    hidden truth), its reference over 2 s, the box from the linearised plant."""
    from hydrolab.control.tuning import TuningProblem

    return TuningProblem(spec=sc.spec, reference=sc.reference, duration=2.0, params=sc.sim,
                         cost=sc.cost)


_TUNED: dict[str, object] = {}


def offline_tuned(sc: Scenario, *, max_evals: int = 600, seed: int = 0):
    """The controller tuned offline on the scenario's simulator by BF-PSO, as ``hydrolab
    tune`` finds it (:func:`hydrolab.control.tuning.tune`, box widened on an edge), cached in
    this process per problem (key: its JSON). Deterministic: fixed seed and budget."""
    from hydrolab.control.tuning import tune

    prob = tuning_problem(sc)
    key = json.dumps([prob.to_dict(), max_evals, seed], sort_keys=True)
    if key not in _TUNED:
        _TUNED[key] = tune(prob, "bfpso", max_evals=max_evals, seed=seed)
    return _TUNED[key]


def _sine_ramp_steps() -> Reference:
    """Sine (0.1 m, 0.5 Hz) for 4 s, a −0.05 m/s ramp for 4 s (0.5 → 0.3 m), then 2 cm
    steps up and down every second."""
    t1 = np.arange(0.0, 4.0, 0.01)
    x1 = 0.5 + 0.1 * np.sin(2 * np.pi * 0.5 * t1)
    t2 = np.arange(4.0, 8.0, 0.01)
    x2 = 0.5 - 0.05 * (t2 - 4.0)
    t3, x3 = [8.0], [0.3]
    for i in range(7):
        level = 0.32 if i % 2 == 0 else 0.3
        t3 += [8.0 + i + 0.001, 9.0 + i]
        x3 += [level, level]
    return Reference("samples", t_samples=tuple(np.r_[t1, t2, t3[1:]]),
                     x_samples=tuple(np.r_[x1, x2, x3[1:]]))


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
             sim=_wrong_model_sim(), truth=ServoParams(), seed=5, t_disturbance=0.0),
    Scenario("friction-increase",
             "sine; the real Coulomb friction Fc doubles from 4 to 9 s (a seal warming up)",
             duration=14.0, friction_ramp=(4.0, 9.0, 2.0), seed=6),
    Scenario("sensor-bias",
             "sine; the position sensor reads 2 mm high from 6 s", duration=12.0,
             sensor_bias=(6.0, 0.002), seed=7),
    Scenario("reference-change",
             "sine 0.1 m 0.5 Hz to 4 s, a -0.05 m/s ramp to 8 s, then 2 cm steps every second",
             reference=_sine_ramp_steps(), duration=14.0, seed=8, t_disturbance=4.0),
)}


def get_scenario(name: str) -> Scenario:
    """A scenario of :data:`SCENARIOS` by name."""
    return lookup("scenario", name, SCENARIOS)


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
        Per sample: ``t``, ``xref``, ``xp`` (measured real position: the sensor's reading,
        before the supervisor's sensor check removes an offset step), ``xp_true``, ``xs``
        (shadow simulator), ``u``, ``v`` (raw command), ``us``, ``p1``, ``p2``, ``ps``,
        ``pt`` (measured), ``g_<name>`` (gains applied), ``event`` (0 none, else
        :data:`~hydrolab.control.switch.EVENT_CODES`).
    events : tuple of SwitchEvent
    handovers : tuple of Handover
    realtime : dict or None
        Timing statistics of a wall-clock run (deadline misses, tick jitter p50/p99/max).
    rounds : int
        Search rounds started.
    convergence : tuple of (float, ndarray)
        Time and best-cost history of every search round's proposal.
    estimates : ndarray (n, 13)
        The learned simulator's ``(t, values, std)`` every 0.1 s (:meth:`estimate`).
    gains0 : tuple
        The baseline gains the run started from.
    options : ModelOptions
    sensor_faults : tuple of (float, float)
        ``(t, estimated offset)`` of every position-sensor offset step the supervisor's
        sensor check found (:mod:`hydrolab.control.sensorcheck`).
    restores : tuple of Handover
        Every re-check restore (``SwitchSettings.recheck``): ``theta_old`` the committed gains
        it left, ``theta_new`` the initial baseline, with the true and controller states at
        the decision, so that :func:`counterfactual` over the decision horizon can judge it
        against the hidden truth (:func:`hydrolab.control.experiments.restore_verdicts`).
    """

    scenario: Scenario
    seed: int
    columns: dict
    events: tuple
    handovers: tuple
    realtime: dict | None
    rounds: int
    convergence: tuple = ()
    estimates: np.ndarray = field(default_factory=lambda: np.zeros((0, 13)))
    gains0: tuple = ()
    options: ModelOptions = field(default_factory=ModelOptions)
    sensor_faults: tuple = ()
    restores: tuple = ()

    def estimate(self, name: str):
        """``(t, value, std)`` of the learned simulator's estimate of ``name`` (every 0.1 s;
        :data:`hydrolab.control.learning.LEARNED`)."""
        i = PlantLearner.names.index(name)
        e = self.estimates
        return e[:, 0], e[:, 1 + i], e[:, 1 + len(PlantLearner.names) + i]

    def true_value(self, name: str, t):
        """The hidden truth of ``name`` at times ``t`` (with the scheduled changes)."""
        t = np.asarray(t, dtype=float)
        sc = self.scenario
        if name in ("ps", "m"):
            tb = VirtualTestBed(sc.truth, disturbances=sc.disturbances)
            ps, m, _ = tb.schedule(t)
            return ps if name == "ps" else m
        v = np.full(t.shape, float(getattr(sc.truth, name)))
        if name == "Fc" and sc.friction_ramp is not None:
            v = v * _ramp_factor(sc.friction_ramp, t)
        return v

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
            if e.kind in ("switch", "revert", "commit", "restore"):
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
                "baseline": json.dumps(s.baseline if isinstance(s.baseline, str)
                                       else list(s.baseline)),
                "search": json.dumps(jsonable(asdict(s.search))),
                "disturbances": json.dumps([asdict(d) for d in s.disturbances]),
                "truth": json.dumps(s.truth.to_dict()), "simulator": json.dumps(s.sim.to_dict()),
                "events": json.dumps([e.to_dict() for e in self.events]),
                "event_codes": json.dumps(EVENT_CODES),
                "counts": json.dumps({k: self.count(k) for k in EVENT_CODES}),
                "mode": "realtime" if self.realtime else "lockstep",
                "model_options": self.options.to_json()}
        if self.realtime:
            meta["realtime"] = json.dumps(self.realtime)
        meta["baseline_gains"] = json.dumps(list(self.gains0))
        if self.sensor_faults:
            meta["sensor_faults"] = json.dumps([list(f) for f in self.sensor_faults])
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



def cosimulate(scenario: Scenario | str, *, duration: float | None = None, seed: int | None = None,
               realtime: bool = False, progress=None,
               options: ModelOptions | None = None) -> CosimResult:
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
    options : ModelOptions, optional
        Model options of the real system (the virtual test bed) and of the simulator;
        default :class:`ModelOptions`; recorded in the log (``model_options``).

    Returns
    -------
    CosimResult
    """
    sc, T, seed = _resolve(scenario, duration, seed)
    run = _CosimRun(sc, T, seed, ModelOptions() if options is None else options, realtime)
    try:
        for k in range(run.n):
            run.tick(k)
            if progress is not None and (k % 100 == 99 or k == run.n - 1):
                progress(k + 1, run.n)
    finally:
        run.runner.close()
    return run.result()


def _resolve(scenario, duration, seed):
    """The scenario, run length and seed of a :func:`cosimulate` call, checked."""
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(sc, Scenario):
        raise ParameterError("scenario must be a Scenario or a scenario name")
    T = sc.duration if duration is None else duration
    if not (isinstance(T, (int, float)) and 0.1 <= T <= 3600):
        raise ParameterError(f"duration must be in [0.1, 3600] s, got {T!r}")
    seed = sc.seed if seed is None else seed
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError(f"seed must be a non-negative int, got {seed!r}")
    return sc, T, seed


#: the logged columns of :class:`CosimResult` besides the gains
_COLUMNS = ("t", "xref", "xp", "xp_true", "xs", "u", "v", "us", "p1", "p2", "ps", "pt", "event")


class _CosimRun:
    """The state of one :func:`cosimulate` run and its tick, in the named steps of the module
    docstring: proposal, control, monitor, search round, log, advance."""

    def __init__(self, sc: Scenario, T: float, seed: int, options: ModelOptions, realtime: bool):
        spec, sw, se = sc.spec, sc.switch, sc.search
        self.sc, self.seed, self.options, self.dt = sc, seed, options, spec.dt
        dt = spec.dt
        self.n = n = int(round(T / dt))
        self.W = int(round(se.window / dt))
        self.n_lead = int(round(se.lead / dt))
        self.n_rec = int(round(sw.gate.recovery / dt))
        self.n_blend = int(round(sw.blend / dt))
        self.n_gap = max(1, int(round(se.round_gap / dt)))
        self.n_ahead = max(self.W + self.n_rec, int(round(se.horizon / dt)))  # reference ahead
        horizon = n + self.n_lead + self.n_ahead + 2
        self.ref_all = sc.reference.sample(dt * np.arange(horizon))
        self.gains0 = gains0 = sc.gains0
        ss = np.random.SeedSequence(seed)
        tb_seed = int(ss.generate_state(1)[0])
        self.tb = _RealPlant(sc.truth, sensors=SensorModel(), disturbances=sc.disturbances,
                             seed=tb_seed, friction_ramp=sc.friction_ramp, options=options)
        self.bias_t0, self.bias = sc.sensor_bias if sc.sensor_bias is not None else (np.inf, 0.0)
        self.check = SensorJumpCheck(sc.sim, dt, sc.sensor_check)
        self.meas = self.tb.reset(rest_state(sc.truth, float(self.ref_all[0])))
        self.xp_read = self.meas.xp  #: the sensor's reading (before the sensor check)
        self.est = StateEstimator(sc.sim, dt)
        self.est.reset(self.meas)
        self.learner = PlantLearner(sc.sim, dt, sc.learner)
        self.learner.update(self.meas)
        self.ctrl = Controller(spec, gains0)
        self.switch = IntelligentSwitch(gains0, sw, dt=dt, n_window=self.W,
                                        ps_nominal=sc.sim.ps, L=sc.sim.L)
        # shadow simulator under the intelligent controller's best gains
        self.shadow_x = rest_state(sc.sim, float(self.ref_all[0]))
        self.shadow_ctrl = Controller(spec, gains0)
        self.P_sim = sc.sim.to_vector()
        self.O_sim = pk.pack_options(options, None, 0.5)
        self.cache_sim = valve_cache(self.P_sim, dt, self.O_sim)
        self.runner = ProcessRunner() if realtime else LockStepRunner()
        self.clock = TickClock(dt, n) if realtime else None
        names = list(_COLUMNS) + [f"g_{g}" for g in spec.gain_names]
        self.cols = {k: np.zeros(n) for k in names}
        self.handovers: list[Handover] = []
        self.restores: list[Handover] = []
        self.convergence = []
        self.rounds = 0
        self.k_next_round = 0
        self.theta_best = None

    def tick(self, k: int) -> None:
        """One sample: the six steps in order."""
        if self.clock is not None:
            self.clock.wait(k)
        r = float(self.ref_all[k])
        self._proposal(k)
        g, u = self._control(k, r)
        self._watch(k, r)
        if (self.sc.handovers and not self.runner.busy() and self.switch.idle(k)
                and k >= self.k_next_round):
            self._start_round(k, g)
        self._log_sample(k, r, u, g)
        self._advance(k, r, u)
        if self.clock is not None:
            self.clock.done(k)

    def _proposal(self, k):
        """1. A proposal due now: the switch decides on it (a hand-over is recorded)."""
        got = self.runner.poll(k)
        if got == "late":
            self.switch.note_late(k, self.sc.search.method)
        elif got is not None:
            if got.safe and not self.sc.adversary:
                self.theta_best = got.theta.copy()
                self.shadow_ctrl.set_gains(got.theta)
            self.convergence.append((k * self.dt, got.best_fun))
            n_events = len(self.switch.events)
            if self.switch.consider(k, got, self.meas.xp):
                self.handovers.append(self._record(k, got.theta, got.source))
            elif self.switch.events[n_events:] and self.switch.events[-1].kind == "restore":
                self.restores.append(self._record(k, self.switch.target, "recheck"))

    def _record(self, k, theta_new, source) -> Handover:
        """A hand-over or restore decided at sample ``k``, with the true state for the
        after-the-fact checks."""
        return Handover(k=k, theta_old=self.switch.blend_from.copy(),
                        theta_new=np.array(theta_new, dtype=float),
                        true_state=self.tb.true_state, controller_state=self.ctrl.state.copy(),
                        source=source, reverted=False)

    def _control(self, k, r):
        """2. The linear controller under the gains the switch applies now."""
        g = self.switch.gains_at(k)
        self.ctrl.theta = g
        return g, self.ctrl.step(r, self.meas.xp)

    def _watch(self, k, r):
        """3. The monitor on this sample; a revert marks the last hand-over."""
        m = self.meas
        reason = self.switch.monitor(k, r - m.xp, m.xp, m.p1, m.p2,
                                     abs(self.ctrl.raw) >= self.sc.spec.u_max, ps=self.est.ps,
                                     r=r)
        if reason is not None and self.handovers:
            self.handovers[-1] = replace(self.handovers[-1], reverted=True)

    def _start_round(self, k, g):
        """4. A search round from a snapshot of the measured state, on the learned
        simulator and its draws."""
        sc = self.sc
        sl = slice(k, k + self.n_lead + self.n_ahead)
        learned = self.learner.params()
        PP = param_matrix([learned, *self.learner.draws(), *sc.draws])
        self.switch.model_version = self.learner.version
        m = sl.stop - sl.start
        req = SearchRequest(
            round=self.rounds, k_snapshot=k, n_lead=self.n_lead, n_window=self.W,
            n_blend=self.n_blend, n_recovery=self.n_rec, spec=sc.spec, search=sc.search,
            gate=sc.switch.gate, cost=sc.cost, PP=PP, options=self.options, x=self.est.state(),
            c=self.ctrl.state.copy(), theta=g.copy(), theta_best=self.theta_best,
            ref=self.ref_all[sl].copy(), ps=np.full(m, learned.ps), mass=np.full(m, learned.m),
            seed=(self.seed, 7, self.rounds), adversary=sc.adversary,
            version=self.switch.version, theta_safe=self.switch.safe.copy())
        self.runner.submit(req)
        self.rounds += 1
        self.k_next_round = k + self.n_gap

    def _log_sample(self, k, r, u, g):
        """5. The sample's columns."""
        c, m = self.cols, self.meas
        c["t"][k] = k * self.dt
        c["xref"][k] = r
        c["xp"][k] = self.xp_read
        c["xp_true"][k] = self.tb.true_state[0]
        c["xs"][k] = self.shadow_x[0]
        c["u"][k] = u
        c["v"][k] = self.ctrl.raw
        for name in ("us", "p1", "p2", "ps", "pt"):
            c[name][k] = getattr(m, name)
        for i, gname in enumerate(self.sc.spec.gain_names):
            c[f"g_{gname}"][k] = g[i]

    def _advance(self, k, r, u):
        """6. Advance the shadow simulator and the real plant; measure."""
        sc, dt = self.sc, self.dt
        us_ = self.shadow_ctrl.step(r, self.shadow_x[0])
        rs = pk.step_sample(self.shadow_x, us_, self.est.ps, sc.sim.pt, sc.sim.m, 0.0,
                            self.P_sim, self.O_sim, dt, self.cache_sim)
        if rs < 0:  # the shadow never drives anything; restart it from the real state
            self.shadow_x = self.est.state()
            self.shadow_ctrl.reset()
        meas = self.tb.step(u)
        if (k + 1) * dt >= self.bias_t0:
            meas = replace(meas, xp=meas.xp + self.bias)
        self.xp_read = meas.xp
        if self.check.s.enabled:
            meas = replace(meas, xp=self.check.correct(meas.xp, (k + 1) * dt))
        self.meas = meas
        self.est.update(meas)
        self.learner.update(meas)
        if k % 100 == 99:
            self.learner.record((k + 1) * dt)

    def result(self) -> CosimResult:
        """The finished run."""
        n, cols, sw = self.n, self.cols, self.switch
        for k, code in sw.event_at.items():
            if k < n:
                cols["event"][k] = code
        est = np.array(self.learner.history).reshape(-1, 1 + 2 * len(PlantLearner.names))
        return CosimResult(scenario=self.sc, seed=self.seed, columns=cols,
                           events=tuple(sw.events), handovers=tuple(self.handovers),
                           realtime=None if self.clock is None else self.clock.stats(),
                           rounds=self.rounds, convergence=tuple(self.convergence),
                           estimates=est, gains0=tuple(self.gains0), options=self.options,
                           sensor_faults=tuple(self.check.faults),
                           restores=tuple(self.restores))


def _ramp_factor(ramp, t):
    """Multiplier of Fc at times ``t`` for a ``(t0, t1, factor)`` ramp."""
    t0, t1, f = ramp
    return 1.0 + (f - 1.0) * np.clip((np.asarray(t, dtype=float) - t0) / (t1 - t0), 0.0, 1.0)


class _RealPlant(VirtualTestBed):
    """The test bed with, optionally, a Coulomb friction that drifts over time
    (``friction_ramp``): before each sample the true parameter vector's Fc is set from the
    ramp. Everything else is :class:`~hydrolab.plant.testbed.VirtualTestBed`'s."""

    def __init__(self, truth, *, friction_ramp=None, **kw):
        super().__init__(truth, **kw)
        self._ramp = friction_ramp

    def step(self, u):
        if self._ramp is not None:
            self.set_true_value("Fc", self.truth.Fc * float(_ramp_factor(self._ramp, self.t)))
        return super().step(u)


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
           "get_scenario", "offline_tuned", "perturbed", "law", "tuning_problem"]
