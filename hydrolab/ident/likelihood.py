"""The likelihood over experiment logs: per-channel sums of squares of simulated vs observed.

For a parameter vector ``theta`` (the free physical parameters, then, with
``initial_state="estimate"``, four initial-state values per experiment) every experiment is
replayed on the simulator with its own mass, supply and tank pressure and initial state, and

``SS_c(theta) = sum_e sum_k (y_{e,k,c} - yhat_{e,k,c}(theta))^2``

for each observed channel ``c`` (docs/model.md §3.2: one error variance per channel, shared by the
experiments because they are measured by the same sensors). A diverging simulation gives
``SS = inf`` (the sampler rejects it as ``-inf``) and is counted, never raised.

Initial state (project decision (docs/model.md §14): from the log's first row, ``vp = dus = z =
0``):

* ``"first-row"`` — ``xp, p1, p2, us`` of the first row; that row is then the initial condition,
  not an observation, and is left out of the sums of squares.
* ``"estimate"`` — the first row is only the *start*: ``xp, p1, p2, us`` at ``t0`` of each
  experiment are sampled too (uniform priors around the first row, names ``x0_xp[e]`` ...), and
  the first row is an observation like the others. [INFERRED] Reason: the first row carries
  sensor noise (5 µm, 10 kPa, 2 mV on the test bed), a position offset persists for the whole
  open-loop replay, and with 3 x 5 s of 1 kHz data the posterior is so narrow that this one
  noisy row biases several parameters by tens of posterior standard deviations
  (linearised estimate on the Fig. 2 experiments, tests/ident/test_recovery.py).

Single parameter sets run the compiled single-trajectory kernel directly (no per-call
validation: the priors' bounds keep the values physical); batches use
:func:`~hydrolab.plant.simulate.simulate_batch` (parallel over sets).

References
----------
M. Laine, mcmcstat ``mcmcrun.m`` (``model.ssfun`` returning one sum of squares per observed
channel).
"""

from __future__ import annotations

import math
import threading

import numpy as np

from hydrolab.errors import ParameterError
from hydrolab.ident.experiment import ObservedExperiment, check_channels
from hydrolab.ident.priors import PriorSet
from hydrolab.plant import kernels
from hydrolab.plant.model import STATE_NAMES
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.packs import signals
from hydrolab.plant.params import PARAM_NAMES, ServoParams
from hydrolab.plant.replay import initial_state_from
from hydrolab.plant.simulate import DEFAULT_SUBSTEP_FACTOR, simulate_batch

INITIAL_STATES = ("first-row", "estimate")
SUPPLY_MODES = ("nominal", "measured")
#: Initial-state components estimated per experiment with ``initial_state="estimate"``.
X0_STATES = ("xp", "p1", "p2", "us")
_X0_INDEX = np.array([STATE_NAMES.index(s) for s in X0_STATES])
#: Half-widths of the uniform priors of the initial state around the first row [INFERRED:
#: ~400x the test bed's sensor noise, far outside any plausible sensor error].
X0_HALF_WIDTH = {"xp": 2e-3, "p1": 1e6, "p2": 1e6, "us": 0.5}
_P_INDEX = {n: i for i, n in enumerate(PARAM_NAMES)}
_CHANNEL_INDEX = {c: STATE_NAMES.index(c) for c in ("xp", "p1", "p2", "us")}

# numba's parallel batch kernel is launched from one thread at a time (safe with every
# threading layer, including workqueue, which is not thread-safe)
_BATCH_LOCK = threading.Lock()


def x0_names(n_experiments: int) -> tuple:
    """Names of the initial-state parameters: ``x0_xp[0], x0_p1[0], ..., x0_us[E-1]``."""
    return tuple(f"x0_{s}[{e}]" for e in range(n_experiments) for s in X0_STATES)


class HydraulicLikelihood:
    """Per-channel sums of squares over one or more experiments (callable: ``ss(theta)``).

    Parameters
    ----------
    experiments : sequence of ObservedExperiment
    priors : PriorSet
        Free parameters and the base values of the fixed ones.
    channels : sequence of str
        Observed channels (subset of ``xp, p1, p2, us``); every experiment must have them.
    initial_state : {"first-row", "estimate"}
        See the module docstring.
    supply : {"nominal", "measured"}
        Drive each replay with the metadata's constant supply/tank pressure (default) or the
        logged ``ps(t)``, ``pt(t)`` columns (e.g. a supply-pressure disturbance).
    options : ModelOptions, optional
    substep_factor : float
        RK4 sub-step factor of the simulator.

    Notes
    -----
    Instances are picklable (module-level class) so that chains can run in worker processes.
    The evaluation counters are per thread (:meth:`stats`).
    """

    def __init__(self, experiments, priors: PriorSet, channels=("xp", "p1", "p2"), *,
                 initial_state: str = "first-row", supply: str = "nominal",
                 options: ModelOptions | None = None,
                 substep_factor: float = DEFAULT_SUBSTEP_FACTOR):
        experiments = tuple(experiments)
        if not experiments or not all(isinstance(e, ObservedExperiment) for e in experiments):
            raise ParameterError("experiments must be a non-empty sequence of "
                                 "ObservedExperiment")
        if not isinstance(priors, PriorSet):
            raise ParameterError(f"priors must be a PriorSet, got {type(priors).__name__}")
        if initial_state not in INITIAL_STATES:
            raise ParameterError(f"initial_state must be one of {INITIAL_STATES}, "
                                 f"got {initial_state!r}")
        if supply not in SUPPLY_MODES:
            raise ParameterError(f"supply must be one of {SUPPLY_MODES}, got {supply!r}")
        self.channels = check_channels(channels)
        for e in experiments:
            missing = [c for c in self.channels if c not in e.observed]
            if missing:
                raise ParameterError(f"experiment {e.label!r} was prepared without channel(s) "
                                     f"{', '.join(missing)}")
        self.experiments = experiments
        self.priors = priors
        self.initial_state = initial_state
        self.supply = supply
        self.options = ModelOptions() if options is None else options
        self.substep_factor = float(substep_factor)
        self.n_free = priors.dim
        self.estimate_x0 = initial_state == "estimate"
        self.names = tuple(priors.names) + (x0_names(len(experiments)) if self.estimate_x0
                                            else ())
        self._free_idx = np.array([_P_INDEX[n] for n in priors.names], dtype=np.intp)
        self._O = kernels.pack_options(self.options, None, self.substep_factor)
        self._P, self._X0, self._dps, self._dpt, self._rows = [], [], [], [], []
        for e in experiments:
            if e.ps <= e.pt:
                raise ParameterError(f"experiment {e.label!r}: supply pressure {e.ps:g} Pa "
                                     f"must exceed tank pressure {e.pt:g} Pa")
            ps0 = float(e.ps_t[0]) if supply == "measured" else e.ps
            pt0 = float(e.pt_t[0]) if supply == "measured" else e.pt
            params = priors.base.replace(m=e.mass, ps=ps0, pt=pt0)
            self._P.append(params.to_vector())
            cols = {s: e.first_row[i:i + 1] for i, s in enumerate(X0_STATES)}
            self._X0.append(initial_state_from(cols, params))
            if supply == "measured":
                self._dps.append(e.ps_t - ps0)
                self._dpt.append(e.pt_t - pt0)
            else:
                self._dps.append(np.zeros(e.n))
                self._dpt.append(np.zeros(e.n))
            self._rows.append(0 if self.estimate_x0 else 1)
        z = [np.zeros(e.n) for e in experiments]
        #: per-sample signals of each experiment (rows :data:`hydrolab.plant.packs.SIG`)
        self._sig = [signals(e.u, self._dps[i], self._dpt[i], z[i], z[i])
                     for i, e in enumerate(experiments)]
        self._obs = [[np.ascontiguousarray(e.observed[c][r:]) for c in self.channels]
                     for e, r in zip(experiments, self._rows, strict=True)]
        self._cidx = [_CHANNEL_INDEX[c] for c in self.channels]
        self.n_obs = tuple(int(sum(e.n - r for e, r in zip(experiments, self._rows,
                                                           strict=True)))
                           for _ in self.channels)
        self._init_counters()

    # ----------------------------------------------------------------- counters
    def _init_counters(self):
        self._local = threading.local()
        self._lock = threading.Lock()
        self._totals = {"n_calls": 0, "n_diverged": 0}

    def __getstate__(self):
        state = self.__dict__.copy()
        for k in ("_local", "_lock", "_totals"):
            state.pop(k, None)
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._init_counters()

    def _count(self, calls, diverged):
        loc = self._local
        loc.n_calls = getattr(loc, "n_calls", 0) + calls
        loc.n_diverged = getattr(loc, "n_diverged", 0) + diverged
        with self._lock:
            self._totals["n_calls"] += calls
            self._totals["n_diverged"] += diverged

    def stats(self, total: bool = False) -> dict:
        """Evaluations and divergences counted by this thread (``total``: by all threads of
        this process) since the object was created or unpickled."""
        if total:
            with self._lock:
                return dict(self._totals)
        loc = self._local
        return {"n_calls": getattr(loc, "n_calls", 0),
                "n_diverged": getattr(loc, "n_diverged", 0)}

    # ------------------------------------------------------------ parameter maps
    @property
    def dim(self) -> int:
        """Length of ``theta``."""
        return len(self.names)

    def x0_bounds(self):
        """Start, lower and upper bounds of the initial-state parameters (natural scale)."""
        start, lo, hi = [], [], []
        for e in self.experiments:
            for i, s in enumerate(X0_STATES):
                v = float(e.first_row[i])
                w = X0_HALF_WIDTH[s]
                a, b = v - w, v + w
                if s == "xp":
                    L = self.priors.base.L
                    a, b = max(a, 0.0), min(b, L)
                    v = min(max(v, a + 1e-9), b - 1e-9)
                elif s in ("p1", "p2"):
                    a = max(a, 0.0)
                    v = max(v, 1.0)
                start.append(v)
                lo.append(a)
                hi.append(b)
        return np.array(start), np.array(lo), np.array(hi)

    def start(self) -> np.ndarray:
        """The natural-scale start: the priors' start and, when estimated, the first rows."""
        x = np.array(self.priors.start, dtype=float)
        if self.estimate_x0:
            x = np.concatenate([x, self.x0_bounds()[0]])
        return x

    def params_for(self, theta, e: int) -> np.ndarray:
        """Canonical parameter vector (32,) of experiment ``e`` at ``theta``."""
        P = self._P[e].copy()
        P[self._free_idx] = np.asarray(theta, dtype=float)[: self.n_free]
        return P

    def x0_for(self, theta, e: int) -> np.ndarray:
        """Initial state (7,) of experiment ``e`` at ``theta``."""
        x = self._X0[e].copy()
        if self.estimate_x0:
            j = self.n_free + 4 * e
            x[_X0_INDEX] = np.asarray(theta, dtype=float)[j:j + 4]
        return x

    def servo_params(self, theta, e: int = 0) -> ServoParams:
        """The :class:`ServoParams` of experiment ``e`` at ``theta`` (validated)."""
        return ServoParams.from_vector(self.params_for(theta, e))

    # ------------------------------------------------------------------ single
    def _simulate(self, theta, e):
        """States (n, 7) of experiment ``e`` or None when the integration failed."""
        ex = self.experiments[e]
        out = np.empty((ex.n, 7))
        forces = np.empty(ex.n)
        pl = kernels.plant_pack(self.params_for(theta, e), self._O, ex.dt)
        status = kernels.run_open_loop(self.x0_for(theta, e), self._sig[e], pl, out, forces)[0]
        return out if status == kernels.STATUS_OK else None

    def simulate(self, theta) -> list:
        """Simulated states ``(n_e, 7)`` per experiment (None for a failed one); not counted."""
        theta = np.asarray(theta, dtype=float)
        return [self._simulate(theta, e) for e in range(len(self.experiments))]

    def __call__(self, theta) -> np.ndarray:
        """Sums of squares per channel at ``theta`` (natural scale); ``inf`` on divergence."""
        theta = np.asarray(theta, dtype=float)
        ss = np.zeros(len(self.channels))
        for e in range(len(self.experiments)):
            out = self._simulate(theta, e)
            if out is None:
                self._count(1, 1)
                return np.full(len(self.channels), math.inf)
            r0 = self._rows[e]
            for c, (ci, y) in enumerate(zip(self._cidx, self._obs[e], strict=True)):
                d = y - out[r0:, ci]
                ss[c] += d @ d
        if not np.all(np.isfinite(ss)):
            self._count(1, 1)
            return np.full(len(self.channels), math.inf)
        self._count(1, 0)
        return ss

    def residuals(self, theta):
        """Residuals ``y - yhat`` per channel (all experiments concatenated), or None."""
        parts = self.residual_segments(theta)
        return None if parts is None else [np.concatenate(p) for p in parts]

    def residual_segments(self, theta):
        """Residuals ``y - yhat`` per channel, one array per experiment (``[c][e]``), or None
        when the simulation fails; counted."""
        theta = np.asarray(theta, dtype=float)
        parts = [[] for _ in self.channels]
        for e in range(len(self.experiments)):
            out = self._simulate(theta, e)
            if out is None:
                self._count(1, 1)
                return None
            r0 = self._rows[e]
            for c, (ci, y) in enumerate(zip(self._cidx, self._obs[e], strict=True)):
                parts[c].append(y - out[r0:, ci])
        self._count(1, 0)
        return parts

    # ------------------------------------------------------------------- batch
    def simulate_batch(self, thetas) -> tuple:
        """Simulate many parameter vectors at once (:func:`simulate_batch`, parallel).

        Parameters
        ----------
        thetas : array_like (nsets, dim)

        Returns
        -------
        states : list of ndarray (nsets, n_e, 7), one per experiment
        ok : ndarray of bool (nsets,)
            False where any experiment's integration failed.
        """
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        if thetas.shape[1] != self.dim:
            raise ParameterError(f"thetas must have {self.dim} columns, got {thetas.shape}")
        nsets = thetas.shape[0]
        ok = np.ones(nsets, dtype=bool)
        PPs = [np.array([self.params_for(th, e) for th in thetas])
               for e in range(len(self.experiments))]
        # simulate_batch validates every set and raises on a physically invalid one (e.g. a
        # negative bulk-modulus coefficient), where the single-run kernel just fails: such
        # sets are failed rows here too, like a diverged integration
        for e in range(len(self.experiments)):
            for k in range(nsets):
                if ok[k]:
                    try:
                        ServoParams.from_vector(PPs[e][k])
                    except ParameterError:
                        ok[k] = False
        idx = np.flatnonzero(ok)
        states = []
        for e, ex in enumerate(self.experiments):
            st = np.full((nsets, ex.n, 7), np.nan)
            if idx.size:
                X0 = np.array([self.x0_for(thetas[k], e) for k in idx])
                ps = ex.ps_t if self.supply == "measured" else None
                pt = ex.pt_t if self.supply == "measured" else None
                with _BATCH_LOCK:
                    res = simulate_batch(ex.u, PPs[e][idx], dt=ex.dt, x0=X0, ps=ps, pt=pt,
                                         options=self.options,
                                         substep_factor=self.substep_factor)
                ok[idx] &= res.ok
                st[idx] = res.states
            states.append(st)
        return states, ok

    def ss_batch(self, thetas) -> np.ndarray:
        """Sums of squares ``(nsets, n_channels)`` of many parameter vectors (counted)."""
        states, ok = self.simulate_batch(thetas)
        nsets = ok.size
        ss = np.zeros((nsets, len(self.channels)))
        for e, st in enumerate(states):
            r0 = self._rows[e]
            for c, (ci, y) in enumerate(zip(self._cidx, self._obs[e], strict=True)):
                d = y[None, :] - st[:, r0:, ci]
                ss[:, c] += np.einsum("ij,ij->i", d, d)
        bad = ~ok | ~np.all(np.isfinite(ss), axis=1)
        ss[bad] = math.inf
        self._count(nsets, int(bad.sum()))
        return ss

    def residuals_batch(self, thetas):
        """Stacked residual vectors ``(nsets, N)`` (channels in order, experiments
        concatenated within each channel) and the ``ok`` mask; counted."""
        states, ok = self.simulate_batch(thetas)
        blocks = []
        for c, ci in enumerate(self._cidx):
            for e, st in enumerate(states):
                r0 = self._rows[e]
                blocks.append(self._obs[e][c][None, :] - st[:, r0:, ci])
        R = np.concatenate(blocks, axis=1)
        ok = ok & np.all(np.isfinite(R), axis=1)
        self._count(ok.size, int((~ok).sum()))
        return R, ok

    def describe(self) -> dict:
        """JSON-ready description (provenance, checkpoint fingerprints)."""
        return {"experiments": [e.describe() for e in self.experiments],
                "channels": list(self.channels), "names": list(self.names),
                "initial_state": self.initial_state, "supply": self.supply,
                "options": {k: getattr(self.options, k) for k in
                            ("leakage", "leak_width", "dp_lam", "p2_sign")},
                "substep_factor": self.substep_factor, "priors": self.priors.to_dict(),
                "n_obs": list(self.n_obs)}
