"""The teleoperation slave under the intelligent switch of :mod:`hydrolab.control` (docs/model.md
§8.2,
§12.3; issue 6 item 3: "the hydraulic side under the controller and switch").

:class:`SwitchSupervisor` is the ``supervisor(t, rec)`` of
:func:`hydrolab.haptics.teleop.run_lockstep`, called after every tick (``segment`` = one tick:
the monitor must see every sample and a revert must act on the next one, as in
:func:`hydrolab.control.cosim.cosimulate`). After tick ``j`` (``k = j + 1`` ticks done) it does,
in the order of one tick of :func:`~hydrolab.control.cosim.cosimulate`:

1. **monitor** — :meth:`IntelligentSwitch.monitor` on the real sample ``j``: tracking error
   ``x_ref − x_p`` (measured), measured position and chamber pressures (the rig's
   :class:`~hydrolab.plant.testbed.SensorModel` noise and ADC, drawn from the supervisor's own
   random stream), valve saturation of the raw command, the estimated supply pressure. A revert
   is applied to the loop from tick ``k`` over ``revert_blend``;
2. **estimate** — :class:`~hydrolab.control.estimator.StateEstimator` takes the measurement of
   sample ``j`` (``vp``, ``dus`` by filtered differentiation, LuGre ``z`` by the open-loop
   bristle observer);
3. **decide** — a proposal whose hand-over sample is due is passed to
   :meth:`IntelligentSwitch.consider` (freshness, dwell, the gate's verdict, the ISE criterion
   with hysteresis); on a hand-over the gains blend from tick ``k`` over ``blend``;
4. **search** — when no round is pending, the switch is idle and ``round_gap`` has passed, a
   round of :func:`hydrolab.control.search.search_round` starts from the *measured* state
   (estimate at ``t_j``, the slave controller's state) over the master's *predicted*
   reference (below); its proposal is due ``lead`` later.

Gains reach the loop only through the hook's return value, a
:class:`~hydrolab.haptics.teleop.HandOver` carrying the switch's own blend (start gains, target
and length), so the gains the loop applies at every tick are exactly
:meth:`IntelligentSwitch.gains_at` — the bumpless transfer of the law (the integral state holds
its term) keeps ``u`` continuous.

**Reference prediction** [INFERRED]. The switch compares candidates on the reference of the
coming window, which in teleoperation is the operator's future motion — unknown. Default
``prediction="extrapolate"``: the slave reference ``x_ref`` (after deadband, rate limit and
stroke clip) is extrapolated from its least-squares velocity ``v_0`` over the last
``velocity_window`` seconds with an exponentially *decaying* velocity,
``r(t) = r_0 + v_0 τ (1 − e^{−t/τ})``, clipped to the stroke margins. Why: (a) the switch
refuses a proposal whose predicted hand-over position is more than ``state_tol`` (5 mm) from
the measured one; with a held reference every round started while the operator moves at the
slave speeds of these scenarios (≈ 35 mm/s over the 0.2 s lead ≈ 7 mm) would go stale, and the
windows would judge regulation only, where both ISEs are at noise level and the 5 % hysteresis
decides on noise; (b) a hand slows down and stops — it does not keep a constant velocity for
the 1.7 s of lead + window + recovery — so the decay bounds the predicted travel to
``v_0 τ`` (≤ 0.3 m/s · 0.25 s = 75 mm at the rate limit) and the search never tunes for a run
into an end stop that the operator will not make. ``prediction="hold"`` (``τ = 0``, the
zero-order hold) is available for comparison. A wrong prediction costs performance, not
safety: the monitor judges the candidate on the real samples, and reverts.

**Contact.** The simulator of the search rounds includes the environment's contact model
(the same Hunt–Crossley law the slave's plant sees, passed as
``SearchRequest.contact``), so candidates are predicted and gated in contact too; what it
cannot know is the operator's future motion (see the reference prediction above). Rounds can
still be restricted to free space with ``max_contact_force``.

Every decision (switch, revert, commit, reject, stale) is a
:class:`~hydrolab.control.switch.SwitchEvent` in the run's :class:`TeleopResult` (its
``events``, the CSV metadata ``switch_events`` and the JSON ``meta.switch``); the columns
``g_<name>`` hold the gains applied at every tick and ``event`` the event codes.

References
----------
.. [1] L. Sha, "Using simplicity to control complexity", IEEE Software 18(4), 20-28, 2001.
.. [2] D. Seto, B. Krogh, L. Sha, A. Chutinan, "The Simplex architecture for safe online
       control system upgrades", Proc. ACC 1998.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from hydrolab._checks import check_bool, check_real
from hydrolab._json import jsonable
from hydrolab.control.closedloop import param_matrix
from hydrolab.control.costs import CostSettings
from hydrolab.control.estimator import StateEstimator
from hydrolab.control.realtime import LockStepRunner
from hydrolab.control.search import SearchRequest, SearchSettings
from hydrolab.control.switch import EVENT_CODES, IntelligentSwitch, SwitchSettings
from hydrolab.errors import ParameterError
from hydrolab.haptics import teleop
from hydrolab.plant import kernels as pk
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import ServoParams
from hydrolab.plant.testbed import Measurement

__all__ = ["TeleopSwitchSettings", "SwitchSupervisor", "PREDICTIONS", "predict_reference"]

PREDICTIONS = ("extrapolate", "hold")
COL = teleop.COL


@dataclass(frozen=True)
class TeleopSwitchSettings:
    """The intelligent switch over the teleoperation slave [INFERRED unless noted].

    Parameters
    ----------
    switch : SwitchSettings
        Switch and monitor (docs/model.md §8.2 defaults); its ``blend`` is the hand-over blend.
    search : SearchSettings
        Search rounds: optimizer, budget, lead (0.2 s), round gap, window (1 s). Default a
        budget of 48 window simulations per round (half the co-simulation's: a teleoperation
        run is short and the slave's PI has two gains).
    cost : CostSettings
        Window cost of the search (default ISE, Eq. 12).
    sim : ServoParams, optional
        The simulator's parameters (what the switch believes); default the slave's own
        (``ps`` is always the slave's supply pressure).
    draws : tuple of ServoParams
        Extra parameter sets (posterior draws) the gate checks every candidate under.
    prediction : {"extrapolate", "hold"}
        Master reference over the coming window (see the module docstring).
    extrapolation_tau : float
        ``τ`` (s) of the decaying-velocity extrapolation; 0.25.
    velocity_window : float
        Seconds of ``x_ref`` the velocity ``v_0`` is fitted over; 0.05.
    max_contact_force : float, optional
        Start rounds only while the calibrated sensor force is below this (N); default None
        (rounds in contact too, on the free-space simulator).
    adversary : bool
        Replace the optimizer by the adversary of
        :func:`hydrolab.control.search.adversarial_candidate` (destabilising, saturating,
        random proposals claiming zero cost), as the co-simulation's ``adversarial`` scenario.
    """

    switch: SwitchSettings = field(default_factory=SwitchSettings)
    search: SearchSettings = field(default_factory=lambda: SearchSettings(budget=48))
    cost: CostSettings = field(default_factory=CostSettings)
    sim: ServoParams | None = None
    draws: tuple = ()
    prediction: str = "extrapolate"
    extrapolation_tau: float = 0.25
    velocity_window: float = 0.05
    max_contact_force: float | None = None
    adversary: bool = False

    def __post_init__(self):
        if not isinstance(self.switch, SwitchSettings):
            raise ParameterError("TeleopSwitchSettings.switch must be a SwitchSettings")
        if not isinstance(self.search, SearchSettings):
            raise ParameterError("TeleopSwitchSettings.search must be a SearchSettings")
        if not isinstance(self.cost, CostSettings):
            raise ParameterError("TeleopSwitchSettings.cost must be a CostSettings")
        if self.sim is not None and not isinstance(self.sim, ServoParams):
            raise ParameterError("TeleopSwitchSettings.sim must be a ServoParams or None")
        if not all(isinstance(p, ServoParams) for p in self.draws):
            raise ParameterError("TeleopSwitchSettings.draws must be ServoParams")
        if self.prediction not in PREDICTIONS:
            raise ParameterError(f"prediction must be one of {', '.join(PREDICTIONS)}, got "
                                 f"{self.prediction!r}")
        check_real("TeleopSwitchSettings.extrapolation_tau", self.extrapolation_tau, low=0)
        check_real("TeleopSwitchSettings.velocity_window", self.velocity_window, low=2e-3)
        check_real("TeleopSwitchSettings.max_contact_force", self.max_contact_force, low=0,
                   optional=True)
        check_bool("TeleopSwitchSettings.adversary", self.adversary)

    def to_dict(self) -> dict:
        """JSON-able description (parameter sets by their values)."""
        d = {"switch": jsonable(asdict(self.switch)), "search": jsonable(asdict(self.search)),
             "cost": jsonable(asdict(self.cost)), "prediction": self.prediction,
             "extrapolation_tau": self.extrapolation_tau,
             "velocity_window": self.velocity_window,
             "max_contact_force": self.max_contact_force, "adversary": self.adversary,
             "sim": None if self.sim is None else self.sim.to_dict(),
             "draws": [p.to_dict() for p in self.draws]}
        return d



def predict_reference(xref, n: int, *, dt: float, mode: str = "extrapolate", tau: float = 0.25,
                      window: float = 0.05, lo: float = -math.inf,
                      hi: float = math.inf) -> np.ndarray:
    """The master's reference over the next ``n`` samples from its recent samples.

    Parameters
    ----------
    xref : array_like
        Slave reference so far (m); the last sample is ``r_0``, the first of the prediction.
    n : int
        Samples to predict (including ``r_0``).
    dt : float
        Sample period (s).
    mode : {"extrapolate", "hold"}
        ``r(t) = r_0 + v_0 τ (1 − e^{−t/τ})`` with ``v_0`` the least-squares slope over the
        last ``window`` seconds, or ``r(t) = r_0``.
    tau, window : float
        Decay time (s) of the velocity and the fit window (s).
    lo, hi : float
        Clip (m), the stroke less its margins.

    Returns
    -------
    ndarray (n,)
    """
    x = np.asarray(xref, dtype=float)
    r0 = float(x[-1])
    t = dt * np.arange(n)
    m = min(x.size, max(2, int(round(window / dt))))
    if mode == "hold" or tau <= 0 or m < 2:
        out = np.full(n, r0)
    else:
        seg = x[-m:]
        ts = dt * np.arange(m)
        ts = ts - ts.mean()
        v0 = float(np.dot(ts, seg - seg.mean()) / np.dot(ts, ts))
        out = r0 + v0 * tau * (1.0 - np.exp(-t / tau))
    return np.clip(out, lo, hi)


class SwitchSupervisor:
    """The intelligent switch as the supervisor hook of the teleoperation loop.

    Parameters
    ----------
    loop : from :func:`hydrolab.haptics.teleop.prepare`
        The run it supervises (read only, except through the hook's :class:`HandOver`).
    settings : TeleopSwitchSettings
    seed : int or tuple of int
        Root of the search rounds' seeds and of the measurement noise of the supervisor's
        pressure and LVDT readings (a stream of its own: the loop's streams are untouched).

    Attributes
    ----------
    switch : IntelligentSwitch
    requests : list of SearchRequest
        Every round's request (a round is deterministic in its request: it can be re-judged).
    proposals : list of Proposal
        Every proposal judged by the switch (gate verdict in ``reasons``).
    handovers : list of (int, Proposal)
        Tick and proposal of every hand-over.
    gains : ndarray (n, d)
        Gains applied at every tick (read back from the loop).
    books : ndarray (n, d)
        Gains on the switch's books for every tick (:meth:`IntelligentSwitch.gains_at` when
        the tick was decided); equal to ``gains``.
    measured : dict of ndarray
        The supervisor's measured ``p1``, ``p2``, ``us``, ``ps`` (Pa, V) per tick.
    rounds : int
    """

    segment_ticks = 1

    def __init__(self, loop, settings: TeleopSwitchSettings | None = None, *, seed=0):
        st = TeleopSwitchSettings() if settings is None else settings
        if not isinstance(st, TeleopSwitchSettings):
            raise ParameterError("settings must be a TeleopSwitchSettings")
        self.loop, self.s = loop, st
        h = loop.h
        self.h = h
        spec = loop.spec
        if abs(spec.dt - h) > 1e-12:
            raise ParameterError("the controller's dt differs from the loop's tick")
        self.spec = spec
        p = loop.params
        sim = (p if st.sim is None else st.sim).replace(ps=p.ps)
        self.sim = sim
        self.PP = param_matrix([sim, *[d.replace(ps=p.ps) for d in st.draws]])
        se, sw = st.search, st.switch
        self.W = int(round(se.window / h))
        self.n_lead = int(round(se.lead / h))
        self.n_rec = int(round(sw.gate.recovery / h))
        self.n_blend = int(round(sw.blend / h))
        self.n_revert = int(round(sw.revert_blend / h))
        self.n_gap = max(1, int(round(se.round_gap / h)))
        self.switch = IntelligentSwitch(np.array(loop.g, float), sw, dt=h, n_window=self.W,
                                        ps_nominal=p.ps, L=sim.L)
        self.est = StateEstimator(sim, h)
        self.runner = LockStepRunner()
        ss = np.random.SeedSequence(list(seed) if isinstance(seed, tuple) else seed)
        self._seed = tuple(int(v) for v in ss.generate_state(2))
        self.rng = np.random.default_rng(ss.spawn(1)[0])
        self.options = ModelOptions()
        # the environment's contact (the ball, the wall) goes into the search's simulator too
        O = loop.O
        self.contact = pk.unpack_contact(O)
        n = loop.n
        self.gains = np.zeros((n, spec.n_gains))
        self.books = np.zeros((n, spec.n_gains))
        self.books[0] = self.switch.gains_at(0)
        self.measured = {k: np.zeros(n) for k in ("p1", "p2", "us", "ps")}
        self.requests: list[SearchRequest] = []
        self.handovers = []
        self.proposals = []
        self.rounds = 0
        self._k_next = 0
        self._theta_best = None
        self._started = False
        self._revert = False
        tp = loop.tp
        self._lo, self._hi = float(tp[teleop.TP.xmin]), float(tp[teleop.TP.xmax])
        self.sat_umax = spec.u_max
        # the loop's supervisor segment must be one tick
        self.segment = h * self.segment_ticks

    # -- the hook -------------------------------------------------------------------------
    def __call__(self, t: float, rec):
        """``supervisor(t, rec)`` of :func:`~hydrolab.haptics.teleop.run_lockstep`: ``rec``
        holds the ticks done (``k`` rows); returns a :class:`HandOver` or None."""
        k = rec.shape[0]
        j = k - 1
        self._absorb(j, rec[j])
        return self._decide(k, rec)

    def finish(self, rec) -> None:
        """Take the last tick's sample (the loop calls the hook only between segments, not
        after the last one); a revert it triggers is logged, the run being over."""
        j = rec.shape[0] - 1
        if j >= 0:
            self._absorb(j, rec[j])

    def _absorb(self, j, row):
        """Read back the gains of tick ``j``, measure it, monitor, estimate."""
        loop, rig, rng = self.loop, self.loop.rig, self.rng
        self.gains[j] = loop.g
        p1 = float(rig.pressure(row[COL.p1_true], rng))
        p2 = float(rig.pressure(row[COL.p2_true], rng))
        us = float(rig.lvdt(row[COL.us_true], rng))
        ps = float(rig.pressure(loop.params.ps, rng))
        m = self.measured
        m["p1"][j], m["p2"][j], m["us"][j], m["ps"][j] = p1, p2, us, ps
        meas = Measurement(t=j * self.h, xp=float(row[COL.xp]), p1=p1, p2=p2, ps=ps,
                           pt=loop.params.pt, us=us)
        if not self._started:
            self.est.reset(meas)
            self._started = True
        else:
            self.est.update(meas)
        r = float(row[COL.xref])
        reason = self.switch.monitor(j, r - float(row[COL.xp]), meas.xp, p1, p2,
                                     abs(row[COL.v]) >= self.sat_umax, ps=self.est.ps, r=r)
        self._revert = reason is not None

    def _apply(self):
        sw = self.switch
        return teleop.HandOver(gains=sw.target.copy(), blend_ticks=sw.blend_samples,
                               start=sw.blend_from.copy())

    def _decide(self, k, rec):
        sw = self.switch
        out = self._apply() if self._revert else None
        got = self.runner.poll(k)
        if got is not None:
            self.proposals.append(got)
            if got.safe and not self.s.adversary:
                self._theta_best = got.theta.copy()
            if sw.consider(k, got, float(rec[k - 1, COL.xp])):
                self.handovers.append((k, got))
                out = self._apply()
        fmax = self.s.max_contact_force
        in_free = fmax is None or abs(rec[k - 1, COL.Fsensor]) <= fmax
        if (not self.runner.busy() and sw.idle(k) and k >= self._k_next and in_free
                and k + self.n_lead < self.loop.n):
            self._start_round(k, rec)
        self.books[k] = sw.gains_at(k)
        return out

    def _start_round(self, k, rec):
        j = k - 1
        N = self.n_lead + self.W + self.n_rec
        ref = predict_reference(rec[:k, COL.xref], N, dt=self.h, mode=self.s.prediction,
                                tau=self.s.extrapolation_tau, window=self.s.velocity_window,
                                lo=self._lo, hi=self._hi)
        req = SearchRequest(
            round=self.rounds, k_snapshot=j, n_lead=self.n_lead, n_window=self.W,
            n_blend=self.n_blend, n_recovery=self.n_rec, spec=self.spec, search=self.s.search,
            gate=self.s.switch.gate, cost=self.s.cost, PP=self.PP, options=self.options,
            x=self.est.state(), c=self.loop.c.copy(), theta=self.switch.gains_at(k).copy(),
            theta_best=self._theta_best, ref=ref, ps=np.full(N, self.est.ps),
            mass=np.full(N, self.sim.m), seed=(*self._seed, 7, self.rounds),
            adversary=self.s.adversary, version=self.switch.version, contact=self.contact)
        # the proposal is due at k_snapshot + n_lead = the tick the state prediction reaches
        self.requests.append(req)
        self.runner.submit(req)
        self.rounds += 1
        self._k_next = k + self.n_gap

    # -- results --------------------------------------------------------------------------
    def columns(self) -> dict:
        """``g_<name>`` (gains applied per tick) and ``event`` (event codes per tick)."""
        n = self.loop.n
        cols = {f"g_{name}": self.gains[:, i].copy()
                for i, name in enumerate(self.spec.gain_names)}
        ev = np.zeros(n)
        for kk, code in self.switch.event_at.items():
            if 0 <= kk < n:
                ev[kk] = code
        cols["event"] = ev
        return cols

    def counts(self) -> dict:
        return {kind: sum(1 for e in self.switch.events if e.kind == kind)
                for kind in EVENT_CODES}

    def meta(self) -> dict:
        """Provenance of the supervision: settings, rounds, counts, every event."""
        return {"settings": self.s.to_dict(), "baseline": list(map(float, self.loop.settings
                                                                    .gains)),
                "rounds": int(self.rounds), "counts": self.counts(),
                "event_codes": dict(EVENT_CODES),
                "events": [e.to_dict() for e in self.switch.events],
                "final_gains": [float(v) for v in self.switch.gains_at(self.loop.n - 1)]}
