"""One search round of the intelligent controller and the safety gate (docs/model.md §8.2 steps
2-3).

A round starts from a *snapshot* of the real system taken at sample ``k_s`` — the estimated
plant state, the controller state, the gains in use — and proposes a hand-over at
``k_h = k_s + n_lead``: it predicts the state at ``k_h`` by simulating the gains in use over the
lead (under every parameter draw), searches on the simulator for better gains over the window
``[k_h, k_h + W)`` (BF-PSO by default, a small budget), picks among the swarm's best personal
bests the one that does best by the gate's window and decision-horizon criteria
(``SearchSettings.pick``), and runs the gate on it:
predicted limits, divergence and recovery of the baseline, under every draw. The result is a
:class:`Proposal`. The same function runs inline (lock-step mode) or in a worker process (real
time), so both modes make the same decisions from the same snapshot.

An *adversary* can replace the search (``adversary=True``): it proposes destabilising,
saturating or random gains and claims a zero cost, to show that the gate, not the optimizer's
word, decides (docs/model.md §11, §7.1 stability claim).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hydrolab._checks import check_bool, check_choice, check_int, check_real
from hydrolab.control import law, loop
from hydrolab.control.boxes import (
    GAIN_MARGIN,
    MARGINAL,
    operating_point,
    sampled_plant,
    spectral_radii,
    spectral_radius,
)
from hydrolab.control.closedloop import SUBSTEP_FACTOR, SwarmEvaluator
from hydrolab.control.controllers import ControllerSpec
from hydrolab.control.costs import CostSettings
from hydrolab.control.limits import SafetyLimits
from hydrolab.control.reference import Reference
from hydrolab.errors import ParameterError
from hydrolab.optim import minimize
from hydrolab.plant import kernels as pk
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.packs import SP
from hydrolab.plant.params import ServoParams

ADVERSARY_KINDS = ("destabilising", "saturating", "random")
#: The gate's stability check also linearises the simulator with this much more mass
#: [INFERRED: the mass scenario adds 13 %; a candidate must keep its margins under a load it
#: has not seen yet]
MASS_MARGIN = 1.15


@dataclass(frozen=True)
class GateSettings:
    """The safety gate before a hand-over (Simplex decision module; Sha 2001) [INFERRED].

    Parameters
    ----------
    limits : SafetyLimits
        Predicted-window limits (divergence, saturation share, pressure, stroke).
    diverge_factor, diverge_tol : float
        The candidate "diverges" if its max |e| over the window's second half exceeds
        ``diverge_factor · max(baseline's, diverge_tol)`` (m).
    recovery : float
        Length (s) of the recovery check: the baseline simulated from where the candidate's
        window ends. Default 0.5 s.
    recovery_factor, recovery_tol : float
        Recovery passes if the baseline keeps the limits and its max |e| over the recovery's
        second half is at most ``recovery_factor · baseline's own late max |e| + recovery_tol``.
    admissible : tuple of (low, high), optional
        A hard box on the gains checked before simulating; default none (the simulation
        judges every candidate).
    probe_step : float
        Excitation probe (m, default 5 mm; 0 disables): the candidate and the baseline are
        also simulated with the predicted reference offset by this step, and the candidate
        must pass the same limit and divergence checks there. A window in which the plant
        rests (a still operator, a flat reference) excites nothing, so without the probe a
        destabilising candidate can look harmless; the probe is a simulation only, never
        applied to the real plant. [INFERRED, added after a teleoperation run at rest let a
        destabilising candidate through to the ISE comparison]
    """

    limits: SafetyLimits = field(default_factory=SafetyLimits)
    diverge_factor: float = 3.0
    diverge_tol: float = 0.002
    recovery: float = 0.5
    recovery_factor: float = 2.0
    recovery_tol: float = 0.005
    admissible: tuple | None = None
    probe_step: float = 0.005

    def __post_init__(self):
        for name in ("diverge_factor", "diverge_tol", "recovery", "recovery_factor",
                     "recovery_tol", "probe_step"):
            check_real(f"GateSettings.{name}", getattr(self, name), low=0)


@dataclass(frozen=True)
class SearchSettings:
    """Budget and schedule of the search rounds.

    Parameters
    ----------
    method : {"bfpso", "pso", "bfo"}
        Optimizer; default BF-PSO.
    budget : int
        Window simulations per round (default 96).
    lead : float
        Time (s) between snapshot and proposed hand-over: the round's deadline (default 0.2).
    round_gap : float
        Least time (s) between the starts of two rounds (default 0.25).
    window : float
        Candidate window (s), default 1 s (docs/model.md §8.2 suggests 2 s; 1 s reacts faster).
    warm_start : bool
        Put the gains in use and the last best candidate into the initial population.
    bounds : tuple of (low, high), optional
        Search box; default a box around the gains in use (``refine``), else the
        controller's default box.
    refine : float
        When > 1 and no ``bounds`` are given, search in ``[θ/refine, θ·refine]`` around the
        gains in use (a zero gain: ``[0, its default upper edge / refine]``): the rounds
        refine the offline-tuned controller rather than search the whole space. Default 2.
    stable : bool
        Penalise in the search, and refuse in the gate, candidates whose sampled loop on the
        linearised *simulator* (the learned one; also with ``MASS_MARGIN`` times its mass,
        and with the valve gain scaled by the gain margin both ways) has a larger spectral
        radius than ``max(1, that of the gains in use, that of the initial baseline)``
        (:func:`robust_radius`): a 1 s window hides a slowly growing oscillation, and a
        candidate must not be less robustly stable than the gains it replaces or, when those
        are committed gains with more margin than it, than the offline-tuned controller the
        switch started from and falls back to (Simplex's trusted controller) [INFERRED:
        before, committed gains with more margin raised the bar for every later round;
        measured on the mass scenario, seed 4, 9.75-11.25 s, personal bests 0.75-0.89x the
        committed gains over the decision horizon (on the learned simulator and on the
        hidden truth alike) were all penalised as less robust than the committed gains,
        though not less robust than the offline-tuned PID]. P/PI/PD/PID only; default
        ``True``.
    options : tuple of (name, value)
        Method options for :func:`hydrolab.optim.minimize` (default: the library's; the
        on-line rounds keep BF-PSO's default population S = 24, unlike :func:`tune`).
    horizon : float
        Decision horizon (s; 0 disables) [INFERRED]: the gate also predicts the ISE of the
        candidate and of the gains in use from the hand-over over this long, under every
        draw (``Proposal.Jh_c``, ``Jh_b``), and the switch hands over only when the candidate
        wins there too. Committed gains stay in use long after the 1 s window they were
        chosen on: measured on the mass scenario's ramp, gains that won a quiet 1 s window
        between two reversals lost at the next reversal (the next 1 s ISE 1.5x the fixed
        controller's). Default 4 s: the ramp's period, two periods of the 0.5 Hz sine.
    pick : int
        Horizon-aware final pick [INFERRED] (1 disables: the window's best is handed to the
        gate, as before): the candidate handed to the gate is chosen among the ``pick`` best
        distinct personal bests of the swarm (by window cost; only those that beat the gains
        in use on the window) by the gate's own criteria — the larger of the window ratio
        (nominal draw) and the worst-draw ratio of the predicted ISE over the decision
        horizon (:func:`horizon_ise`, the function the gate's horizon uses), the least
        wins. The search optimises the 1 s window, so between two reversals of the
        reference it proposes low gains that lose at the next reversal and the gate refuses
        them (measured on the mass scenario, seed 5, 7-9 s: window best 0.17-0.25x, horizon
        1.0-1.7x on the learned simulator and on the hidden truth, while personal bests of
        the same swarm were 0.67-0.77x over the horizon on both). Default 4: their horizon
        runs (4 x the draws x the 4 s horizon) cost about half of the round's 96 window
        simulations; the winner's horizon runs are reused by the gate.
    """

    method: str = "bfpso"
    budget: int = 96
    lead: float = 0.2
    round_gap: float = 0.25
    window: float = 1.0
    warm_start: bool = True
    bounds: tuple | None = None
    options: tuple = ()
    refine: float = 2.0
    stable: bool = True
    horizon: float = 4.0
    pick: int = 4

    def __post_init__(self):
        check_choice("SearchSettings.method", self.method, ("bfpso", "pso", "bfo"))
        check_int("SearchSettings.budget", self.budget, minimum=2)
        check_int("SearchSettings.pick", self.pick, minimum=1)
        for name in ("lead", "round_gap", "horizon"):
            check_real(f"SearchSettings.{name}", getattr(self, name), low=0)
        check_real("SearchSettings.window", self.window, low=0.01, low_open=True)
        check_real("SearchSettings.refine", self.refine, low=0, low_open=True)
        check_bool("SearchSettings.stable", self.stable)


@dataclass
class SearchRequest:
    """Everything a round needs (picklable: it crosses to the worker process in real time)."""

    round: int
    k_snapshot: int
    n_lead: int
    n_window: int
    n_blend: int
    n_recovery: int
    spec: ControllerSpec
    search: SearchSettings
    gate: GateSettings
    cost: CostSettings
    PP: np.ndarray
    options: ModelOptions
    x: np.ndarray
    c: np.ndarray
    theta: np.ndarray
    theta_best: np.ndarray | None
    ref: np.ndarray
    ps: np.ndarray
    mass: np.ndarray
    seed: tuple
    adversary: bool = False
    version: int = 0
    #: Hunt–Crossley contact (x_c, k, n, lam) the simulator includes (e.g. the teleoperated
    #: slave squeezing the test ball); None: free space.
    contact: tuple | None = None
    #: the switch's initial baseline (the offline-tuned controller); when it differs from
    #: ``theta`` the round also predicts it over the decision horizon (``Proposal.Jh_safe``)
    theta_safe: np.ndarray | None = None


@dataclass
class Proposal:
    """A candidate with the gate's predictions, ready for the switch's decision at ``k_handover``.

    Attributes
    ----------
    theta, theta_base : ndarray
        Candidate and the gains in use at the snapshot.
    source : str
        ``"bfpso"``/``"pso"``/``"bfo"`` or ``"adversary:<kind>"``.
    claimed_cost : float
        What the proposer says the candidate costs (the adversary lies: 0).
    J_c, J_b : ndarray (nd,)
        Predicted window ISE of candidate and baseline under each parameter draw.
    reasons : tuple of str
        Why the gate refuses it (empty: the gate passes it).
    x_handover : ndarray (7,)
        Predicted plant state at the hand-over (nominal draw).
    cum_c, cum_b : ndarray (W,)
        Predicted cumulative ISE after each window sample, candidate and baseline (nominal).
    xs_c : ndarray (W,)
        Predicted position under the candidate (nominal).
    max_e_c : float
        Predicted max |e| of the candidate over the window (worst draw).
    nfev : int
        Window simulations of the search.
    Jh_c, Jh_b : ndarray (nd,)
        Predicted ISE of candidate and baseline over the decision horizon
        (``SearchSettings.horizon``) under each draw; empty when disabled, when the
        reference known ahead is shorter than the window, or when the gate refused (``Jh_b``
        is still given when ``Jh_safe`` is).
    Jh_safe : ndarray (nd,)
        The same for the switch's initial baseline (``SearchRequest.theta_safe``, blended to
        from the gains in use); empty when it is the gains in use or the horizon is off.
    """

    round: int
    k_snapshot: int
    k_handover: int
    version: int
    theta: np.ndarray
    theta_base: np.ndarray
    source: str
    claimed_cost: float
    J_c: np.ndarray
    J_b: np.ndarray
    reasons: tuple
    x_handover: np.ndarray
    cum_c: np.ndarray
    cum_b: np.ndarray
    xs_c: np.ndarray
    max_e_c: float
    nfev: int
    best_fun: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Jh_c: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Jh_b: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Jh_safe: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def safe(self) -> bool:
        """``True`` if the gate found nothing against the candidate."""
        return not self.reasons


def _record(req, theta, theta_from, n_blend, P, x0, c0, ref, ps, mass, n):
    """Recorded run of one gain vector: (xrec (n+1, 7), c_end, metrics)."""
    O = pk.pack_options(req.options, req.contact, SUBSTEP_FACTOR)
    h = req.spec.dt
    met = np.zeros(loop.NMET)
    xrec = np.zeros((n + 1, 7))
    urec = np.zeros(n)
    c_end = np.zeros(law.N_STATE)
    w = req.cost.pack(ref, n)
    loop.run_window(theta, loop.controller_pack(req.spec, theta_from, theta, n_blend, c0),
                    loop.window_pack(x0, n, 0, w), loop.signals(ref, ps, mass, np.zeros(n)),
                    pk.plant_pack(P, O, h), met, c_end, xrec, urec)
    return xrec, c_end, met


def _recovery_violations(limits, mc, mb, ps, L):
    """Limits broken by the baseline's recovery from the candidate's end state.

    Saturation and pressure limits are judged against the baseline's own predicted window:
    the recovery is not asked to be safer than the baseline itself is predicted to be (a
    baseline the model thinks marginal would otherwise veto every candidate). The stroke
    margin and numerical divergence are absolute.
    """
    if mc[loop.M_RSTATUS] != 0:
        return ["the simulation diverged numerically"]
    out = []
    if mc[loop.M_RSAT] > max(limits.sat_share_max, mb[loop.M_SAT]):
        out.append(f"valve saturated {100 * mc[loop.M_RSAT]:.0f} % of the time")
    if mc[loop.M_RXMIN] < limits.stroke_margin or mc[loop.M_RXMAX] > L - limits.stroke_margin:
        out.append(f"piston within {limits.stroke_margin:g} m of an end stop")
    if mc[loop.M_RPMIN] < min(limits.p_min, mb[loop.M_PMIN]):
        out.append(f"chamber pressure {mc[loop.M_RPMIN] / 1e6:.3g} MPa below "
                   f"{min(limits.p_min, mb[loop.M_PMIN]) / 1e6:.3g} MPa")
    if mc[loop.M_RPMAX] > max(limits.p_max_factor * ps, mb[loop.M_PMAX]):
        out.append(f"chamber pressure {mc[loop.M_RPMAX] / 1e6:.3g} MPa above "
                   f"{max(limits.p_max_factor * ps, mb[loop.M_PMAX]) / 1e6:.3g} MPa")
    return out


def adversarial_candidate(rng, spec: ControllerSpec, bounds, kind: str) -> np.ndarray:
    """A deliberately bad candidate of ``kind`` in ``ADVERSARY_KINDS``.

    ``destabilising``: the loop gain with a reversed sign (positive feedback: the piston runs
    away to a stop) or, every other draw, a negative derivative gain (negative damping);
    ``saturating``: a loop gain 2-5 times the top of the box with the other gains at their
    top (a saturated limit cycle); ``random``: uniform over the box widened by its width on
    each side, negative values included.
    """
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    if kind == "destabilising":
        th = rng.uniform(lo, hi)
        if th.size > 1 and rng.random() < 0.5:
            th[-1] = -hi[-1] * rng.uniform(1.0, 3.0)
        else:
            th[0] = -hi[0] * rng.uniform(0.1, 1.0)
        return th
    if kind == "saturating":
        th = hi.copy()
        th[0] = hi[0] * rng.uniform(2.0, 5.0)
        return th
    if kind == "random":
        wdt = hi - lo
        return rng.uniform(lo - wdt, hi + wdt)
    raise ParameterError(f"unknown adversary kind {kind!r}")


def _gate_checks(req, cand, theta, P, xh, ch, ref, ps, mass, contact, tag):
    """The gate's checks of candidate ``cand`` against the baseline ``theta`` for one
    parameter draw and one environment: limits, growing error, baseline recovery and the
    excitation probe. Returns ``(reasons, J_candidate, J_baseline, max |e| of the candidate)``."""
    spec, gate = req.spec, req.gate
    W, R = req.n_window, req.n_recovery
    L_stroke = float(P[SP.L])
    ev = SwarmEvaluator(spec, ref[:W + R], n=W, params=P, x0=xh, c0=ch, theta_from=theta,
                        n_blend=req.n_blend, theta_recovery=theta, n_recovery=R,
                        ps=ps[:W + R], mass=mass[:W + R], options=req.options, cost=req.cost,
                        contact=contact)
    met = ev.metrics(np.array([cand, theta]))[:, 0]
    mc, mb = met[0], met[1]
    reasons = []
    ps_min = float(ps[:W + R].min())
    v = gate.limits.violations(mc, ps_min, L_stroke)
    reasons += [tag + r for r in v]
    if not v:
        lim = gate.diverge_factor * max(mb[loop.M_MAXE_LATE], gate.diverge_tol)
        if mc[loop.M_MAXE_LATE] > lim:
            reasons.append(tag + f"tracking error growing: late max |e| "
                           f"{mc[loop.M_MAXE_LATE]:.3g} m > {lim:.3g} m")
        if R > 0:
            rv = _recovery_violations(gate.limits, mc, mb, ps_min, L_stroke)
            rlim = gate.recovery_factor * mb[loop.M_MAXE_LATE] + gate.recovery_tol
            if rv:
                reasons += [tag + "baseline recovery: " + r for r in rv]
            elif mc[loop.M_RMAXE_LATE] > rlim:
                reasons.append(tag + f"baseline does not recover from the candidate's end "
                               f"state (late max |e| {mc[loop.M_RMAXE_LATE]:.3g} m > "
                               f"{rlim:.3g} m)")
        if gate.probe_step > 0:
            # excitation probe: the same checks with the reference offset by a step
            evp = SwarmEvaluator(spec, ref[:W] + gate.probe_step, n=W, params=P, x0=xh, c0=ch,
                                 theta_from=theta, n_blend=req.n_blend, ps=ps[:W],
                                 mass=mass[:W], options=req.options, cost=req.cost,
                                 contact=contact)
            pm = evp.metrics(np.array([cand, theta]))[:, 0]
            pc, pb = pm[0], pm[1]
            pv = gate.limits.violations(pc, ps_min, L_stroke)
            reasons += [tag + "probe: " + r for r in pv]
            plim = gate.diverge_factor * max(pb[loop.M_MAXE_LATE], gate.diverge_tol)
            if not pv and pc[loop.M_MAXE_LATE] > plim:
                reasons.append(tag + f"probe: tracking error growing after a "
                               f"{1e3 * gate.probe_step:g} mm step: late max |e| "
                               f"{pc[loop.M_MAXE_LATE]:.3g} m > {plim:.3g} m")
    return reasons, mc[loop.M_ISE], mb[loop.M_ISE], mc[loop.M_MAXE]


def _round_box(search, spec, theta):
    """The search box of a round (see :class:`SearchSettings`)."""
    if search.bounds is not None:
        return search.bounds
    if search.refine <= 1.0:
        return spec.default_bounds
    out = []
    for v, (_, hi) in zip(theta, spec.default_bounds, strict=True):
        if v > 0:
            out.append((v / search.refine, v * search.refine))
        else:
            out.append((0.0, hi / search.refine))
    return tuple(out)


def _linearised(req, spec, ref):
    """ZOH linearisations of the request's nominal simulator at the window's operating point
    (mean reference speed and position, :func:`hydrolab.control.boxes.operating_point`):
    with its mass and with the mass ``MASS_MARGIN`` times higher (a load the window has not
    seen)."""
    P = ServoParams.from_vector(req.PP[0]).replace(ps=float(req.ps[0]), m=float(req.mass[0]))
    v0 = float(np.mean(np.abs(np.diff(ref)))) / spec.dt if ref.size > 1 else 0.0
    r = Reference("step", size=0.0, offset=float(np.clip(np.mean(ref), 0.03, 0.97)))
    out = []
    for p in (P, P.replace(m=P.m * MASS_MARGIN)):
        x0, u0 = operating_point(p, r, v0=v0)
        out.append(sampled_plant(p, spec.dt, x0, u0))
    return out


def robust_radius(lin, spec, theta) -> float:
    """Largest spectral radius of the sampled loop of ``theta`` over the linearisations
    ``lin`` and the gain margin :data:`hydrolab.control.boxes.GAIN_MARGIN` both ways."""
    return max(spectral_radius(Ad, Bd, spec, theta, GAIN_MARGIN) for Ad, Bd in lin)


def robust_radii(lin, spec, X) -> np.ndarray:
    """:func:`robust_radius` of every row of ``X`` (batched eigenvalues)."""
    return np.max([spectral_radii(Ad, Bd, spec, X, GAIN_MARGIN) for Ad, Bd in lin], axis=0)


class _RobustPenalty:
    """Candidates less robustly stable than ``max(1, the gains in use)`` (see
    :func:`robust_radius`) cost ``1 + 100 (ρ − ρ_max) + J`` in the search."""

    def __init__(self, ev, lin, spec, rho_max):
        self.ev, self.lin, self.spec, self.rho_max = ev, lin, spec, rho_max

    def metrics(self, X):
        return self.ev.metrics(X)

    def __call__(self, X):
        J = self.ev(X)
        r = robust_radii(self.lin, self.spec, X)
        bad = r > self.rho_max
        return np.where(bad, 1.0 + 100.0 * (r - self.rho_max)
                        + np.where(np.isfinite(J), J, 0.0), J)


def horizon_ise(req, rows, theta, XH, CH, ref, ps, mass) -> np.ndarray | None:
    """Predicted ISE over the decision horizon (``SearchSettings.horizon``) of every gain
    vector of ``rows`` (blended to from the gains in use ``theta``) from the predicted
    hand-over states ``XH``, ``CH`` under every draw: an array (draws, rows), or ``None``
    when the horizon is off or no longer than the window (the reference known ahead is
    shorter). The gate's horizon (:func:`_horizon`) and the search's final pick
    (:func:`_pick`) both judge by it."""
    spec, nd, W = req.spec, req.PP.shape[0], req.n_window
    Hn = min(int(round(req.search.horizon / spec.dt)), ref.size)
    if Hn <= W:
        return None
    rows = np.atleast_2d(np.asarray(rows, dtype=float))
    J = np.full((nd, rows.shape[0]), np.inf)
    for j in range(nd):
        evh = SwarmEvaluator(spec, ref[:Hn], n=Hn, params=req.PP[j], x0=XH[j], c0=CH[j],
                             theta_from=theta, n_blend=req.n_blend, ps=ps[:Hn],
                             mass=mass[:Hn], options=req.options, cost=req.cost,
                             contact=req.contact)
        J[j] = evh.metrics(rows)[:, 0, loop.M_ISE]
    return J


def _safe_row(req, theta):
    """The initial baseline when it differs from the gains in use, else ``None``."""
    safe = req.theta_safe
    if safe is None or np.array_equal(safe, theta):
        return None
    return np.asarray(safe, dtype=float)


def _horizon(req, cand, theta, passed, XH, CH, ref, ps, mass, known=None):
    """Predicted ISE over the decision horizon (:func:`horizon_ise`) under every draw of the
    candidate (when the gate ``passed`` it), of the gains in use and of the initial baseline
    ``req.theta_safe`` (when it differs from them): ``(Jh_c, Jh_b, Jh_safe)``, empty arrays
    for what is not predicted. ``known``: those three columns already predicted by the
    final pick (:func:`_pick`), reused."""
    safe = _safe_row(req, theta)
    empty = np.zeros(0)
    if not passed and safe is None:
        return empty, empty, empty
    if known is not None:
        jc, jb, js = known
        return (jc.copy() if passed else empty, jb.copy(),
                empty if safe is None else js.copy())
    rows = ([cand] if passed else []) + [theta] + ([] if safe is None else [safe])
    J = horizon_ise(req, rows, theta, XH, CH, ref, ps, mass)
    if J is None:
        return empty, empty, empty
    i = 0
    Jh_c = empty
    if passed:
        Jh_c, i = J[:, 0].copy(), 1
    Jh_b = J[:, i].copy()
    Jh_safe = empty if safe is None else J[:, i + 1].copy()
    return Jh_c, Jh_b, Jh_safe


def _personal_bests(res, k):
    """The ``k`` best distinct personal bests of a search (the lowest cost each population
    member reached, from the run's history; finite costs only), best first:
    ``(X (m, d), J (m,))``."""
    h = res.history
    best = {}
    for x, j, m in zip(h.X, h.J, h.member, strict=True):
        if np.isfinite(j) and (m not in best or j < best[m][1]):
            best[int(m)] = (x, float(j))
    pts = sorted(best.values(), key=lambda t: t[1])
    X, J = [], []
    for x, j in pts:
        if not any(np.array_equal(x, y) for y in X):
            X.append(np.array(x, dtype=float))
            J.append(j)
        if len(X) == k:
            break
    d = h.X.shape[1] if h.X.ndim == 2 else 0
    return np.array(X).reshape(-1, d), np.array(J)


def _pick(req, res, ev, theta, XH, CH, ref, ps, mass):
    """The search's final pick (``SearchSettings.pick``, INFERRED): among the best distinct
    personal bests that beat the gains in use on the window, the one with the least
    ``max(window ratio, worst-draw horizon ratio)`` — the gate's two ISE criteria, before the
    switch's model-gap correction, which scales every candidate alike. Returns
    ``(candidate, its window cost, (Jh_c, Jh_b, Jh_safe) or None)``; the window's best when
    there is nothing to choose (one eligible candidate, horizon off or shorter than the
    window)."""
    only = (res.x.copy(), float(res.fun), None)
    if req.search.pick <= 1:
        return only
    X, Jw = _personal_bests(res, req.search.pick)
    jb = float(ev(theta[None, :])[0])
    ok = Jw < jb
    if np.count_nonzero(ok) < 2:
        return only
    X, Jw = X[ok], Jw[ok]
    safe = _safe_row(req, theta)
    rows = np.vstack([X, theta] + ([] if safe is None else [safe]))
    H = horizon_ise(req, rows, theta, XH, CH, ref, ps, mass)
    if H is None:
        return only
    m = X.shape[0]
    hz = np.max(H[:, :m] / np.maximum(H[:, m:m + 1], 1e-30), axis=0)
    hz = np.where(np.isfinite(hz), hz, np.inf)
    score = np.maximum(Jw / max(jb, 1e-30), hz)
    js = np.zeros(0) if safe is None else H[:, m + 1]
    i = int(np.argmin(score))
    return X[i].copy(), float(Jw[i]), (H[:, i], H[:, m], js)


def _lead(req, theta):
    """Step 1 of a round: the predicted plant and controller states at the hand-over under
    every draw, the gains in use run over the lead from the snapshot: ``(XH, CH)``."""
    nd, L = req.PP.shape[0], req.n_lead
    XH = np.empty((nd, 7))
    CH = np.empty((nd, law.N_STATE))
    for j in range(nd):
        if L > 0:
            xr, ce, _ = _record(req, theta, theta, 0, req.PP[j], req.x, req.c, req.ref[:L],
                                req.ps[:L], req.mass[:L], L)
            XH[j] = xr[L] if np.all(np.isfinite(xr[L])) else req.x
            CH[j] = ce
        else:
            XH[j] = req.x
            CH[j] = req.c
    return XH, CH


def _stability(req, spec, theta, ref):
    """The linearisations of the stability check and the largest robust spectral radius a
    candidate may have (:class:`SearchSettings` ``stable``): that of the gains in use or of
    the initial baseline ``req.theta_safe``, whichever is larger, and at least
    ``1 + MARGINAL``; or ``(None, None)``."""
    if req.search.stable and spec.kind in ("p", "pi", "pd", "pid") and req.contact is None:
        lin = _linearised(req, spec, ref)
        rho = robust_radius(lin, spec, theta)
        if req.theta_safe is not None:
            rho = max(rho, robust_radius(lin, spec, np.asarray(req.theta_safe, dtype=float)))
        return lin, max(1.0 + MARGINAL, rho)
    return None, None


def _propose(req, rng, theta, bounds, lin, rho_max, XH, CH, ref, ps, mass):
    """Step 2: search the window on the nominal simulator (or ask the adversary), then the
    final pick (:func:`_pick`). Returns ``((candidate, claimed cost, its horizon
    predictions or None), source, nfev, best-cost history)``."""
    spec, W = req.spec, req.n_window
    if req.adversary:
        kind = ADVERSARY_KINDS[req.round % len(ADVERSARY_KINDS)]
        cand = adversarial_candidate(rng, spec, bounds, kind)
        return (cand, 0.0, None), f"adversary:{kind}", 0, np.zeros(0)
    ev = SwarmEvaluator(spec, ref[:W], n=W, params=req.PP[0], x0=XH[0], c0=CH[0],
                        theta_from=theta, n_blend=req.n_blend, ps=ps[:W], mass=mass[:W],
                        options=req.options, cost=req.cost, limits=req.gate.limits,
                        contact=req.contact)
    if lin is not None:
        ev = _RobustPenalty(ev, lin, spec, rho_max)
    x0 = None
    if req.search.warm_start:
        lo, hi = [b[0] for b in bounds], [b[1] for b in bounds]
        pts = [np.clip(theta, lo, hi)]
        if req.theta_best is not None:
            pts.append(np.clip(req.theta_best, lo, hi))
        x0 = np.array(pts)
    res = minimize(ev, bounds, req.search.method, max_evals=req.search.budget, seed=rng,
                   x0=x0, **dict(req.search.options))
    return (_pick(req, res, ev, theta, XH, CH, ref, ps, mass), req.search.method, res.nfev,
            np.asarray(res.history.best_fun, dtype=float))


def _static_reasons(req, spec, cand, lin, rho_max):
    """The gate's checks that need no simulation: the admissible box and the robust
    stability of the linearised simulator."""
    reasons = []
    gate = req.gate
    if gate.admissible is not None:
        lo = np.array([b[0] for b in gate.admissible])
        hi = np.array([b[1] for b in gate.admissible])
        if np.any(cand < lo) or np.any(cand > hi):
            reasons.append("gains outside the admissible box")
    if lin is not None:
        rho = robust_radius(lin, spec, cand)
        if rho > rho_max:
            reasons.append(f"less robustly stable than the gains in use on the linearised "
                           f"simulator (gain margin {GAIN_MARGIN:g}, mass x{MASS_MARGIN:g}): "
                           f"spectral radius {rho:.5f} > {rho_max:.5f}")
    return reasons


def _gate_draws(req, cand, theta, XH, CH, ref, ps, mass):
    """Step 3: the gate's simulated checks under every draw and environment (the request's
    contact and, when there is one, free space too: an operator may pull the slave off the
    ball at any moment, so a gain set that is good only while the slider rests against the
    ball must not pass). Returns ``(reasons, J_c, J_b, max |e| of the candidate)``."""
    nd = req.PP.shape[0]
    reasons = []
    J_c = np.full(nd, np.inf)
    J_b = np.full(nd, np.inf)
    max_e_c = 0.0
    envs = [(req.contact, "")]
    if req.contact is not None:
        envs.append((None, "free space: "))
    for j in range(nd):
        for e, (contact, etag) in enumerate(envs):
            tag = ("" if nd == 1 else f"draw {j}: ") + etag
            r_, jc, jb, me = _gate_checks(req, cand, theta, req.PP[j], XH[j], CH[j], ref, ps,
                                          mass, contact, tag)
            reasons += r_
            max_e_c = max(max_e_c, me)
            if e == 0:
                J_c[j], J_b[j] = jc, jb
        if not np.isfinite(J_c[j]):
            J_c[j] = np.inf
    return reasons, J_c, J_b, max_e_c


def _nominal_traces(req, cand, theta, xh, ch, ref, ps, mass, n):
    """Step 5: the nominal draw's predicted ``n`` samples (the window) for the
    monitor: cumulative ISE of the candidate and of the baseline, and the candidate's
    position ``(cum_c, cum_b, xs_c)``."""
    h = req.spec.dt
    xc, _, _ = _record(req, cand, theta, req.n_blend, req.PP[0], xh, ch, ref[:n], ps[:n],
                       mass[:n], n)
    xb, _, _ = _record(req, theta, theta, 0, req.PP[0], xh, ch, ref[:n], ps[:n], mass[:n], n)
    ec = np.nan_to_num(ref[:n] - xc[:n, 0], nan=1.0)
    eb = np.nan_to_num(ref[:n] - xb[:n, 0], nan=1.0)
    return h * np.cumsum(ec * ec), h * np.cumsum(eb * eb), xc[:n, 0].copy()


def search_round(req: SearchRequest) -> Proposal:
    """Run one round: lead prediction, search (or adversary), gate, decision horizon and the
    monitor's nominal traces (the named steps ``_lead`` ... ``_nominal_traces``).
    Deterministic in ``req.seed``.

    References
    ----------
    .. [1] L. Sha, "Using simplicity to control complexity", IEEE Software 18(4), 2001.
    .. [2] W. M. Korani, H. T. Dorrah, H. M. Emara, Proc. GECCO 2008.
    """
    rng = np.random.default_rng(np.random.SeedSequence(list(req.seed)))
    spec, L = req.spec, req.n_lead
    theta = np.asarray(req.theta, dtype=float)
    XH, CH = _lead(req, theta)  # 1. where will the plant be at the hand-over? (every draw)
    ref, ps, mass = req.ref[L:], req.ps[L:], req.mass[L:]
    bounds = _round_box(req.search, spec, theta)
    lin, rho_max = _stability(req, spec, theta, ref)
    # 2. search on the simulator (nominal draw) — or the adversary — and the final pick
    (cand, claimed, known), source, nfev, best_fun = _propose(req, rng, theta, bounds, lin,
                                                              rho_max, XH, CH, ref, ps, mass)
    # 3. the gate, under every draw, with the recovery check
    reasons = _static_reasons(req, spec, cand, lin, rho_max)
    r_, J_c, J_b, max_e_c = _gate_draws(req, cand, theta, XH, CH, ref, ps, mass)
    reasons += r_
    # 4. the decision horizon: candidate, baseline and the initial baseline, every draw
    Jh_c, Jh_b, Jh_safe = _horizon(req, cand, theta, not reasons, XH, CH, ref, ps, mass,
                                   known)
    # 5. nominal predicted trajectories for the monitor (the window)
    W = req.n_window
    cum_c, cum_b, xs_c = _nominal_traces(req, cand, theta, XH[0], CH[0], ref, ps, mass, W)
    return Proposal(round=req.round, k_snapshot=req.k_snapshot, k_handover=req.k_snapshot + L,
                    version=req.version, theta=cand, theta_base=theta.copy(), source=source,
                    claimed_cost=claimed, J_c=J_c, J_b=J_b, reasons=tuple(reasons),
                    x_handover=XH[0].copy(), cum_c=cum_c[:W].copy(), cum_b=cum_b[:W].copy(),
                    xs_c=xs_c[:W].copy(), max_e_c=max_e_c, nfev=nfev, best_fun=best_fun,
                    Jh_c=Jh_c, Jh_b=Jh_b, Jh_safe=Jh_safe)
