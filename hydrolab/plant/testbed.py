"""The virtual test bed: a stand-in for the hydraulic rig that records experiment logs.

A :class:`VirtualTestBed` hides a set of true parameters (default Table 2), integrates the plant
with the simulator's kernel at the DAQ rate, and measures it through sensor models (noise,
16-bit quantisation over each sensor's range, clipping to the range). Scheduled disturbances
(supply-pressure step, added mass, external force) act on the true plant. Logs it records say in
their metadata that they are synthetic, with the seed and the truth, so they are never mistaken
for measurements.

It runs either a whole input program (:meth:`VirtualTestBed.run`) or sample by sample
(:meth:`VirtualTestBed.reset` / :meth:`VirtualTestBed.step`) for closed-loop use.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field

import numpy as np

from hydrolab._checks import lookup
from hydrolab._rng import as_generator
from hydrolab._version import __version__
from hydrolab.errors import ParameterError
from hydrolab.io.logs import ExperimentLog
from hydrolab.plant import kernels
from hydrolab.plant.model import STATE_NAMES, equilibrium_state
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import PARAM_NAMES, ServoParams

SYNTHETIC_SOURCE = "synthetic (hydrolab VirtualTestBed)"


@dataclass(frozen=True)
class SensorModel:
    """Measurement chain of the rig [INFERRED: typical industrial sensors].

    Parameters
    ----------
    pressure_noise : float
        Standard deviation of the pressure transducers' noise (Pa). Default 10 kPa.
    pressure_range : tuple of float
        Transducer range (Pa), quantised to ``bits`` over it; readings are clipped to it.
        Default 0-25 MPa (a 250 bar transducer).
    position_noise : float
        Standard deviation of the position sensor (m). Default 5 µm.
    position_resolution : float
        Position quantum (m). Default 1 µm (a 1 µm linear encoder).
    lvdt_noise : float
        Standard deviation of the spool LVDT signal (V). Default 2 mV.
    lvdt_range : tuple of float
        LVDT signal range (V), default ±10 V, quantised to ``bits``.
    bits : int
        ADC resolution (16).
    """

    pressure_noise: float = 10e3
    pressure_range: tuple = (0.0, 25e6)
    position_noise: float = 5e-6
    position_resolution: float = 1e-6
    lvdt_noise: float = 2e-3
    lvdt_range: tuple = (-10.0, 10.0)
    bits: int = 16

    def __post_init__(self):
        for name in ("pressure_noise", "position_noise", "lvdt_noise", "position_resolution"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ParameterError(f"SensorModel.{name} must be >= 0, got {v!r}")
        for name in ("pressure_range", "lvdt_range"):
            lo, hi = getattr(self, name)
            if not hi > lo:
                raise ParameterError(f"SensorModel.{name} must be (low, high) with low < high")
        if not (isinstance(self.bits, int) and 4 <= self.bits <= 32):
            raise ParameterError(f"SensorModel.bits must be an int in [4, 32], got {self.bits!r}")

    def _adc(self, value, lo, hi):
        q = (hi - lo) / (2**self.bits - 1)
        return np.clip(lo + np.round((value - lo) / q) * q, lo, hi)

    def pressure(self, p, rng):
        """Measured pressure(s): noise, then quantisation and clipping to the range."""
        p = np.asarray(p, dtype=np.float64)
        return self._adc(p + self.pressure_noise * rng.standard_normal(p.shape),
                         *self.pressure_range)

    def position(self, x, rng):
        """Measured position(s): noise, then the encoder quantum."""
        x = np.asarray(x, dtype=np.float64)
        noisy = x + self.position_noise * rng.standard_normal(x.shape)
        if self.position_resolution > 0:
            noisy = np.round(noisy / self.position_resolution) * self.position_resolution
        return noisy

    def lvdt(self, us, rng):
        """Measured spool signal(s): noise, quantisation, clipping to ±10 V."""
        us = np.asarray(us, dtype=np.float64)
        return self._adc(us + self.lvdt_noise * rng.standard_normal(us.shape), *self.lvdt_range)


@dataclass(frozen=True)
class Disturbance:
    """A scheduled disturbance of the true plant.

    Parameters
    ----------
    kind : {"supply_pressure", "mass", "force"}
        ``supply_pressure``: the supply pressure becomes ``value`` (Pa) from ``t_start``;
        ``mass``: the moving mass becomes ``value`` (kg) from ``t_start`` (a load added);
        ``force``: an external force ``value`` (N, along +xp) acts from ``t_start`` to ``t_end``.
    t_start : float
        Start time (s).
    value : float
    t_end : float, optional
        End time (s); default: to the end of the run.
    """

    kind: str
    t_start: float
    value: float
    t_end: float = float("inf")

    def __post_init__(self):
        if self.kind not in ("supply_pressure", "mass", "force"):
            raise ParameterError(f"Disturbance.kind must be supply_pressure, mass or force, "
                                 f"got {self.kind!r}")
        if not (np.isfinite(self.t_start) and np.isfinite(self.value)):
            raise ParameterError("Disturbance t_start and value must be finite")
        if not self.t_end > self.t_start:
            raise ParameterError("Disturbance t_end must be after t_start")
        if self.kind == "mass" and self.value <= 0:
            raise ParameterError(f"a mass disturbance needs a positive mass, got {self.value}")
        if self.kind == "supply_pressure" and self.value <= 0:
            raise ParameterError(f"a supply-pressure disturbance needs p > 0, got {self.value}")


@dataclass(frozen=True)
class Measurement:
    """One DAQ sample: measured signals at time ``t`` (SI units)."""

    t: float
    xp: float
    p1: float
    p2: float
    ps: float
    pt: float
    us: float


class VirtualTestBed:
    """Stand-in for the hydraulic test bed (hidden truth, sensors, disturbances).

    Parameters
    ----------
    truth : ServoParams, optional
        The hidden true parameters; default the thesis values (Table 2).
    sensors : SensorModel, optional
    disturbances : sequence of Disturbance
    options : ModelOptions, optional
        Model options of the true plant.
    contact : tuple (x_c, k, n, lam), optional
        Hunt–Crossley contact of the slider with an object (see :func:`hydrolab.simulate`).
    dt : float
        DAQ sample period (s), default 1 ms.
    seed : int or numpy.random.Generator, optional
        Seed of the sensor noise; the same seed gives the same bytes.
    """

    def __init__(self, truth: ServoParams | None = None, *, sensors: SensorModel | None = None,
                 disturbances=(), options: ModelOptions | None = None, contact=None,
                 dt: float = 1e-3, seed=None):
        self.truth = ServoParams() if truth is None else truth
        if not isinstance(self.truth, ServoParams):
            raise ParameterError("truth must be a ServoParams")
        self.sensors = SensorModel() if sensors is None else sensors
        self.disturbances = tuple(disturbances)
        for d in self.disturbances:
            if not isinstance(d, Disturbance):
                raise ParameterError(f"disturbances must be Disturbance objects, got {d!r}")
        self.options = ModelOptions() if options is None else options
        if not (np.isfinite(dt) and 0 < dt <= 0.01):
            raise ParameterError(f"dt must be in (0, 0.01] s, got {dt!r}")
        self.dt = float(dt)
        self.contact = None if contact is None else tuple(float(c) for c in contact)
        self.seed = seed
        self._rng = as_generator(seed)
        self._P = self.truth.to_vector()
        self._O = kernels.pack_options(self.options, self.contact)
        self._cache = kernels.valve_cache(self._P, self.dt)
        self.reset()

    # -- schedules -------------------------------------------------------------------------
    def schedule(self, t):
        """Supply pressure (Pa), mass (kg) and external force (N) in force at times ``t``."""
        t = np.asarray(t, dtype=np.float64)
        ps = np.full(t.shape, self.truth.ps)
        m = np.full(t.shape, self.truth.m)
        f = np.zeros(t.shape)
        for d in self.disturbances:
            on = (t >= d.t_start - 1e-12) & (t < d.t_end - 1e-12)
            if d.kind == "supply_pressure":
                ps[on] = d.value
            elif d.kind == "mass":
                m[on] = d.value
            else:
                f[on] += d.value
        return ps, m, f

    # -- sample by sample --------------------------------------------------------------------
    def reset(self, x0=None, t0: float = 0.0) -> Measurement:
        """Put the plant in state ``x0`` (default: rest at mid-stroke) and return a measurement."""
        x = equilibrium_state(self.truth) if x0 is None else np.array(x0, dtype=np.float64)
        if x.shape != (7,) or not np.all(np.isfinite(x)):
            raise ParameterError(f"x0 must be 7 finite numbers {STATE_NAMES}")
        self._x = x.copy()
        self._t = float(t0)
        return self.measure()

    @property
    def t(self) -> float:
        """Current time (s)."""
        return self._t

    @property
    def true_state(self) -> np.ndarray:
        """A copy of the hidden true state ``[xp, vp, p1, p2, us, dus, z]``."""
        return self._x.copy()

    def set_true_value(self, name: str, value: float) -> None:
        """Change one hidden true parameter of the running plant from the next sample on (a
        drift such as a seal warming up; the caller sets it before each sample).

        ``truth`` keeps the values the run started from; the valve cache is rebuilt.

        Raises
        ------
        ParameterError
            If ``name`` is not a parameter name or ``value`` is not finite.
        """
        if name not in PARAM_NAMES:
            raise ParameterError(f"unknown parameter {name!r}; expected one of "
                                 f"{', '.join(PARAM_NAMES)}")
        if not np.isfinite(value):
            raise ParameterError(f"value of {name} must be finite, got {value!r}")
        self._P[PARAM_NAMES.index(name)] = float(value)
        self._cache = kernels.valve_cache(self._P, self.dt)

    def measure(self) -> Measurement:
        """Measure the current state through the sensors."""
        ps, _, _ = self.schedule(self._t)
        rng, s = self._rng, self.sensors
        return Measurement(
            t=self._t, xp=float(s.position(self._x[0], rng)),
            p1=float(s.pressure(self._x[2], rng)), p2=float(s.pressure(self._x[3], rng)),
            ps=float(s.pressure(ps, rng)), pt=float(s.pressure(self.truth.pt, rng)),
            us=float(s.lvdt(self._x[4], rng)),
        )

    def step(self, u: float) -> Measurement:
        """Apply command ``u`` (V) for one sample and return the measurement at the next one.

        Raises
        ------
        SimulationError
            If the true plant's integration fails numerically.
        """
        from hydrolab.errors import SimulationError

        ps, m, f = self.schedule(self._t)
        r = kernels.step_sample(self._x, float(u), float(ps), self.truth.pt, float(m), float(f),
                                self._P, self._O, self.dt, self._cache)
        if r < 0:
            raise SimulationError(f"test bed plant diverged at t = {self._t:g} s")
        self._t += self.dt
        return self.measure()

    # -- whole programs ----------------------------------------------------------------------
    def run(self, u, *, x0=None, name: str = "", meta=None) -> ExperimentLog:
        """Run an input program and record an :class:`~hydrolab.io.logs.ExperimentLog`.

        Parameters
        ----------
        u : array_like (n,)
            Valve command (V) per sample.
        x0 : array_like (7,), optional
            Initial true state; default rest at mid-stroke.
        name : str
            Experiment name, recorded in the metadata.
        meta : dict, optional
            Extra metadata.
        """
        from hydrolab.plant.simulate import simulate

        u = np.asarray(u, dtype=np.float64)
        n = u.size
        t = np.arange(n) * self.dt
        ps, m, f = self.schedule(t)
        x0 = equilibrium_state(self.truth) if x0 is None else np.asarray(x0, dtype=np.float64)
        res = simulate(u, self.truth, dt=self.dt, x0=x0, ps=ps, mass=m, f_ext=f,
                       options=self.options, contact=self.contact)
        rng, s = self._rng, self.sensors
        cols = dict(
            t=t, u=u, us=s.lvdt(res.us, rng), xp=s.position(res.xp, rng),
            p1=s.pressure(res.p1, rng), p2=s.pressure(res.p2, rng), ps=s.pressure(ps, rng),
            pt=s.pressure(np.full(n, self.truth.pt), rng),
        )
        if self.contact is not None or any(d.kind == "force" for d in self.disturbances):
            cols["F"] = res.F + f
        self._x = res.state[-1].copy()
        self._t = float(t[-1])
        return ExperimentLog.from_arrays(meta=self._meta(name, x0, meta, res), **cols)

    def _meta(self, name, x0, extra, res):
        md = {
            "hydrolab-log": 1,
            "mass_kg": self.truth.m,
            "supply_pressure_pa": self.truth.ps,
            "tank_pressure_pa": self.truth.pt,
            "sample_rate_hz": 1.0 / self.dt,
            "source": SYNTHETIC_SOURCE,
            "experiment": name or "custom",
            "seed": json.dumps(self.seed if isinstance(self.seed, (int, type(None))) else
                               "generator"),
            "truth": json.dumps(self.truth.to_dict()),
            "true_x0": json.dumps(dict(zip(STATE_NAMES, map(float, x0), strict=True))),
            "model_options": json.dumps(asdict(self.options)),
            "sensors": json.dumps(asdict(self.sensors)),
            "disturbances": json.dumps([asdict(d) for d in self.disturbances]),
            "time_at_stop_s": res.time_at_stop,
            "hydrolab_version": __version__,
        }
        if self.contact is not None:
            md["contact"] = json.dumps(self.contact)
        md.update(extra or {})
        return md


# ------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class NamedExperiment:
    """A reproducible experiment: plant configuration, input program and default seed."""

    name: str
    description: str
    mass: float
    ps: float
    duration: float
    program: str
    seed: int
    xp0: float = 0.5
    p1_fraction: float = 0.4
    disturbances: tuple = field(default_factory=tuple)

    def inputs(self, dt: float = 1e-3) -> np.ndarray:
        """The valve command program (V) per sample."""
        n = int(round(self.duration / dt))
        t = np.arange(n) * dt
        if self.program == "square":
            # ±0.8 V square wave, 0.5 s half-period, after 0.2 s at rest
            u = 0.8 * np.sign(np.sin(2 * np.pi * (t - 0.2) / 1.0))
            u[t < 0.2] = 0.0
            return u
        if self.program == "chirp":
            # 1.5 V chirp, 0.5 -> 5 Hz
            f0, f1 = 0.5, 5.0
            phase = 2 * np.pi * (f0 * t + 0.5 * (f1 - f0) / self.duration * t**2)
            return 1.5 * np.sin(phase)
        if self.program == "multisine":
            rng = np.random.default_rng(self.seed + 1000)
            f = rng.uniform(0.5, 8.0, 6)
            ph = rng.uniform(0, 2 * np.pi, 6)
            a = 1.0 / np.sqrt(f)
            u = (a[:, None] * np.sin(2 * np.pi * f[:, None] * t + ph[:, None])).sum(0)
            return 1.5 * u / np.abs(u).max()
        if self.program == "steps":
            u = np.zeros(n)
            for t_on, level in ((0.2, 1.0), (1.2, -1.0), (2.2, 0.5), (3.2, -0.5), (4.2, 0.0)):
                u[t >= t_on] = level
            return u
        raise ParameterError(f"unknown input program {self.program!r}")

    def initial_state(self, params: ServoParams) -> np.ndarray:
        """Rest at ``xp0`` with force-balanced pressurised chambers (p1 A1 = p2 A2)."""
        p1 = self.p1_fraction * params.ps
        x = equilibrium_state(params, self.xp0)
        x[2] = p1
        x[3] = p1 * params.A1 / params.A2
        x[6] = 0.0
        return x

    def testbed(self, truth: ServoParams | None = None, *, seed=None, sensors=None,
                options: ModelOptions | None = None):
        """A :class:`VirtualTestBed` configured for this experiment (``options``: the true
        plant's model options, default :class:`ModelOptions`)."""
        truth = (ServoParams() if truth is None else truth).replace(m=self.mass, ps=self.ps)
        return VirtualTestBed(truth, sensors=sensors, disturbances=self.disturbances,
                              seed=self.seed if seed is None else seed, options=options)

    def run(self, truth: ServoParams | None = None, *, seed=None, sensors=None,
            dt: float = 1e-3, options: ModelOptions | None = None) -> ExperimentLog:
        """Record this experiment on a fresh test bed."""
        tb = self.testbed(truth, seed=seed, sensors=sensors, options=options)
        return tb.run(self.inputs(dt), x0=self.initial_state(tb.truth), name=self.name,
                      meta={"description": self.description})


#: The named experiments of ``hydrolab testbed --experiment``: the three validation cases of
#: Fig. 2 (docs/model.md §2.5: mass and supply pressure FOUND; the input programs INFERRED — the
#: thesis
#: says only "different valve inputs") and two identification/teaching experiments.
EXPERIMENTS: dict[str, NamedExperiment] = {
    e.name: e
    for e in (
        NamedExperiment("fig2-case1", "Fig. 2 case 1: 210 kg, ps 11 MPa, square-wave valve input",
                        210.0, 11e6, 5.0, "square", seed=1),
        NamedExperiment("fig2-case2", "Fig. 2 case 2: 238 kg, ps 11 MPa, chirp valve input",
                        238.0, 11e6, 5.0, "chirp", seed=2),
        NamedExperiment("fig2-case3", "Fig. 2 case 3: 238 kg, ps 12 MPa, multi-sine valve input",
                        238.0, 12e6, 5.0, "multisine", seed=3),
        NamedExperiment("steps", "valve steps ±1 V, thesis plant (210 kg, 14 MPa)",
                        210.0, 14e6, 5.0, "steps", seed=4),
        NamedExperiment("supply-drop", "square-wave input with a supply step 14 -> 11 MPa at 2.5 s",
                        210.0, 14e6, 5.0, "square", seed=5,
                        disturbances=(Disturbance("supply_pressure", 2.5, 11e6),)),
    )
}


def get_experiment(name: str) -> NamedExperiment:
    """Look up a named experiment (``hydrolab testbed --list`` shows them)."""
    return lookup("experiment", name, EXPERIMENTS)
