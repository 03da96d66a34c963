"""Off-line tuning of a controller on the simulator (the intelligent controller's search,
docs/model.md §4, §8.3): :func:`tune` minimises the closed-loop cost of a window over the gains with
PSO, BFO or BF-PSO (:func:`hydrolab.optim.minimize`), every swarm evaluated in one kernel call.

References
----------
.. [1] J. Kennedy, R. Eberhart, "Particle swarm optimization", Proc. IEEE ICNN, 1995.
.. [2] K. M. Passino, IEEE Control Systems Magazine 22(3), 52-67, 2002.
.. [3] W. M. Korani, H. T. Dorrah, H. M. Emara, "Bacterial foraging oriented by particle swarm
       optimization strategy for PID tuning", Proc. GECCO 2008.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from hydrolab._files import read_text
from hydrolab.control.boxes import (
    GAIN_MARGIN,
    MARGINAL,
    gain_box,
    operating_point,
    sampled_plant,
    spectral_radius,
    widen_edges,
)
from hydrolab.control.closedloop import LoopResult, SwarmEvaluator, closed_loop, rest_state
from hydrolab.control.controllers import ControllerSpec, Gains
from hydrolab.control.costs import CostSettings
from hydrolab.control.limits import SafetyLimits
from hydrolab.control.reference import Reference
from hydrolab.errors import DataError, ParameterError
from hydrolab.io.atomic import write_text_atomic
from hydrolab.optim import OptimizeResult, minimize
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import ServoParams

FORMAT = "hydrolab-tuning-result"

#: BF-PSO options used for gain tuning unless given [INFERRED]: the library default
#: population (S = 24, chosen on 10-D test functions) is far more than a 1-3 gain problem
#: needs. Chosen on seeds 100-119 of the benchmark's tuning problem (held out from the
#: benchmark's seeds 0-9), median evaluations to the target ISE: S = 24: ~180, S = 12: 104,
#: S = 8: 79, S = 6: 67.5 (PSO: 125.5). S = 8 keeps some diversity for the multi-modal
#: PID surface (benchmarks/bench_optim.py, section "closed-loop tuning").
BFPSO_CONTROL_OPTIONS = {"S": 8}


class StabilityPenalty:
    """A :class:`SwarmEvaluator` whose candidates that are unstable on the linearised plant
    (:mod:`hydrolab.control.boxes`) cost ``1 + 100 (ρ − 1) + J``: behind every stable one."""

    def __init__(self, ev: SwarmEvaluator, params: ServoParams, reference: Reference):
        self.ev = ev
        x0, u0 = operating_point(params, reference)
        self.Ad, self.Bd = sampled_plant(params, ev.spec.dt, x0, u0)

    @classmethod
    def from_linearisation(cls, ev: SwarmEvaluator, Ad, Bd) -> StabilityPenalty:
        """The penalty on a given sampled linearisation ``(Ad, Bd)``."""
        self = cls.__new__(cls)
        self.ev, self.Ad, self.Bd = ev, Ad, Bd
        return self

    def rho(self, X) -> np.ndarray:
        """Spectral radius of the sampled linear loop of each row of ``X``."""
        return np.array([spectral_radius(self.Ad, self.Bd, self.ev.spec, x, GAIN_MARGIN)
                         for x in np.atleast_2d(X)])

    def metrics(self, X):
        return self.ev.metrics(X)

    def __call__(self, X) -> np.ndarray:
        J = self.ev(X)
        r = self.rho(X)
        bad = r >= 1.0 + MARGINAL
        return np.where(bad, 1.0 + 100.0 * (r - 1.0) + np.where(np.isfinite(J), J, 0.0), J)


@dataclass(frozen=True)
class TuningProblem:
    """What to tune: structure, reference window, plant, cost, box and limits.

    Parameters
    ----------
    spec : ControllerSpec
    reference : Reference
        Default ``sine:0.1,0.5`` (the Fig. 13 input, INFERRED amplitude and frequency).
    duration : float
        Window length (s); default 1 s.
    params : ServoParams
        The simulator's plant parameters.
    cost : CostSettings
        Default ISE (Eq. 12).
    bounds : tuple of (low, high), optional
        Search box; default: for P/PI/PD/PID the box derived from the linearised plant
        (:func:`hydrolab.control.boxes.gain_box`: the stability limit along each gain axis at
        the reference's operating point), else ``spec.default_bounds``.
    limits : SafetyLimits or None
        Candidates breaking them cost ``1 + J`` (see :class:`SwarmEvaluator`); default the
        switch's gate limits, so tuned gains pass the gate. ``None`` disables.
    stable : bool
        Candidates whose sampled loop on the linearised plant is unstable with the gain
        margin :data:`hydrolab.control.boxes.GAIN_MARGIN` (spectral radius ``ρ ≥ 1`` with
        the valve gain scaled by 1, 1.5 and 1/1.5, :func:`hydrolab.control.boxes.
        spectral_radius`) cost ``1 + 100 (ρ − 1) + J`` (default ``True`` for P/PI/PD/PID).
        A 1 s window hides a slowly growing
        oscillation: without this the optimum of a wide box sits just past the stability
        limit and is fragile — on a plant 6-10 % off it rings (measured: ISE x 100 on the
        sine) [INFERRED].
    options : ModelOptions
        The simulator's model options (default :class:`ModelOptions`), recorded in the result.
    """

    spec: ControllerSpec = field(default_factory=ControllerSpec)
    reference: Reference = field(default_factory=Reference)
    duration: float = 1.0
    params: ServoParams = field(default_factory=ServoParams)
    cost: CostSettings = field(default_factory=CostSettings)
    bounds: tuple | None = None
    limits: SafetyLimits | None = field(default_factory=SafetyLimits)
    stable: bool = True
    options: ModelOptions = field(default_factory=ModelOptions)

    def __post_init__(self):
        if not isinstance(self.spec, ControllerSpec):
            raise ParameterError("spec must be a ControllerSpec")
        if not isinstance(self.reference, Reference):
            raise ParameterError("reference must be a Reference")
        if not isinstance(self.params, ServoParams):
            raise ParameterError("params must be a ServoParams")
        if not (isinstance(self.duration, (int, float)) and 2 * self.spec.dt <= self.duration
                <= 600):
            raise ParameterError(f"duration must be in [2 dt, 600] s, got {self.duration!r}")
        if not isinstance(self.stable, bool):
            raise ParameterError(f"stable must be True or False, got {self.stable!r}")
        if self.bounds is None:
            b = (gain_box(self.params, self.spec, self.reference).bounds if self.linear
                 else self.spec.default_bounds)
        else:
            b = self.bounds
        try:
            b = tuple((float(lo), float(hi)) for lo, hi in b)
        except (TypeError, ValueError):
            raise ParameterError(f"bounds must be (low, high) pairs, got {self.bounds!r}") from None
        if len(b) != self.spec.n_gains or any(not lo < hi for lo, hi in b):
            raise ParameterError(f"bounds need {self.spec.n_gains} pairs with low < high "
                                 f"({', '.join(self.spec.gain_names)}), got {b}")
        object.__setattr__(self, "bounds", b)

    @property
    def n(self) -> int:
        """Window length in samples."""
        return int(round(self.duration / self.spec.dt))

    @property
    def linear(self) -> bool:
        """Whether the linearised-plant box and stability check apply (P/PI/PD/PID)."""
        return self.spec.kind in ("p", "pi", "pd", "pid")

    def x0(self) -> np.ndarray:
        """Initial state: pressurised rest at the first reference value."""
        return rest_state(self.params, float(self.reference.sample(0.0)))

    def evaluator(self):
        """The batch cost ``cost(X) -> (m,)`` of this problem (a :class:`SwarmEvaluator`,
        wrapped by the linear stability penalty when ``stable``)."""
        ev = SwarmEvaluator(self.spec, self.reference, n=self.n, params=self.params,
                            x0=self.x0(), cost=self.cost, limits=self.limits,
                            options=self.options)
        if self.stable and self.linear:
            return StabilityPenalty(ev, self.params, self.reference)
        return ev

    def simulate(self, gains, duration: float | None = None) -> LoopResult:
        """The closed loop of ``gains`` on this problem (default over the window)."""
        return closed_loop(self.spec, gains, self.reference, duration=duration or self.duration,
                           params=self.params, x0=self.x0(), cost=self.cost,
                           options=self.options)

    def to_dict(self) -> dict:
        return {"spec": self.spec.to_dict(), "reference": self.reference.to_dict(),
                "duration": self.duration, "params": self.params.to_dict(),
                "cost": self.cost.to_dict(), "bounds": [list(b) for b in self.bounds],
                "limits": None if self.limits is None else self.limits.to_dict(),
                "stable": self.stable, "options": self.options.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> TuningProblem:
        return cls(spec=ControllerSpec.from_dict(d["spec"]),
                   reference=Reference.from_dict(d["reference"]), duration=d["duration"],
                   params=ServoParams.from_dict(d["params"]), cost=CostSettings(**d["cost"]),
                   bounds=tuple(tuple(b) for b in d["bounds"]),
                   limits=None if d["limits"] is None else SafetyLimits(**d["limits"]),
                stable=bool(d.get("stable", False)),
                   options=ModelOptions.from_dict(d.get("options", {})))


@dataclass(frozen=True)
class TuningResult:
    """Outcome of :func:`tune`.

    Attributes
    ----------
    problem : TuningProblem
    gains : Gains
        Best gains found.
    cost : float
        Their cost (``≥ 1`` means no candidate met the limits).
    optimize : OptimizeResult
        The optimizer's result with the full history (Figs. 9-11 are drawn from it).
    metrics : dict
        Window metrics of the best gains (:data:`hydrolab.control.loop.METRIC_NAMES`).
    feasible : bool
        Whether the best gains meet the problem's limits.
    widened : tuple of str
        Gains whose upper box edge the optimum sat on, so that the box was widened (x2) and
        the search continued; ``problem.bounds`` is the final box.
    """

    problem: TuningProblem
    gains: Gains
    cost: float
    optimize: OptimizeResult
    metrics: dict
    feasible: bool
    widened: tuple = ()

    @property
    def success(self) -> bool:
        return bool(self.optimize.success and self.feasible)

    def summary(self) -> str:
        p = self.problem
        m = self.metrics
        lines = [f"[[hydrolab tune: {p.spec.kind} by {self.optimize.method}]]",
                 f"    reference   = {p.reference.describe()} over {p.duration:g} s",
                 f"    gains       = {self.gains}",
                 f"    cost        = {self.cost:.6g} ({p.cost.criterion})",
                 f"    ISE         = {m['ise']:.6g} m^2 s, max |e| {m['max_e']:.4g} m, "
                 f"saturated {100 * m['sat_share']:.1f} %",
                 f"    feasible    = {self.feasible}",
                 "    box         = " + ", ".join(f"{n} [{lo:.4g}, {hi:.4g}]" for n, (lo, hi)
                                                 in zip(p.spec.gain_names, p.bounds,
                                                        strict=True)),
                 f"    widened     = {', '.join(self.widened) if self.widened else 'no'}",
                 f"    evaluations = {self.optimize.nfev}, iterations {self.optimize.nit}",
                 f"    message     = {self.optimize.message}"]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"format": FORMAT, "version": 1, "problem": self.problem.to_dict(),
                "gains": self.gains.as_dict(), "cost": float(self.cost),
                "metrics": {k: (float(v) if np.isfinite(v) else None)
                            for k, v in self.metrics.items()},
                "feasible": bool(self.feasible), "widened": list(self.widened),
                "optimize": self.optimize.to_dict()}

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), allow_nan=False)

    def save(self, path) -> Path:
        """Write JSON atomically."""
        write_text_atomic(path, self.to_json())
        return Path(path)

    @classmethod
    def load(cls, path) -> TuningResult:
        """Read a result written by :meth:`save`."""
        path = Path(path)
        try:
            d = json.loads(read_text(path, "tuning result JSON"))
        except json.JSONDecodeError as exc:
            raise DataError(f"invalid JSON: {exc.msg}", path=path, line=exc.lineno,
                            column=exc.colno) from None
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise DataError(f"not a {FORMAT} document", path=path)
        try:
            problem = TuningProblem.from_dict(d["problem"])
            gains = problem.spec.gains(**d["gains"])
            return cls(problem=problem, gains=gains,
                       cost=float(d["cost"]), optimize=OptimizeResult.from_dict(d["optimize"]),
                       metrics={k: (np.inf if v is None else v) for k, v in d["metrics"].items()},
                       feasible=bool(d["feasible"]),
                       widened=tuple(d.get("widened", ())))
        except (KeyError, TypeError, ValueError, AttributeError, DataError, ParameterError) as exc:
            msg = exc.bare_message if isinstance(exc, DataError) else exc
            raise DataError(f"malformed {FORMAT} document: {msg}", path=path) from None


def tune(problem: TuningProblem, method: str = "bfpso", *, max_evals: int | None = 600,
         seed=None, callback=None, x0=None, widen: int = 2, **options) -> TuningResult:
    """Tune the gains of ``problem`` on the simulator.

    Parameters
    ----------
    problem : TuningProblem
    method : {"bfpso", "pso", "bfo"}
        Optimizer (:func:`hydrolab.optim.minimize`); default BF-PSO (Korani et al. 2008).
    max_evals : int, optional
        Exact budget of closed-loop window simulations.
    seed : int or Generator, optional
        Random stream of the optimizer; the same seed gives the same result.
    callback : callable, optional
        Passed to :func:`minimize` (``callback(progress)``; ``True`` stops).
    x0 : array_like, optional
        Gain vector(s) placed in the initial population (a warm start).
    widen : int
        How often the box may be widened: when the optimum sits on an upper edge (within 1 %
        of the width), that edge moves out to twice the width and the search runs again from
        the optimum with the same budget and seed; the result lists the widened gains. 0: never.
    **options
        Method options of :func:`minimize`.

    Returns
    -------
    TuningResult
    """
    if not isinstance(problem, TuningProblem):
        raise ParameterError("problem must be a TuningProblem")
    kw = dict(BFPSO_CONTROL_OPTIONS) if method == "bfpso" else {}
    kw.update(options)
    if x0 is not None:
        kw["x0"] = x0
    widened: list[str] = []
    for _ in range(1 + max(0, int(widen))):
        ev = problem.evaluator()
        res = minimize(ev, problem.bounds, method, max_evals=max_evals, seed=seed,
                       callback=callback, **kw)
        if len(widened) >= widen * problem.spec.n_gains:
            break
        bounds, hit = widen_edges(problem.bounds, res.x)
        if not hit:
            break
        widened += [problem.spec.gain_names[i] for i in hit]
        problem = replace(problem, bounds=bounds)
        kw["x0"] = np.atleast_2d(res.x)
    gains = Gains(problem.spec.kind, tuple(res.x))
    met = ev.metrics(res.x[None, :])[0, 0]
    from hydrolab.control.loop import METRIC_NAMES

    metrics = dict(zip(METRIC_NAMES, met.tolist(), strict=True))
    feasible = True if problem.limits is None else bool(
        problem.limits.feasible(met, problem.params.ps, problem.params.L))
    return TuningResult(problem=problem, gains=gains, cost=float(res.fun), optimize=res,
                        metrics=metrics, feasible=feasible, widened=tuple(widened))
