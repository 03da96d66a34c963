"""The simulator: :func:`simulate` (one trajectory) and :func:`simulate_batch` (many parameter
sets at once, in parallel), driven by a sampled valve command held over each sample.

Sample convention (as on a DAQ at ``1/dt``): ``u[k]`` is output at ``t[k] = t0 + k·dt`` and held
until ``t[k+1]``; the returned state at ``t[k]`` is the state before ``u[k]`` acts, so
``x[0] = x0`` and the last command is not used. This matches an experiment log row by row.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import numpy as np

from hydrolab.errors import ParameterError, SimulationError
from hydrolab.plant import kernels, lanes
from hydrolab.plant.model import STATE_NAMES, equilibrium_state
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.packs import RUN, signals
from hydrolab.plant.params import PARAM_NAMES, ServoParams

#: RK4 sub-step factor c of ``n_sub = ceil(dt·λ/c)``: chosen so that the default call meets
#: the validation target (xp within 1 µm, pressures within 1 kPa of Radau at rtol 1e-10 over
#: 5 s at 1 ms samples; tests/plant/test_validation.py).
DEFAULT_SUBSTEP_FACTOR = 0.5

_DEFAULT_OPTIONS = ModelOptions()  # frozen, so one shared instance serves every default call


@dataclass(frozen=True)
class SimResult:
    """One simulated trajectory (SI units), sampled at ``t``.

    Attributes
    ----------
    t, u : numpy.ndarray
        Time (s) and the (unsaturated) valve command (V) held from ``t[k]``.
    xp, vp, p1, p2, us, dus, z : numpy.ndarray
        The state at ``t`` (m, m/s, Pa, Pa, V, V/s, m).
    F : numpy.ndarray
        Contact force on the piston (N; zero without a contact model).
    ps, pt, mass : numpy.ndarray
        Supply and tank pressure (Pa) and moving mass (kg) in force over each sample.
    params : ServoParams
    options : ModelOptions
    substeps : int
        RK4 sub-steps taken in total (``len(t) - 1`` when one per sample sufficed).
    time_at_stop : float
        Time (s) the piston rested at an end stop.
    """

    t: np.ndarray
    u: np.ndarray
    xp: np.ndarray
    vp: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    us: np.ndarray
    dus: np.ndarray
    z: np.ndarray
    F: np.ndarray
    ps: np.ndarray
    pt: np.ndarray
    mass: np.ndarray
    params: ServoParams
    options: ModelOptions = field(default_factory=ModelOptions)
    substeps: int = 0
    time_at_stop: float = 0.0

    @property
    def dt(self) -> float:
        """Sample period (s)."""
        return float(self.t[1] - self.t[0]) if self.t.size > 1 else float("nan")

    @property
    def cavitation_time(self) -> float:
        """Time (s) with a chamber pressure below zero.

        Negative absolute pressures are outside the model's validity (cavitation is not
        modelled; Eq. 10 clamps the pressure at 0, docs/model.md §2.2 item 8). A run with a non-zero
        value has left the validated regime.
        """
        return float(np.count_nonzero((self.p1 < 0) | (self.p2 < 0))) * self.dt

    @property
    def state(self) -> np.ndarray:
        """States as an (n, 7) array, columns :data:`~hydrolab.plant.model.STATE_NAMES`."""
        return np.column_stack([getattr(self, n) for n in STATE_NAMES])

    def summary(self) -> str:
        """Short text description of the run."""
        dur = self.t[-1] - self.t[0] if self.t.size else 0.0
        return (
            f"SimResult: {self.t.size} samples, dt = {self.dt:g} s, duration {dur:g} s\n"
            f"  xp in [{self.xp.min():.6g}, {self.xp.max():.6g}] m, "
            f"p1 in [{self.p1.min():.6g}, {self.p1.max():.6g}] Pa, "
            f"p2 in [{self.p2.min():.6g}, {self.p2.max():.6g}] Pa\n"
            f"  RK4 sub-steps: {self.substeps}, time at end stops: {self.time_at_stop:g} s, "
            f"time below zero pressure: {self.cavitation_time:g} s"
        )

    def to_log(self, meta=None, *, source="simulated (hydrolab.simulate)"):
        """The trajectory as an :class:`~hydrolab.io.logs.ExperimentLog` (data contract)."""
        from hydrolab.io.logs import ExperimentLog

        md = {
            "hydrolab-log": 1,
            "mass_kg": float(self.mass[0]),
            "supply_pressure_pa": float(self.ps[0]),
            "tank_pressure_pa": float(self.pt[0]),
            "sample_rate_hz": round(1.0 / self.dt, 6),
            "source": source,
            "params": json.dumps(self.params.to_dict()),
            "model_options": self.options.to_json(),
        }
        md.update(meta or {})
        cols = dict(t=self.t, u=self.u, us=self.us, xp=self.xp, p1=self.p1, p2=self.p2,
                    ps=self.ps, pt=self.pt, vp=self.vp)
        if np.any(self.F != 0.0):
            cols["F"] = self.F
        return ExperimentLog.from_arrays(meta=md, **cols)


@dataclass(frozen=True)
class BatchResult:
    """Trajectories of many parameter sets driven by the same input.

    Attributes
    ----------
    t, u : numpy.ndarray
        Shared time base (s) and command (V).
    states : numpy.ndarray, shape (nsets, n, 7)
        States; a failed set is NaN from its failing sample on.
    F : numpy.ndarray, shape (nsets, n)
        Contact forces.
    status : numpy.ndarray of int, shape (nsets,)
        0 ok, 1 non-finite state, 2 pressure outside [-10, 100] MPa (numerical failure).
    k_fail : numpy.ndarray of int
        Sample index of the failure (-1 when ok).
    substeps, stop_samples : numpy.ndarray of int
        RK4 sub-steps taken and samples spent at an end stop, per set.
    """

    t: np.ndarray
    u: np.ndarray
    states: np.ndarray
    F: np.ndarray
    status: np.ndarray
    k_fail: np.ndarray
    substeps: np.ndarray
    stop_samples: np.ndarray

    @property
    def ok(self) -> np.ndarray:
        """Boolean mask of the sets that integrated without numerical failure."""
        return self.status == kernels.STATUS_OK

    def channel(self, name: str) -> np.ndarray:
        """One state channel (``'xp'``, ``'p1'``, ...) as an (nsets, n) array."""
        if name not in STATE_NAMES:
            raise ParameterError(f"unknown channel {name!r}; expected one of {STATE_NAMES}")
        return self.states[:, :, STATE_NAMES.index(name)]

    def __getattr__(self, name):
        if name in STATE_NAMES:
            return self.channel(name)
        raise AttributeError(name)

    def summary(self) -> str:
        """Short text description."""
        nf = int((~self.ok).sum())
        return (f"BatchResult: {self.states.shape[0]} sets x {self.t.size} samples; "
                f"{nf} failed; sub-steps per set {int(self.substeps.min())}-"
                f"{int(self.substeps.max())}")


# ----------------------------------------------------------------------------------------
def _as_samples(value, n, name, *, default, zeros=None):
    """A scalar or length-n array -> (base, offsets array).

    ``zeros`` (optional) is a shared read-only array of ``n`` zeros returned as the offsets of
    a constant, instead of a new allocation per channel (the kernels only read offsets).
    """
    if value is None:
        return default, np.zeros(n) if zeros is None else zeros
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ParameterError(f"{name} must be finite, got {float(value)}")
        return float(value), np.zeros(n) if zeros is None else zeros
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim == 0:
        if not np.isfinite(arr):
            raise ParameterError(f"{name} must be finite, got {float(arr)}")
        return float(arr), np.zeros(n) if zeros is None else zeros
    if arr.shape != (n,):
        raise ParameterError(f"{name} must be a scalar or have one value per sample ({n}), "
                             f"got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} contains NaN or inf")
    return float(arr[0]), arr - arr[0]


def _check_u(u):
    u = np.ascontiguousarray(u, dtype=np.float64)
    if u.ndim != 1 or u.size < 2:
        raise ParameterError(f"u must be a 1-D array of at least 2 samples, got shape {u.shape}")
    if not np.all(np.isfinite(u)):
        k = int(np.flatnonzero(~np.isfinite(u))[0])
        raise ParameterError(f"u contains NaN or inf (first at sample {k})")
    return u


def _check_dt(dt):
    if isinstance(dt, bool) or not isinstance(dt, (int, float)) or not np.isfinite(dt) or dt <= 0:
        raise ParameterError(f"dt must be a positive number of seconds, got {dt!r}")
    if dt > 0.1:
        raise ParameterError(f"dt = {dt} s is too coarse for the valve dynamics (expected <= 0.1)")
    return float(dt)


def _check_x0(x0, params, n_sets=None):
    if x0 is None:
        x = equilibrium_state(params)
        return x if n_sets is None else np.tile(x, (n_sets, 1))
    x = np.array(x0, dtype=np.float64)
    if x.shape == (7,):  # the common single-trajectory case, checked on Python floats (fast)
        xp, _, p1, p2 = x[:4].tolist()
        if not all(math.isfinite(v) for v in x.tolist()):
            raise ParameterError("x0 contains NaN or inf")
        if not 0.0 <= xp <= params.L:
            raise ParameterError(f"x0: piston position xp must lie in [0, L = {params.L}] m")
        if not (0.0 <= p1 <= 50e6 and 0.0 <= p2 <= 50e6):
            raise ParameterError("x0: chamber pressures must lie in [0, 50 MPa]")
        return x if n_sets is None else np.tile(x, (n_sets, 1))
    shape_ok = x.shape == (7,) or (n_sets is not None and x.shape == (n_sets, 7))
    if not shape_ok:
        raise ParameterError(f"x0 must have shape (7,) [{', '.join(STATE_NAMES)}]"
                             + ("" if n_sets is None else f" or ({n_sets}, 7)")
                             + f", got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ParameterError("x0 contains NaN or inf")
    xs = x.reshape(-1, 7)
    if np.any(xs[:, 0] < 0) or np.any(xs[:, 0] > params.L):
        raise ParameterError(f"x0: piston position xp must lie in [0, L = {params.L}] m")
    if np.any(xs[:, 2:4] < 0) or np.any(xs[:, 2:4] > 50e6):
        raise ParameterError("x0: chamber pressures must lie in [0, 50 MPa]")
    if n_sets is not None and x.ndim == 1:
        x = np.tile(x, (n_sets, 1))
    return np.ascontiguousarray(x)


def _check_contact(contact):
    if contact is None:
        return None
    vals = getattr(contact, "as_tuple", None)
    vals = tuple(vals()) if callable(vals) else tuple(contact)
    if len(vals) != 4 or not all(np.isfinite(vals)):
        raise ParameterError("contact must be (x_c, k, n, lam) finite numbers or have as_tuple()")
    if vals[1] < 0 or vals[2] < 1 or vals[3] < 0:
        raise ParameterError(f"contact needs k >= 0, n >= 1, lam >= 0, got {vals}")
    return vals


# public keyword-only API, documented in the README and the notebooks (every option named and
# defaulted; simulate_batch takes the same names)
def simulate(  # noqa: PLR0913
        u, params: ServoParams | None = None, *, dt: float = 1e-3, x0=None, ps=None, pt=None,
        mass=None, f_ext=None, options: ModelOptions | None = None, contact=None,
        t0: float = 0.0, substep_factor: float = DEFAULT_SUBSTEP_FACTOR,
        raise_on_failure: bool = True) -> SimResult:
    """Simulate the servo system driven by a sampled valve command (zero-order hold).

    Parameters
    ----------
    u : array_like, shape (n,)
        Valve command (V) at each sample; saturated at ±10 V inside the model.
    params : ServoParams, optional
        Physical parameters; default the thesis values (Tables 1-2).
    dt : float
        Sample period (s), default 1 ms (1 kHz).
    x0 : array_like, shape (7,), optional
        Initial state ``[xp, vp, p1, p2, us, dus, z]``; default the exact equilibrium of
        :func:`~hydrolab.plant.model.equilibrium_state` at mid-stroke.
    ps, pt, mass : float or array_like (n,), optional
        Supply/tank pressure (Pa) and moving mass (kg), constant or per sample (schedules such
        as a supply-pressure step); default from ``params``.
    f_ext : float or array_like (n,), optional
        External force on the piston along +xp (N), held per sample.
    options : ModelOptions, optional
        Leakage model, laminar transition, Eq. 9 sign (see :class:`ModelOptions`).
    contact : tuple (x_c, k, n, lam) or object with ``as_tuple()``, optional
        Hunt–Crossley contact beyond ``x_c`` (see :func:`~hydrolab.plant.kernels.pack_options`).
    t0 : float
        Time of the first sample (s).
    substep_factor : float
        Accuracy factor ``c`` of the adaptive RK4 sub-steps (smaller is more accurate).
    raise_on_failure : bool
        Raise :class:`SimulationError` on numerical failure (default); otherwise return the
        result with NaN from the failing sample on.

    Returns
    -------
    SimResult

    Raises
    ------
    ParameterError
        On invalid arguments.
    SimulationError
        If the integration fails numerically (non-finite state or a pressure outside
        [-10, 100] MPa) and ``raise_on_failure``.

    Notes
    -----
    The valve (Eq. 1) is propagated exactly over each held sample; the other states by RK4
    with stiffness-adaptive sub-steps (:mod:`hydrolab.plant.kernels`). Validated against
    scipy's Radau at rtol 1e-10 (tests/plant/test_validation.py).
    """
    params = ServoParams() if params is None else params
    if not isinstance(params, ServoParams):
        raise ParameterError(f"params must be a ServoParams, got {type(params).__name__}")
    options = _DEFAULT_OPTIONS if options is None else options
    u = _check_u(u)
    dt = _check_dt(dt)
    n = u.size
    zeros = np.zeros(n)  # shared by every constant channel: the kernel only reads offsets
    ps0, dps = _as_samples(ps, n, "ps", default=params.ps, zeros=zeros)
    pt0, dpt = _as_samples(pt, n, "pt", default=params.pt, zeros=zeros)
    m0, dm = _as_samples(mass, n, "mass", default=params.m, zeros=zeros)
    if f_ext is None:
        fext = zeros
    else:
        fext = np.broadcast_to(np.asarray(f_ext, dtype=np.float64), (n,)).copy()
        if not np.all(np.isfinite(fext)):
            raise ParameterError("f_ext contains NaN or inf")
    if (ps0, pt0, m0) != (params.ps, params.pt, params.m):
        try:
            params = params.replace(ps=ps0, pt=pt0, m=m0)
        except ParameterError as exc:
            raise ParameterError(f"ps/pt/mass: {exc}") from None
    if (dm is not zeros or dps is not zeros or dpt is not zeros) and (
            np.any(params.m + dm <= 0) or np.any(params.ps + dps <= params.pt + dpt)):
        raise ParameterError("mass must stay positive and ps above pt over the whole run")
    x = _check_x0(x0, params)
    if not (isinstance(substep_factor, (int, float)) and 0 < substep_factor <= 2.5):
        raise ParameterError(f"substep_factor must be in (0, 2.5], got {substep_factor!r}")
    O = kernels.pack_options(options, _check_contact(contact), substep_factor)
    pl = kernels.plant_pack(params.to_vector(), O, dt)
    out = np.empty((n, 7))
    forces = np.empty(n)
    status, kfail, total, stops = kernels.run_open_loop(
        x, signals(u, dps, dpt, dm, fext), pl, out, forces
    )
    if status != kernels.STATUS_OK and raise_on_failure:
        raise SimulationError(_failure_message(status, kfail, dt, t0))
    t = np.arange(n, dtype=np.float64)
    t *= dt
    t += t0  # = t0 + dt·k, the same bytes as the expression, without temporaries
    cols = {name: out[:, i] for i, name in enumerate(STATE_NAMES)}
    return SimResult(t=t, u=u, F=forces, ps=_level(params.ps, dps, zeros),
                     pt=_level(params.pt, dpt, zeros), mass=_level(params.m, dm, zeros),
                     params=params, options=options, substeps=int(total),
                     time_at_stop=float(stops) * dt, **cols)


def _level(base, offsets, zeros):
    """``base + offsets`` per sample (a constant channel is filled without the addition)."""
    return np.full(zeros.size, base) if offsets is zeros else base + offsets


def _failure_message(status, kfail, dt, t0):
    what = {kernels.STATUS_NONFINITE: "the state became non-finite",
            kernels.STATUS_PRESSURE: "a chamber pressure left [-10, 100] MPa"}[int(status)]
    return (f"simulation diverged at sample {kfail} (t = {t0 + kfail * dt:g} s): {what}; "
            "check the parameters (bulk modulus, volumes, valve gain) and the input")


def params_matrix(params) -> np.ndarray:
    """Stack parameter sets into an (nsets, len(PARAM_NAMES)) matrix in canonical order.

    ``params`` is a sequence of :class:`ServoParams` or an array of canonical vectors.
    """
    if isinstance(params, ServoParams):
        params = [params]
    if isinstance(params, np.ndarray):
        PP = np.array(params, dtype=np.float64, ndmin=2)
        if PP.ndim != 2 or PP.shape[1] != len(PARAM_NAMES):
            raise ParameterError(f"parameter matrix must be (nsets, {len(PARAM_NAMES)}), "
                                 f"got {PP.shape}")
        if not np.all(np.isfinite(PP)):
            raise ParameterError("parameter matrix contains NaN or inf")
        return np.ascontiguousarray(PP)
    sets = list(params)
    if not sets or not all(isinstance(p, ServoParams) for p in sets):
        raise ParameterError("params must be a non-empty sequence of ServoParams or a matrix")
    return np.array([p.to_vector() for p in sets])


def simulate_batch(u, params, *, dt: float = 1e-3, x0=None, ps=None, pt=None, mass=None,
                   f_ext=None, options: ModelOptions | None = None, contact=None,
                   t0: float = 0.0, substep_factor: float = DEFAULT_SUBSTEP_FACTOR
                   ) -> BatchResult:
    """Simulate many parameter sets driven by the same input, in parallel (numba prange).

    Parameters
    ----------
    u : array_like, shape (n,)
        Valve command (V), shared by all sets.
    params : sequence of ServoParams or array (nsets, len(PARAM_NAMES))
        The parameter sets (canonical order for a matrix, see ``ServoParams.to_vector``).
        A matrix is trusted as given (no per-field validation) for speed; build it from
        validated values.
    x0 : array_like (7,) or (nsets, 7), optional
        Initial state(s); default each set's equilibrium at mid-stroke.
    ps, pt, mass : float or array (n,), optional
        If given, override every set's value (a per-sample array gives a schedule);
        default each set's own value.
    dt, f_ext, options, contact, t0, substep_factor
        As in :func:`simulate`.

    Returns
    -------
    BatchResult
        Never raises on numerical failure of a set: such sets are flagged in ``status``.

    Notes
    -----
    Uses all the threads numba is allowed (``numba.set_num_threads``). With the default
    leakage model, no contact and at least :data:`hydrolab.plant.lanes.LANES` sets, the sets
    advance in lock-step blocks of that many, vectorised across sets
    (:mod:`hydrolab.plant.lanes`), one block per thread at a time; otherwise one set per
    thread at a time. Either way each row equals :func:`simulate` of that set bit for bit.
    """
    options = ModelOptions() if options is None else options
    u = _check_u(u)
    dt = _check_dt(dt)
    n = u.size
    PP = params_matrix(params).copy()
    nsets = PP.shape[0]
    for name, value in (("ps", ps), ("pt", pt), ("m", mass)):
        col = PARAM_NAMES.index(name)
        base, _ = _as_samples(value, n, name if name != "m" else "mass", default=None)
        if base is not None:
            PP[:, col] = base
    _, dps = _as_samples(ps, n, "ps", default=None)
    _, dpt = _as_samples(pt, n, "pt", default=None)
    _, dm = _as_samples(mass, n, "mass", default=None)
    fext = np.zeros(n) if f_ext is None else np.broadcast_to(
        np.asarray(f_ext, dtype=np.float64), (n,)).copy()
    ref = ServoParams.from_vector(PP[0])
    if x0 is None:
        X0 = np.array([equilibrium_state(ServoParams.from_vector(row)) for row in PP])
    else:
        X0 = _check_x0(x0, ref, nsets)
    O = kernels.pack_options(options, _check_contact(contact), substep_factor)
    out = np.empty((nsets, n, 7))
    forces = np.empty((nsets, n))
    res = np.zeros((nsets, RUN.size), dtype=np.int64)
    run = lanes.run_batch_lanes if lanes.worthwhile(O, nsets) else kernels.run_batch
    run(X0, signals(u, dps, dpt, dm, fext), kernels.plant_packs(PP, O, dt), out, forces, res)
    t = t0 + dt * np.arange(n)
    outcome = {name: np.ascontiguousarray(res[:, i]) for name, i in RUN._asdict().items()}
    return BatchResult(t=t, u=u, states=out, F=forces, status=outcome["status"],
                       k_fail=outcome["k_fail"], substeps=outcome["substeps"],
                       stop_samples=outcome["stops"])
