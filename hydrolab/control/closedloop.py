"""Closed-loop simulation of a controller on the plant model: one trajectory or a swarm.

:func:`closed_loop` records one closed-loop trajectory (:class:`LoopResult`);
:class:`SwarmEvaluator` is the batch cost ``cost(X) -> (n,)`` of :func:`hydrolab.optim.minimize`
over a window — every row of ``X`` a gain vector, evaluated under one or several plant
parameter sets in one parallel kernel call (:func:`hydrolab.control.loop.eval_batch`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from hydrolab.control import law, loop
from hydrolab.control.controllers import ControllerSpec, Gains
from hydrolab.control.costs import CostSettings
from hydrolab.control.limits import SafetyLimits
from hydrolab.control.reference import Reference
from hydrolab.errors import ParameterError
from hydrolab.plant import kernels as pk
from hydrolab.plant.model import STATE_NAMES
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import PARAM_NAMES, ServoParams

#: RK4 sub-step factor used by the closed-loop kernels (the simulator's default, 0.5).
SUBSTEP_FACTOR = 0.5


def valve_cache(P, h, O) -> np.ndarray:
    """The plant kernels' per-parameter-set cache (:func:`hydrolab.plant.kernels.valve_cache`).

    Accepts both signatures of the plant kernel (``(P, h)`` and the newer ``(P, h, O)``) so
    this layer follows the plant module as it evolves.
    """
    try:
        return pk.valve_cache(P, h, O)
    except TypeError:
        return pk.valve_cache(P, h)


def rest_state(params: ServoParams, xp: float = 0.5, p1_fraction: float = 0.4) -> np.ndarray:
    """A pressurised rest state at ``xp``: ``p1 = p1_fraction·ps``, ``p2 = p1 A1/A2`` (the
    pressure forces balance), valve centred, bristles relaxed [INFERRED: the state of a rig
    holding position after start-up, as in the test bed's named experiments]."""
    p1 = p1_fraction * params.ps
    return np.array([xp, 0.0, p1, p1 * params.A1 / params.A2, 0.0, 0.0, 0.0])


def param_matrix(params) -> np.ndarray:
    """(nd, 32) matrix of one ServoParams, a sequence of them, or a matrix of vectors."""
    if params is None:
        params = ServoParams()
    if isinstance(params, ServoParams):
        return params.to_vector()[None, :]
    if isinstance(params, np.ndarray):
        PP = np.array(params, dtype=float, ndmin=2)
        if PP.ndim != 2 or PP.shape[1] != len(PARAM_NAMES) or not np.all(np.isfinite(PP)):
            raise ParameterError(f"parameter matrix must be finite (nd, {len(PARAM_NAMES)})")
        return np.ascontiguousarray(PP)
    sets = list(params)
    if not sets or not all(isinstance(p, ServoParams) for p in sets):
        raise ParameterError("params must be a ServoParams, a sequence of them or a matrix")
    return np.array([p.to_vector() for p in sets])


def _per_sample(value, n, default, name):
    if value is None:
        return np.full(n, float(default))
    a = np.asarray(value, dtype=float)
    if a.ndim == 0:
        a = np.full(n, float(a))
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be a finite scalar or {n} samples, got shape {a.shape}")
    return np.ascontiguousarray(a)


def _ref_samples(reference, n, dt, t0):
    if isinstance(reference, Reference):
        return reference.sample(t0 + dt * np.arange(n))
    r = np.ascontiguousarray(reference, dtype=float)
    if r.ndim != 1 or r.size < n or not np.all(np.isfinite(r)):
        raise ParameterError(f"reference must be a Reference or >= {n} finite samples")
    return r[:n].copy()


def _theta(spec, g, name):
    if g is None:
        return None
    if isinstance(g, Gains):
        if g.kind != spec.kind:
            raise ParameterError(f"{name}: gains of kind {g.kind!r} for a {spec.kind!r} spec")
        return g.as_array()
    a = np.asarray(g, dtype=float).ravel()
    if a.size != spec.n_gains or not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be {spec.n_gains} finite gains "
                             f"({', '.join(spec.gain_names)})")
    return a


def _c0(c0):
    if c0 is None:
        return law.new_state()
    c = np.array(c0, dtype=float)
    if c.shape != (law.N_STATE,) or not np.all(np.isfinite(c)):
        raise ParameterError(f"controller state must be {law.N_STATE} finite numbers")
    return c


@dataclass(frozen=True)
class LoopResult:
    """One closed-loop trajectory (SI units) and its window metrics.

    Attributes
    ----------
    t, xref : ndarray (n,)
        Time (s) and reference (m).
    xp, vp, p1, p2, us, dus, z : ndarray (n,)
        Plant state at ``t`` (before the command of that sample acts).
    v, u : ndarray (n,)
        Raw controller output and saturated valve command (V).
    e : ndarray (n,)
        Tracking error ``xref − xp`` (m).
    metrics : dict
        The kernel's window metrics (:data:`hydrolab.control.loop.METRIC_NAMES`) of the
        first ``n_window`` samples.
    gains : Gains
    spec : ControllerSpec
    ps, mass : ndarray (n,)
        Supply pressure (Pa) and mass (kg) in force.
    final_state : ndarray (7,)
        State after the last sample.
    """

    t: np.ndarray
    xref: np.ndarray
    xp: np.ndarray
    vp: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    us: np.ndarray
    dus: np.ndarray
    z: np.ndarray
    v: np.ndarray
    u: np.ndarray
    e: np.ndarray
    metrics: dict
    gains: Gains
    spec: ControllerSpec
    ps: np.ndarray
    mass: np.ndarray
    params: ServoParams = field(default_factory=ServoParams)
    final_state: np.ndarray = field(default_factory=lambda: np.zeros(7))

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])

    @property
    def ise(self) -> float:
        """ISE of the window (Eq. 12)."""
        return float(self.metrics["ise"])

    @property
    def success(self) -> bool:
        """``True`` if the simulation did not fail numerically."""
        return self.metrics["status"] == 0

    def summary(self) -> str:
        m = self.metrics
        return (f"LoopResult: {self.spec.kind} [{self.gains}], {self.t.size} samples\n"
                f"  ISE {m['ise']:.4g} m²s, IAE {m['iae']:.4g} m s, max |e| {m['max_e']:.4g} m,"
                f" overshoot {m['overshoot']:.4g} m\n"
                f"  valve saturated {100 * m['sat_share']:.1f} % of the window; xp in "
                f"[{m['xp_min']:.4g}, {m['xp_max']:.4g}] m; p in [{m['p_min'] / 1e6:.3g}, "
                f"{m['p_max'] / 1e6:.3g}] MPa; status {int(m['status'])}")

    def to_log(self, meta=None):
        """The run as an :class:`~hydrolab.io.logs.ExperimentLog` (plus ``xref``, ``vp``)."""
        from hydrolab.io.logs import ExperimentLog

        md = {"hydrolab-log": 1, "mass_kg": float(self.mass[0]),
              "supply_pressure_pa": float(self.ps[0]), "tank_pressure_pa": self.params.pt,
              "sample_rate_hz": 1.0 / self.dt,
              "source": "simulated closed loop (hydrolab.control.closed_loop)",
              "controller": json.dumps(self.spec.to_dict()),
              "gains": json.dumps(self.gains.as_dict())}
        md.update(meta or {})
        return ExperimentLog.from_arrays(
            meta=md, t=self.t, u=self.u, us=self.us, xp=self.xp, p1=self.p1, p2=self.p2,
            ps=self.ps, pt=np.full(self.t.size, self.params.pt), xref=self.xref, vp=self.vp)


# public keyword-only API (every option named and defaulted, used by name in control/)
def closed_loop(  # noqa: PLR0913
        spec: ControllerSpec, gains, reference, *, duration: float | None = None,
        n: int | None = None, params: ServoParams | None = None, x0=None, c0=None, ps=None,
        mass=None, f_ext=None, options: ModelOptions | None = None,
        cost: CostSettings | None = None, gains_from=None, blend: float = 0.0,
        t0: float = 0.0) -> LoopResult:
    """Simulate one closed loop: controller ``spec``/``gains`` on the plant ``params``.

    Parameters
    ----------
    spec : ControllerSpec
    gains : Gains or array_like
    reference : Reference or array_like
        Position reference (m); samples at ``t0 + k·dt`` are taken from a Reference.
    duration, n : float or int
        Length (s) or number of samples (one of them).
    params : ServoParams, optional
        Plant parameters (default Tables 1-2).
    x0 : array_like (7,), optional
        Initial state; default :func:`rest_state` at the first reference value.
    c0 : array_like, optional
        Initial controller state (default fresh).
    ps, mass, f_ext : float or array (n,), optional
        Supply pressure (Pa), moving mass (kg), external force (N) per sample.
    options : ModelOptions, optional
    cost : CostSettings, optional
        Weights of ``metrics["cost"]`` (default ISE).
    gains_from : Gains or array_like, optional
        Gains in use before; the applied gains blend to ``gains`` over ``blend`` seconds.
    t0 : float
        Time of the first sample (s).

    Returns
    -------
    LoopResult
        Never raises on numerical failure: the trajectory is NaN from the failing sample and
        ``metrics["status"]`` is non-zero.
    """
    if not isinstance(spec, ControllerSpec):
        raise ParameterError("spec must be a ControllerSpec")
    params = ServoParams() if params is None else params
    options = ModelOptions() if options is None else options
    cost = CostSettings() if cost is None else cost
    dt = spec.dt
    if (duration is None) == (n is None):
        raise ParameterError("give exactly one of duration and n")
    n = int(round(duration / dt)) if n is None else int(n)
    if n < 2:
        raise ParameterError(f"a closed-loop run needs at least 2 samples, got {n}")
    th = _theta(spec, gains, "gains")
    thf = th if gains_from is None else _theta(spec, gains_from, "gains_from")
    ref = _ref_samples(reference, n, dt, t0)
    x = rest_state(params, float(ref[0])) if x0 is None else np.array(x0, dtype=float)
    if x.shape != (7,) or not np.all(np.isfinite(x)):
        raise ParameterError("x0 must be 7 finite numbers " + str(STATE_NAMES))
    psa = _per_sample(ps, n, params.ps, "ps")
    ma = _per_sample(mass, n, params.m, "mass")
    fa = _per_sample(f_ext, n, 0.0, "f_ext")
    pl = pk.plant_pack(params.to_vector(), pk.pack_options(options, None, SUBSTEP_FACTOR), dt)
    met = np.zeros(loop.NMET)
    xrec = np.zeros((n + 1, 7))
    urec = np.zeros(n)
    c_end = np.zeros(law.N_STATE)
    loop.run_window(th, loop.controller_pack(spec, thf, th, int(round(blend / dt)), _c0(c0)),
                    loop.window_pack(x, n, 0, cost.pack(ref, n, 0.0)),
                    loop.signals(ref, psa, ma, fa), pl, met, c_end, xrec, urec)
    u = np.clip(urec, -spec.u_max, spec.u_max)
    st = xrec[:n]
    cols = {name: st[:, i].copy() for i, name in enumerate(STATE_NAMES)}
    return LoopResult(t=t0 + dt * np.arange(n), xref=ref, v=urec, u=u, e=ref - cols["xp"],
                      metrics=dict(zip(loop.METRIC_NAMES, met.tolist(), strict=True)),
                      gains=Gains(spec.kind, tuple(th)), spec=spec, ps=psa, mass=ma,
                      params=params, final_state=xrec[n].copy(), **cols)


class SwarmEvaluator:
    """Batch cost of a closed-loop window: ``evaluator(X) -> (m,)`` for gain vectors ``X``.

    Every row of ``X`` (m, d) is simulated from the same initial plant and controller state
    over the same reference window, under every parameter set of ``params`` (the simulator's
    values, or posterior draws), in one parallel kernel call; the cost of a row is the mean
    over the parameter sets (``aggregate="mean"``) or the worst (``"max"``). With ``limits``,
    a row whose window breaks them under any parameter set costs ``1 + 10 v + cost``, ``v``
    the size of the worst violation (:meth:`SafetyLimits.violation`): every infeasible row
    ranks behind every feasible one (window costs are far below 1 m² s) and the optimizer
    is steered back towards feasibility [INFERRED].

    Parameters
    ----------
    spec : ControllerSpec
    reference : Reference or array_like
        Reference for ``n + n_recovery`` samples from ``t0``.
    n : int
        Window length in samples.
    params : ServoParams, sequence of ServoParams or (nd, 32) array
    x0 : array_like (7,), optional
        Initial state (default :func:`rest_state` at the first reference value).
    c0 : array_like, optional
        Initial controller state.
    theta_from : array_like (d,), optional
        Gains in use; candidates blend in from them over ``n_blend`` samples (bumpless
        hand-over, docs/model.md §8.2 step 5). Default: no blend.
    theta_recovery : array_like (d,), optional
        Baseline gains simulated for ``n_recovery`` samples after the window.
    ps, mass, f_ext : float or array (n + n_recovery,), optional
        Conditions per sample; default those of the first parameter set.
    options : ModelOptions, optional
    cost : CostSettings, optional
    contact : tuple (x_c, k, n, lam), optional
        Hunt–Crossley contact included in the plant (see ``hydrolab.simulate``).
    limits : SafetyLimits, optional
    t0 : float
        Time of the window start (s; only for the ITAE weight and Reference sampling).
    aggregate : {"mean", "max"}

    Attributes
    ----------
    n_calls, n_evals : int
        Kernel calls and candidate rows evaluated so far.
    """

    # public keyword-only API (every option named and defaulted, used by name in control/)
    def __init__(  # noqa: PLR0913
            self, spec: ControllerSpec, reference, *, n: int, params=None, x0=None, c0=None,
            theta_from=None, n_blend: int = 0, theta_recovery=None, n_recovery: int = 0,
            ps=None, mass=None, f_ext=None, options: ModelOptions | None = None,
            cost: CostSettings | None = None, contact=None, limits: SafetyLimits | None = None,
            t0: float = 0.0, aggregate: str = "mean"):
        if not isinstance(spec, ControllerSpec):
            raise ParameterError("spec must be a ControllerSpec")
        if aggregate not in ("mean", "max"):
            raise ParameterError(f"aggregate must be 'mean' or 'max', got {aggregate!r}")
        n, nrec = int(n), int(n_recovery)
        if n < 2 or nrec < 0 or n_blend < 0:
            raise ParameterError("need n >= 2, n_recovery >= 0 and n_blend >= 0")
        self.spec, self.n, self.n_recovery, self.n_blend = spec, n, nrec, int(n_blend)
        self.PP = param_matrix(params)
        p0 = ServoParams.from_vector(self.PP[0])
        self.params0 = p0
        ntot = n + nrec
        self.ref = _ref_samples(reference, ntot, spec.dt, t0)
        self.x0 = (rest_state(p0, float(self.ref[0])) if x0 is None
                   else np.ascontiguousarray(x0, dtype=float))
        if self.x0.shape != (7,) or not np.all(np.isfinite(self.x0)):
            raise ParameterError("x0 must be 7 finite numbers")
        self.c0 = _c0(c0)
        d = spec.n_gains
        self.theta_from = np.zeros(d) if theta_from is None else _theta(spec, theta_from,
                                                                         "theta_from")
        if theta_from is None:
            self.n_blend = 0
        self.theta_recovery = (np.zeros(d) if theta_recovery is None
                               else _theta(spec, theta_recovery, "theta_recovery"))
        if theta_recovery is None:
            self.n_recovery = nrec = 0
        self.ps = _per_sample(ps, ntot, p0.ps, "ps")
        self.mass = _per_sample(mass, ntot, p0.m, "mass")
        self.f_ext = _per_sample(f_ext, ntot, 0.0, "f_ext")
        self.O = pk.pack_options(ModelOptions() if options is None else options, contact,
                                 SUBSTEP_FACTOR)
        #: the plant packs, one row per parameter set (:func:`hydrolab.plant.kernels.plant_pack`)
        self.plants = np.array([pk.plant_pack(P, self.O, spec.dt) for P in self.PP])
        self.cost_settings = CostSettings() if cost is None else cost
        self.w = self.cost_settings.pack(self.ref, n, t0)
        self.ctrl = loop.controller_pack(spec, self.theta_from, self.theta_recovery,
                                         self.n_blend, self.c0)
        self.win = loop.window_pack(self.x0, n, self.n_recovery, self.w)
        self.sig = loop.signals(self.ref, self.ps, self.mass, self.f_ext)
        self.limits = limits
        self.aggregate = aggregate
        self.n_calls = 0
        self.n_evals = 0

    @property
    def n_draws(self) -> int:
        """Number of parameter sets each candidate is simulated under."""
        return self.PP.shape[0]

    def metrics(self, X) -> np.ndarray:
        """Kernel metrics (m, nd, NMET) of the rows of ``X`` (see :mod:`hydrolab.control.loop`)."""
        X = np.ascontiguousarray(np.atleast_2d(X), dtype=float)
        if X.ndim != 2 or X.shape[1] != self.spec.n_gains:
            raise ParameterError(f"candidates must have shape (m, {self.spec.n_gains}), "
                                 f"got {X.shape}")
        out = np.zeros((X.shape[0], self.n_draws, loop.NMET))
        if X.shape[0]:
            loop.eval_batch(X, self.ctrl, self.win, self.sig, self.plants, out)
        self.n_calls += 1
        self.n_evals += X.shape[0]
        return out

    def costs_from_metrics(self, met) -> np.ndarray:
        """Aggregate per-draw costs to one per candidate (with the limits' penalty)."""
        c = met[..., loop.M_COST]
        J = c.mean(axis=1) if self.aggregate == "mean" else c.max(axis=1)
        if self.limits is not None:
            ps = float(self.ps.min())
            ok = self.limits.feasible(met, ps, self.params0.L).all(axis=1)
            v = self.limits.violation(met, ps, self.params0.L).max(axis=1)
            J = np.where(ok, J, 1.0 + 10.0 * v + np.where(np.isfinite(J), J, 0.0))
        return J

    def __call__(self, X) -> np.ndarray:
        return self.costs_from_metrics(self.metrics(X))
