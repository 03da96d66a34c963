"""Off-line tuning of a controller on the simulator (the intelligent controller's search,
SPEC §4, §8.3): :func:`tune` minimises the closed-loop cost of a window over the gains with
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
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydrolab._files import read_text
from hydrolab.control.closedloop import LoopResult, SwarmEvaluator, closed_loop, rest_state
from hydrolab.control.controllers import ControllerSpec, Gains
from hydrolab.control.costs import CostSettings
from hydrolab.control.limits import SafetyLimits
from hydrolab.control.reference import Reference
from hydrolab.errors import DataError, ParameterError
from hydrolab.io.atomic import write_text_atomic
from hydrolab.optim import OptimizeResult, minimize
from hydrolab.plant.params import ServoParams

FORMAT = "hydrolab-tuning-result"

#: BF-PSO options used for gain tuning unless given [INFERRED]: the library default
#: population (S = 24, chosen on 10-D test functions) is far more than a 1-3 gain problem
#: needs. Chosen on seeds 100-119 of the benchmark's tuning problem (held out from the
#: benchmark's seeds 0-9), median evaluations to the target ISE: S = 24: ~180, S = 12: 104,
#: S = 8: 79, S = 6: 67.5 (PSO: 125.5). S = 8 keeps some diversity for the multi-modal
#: PID surface (benchmarks/bench_optim.py, section "closed-loop tuning").
BFPSO_CONTROL_OPTIONS = {"S": 8}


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
        Search box; default ``spec.default_bounds``.
    limits : SafetyLimits or None
        Candidates breaking them cost ``1 + J`` (see :class:`SwarmEvaluator`); default the
        switch's gate limits, so tuned gains pass the gate. ``None`` disables.
    """

    spec: ControllerSpec = field(default_factory=ControllerSpec)
    reference: Reference = field(default_factory=Reference)
    duration: float = 1.0
    params: ServoParams = field(default_factory=ServoParams)
    cost: CostSettings = field(default_factory=CostSettings)
    bounds: tuple | None = None
    limits: SafetyLimits | None = field(default_factory=SafetyLimits)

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
        b = self.spec.default_bounds if self.bounds is None else self.bounds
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

    def x0(self) -> np.ndarray:
        """Initial state: pressurised rest at the first reference value."""
        return rest_state(self.params, float(self.reference.sample(0.0)))

    def evaluator(self) -> SwarmEvaluator:
        """The batch cost ``cost(X) -> (m,)`` of this problem."""
        return SwarmEvaluator(self.spec, self.reference, n=self.n, params=self.params,
                              x0=self.x0(), cost=self.cost, limits=self.limits)

    def simulate(self, gains, duration: float | None = None) -> LoopResult:
        """The closed loop of ``gains`` on this problem (default over the window)."""
        return closed_loop(self.spec, gains, self.reference, duration=duration or self.duration,
                           params=self.params, x0=self.x0(), cost=self.cost)

    def to_dict(self) -> dict:
        return {"spec": self.spec.to_dict(), "reference": self.reference.to_dict(),
                "duration": self.duration, "params": self.params.to_dict(),
                "cost": self.cost.to_dict(), "bounds": [list(b) for b in self.bounds],
                "limits": None if self.limits is None else self.limits.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> TuningProblem:
        return cls(spec=ControllerSpec.from_dict(d["spec"]),
                   reference=Reference.from_dict(d["reference"]), duration=d["duration"],
                   params=ServoParams.from_dict(d["params"]), cost=CostSettings(**d["cost"]),
                   bounds=tuple(tuple(b) for b in d["bounds"]),
                   limits=None if d["limits"] is None else SafetyLimits(**d["limits"]))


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
    """

    problem: TuningProblem
    gains: Gains
    cost: float
    optimize: OptimizeResult
    metrics: dict
    feasible: bool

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
                 f"    evaluations = {self.optimize.nfev}, iterations {self.optimize.nit}",
                 f"    message     = {self.optimize.message}"]
        return "\n".join(lines)

    def to_dict(self) -> dict:
        return {"format": FORMAT, "version": 1, "problem": self.problem.to_dict(),
                "gains": self.gains.as_dict(), "cost": float(self.cost),
                "metrics": {k: (float(v) if np.isfinite(v) else None)
                            for k, v in self.metrics.items()},
                "feasible": bool(self.feasible), "optimize": self.optimize.to_dict()}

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
                       feasible=bool(d["feasible"]))
        except (KeyError, TypeError, ValueError, AttributeError, DataError, ParameterError) as exc:
            msg = exc.bare_message if isinstance(exc, DataError) else exc
            raise DataError(f"malformed {FORMAT} document: {msg}", path=path) from None


def tune(problem: TuningProblem, method: str = "bfpso", *, max_evals: int | None = 600,
         seed=None, callback=None, x0=None, **options) -> TuningResult:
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
    **options
        Method options of :func:`minimize`.

    Returns
    -------
    TuningResult
    """
    if not isinstance(problem, TuningProblem):
        raise ParameterError("problem must be a TuningProblem")
    ev = problem.evaluator()
    kw = dict(BFPSO_CONTROL_OPTIONS) if method == "bfpso" else {}
    kw.update(options)
    if x0 is not None:
        kw["x0"] = x0
    res = minimize(ev, problem.bounds, method, max_evals=max_evals, seed=seed,
                   callback=callback, **kw)
    gains = Gains(problem.spec.kind, tuple(res.x))
    met = ev.metrics(res.x[None, :])[0, 0]
    from hydrolab.control.loop import METRIC_NAMES

    metrics = dict(zip(METRIC_NAMES, met.tolist(), strict=True))
    feasible = True if problem.limits is None else bool(
        problem.limits.feasible(met, problem.params.ps, problem.params.L))
    return TuningResult(problem=problem, gains=gains, cost=float(res.fun), optimize=res,
                        metrics=metrics, feasible=feasible)
