"""The intelligent switch as a run-time-assurance monitor (Simplex; Sha 2001) — docs/model.md §8.2.

The thesis says only that a parameter set with a smaller cost is handed to the real system
"with a smoothed transition" after the ISE of the simulated and the real output are compared,
and that no unstable set reaches the plant because each is tested on the simulator first
(docs/model.md §8.1). Everything below is INFERRED (docs/model.md §8.2, open question Q7), in the
Simplex
pattern: the gains in use are the *trusted baseline*; a candidate is a *complex controller*
that may take over only through a *decision module*, and is watched while it acts.

Hand-over (:meth:`IntelligentSwitch.consider`, at the proposal's hand-over sample):

1. the proposal is *fresh*: the gains have not changed since its snapshot and the measured
   position is within ``state_tol`` of the predicted one;
2. the minimum dwell time since the last switch, revert or restore has passed;
3. the gate (:func:`hydrolab.control.search.search_round`) found nothing against it —
   divergence, saturation share, pressure and stroke limits, baseline recovery, under every
   parameter draw;
4. it is better by the ISE criterion with hysteresis η: ``J_c < (1 − η)·J_b``, both the mean
   over draws of the predicted window ISE from the same state (``criterion="predicted"``,
   default: the model's bias cancels), or, literally as in the thesis,
   ``J_c < (1 − η)·J_real`` with ``J_real`` the realised ISE of the last window
   (``criterion="realised"``);
   — *after the model-gap correction* (``correct=True``, default): the candidate's
   prediction is multiplied by the realised/predicted ISE ratio of earlier hand-overs of the
   same kind of gains (:meth:`IntelligentSwitch.region_ratio`), the baseline's by the
   running ratio of the gains in use (:attr:`IntelligentSwitch.bias`); gains of the kind of
   a reverted hand-over are refused until the learned simulator has changed
   (:attr:`IntelligentSwitch.model_version`): a revert is evidence against that region;
5. then the gains blend from the old to the new over ``blend`` seconds (cosine ramp); the
   integral and derivative states hold their terms, so the transfer is bumpless.

Monitor (:meth:`IntelligentSwitch.monitor`, every sample of the *probation* window that
follows a hand-over): the candidate is reverted to the baseline at once (over
``revert_blend``) when

* a limit is approached on the real system: |e| beyond ``error_factor ×`` the predicted max
  |e| (plus ``error_tol``), the piston within ``monitor_stroke_margin`` of a stop, a
  measured chamber pressure below ``monitor_p_min`` or above ``p_max_factor·ps``, or the valve
  saturated for more than ``sat_share_max`` of the last ``sat_window`` seconds;
* after ``evidence`` seconds, the realised ISE since the hand-over exceeds
  ``ratio × bias ×`` the predicted one plus ``ise_floor`` ("falls well short of the
  prediction"), where ``bias`` is the running realised/predicted ISE ratio of the baseline
  (learnt on windows where the baseline stayed in use), so a model that is uniformly off
  does not trigger it;
* after ``evidence`` seconds, the realised ISE exceeds ``(1 + worse_margin) × bias ×`` the
  baseline's predicted ISE over the same samples plus ``ise_floor``: the candidate is doing
  worse on the real system than the baseline is estimated to have done.

A candidate that survives its probation window is *committed*: it becomes the baseline. If
committed gains later fail (realised ISE far beyond their prediction, or a model that no longer
predicts the loop under them), the switch falls back to the initial baseline, the Simplex
safety controller.
Committed gains are also re-checked in every round (``recheck``): the round predicts the
initial baseline over the decision horizon on the current learned simulator too, and when it is
predicted better than the committed gains by the hysteresis the switch goes back to it (a
``restore``; the gains it leaves are barred until the model changes).
Every hand-over, revert, commit and refusal is logged as a :class:`SwitchEvent`.

References
----------
.. [1] L. Sha, "Using simplicity to control complexity", IEEE Software 18(4), 20-28, 2001.
.. [2] D. Seto, B. Krogh, L. Sha, A. Chutinan, "The Simplex architecture for safe online
       control system upgrades", Proc. ACC 1998.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from hydrolab.control.law import blend_weight_py
from hydrolab.control.search import GateSettings
from hydrolab.errors import ParameterError

#: stale proposals in a row (position off the prediction) that make committed gains fall back
FALLBACK_STALE = 4
#: time span (s) of the reference-jump measure that widens the committed gains' error bound
#: (:meth:`IntelligentSwitch._ref_jump`) [INFERRED: longer than a smoothed step's rise]
JUMP_SPAN = 0.02
EVENT_CODES = {"switch": 1, "revert": 2, "commit": 3, "reject": 4, "stale": 5, "late": 6,
               "restore": 7}


@dataclass(frozen=True)
class SwitchSettings:
    """Settings of the switch and its monitor (times in s) [INFERRED, docs/model.md §8.2 defaults
    where
    it gives them: hysteresis 5 %, dwell 1 s, blend 0.2 s, 20 % saturation].

    Parameters
    ----------
    gate : GateSettings
    criterion : {"predicted", "realised"}
    hysteresis : float
        η of ``J_c < (1 − η) J_ref``.
    dwell : float
        Least time between two decided changes of the gains (switch, revert, restore).
    blend, revert_blend : float
        Blend time of a hand-over and of a revert.
    state_tol : float
        Largest |measured − predicted| position at the hand-over (m).
    evidence : float
        Probation time before the ISE rules of the monitor apply.
    ratio, worse_margin, ise_floor : float
        Monitor's ISE rules (see the module docstring); ``ise_floor`` in m² s.
    error_factor, error_tol : float
        Immediate revert when |e| > ``error_factor · predicted max |e| + error_tol``.
    monitor_stroke_margin, monitor_p_min : float
        Immediate revert near an end stop (m) or below this chamber pressure (Pa).
    sat_window : float
        Window of the saturation-share rule.
    bias_memory : int
        Number of baseline windows in the running bias estimate.
    region_radius : float
        Two gain vectors are "the same kind of gains" when their distance in log-gain space,
        ``max_i |ln((θ_i + s_i)/(θ'_i + s_i))|`` (``s_i`` 1 % of the larger of the two), is
        below this (default 0.25, i.e. within ~28 %).
    fallback_factor : float
        Fall back to the *initial* baseline (the offline-tuned controller, the Simplex safety
        controller) when committed gains that differ from it realise more than this factor
        times their predicted ISE (the running :attr:`IntelligentSwitch.bias`, two windows
        at least), when ``FALLBACK_STALE`` proposals in a row find the real position off
        the model's prediction under them, or at once when the tracking error exceeds
        ``error_factor ×`` the largest |e| predicted or realised in their probation plus
        ``error_tol`` (a bound on error growth: measured, a stick-slip limit cycle of 58 mm
        on the mass scenario's ramp under committed gains ran for 3.5 s before the stale
        rule caught it), plus the largest jump of the reference (its departure from its own
        linear trend over ``JUMP_SPAN``) in the last ``evidence`` seconds when the caller
        passes the reference to :meth:`monitor` (a 2 cm reference step moves the error 2 cm
        under any gains: measured on the
        reference-change scenario, gains committed on the quiet ramp fell back at the first
        step, 10.9 mm against a 10.2 mm bound): committed gains can fail later, under a
        disturbance their probation never saw. Logged as a revert; 0 disables the
        fallback. Default 4 [INFERRED].
    correct : bool
        Correct the candidate's predicted ISE for the simulator–plant gap (default ``True``):
        by the realised/predicted ratio of earlier hand-overs of the same kind of gains, else
        by the running ratio of the gains in use; and refuse gains of the kind of a reverted
        hand-over until the learned model has changed (:attr:`IntelligentSwitch.model_version`).
    margin_sigma, default_spread : float
        The hand-over margin accounts for the prediction's uncertainty [INFERRED]: the
        corrected candidate prediction is multiplied by ``exp(margin_sigma · s)``, ``s`` the
        scatter of the log realised/predicted ratios seen so far
        (:attr:`IntelligentSwitch.ratio_spread`; ``default_spread`` until three are known):
        a one-sigma win is asked for, not a win on the point estimate. Defaults 1 and 0.2.
    every_draw : bool
        With the predicted criterion, the candidate must beat the baseline by the hysteresis
        under *every* parameter draw (the learned simulator and its ±2σ draws), not only on
        the mean; default ``True`` [INFERRED].
    recheck : bool
        Re-check committed gains against the initial baseline in every round [INFERRED]:
        both are predicted over the decision horizon on the current learned simulator
        (``Proposal.Jh_safe``, ``Jh_b``); when the initial baseline is predicted better by
        the hysteresis (mean over the draws, ``J_safe < (1 − η) J_committed``), the switch
        goes back to it (a ``restore`` event, blended over ``blend``) and bars gains of the
        kind it leaves until the model changes. Committed gains were chosen on an older
        model: measured on the mass scenario, gains committed before the mass step did worse
        than the offline-tuned controller after it. A tie keeps the committed gains:
        measured on the reference-change scenario (seed 2), restoring on a tie (both
        predicted 1.19e-4 m² s) barred the committed gains and cost the run 0.96x the fixed
        controller's ISE against 0.64x without the re-check. Default ``True``.
    """

    gate: GateSettings = field(default_factory=GateSettings)
    criterion: str = "predicted"
    hysteresis: float = 0.05
    dwell: float = 1.0
    blend: float = 0.2
    revert_blend: float = 0.02
    state_tol: float = 0.005
    evidence: float = 0.5
    ratio: float = 1.5
    worse_margin: float = 0.25
    ise_floor: float = 2e-7
    error_factor: float = 2.0
    error_tol: float = 0.01
    monitor_stroke_margin: float = 0.01
    monitor_p_min: float = -0.05e6
    sat_window: float = 0.1
    bias_memory: int = 4
    region_radius: float = 0.25
    correct: bool = True
    fallback_factor: float = 4.0
    margin_sigma: float = 1.0
    default_spread: float = 0.2
    every_draw: bool = True
    recheck: bool = True

    def __post_init__(self):
        if self.criterion not in ("predicted", "realised"):
            raise ParameterError(f"criterion must be 'predicted' or 'realised', "
                                 f"got {self.criterion!r}")
        for name in ("hysteresis", "dwell", "blend", "revert_blend", "state_tol", "evidence",
                     "ratio", "worse_margin", "ise_floor", "error_factor", "error_tol",
                     "fallback_factor", "margin_sigma", "default_spread",
                     "monitor_stroke_margin", "sat_window"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v < 0:
                raise ParameterError(f"SwitchSettings.{name} must be a number >= 0, got {v!r}")
        if not 0 <= self.hysteresis < 1:
            raise ParameterError("SwitchSettings.hysteresis must lie in [0, 1)")
        if not (isinstance(self.region_radius, (int, float)) and self.region_radius > 0):
            raise ParameterError("SwitchSettings.region_radius must be > 0")
        for name in ("correct", "every_draw", "recheck"):
            if not isinstance(getattr(self, name), bool):
                raise ParameterError(f"SwitchSettings.{name} must be True or False")
        if not (isinstance(self.bias_memory, int) and self.bias_memory >= 1):
            raise ParameterError("SwitchSettings.bias_memory must be an int >= 1")


@dataclass(frozen=True)
class SwitchEvent:
    """One decision of the switch.

    Attributes
    ----------
    t : float
        Time (s).
    kind : {"switch", "revert", "commit", "reject", "stale", "late", "restore"}
    old, new : tuple of float
        Gains before and after (for a refusal: in use, proposed).
    predicted_ise : float
        Predicted window ISE of the candidate (mean over draws; m² s).
    baseline_ise : float
        Predicted window ISE of the baseline over the same window.
    realised_ise : float
        Realised ISE (since the hand-over for revert/commit; last window otherwise).
    reason : str
    source : str
        Who proposed the candidate (method or adversary kind).
    """

    t: float
    kind: str
    old: tuple
    new: tuple
    predicted_ise: float
    baseline_ise: float
    realised_ise: float
    reason: str
    source: str = ""

    def to_dict(self) -> dict:
        def f(x):
            return float(x) if math.isfinite(x) else None

        return {"t": round(self.t, 6), "kind": self.kind, "old": [float(v) for v in self.old],
                "new": [float(v) for v in self.new], "predicted_ise": f(self.predicted_ise),
                "baseline_ise": f(self.baseline_ise), "realised_ise": f(self.realised_ise),
                "reason": self.reason, "source": self.source}

    @classmethod
    def from_dict(cls, d) -> SwitchEvent:
        def g(x):
            return float("inf") if x is None else float(x)

        return cls(t=d["t"], kind=d["kind"], old=tuple(d["old"]), new=tuple(d["new"]),
                   predicted_ise=g(d["predicted_ise"]), baseline_ise=g(d["baseline_ise"]),
                   realised_ise=g(d["realised_ise"]), reason=d["reason"],
                   source=d.get("source", ""))


@dataclass(eq=False)
class Probation:
    """The hand-over being watched by :meth:`IntelligentSwitch.monitor`.

    Attributes
    ----------
    k0 : int
        Sample of the hand-over.
    prop : Proposal
        The proposal handed over (:class:`hydrolab.control.search.Proposal`).
    old : ndarray
        Gains applied just before the hand-over.
    trusted : ndarray
        The baseline a revert returns to.
    cum_c, cum_b : ndarray
        Predicted cumulative ISE of the candidate and of the baseline over the probation
        (the window): the monitor's references. Their length is the probation's.
    max_e : float
        Predicted max |e| of the candidate over the probation (worst draw).
    e2 : float
        Sum of the squared real errors since the hand-over (m²).
    emax : float
        Largest |e| since the hand-over (m).
    """

    k0: int
    prop: object
    old: np.ndarray
    trusted: np.ndarray
    cum_c: np.ndarray
    cum_b: np.ndarray
    max_e: float
    e2: float = 0.0
    emax: float = 0.0


@dataclass(frozen=True, eq=False)
class Region:
    """The realised/predicted ISE ratio of one ended hand-over: evidence on gains of its kind.

    Attributes
    ----------
    theta : ndarray
        The gains handed over.
    ratio : float
        Realised over predicted window ISE (a revert's at least 2).
    kind : {"revert", "commit", "restore"}
    version : int
        :attr:`IntelligentSwitch.model_version` when it ended.
    t : float
        When it ended (s).
    """

    theta: np.ndarray
    ratio: float
    kind: str
    version: int
    t: float


@dataclass(eq=False)
class _Track:
    """A baseline window being followed to learn the model bias (predicted cumulative ISE
    ``cum`` from sample ``k0``; ``e2`` the realised squared errors summed so far)."""

    k0: int
    cum: np.ndarray
    e2: float = 0.0


class IntelligentSwitch:
    """Gains in use, hand-over decisions, blending, probation monitor and the event log.

    Parameters
    ----------
    baseline : array_like
        The initial trusted gains (the linear controller of the real system).
    settings : SwitchSettings
    dt : float
        Sample period (s).
    n_window : int
        Probation length in samples (the candidate window).
    ps_nominal : float
        Supply pressure for the monitor's upper pressure limit (Pa); updated by the caller.
    L : float
        Stroke (m).
    """

    def __init__(self, baseline, settings: SwitchSettings, *, dt: float, n_window: int,
                 ps_nominal: float, L: float = 1.0):
        self.s = settings
        self.dt = float(dt)
        self.W = int(n_window)
        self.ps = float(ps_nominal)
        self.L = float(L)
        self.trusted = np.array(baseline, dtype=float)
        self.safe = self.trusted.copy()  #: the initial baseline, the fallback
        self._stale_run = 0
        self._commit_emax = 0.0  #: largest |e| predicted or realised in the probation
        self._from = self.trusted.copy()
        self._to = self.trusted.copy()
        self._k_blend = -(10**9)
        self._n_blend = 0
        self.version = 0
        self.k_last_change = -(10**9)
        self.probation: Probation | None = None
        self.events: list[SwitchEvent] = []
        self.event_at: dict[int, int] = {}
        self.bias_log = deque(maxlen=settings.bias_memory)
        self._tracks: list[_Track] = []
        self._e2 = deque(maxlen=self.W)
        self._sat = deque(maxlen=max(1, int(round(settings.sat_window / dt))))
        #: reference jumps (see :meth:`_ref_jump`) over the last ``evidence`` seconds
        self._dr = deque(maxlen=max(1, int(round(settings.evidence / dt))))
        self._n_jump = max(1, int(round(JUMP_SPAN / dt)))
        self._r = deque(maxlen=2 * self._n_jump + 1)
        self.handovers = []  #: (k, proposal) of every hand-over
        #: version of the learned simulator (the caller sets it); penalties of reverted gains
        #: last until it changes
        self.model_version = 0
        #: realised/predicted ISE ratio of every ended hand-over
        self.regions: list[Region] = []

    # -- gains -----------------------------------------------------------------------------
    def gains_at(self, k: int) -> np.ndarray:
        """Gains applied at sample ``k`` (blending after a change)."""
        j = k - self._k_blend
        if 0 <= j < self._n_blend:
            s = blend_weight_py(j, self._n_blend)
            return self._from + (self._to - self._from) * s
        return self._to

    @property
    def target(self) -> np.ndarray:
        """The gains being blended to (or in use)."""
        return self._to

    @property
    def blend_from(self) -> np.ndarray:
        """The gains the last change blends from (the gains applied just before it)."""
        return self._from

    @property
    def blend_samples(self) -> int:
        """Length of the last change's blend (samples)."""
        return self._n_blend

    @property
    def bias(self) -> float:
        """Running realised/predicted ISE ratio of the baseline (geometric mean; 1 if none)."""
        if not self.bias_log:
            return 1.0
        return float(math.exp(np.mean(np.log(self.bias_log))))

    def idle(self, k: int) -> bool:
        """No blend and no probation in progress: a snapshot now is stationary."""
        return self.probation is None and k - self._k_blend >= self._n_blend

    def _change(self, k, new, n_blend):
        """Blend to ``new`` from sample ``k``; the minimum dwell time runs from here."""
        self._from = self.gains_at(k)
        self._to = np.array(new, dtype=float)
        self._k_blend = k
        self._n_blend = int(n_blend)
        self.version += 1
        self.k_last_change = k
        self._tracks.clear()

    def _log(self, k, kind, old, new, pj, bj, rj, reason, source=""):
        self.events.append(SwitchEvent(k * self.dt, kind, tuple(map(float, old)),
                                       tuple(map(float, new)), float(pj), float(bj), float(rj),
                                       reason, source))
        self.event_at[k] = EVENT_CODES[kind]

    @property
    def realised_window_ise(self) -> float:
        """Realised ISE of the last window (m² s)."""
        return self.dt * float(sum(self._e2))

    def note_late(self, k: int, source: str = "") -> None:
        """Log that the search round due at sample ``k`` missed its deadline."""
        g = self.gains_at(k)
        self._log(k, "late", g, g, np.inf, np.inf, self.realised_window_ise,
                  "search round missed its deadline", source)

    # -- hand-over ---------------------------------------------------------------------------
    def consider(self, k: int, prop, xp_measured: float) -> bool:
        """Decide on a proposal at its hand-over sample ``k``; returns ``True`` on hand-over."""
        s = self.s
        pj, bj = float(np.mean(prop.J_c)), float(np.mean(prop.J_b))
        rj = self.realised_window_ise
        cur = self.gains_at(k)

        def refuse(kind, reason, track=True):
            self._log(k, kind, cur, prop.theta, pj, bj, rj, reason, prop.source)
            if track:
                self._track_baseline(k, prop)
            return False

        if prop.version != self.version or self.probation is not None:
            return refuse("stale", "the gains changed since the snapshot", track=False)
        dx = abs(xp_measured - prop.x_handover[0])
        self._stale_run = self._stale_run + 1 if dx > s.state_tol else 0
        if dx > s.state_tol:
            return refuse("stale", f"measured position {dx * 1e3:.2f} mm from the predicted "
                          "one", track=False)
        if (k - self.k_last_change) * self.dt < s.dwell:
            return refuse("reject", "minimum dwell time", track=False)
        if self._restore_due(prop):
            self._restore(k, prop, cur, rj)
            return False
        ref_j = bj if s.criterion == "predicted" else (rj if len(self._e2) == self.W else bj)
        why = self._refusal(prop, pj, ref_j)
        if why is None and s.criterion == "predicted":
            why = self._horizon_refusal(prop)
        if why is not None:
            return refuse("reject", why)
        old = cur.copy()
        self._change(k, prop.theta, round(s.blend / self.dt))
        msg = f"predicted ISE {pj:.3g} < {(1 - s.hysteresis):g} x {ref_j:.3g}"
        self.probation = Probation(k0=k, prop=prop, old=old, trusted=self.trusted.copy(),
                                   cum_c=prop.cum_c, cum_b=prop.cum_b,
                                   max_e=float(prop.max_e_c))
        self._log(k, "switch", old, prop.theta, pj, bj, rj, msg, prop.source)
        self.handovers.append((k, prop))
        return True

    def _corrections(self, theta):
        """``(corr_c, corr_b, spread)``: the model-gap correction of a candidate's and of the
        baseline's predicted ISE and the uncertainty margin (``correct``)."""
        s = self.s
        if not s.correct:
            return 1.0, 1.0, 1.0
        corr_b = self.bias if s.criterion == "predicted" else 1.0
        return (self.region_ratio(theta), corr_b,
                math.exp(s.margin_sigma * self.ratio_spread))

    def _refusal(self, prop, pj, ref_j) -> str | None:
        """Why a fresh proposal is refused after the dwell time (items 3-4 of the module
        docstring, in order), or ``None``: the gate's reasons, a reverted region, the ISE
        criterion after the model-gap correction and its uncertainty margin, every draw (the
        decision horizon is :meth:`_horizon_refusal`)."""
        s = self.s
        if prop.reasons:
            return "gate: " + "; ".join(prop.reasons[:3])
        if s.correct:
            failed = self._failed_region(prop.theta)
            if failed is not None:
                return (f"gains of the kind reverted at t={failed:.3g} s; the model has not "
                        "changed since")
        corr_c, corr_b, spread = self._corrections(prop.theta)
        eta = 1.0 - s.hysteresis
        if not pj * corr_c * spread < eta * ref_j * corr_b:
            return (f"not better by {100 * s.hysteresis:g} % after the model-gap correction "
                    f"and its uncertainty ({pj:.3g} x {corr_c:.3g} x {spread:.3g} vs "
                    f"{ref_j:.3g} x {corr_b:.3g})")
        if s.criterion != "predicted":
            return None
        if s.every_draw and prop.J_c.size > 1:
            rat = np.asarray(prop.J_c, dtype=float) / np.maximum(prop.J_b, 1e-30)
            if not np.all(rat < eta):
                return (f"not better by {100 * s.hysteresis:g} % under every parameter draw "
                        f"(worst candidate/baseline {np.max(rat):.3g})")
        return None

    def _horizon_ratio(self, prop, Jh) -> np.ndarray:
        """Corrected candidate/baseline ratios of the predicted ISE over the decision horizon
        under every draw (``Jh`` the candidate's)."""
        corr_c, corr_b, spread = self._corrections(prop.theta)
        return np.asarray(Jh, dtype=float) * corr_c * spread / (
            np.maximum(prop.Jh_b, 1e-30) * corr_b)

    def _horizon_refusal(self, prop) -> str | None:
        """Why the candidate, kept, is refused over the decision horizon, or ``None``."""
        Jh_c = np.asarray(getattr(prop, "Jh_c", ()), dtype=float)
        if Jh_c.size:
            rat = self._horizon_ratio(prop, Jh_c)
            if not np.all(rat < 1.0 - self.s.hysteresis):
                return (f"not better by {100 * self.s.hysteresis:g} % over the decision "
                        f"horizon under every draw after the correction (worst "
                        f"candidate/baseline {np.max(rat):.3g})")
        return None

    def _restore_due(self, prop) -> bool:
        """Committed gains are in use and the initial baseline is predicted better than them by
        the hysteresis over the decision horizon on the current model (``recheck``)."""
        jh_s = np.asarray(getattr(prop, "Jh_safe", ()), dtype=float)
        if not (self.s.recheck and jh_s.size and not np.array_equal(self.trusted, self.safe)):
            return False
        a, b = float(np.mean(jh_s)), float(np.mean(prop.Jh_b))
        return math.isfinite(a) and a < (1.0 - self.s.hysteresis) * b

    def _restore(self, k, prop, cur, rj):
        """Back to the initial baseline (see ``recheck``)."""
        a, b = float(np.mean(prop.Jh_safe)), float(np.mean(prop.Jh_b))
        self.regions.append(Region(self.trusted.copy(), max(self.bias, 1.0), "restore",
                                   self.model_version, k * self.dt))
        self._change(k, self.safe, round(self.s.blend / self.dt))
        self._log(k, "restore", cur, self.safe, a, b, rj,
                  f"the initial baseline is predicted better on the learned simulator over "
                  f"the decision horizon ({a:.3g} vs {b:.3g} for the committed gains)",
                  "recheck")
        self.trusted = self.safe.copy()
        self.bias_log.clear()
        self._stale_run = 0

    def _distance(self, a, b) -> float:
        a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
        sc = 0.01 * np.maximum(np.abs(a), np.abs(b)) + 1e-12
        return float(np.max(np.abs(np.log((np.abs(a) + sc) / (np.abs(b) + sc)))
                            + (np.sign(a) != np.sign(b)) * 10.0))

    def _failed_region(self, theta):
        """Time of a revert of the same kind of gains under the current model, or None."""
        for g in self.regions:
            if g.kind in ("revert", "restore") and g.version == self.model_version and \
                    self._distance(g.theta, theta) < self.s.region_radius:
                return g.t
        return None

    def region_ratio(self, theta) -> float:
        """Realised/predicted ISE ratio expected for ``theta``: the geometric mean over the
        ended hand-overs of the same kind under the current model, else the running ratio of
        the gains in use (:attr:`bias`). Ratios are floored at 1/2: a lucky window is weaker
        evidence than an unlucky one."""
        r = [g.ratio for g in self.regions
             if g.version == self.model_version
             and self._distance(g.theta, theta) < self.s.region_radius]
        if not r:
            return self.bias
        return float(math.exp(np.mean(np.log(np.maximum(r, 0.5)))))

    @property
    def ratio_spread(self) -> float:
        """Scatter (standard deviation of the log) of the realised/predicted window-ISE
        ratios seen so far — baseline windows and ended hand-overs under the current model —
        or ``default_spread`` with fewer than three of them: how far one window's prediction
        can be off after the bias correction."""
        r = [g.ratio for g in self.regions if g.version == self.model_version]
        r += list(self.bias_log)
        if len(r) < 3:
            return self.s.default_spread
        return float(np.std(np.log(np.maximum(r, 1e-12)), ddof=1))

    def _track_baseline(self, k, prop):
        """Remember the baseline's predicted window to learn the model bias."""
        self._tracks.append(_Track(k, prop.cum_b))

    def _fallback(self, k, e=0.0):
        """Fall back to :attr:`safe` when committed gains (not the initial baseline) do far
        worse than the model predicts for them, or the model can no longer predict the loop
        under them (see ``fallback_factor``)."""
        s = self.s
        if (s.fallback_factor <= 0 or np.array_equal(self.trusted, self.safe)
                or (k - self.k_last_change) * self.dt < s.dwell):
            return None
        b = self.bias
        # a jump of the reference moves the error at once under any gains: the bound is
        # raised by the largest reference jump of the last ``evidence`` seconds
        lim_e = s.error_factor * self._commit_emax + s.error_tol + (max(self._dr) if self._dr
                                                                    else 0.0)
        if abs(e) > lim_e:
            why = (f"tracking error {abs(e) * 1e3:.1f} mm beyond the committed gains' bound "
                   f"{lim_e * 1e3:.1f} mm ({s.error_factor:g} x the largest of their probation)")
        elif len(self.bias_log) >= 2 and b > s.fallback_factor:
            why = (f"committed gains realise {b:.3g} x their predicted ISE "
                   f"(limit {s.fallback_factor:g})")
        elif self._stale_run >= FALLBACK_STALE:
            why = (f"{self._stale_run} proposals in a row found the real position off the "
                   "model's prediction under the committed gains")
        else:
            return None
        rj = self.realised_window_ise
        cur = self.gains_at(k)
        self.regions.append(Region(self.trusted.copy(), max(b, 2.0), "revert",
                                   self.model_version, k * self.dt))
        self._change(k + 1, self.safe, round(s.revert_blend / self.dt))
        self._log(k, "revert", cur, self.safe, np.nan, np.nan, rj,
                  why + "; back to the initial baseline", "fallback")
        self.trusted = self.safe.copy()
        self.bias_log.clear()
        self._stale_run = 0
        return why

    # -- monitor -----------------------------------------------------------------------------
    def monitor(self, k: int, e: float, xp: float, p1: float, p2: float, saturated: bool,
                ps: float | None = None, r: float | None = None) -> str | None:
        """Feed one real sample (before the command of sample ``k`` acts); may revert.

        ``r`` (optional) is the reference of the sample: its jumps widen the committed gains'
        error bound (see ``fallback_factor``).

        The named steps: learn the baseline's bias (:meth:`_learn_bias`), then, with no
        hand-over on probation, the committed gains' fallback (:meth:`_fallback`); else the
        probation's revert rules (:meth:`_probation_reason`), a revert (:meth:`_revert`) or,
        at the end of the window, the commit (:meth:`_commit`).

        Returns the revert reason, or ``None``.
        """
        e2 = e * e
        self._e2.append(e2)
        self._sat.append(1.0 if saturated else 0.0)
        if r is not None:
            self._r.append(float(r))
            self._dr.append(self._ref_jump())
        if ps is not None:
            self.ps = float(ps)
        self._learn_bias(k, e2)
        pr = self.probation
        if pr is None:
            return self._fallback(k, e)
        j = k - pr.k0
        pr.e2 += e2
        pr.emax = max(pr.emax, abs(e))
        realised = self.dt * pr.e2
        jj = min(j, pr.cum_c.size - 1)
        reason = self._probation_reason(j, jj, e, xp, p1, p2, realised)
        if reason is not None:
            self._revert(k, jj, realised, reason)
            return reason
        if j >= pr.cum_c.size - 1:
            self._commit(k, realised)
        return None

    def _ref_jump(self) -> float:
        """How far the reference departs from its own linear trend: the second difference
        ``|r_k − 2 r_(k−n) + r_(k−2n)|`` over ``n`` samples of :data:`JUMP_SPAN` (zero on a
        ramp, ~1e-4 m on the 0.5 Hz sine, the step size on a step, smoothed or not)."""
        if len(self._r) < self._r.maxlen:
            return 0.0
        n = self._n_jump
        return abs(self._r[-1] - 2.0 * self._r[-1 - n] + self._r[0])

    def _learn_bias(self, k, e2):
        """Learn the bias of the baseline's predictions on windows where it stayed in use."""
        for tr in list(self._tracks):
            j = k - tr.k0
            if 0 <= j < tr.cum.size:
                tr.e2 += e2
            if j == tr.cum.size - 1:
                pred = tr.cum[-1]
                if pred > self.s.ise_floor:
                    self.bias_log.append(max(self.dt * tr.e2, 1e-12) / pred)
                self._tracks.remove(tr)

    def _probation_reason(self, j, jj, e, xp, p1, p2, realised) -> str | None:
        """Why the candidate on probation (``j`` samples in; ``jj`` its predicted sample)
        is reverted now: a limit approached on the real system, or, after ``evidence``
        seconds, a realised ISE beyond the prediction or the baseline's estimate
        (module docstring); ``None`` to keep it."""
        s, pr = self.s, self.probation
        lim_e = s.error_factor * pr.max_e + s.error_tol
        if abs(e) > lim_e:
            return (f"tracking error {abs(e) * 1e3:.1f} mm beyond the limit "
                    f"{lim_e * 1e3:.1f} mm")
        if xp < s.monitor_stroke_margin or xp > self.L - s.monitor_stroke_margin:
            return f"piston at {xp:.4g} m, within {s.monitor_stroke_margin:g} m of a stop"
        if min(p1, p2) < s.monitor_p_min or max(p1, p2) > s.gate.limits.p_max_factor * self.ps:
            return f"chamber pressure out of range ({p1 / 1e6:.3g}, {p2 / 1e6:.3g} MPa)"
        if len(self._sat) == self._sat.maxlen and np.mean(self._sat) > \
                s.gate.limits.sat_share_max and j >= self._sat.maxlen:
            return (f"valve saturated {100 * np.mean(self._sat):.0f} % of the last "
                    f"{s.sat_window:g} s")
        if j * self.dt < s.evidence:
            return None
        b = self.bias
        if realised > s.ratio * b * pr.cum_c[jj] + s.ise_floor:
            return (f"realised ISE {realised:.3g} > {s.ratio:g} x bias {b:.3g} x "
                    f"predicted {pr.cum_c[jj]:.3g}")
        if realised > (1.0 + s.worse_margin) * b * pr.cum_b[jj] + s.ise_floor:
            return (f"realised ISE {realised:.3g} worse than the baseline's estimate "
                    f"{b * pr.cum_b[jj]:.3g}")
        return None

    def _revert(self, k, jj, realised, reason):
        """Back to the probation's trusted baseline over ``revert_blend``; the region of the
        reverted gains is penalised (:class:`Region`)."""
        s, pr = self.s, self.probation
        prop = pr.prop
        pred = max(float(pr.cum_c[jj]), s.ise_floor)
        self.regions.append(Region(prop.theta.copy(), max(realised / pred, 2.0), "revert",
                                   self.model_version, k * self.dt))
        cur = self.gains_at(k)
        self._change(k + 1, pr.trusted, round(s.revert_blend / self.dt))
        self.probation = None
        self._log(k, "revert", cur, pr.trusted, float(np.mean(prop.J_c)),
                  float(np.mean(prop.J_b)), realised, reason, prop.source)

    def _commit(self, k, realised):
        """The candidate passed its probation window: it becomes the baseline."""
        pr = self.probation
        prop = pr.prop
        self.regions.append(Region(prop.theta.copy(), max(realised, 1e-12) / max(
            float(prop.cum_c[-1]), self.s.ise_floor), "commit", self.model_version,
            k * self.dt))
        self.trusted = prop.theta.copy()
        self._commit_emax = max(pr.max_e, pr.emax)
        self.probation = None
        self.bias_log.clear()  # the bias belongs to the old baseline
        self._log(k, "commit", pr.old, prop.theta, float(np.mean(prop.J_c)),
                  float(np.mean(prop.J_b)), realised,
                  f"probation passed (realised {realised:.3g}, predicted "
                  f"{prop.cum_c[-1]:.3g})", prop.source)
