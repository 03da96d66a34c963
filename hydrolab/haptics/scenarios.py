"""Named teleoperation scenarios (docs/model.md §12.4) and :func:`teleoperate`, the one entry point
of the
CLI and the notebooks.

* ``ball-contact`` — §7.7 haptic test (force disturbance; Figs. 43–45): the operator moves the
  stylus forward, the slider closes the 20 mm gap and squeezes the test ball, the operator holds,
  then moves back (a simple contact with forward and backward movement).
* ``wall`` — the same movement against a stiff wall: the contact force is set by the cylinder's
  pressure limit, the rendered stiffness far exceeds the PHANTOM's (a stability probe).
* ``free`` — the same movement in free space: the reflected force must stay ≈ 0.
* ``sweep`` — §7.8 high-frequency test: the operator moves with rising frequency (0.2 → 4 Hz);
  tracking error, reflected-force error, valve saturation, stability.
* ``contact-sweep`` — §7.8 high-frequency test in contact (Fig. 45): the operator presses the
  slider into the test ball as in ``ball-contact``, then sweeps ±2 mm around the held stylus
  position with the frequency rising from 0.5 to 4 Hz, staying in contact (the commanded
  slider stays ≥ 10 mm past the ball's surface).
* ``step`` — a 10 mm stylus step in free space (the slave's step response through the loop).

Every scenario value is INFERRED (the thesis's inputs were not available).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from hydrolab._checks import lookup
from hydrolab._rng import as_generator
from hydrolab._version import __version__
from hydrolab.errors import ParameterError, SimulationError
from hydrolab.haptics import teleop
from hydrolab.haptics.contact import FreeSpace, StiffWall, TestBall
from hydrolab.haptics.device import PhantomSpec, ScriptedOperator, SimulatedPhantom
from hydrolab.haptics.results import TeleopResult, compute_metrics
from hydrolab.haptics.supervised import SwitchSupervisor, TeleopSwitchSettings
from hydrolab.haptics.teleop import SensorSetup, TeleopSettings

__all__ = ["Scenario", "SCENARIOS", "get_scenario", "teleoperate", "warm_up"]


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A reproducible teleoperation experiment.

    Parameters
    ----------
    name, description : str
    environment : TestBall, StiffWall or FreeSpace
    operator : ScriptedOperator
    duration : float
        Default length (s).
    steady : (t0, t1) or None
        Steady-state window (s) of the metrics (the end of the contact hold).
    settings : TeleopSettings
    """

    name: str
    description: str
    environment: object
    operator: ScriptedOperator
    duration: float
    steady: tuple | None = None
    settings: TeleopSettings = dataclasses.field(default_factory=TeleopSettings)

    def __post_init__(self):
        if not (isinstance(self.duration, (int, float)) and 0 < self.duration <= 3600):
            raise ParameterError(f"scenario duration must be in (0, 3600] s, got "
                                 f"{self.duration!r}")


def _contact_op(amplitude, hold=3.0):
    return ScriptedOperator(kind="contact", amplitude=amplitude, t_start=0.2, ramp=1.0,
                            hold=hold)


#: steady window: the last 0.5 s before the backward movement starts (t = 0.2 + 1 + 3 s)
_STEADY = (3.7, 4.2)

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario("ball-contact", "§7.7 haptic test: squeeze the test ball, hold, release "
             "(Figs. 43-45)", TestBall(), _contact_op(0.014), 6.0, _STEADY),
    Scenario("wall", "the same movement against a stiff wall (2e7 N/m)", StiffWall(),
             _contact_op(0.012), 6.0, _STEADY),
    Scenario("free", "the same movement in free space (no contact)", FreeSpace(),
             _contact_op(0.014), 6.0, None),
    Scenario("sweep", "§7.8 high-frequency test: 10 mm stylus sweep 0.2 -> 4 Hz in free space",
             FreeSpace(), ScriptedOperator(kind="sweep", amplitude=0.01, t_start=0.2, f0=0.2,
                                           f1=4.0), 10.0, None),
    Scenario("contact-sweep", "§7.8 high-frequency test in contact: press into the test ball, "
             "then a ±2 mm stylus sweep 0.5 -> 4 Hz (Fig. 45)", TestBall(),
             ScriptedOperator(kind="contact-sweep", amplitude=0.014, t_start=0.2, ramp=1.0,
                              f0=0.5, f1=4.0, sweep_amplitude=0.002), 8.0, None),
    Scenario("step", "10 mm stylus step in free space", FreeSpace(),
             ScriptedOperator(kind="step", amplitude=0.01, t_start=0.2), 3.0, None),
)}


def get_scenario(name: str) -> Scenario:
    """A scenario of :data:`SCENARIOS` by name."""
    return lookup("scenario", name, SCENARIOS)


def _env_dict(env):
    d = {"name": env.name, "type": type(env).__name__}
    for key in ("gap", "k", "n", "lam"):
        if hasattr(env, key):
            d[key] = float(getattr(env, key))
    return d


_WARM = False


def warm_up() -> None:
    """Compile (or load from numba's cache) the loop's kernels with a two-tick run, so that
    timings — lock-step speed, real-time jitter — measure the loop, not the compiler."""
    global _WARM
    if _WARM:
        return
    st = TeleopSettings()
    dev = SimulatedPhantom(duration=0.01)
    loop = teleop.prepare(2, st, FreeSpace(), SensorSetup(), seed=0, xm0=0.0)
    teleop.run_lockstep(loop, dev)
    dev = SimulatedPhantom(duration=0.01)
    loop = teleop.prepare(2, st, FreeSpace(), SensorSetup(), seed=0, xm0=0.0)
    teleop.run_device(loop, dev)
    _WARM = True


def teleoperate(scenario: Scenario | str = "ball-contact", *, duration: float | None = None,
                sensor: SensorSetup | None = None, settings: TeleopSettings | None = None,
                phantom: PhantomSpec | None = None, seed=0, realtime: bool = False,
                device=None, supervisor=None, params=None, switch=None) -> TeleopResult:
    """Run a teleoperation scenario and measure it.

    Parameters
    ----------
    scenario : Scenario or str
        A :class:`Scenario` or a name of :data:`SCENARIOS`. Another environment or operator:
        ``dataclasses.replace(get_scenario(name), environment=..., operator=...)``.
    duration : float, optional
        Seconds (default the scenario's).
    sensor : SensorSetup, optional
        True sensor and the calibration applied (default a perfectly calibrated synthetic
        Omega160).
    settings : TeleopSettings, optional
        Override the scenario's.
    phantom : PhantomSpec, optional
        The simulated PHANTOM's specification (default the Premium 1.5 6-DOF's).
    seed : int or Generator
        Sensor and encoder noise; the same seed gives the same bytes in lock-step mode.
    realtime : bool
        Hold the 1 kHz tick to the wall clock (Python tick loop) and report jitter; otherwise
        lock-step (compiled, as fast as the CPU allows).
    device : HapticDevice, optional
        A device other than the simulated PHANTOM (then the tick loop of
        :func:`~hydrolab.haptics.teleop.run_device` is used).
    supervisor : callable, optional
        Gain supervisor (see :func:`~hydrolab.haptics.teleop.run_lockstep`).
    params : ServoParams, optional
        Slider parameters (default Tables 1–2).
    switch : bool or TeleopSwitchSettings, optional
        Put the slave under the intelligent switch
        (:class:`~hydrolab.haptics.supervised.SwitchSupervisor`: search rounds on the
        simulator, gated hand-overs, the probation monitor); ``True`` for the default
        :class:`~hydrolab.haptics.supervised.TeleopSwitchSettings`. Lock-step mode with the
        simulated PHANTOM only. The events are in the result's ``events``, its CSV metadata
        and JSON; the columns ``g_<name>`` and ``event`` are added.

    Returns
    -------
    TeleopResult
        ``success`` False (NaN from the failure on) if the plant diverged; with ``switch`` its
        ``supervisor`` attribute is the :class:`~hydrolab.haptics.supervised.SwitchSupervisor`
        (requests and proposals of every round; not saved), else None.
    """
    sc, st, env, op, sensor, T, n = _resolve(scenario, settings, sensor, duration)
    switch = _switch_settings(switch, realtime=realtime, device=device, supervisor=supervisor)
    warm_up()
    rng = as_generator(seed)
    if device is None:
        device = SimulatedPhantom(phantom, op, scheduler_rate=1.0 / st.dt, duration=T + st.dt)
    xm0 = float(device.position()[0])
    loop = teleop.prepare(n, st, env, sensor, seed=rng, xm0=xm0, params=params)
    sup = None
    if switch is not None:
        sup = SwitchSupervisor(loop, switch, seed=seed if isinstance(seed, int) else int(
            rng.integers(2**63)))
        supervisor = sup
    success, message, timing, wall = _run(loop, device, realtime=realtime,
                                          supervisor=supervisor, sup=sup)
    cols = _logged_columns(loop, rng, sup)
    sm = sensor.true
    if success:
        metrics = compute_metrics(
            cols, Kx=st.position_scale, Kf=st.force_scale, x0=st.slave_start, xm0=xm0,
            u_max=st.controller.u_max, force_clip=st.force_clip, v_range=sm.v_range,
            lsb=sm.lsb, tol=st.passivity_tolerance, steady=sc.steady if duration is None
            or (sc.steady and sc.steady[1] <= T) else None, dt=st.dt)
    else:
        metrics = {"duration_s": T, "stable": False, "message": message}
    if timing is not None and realtime:
        metrics["timing"] = _timing_metrics(timing, n, st.dt)
    else:
        metrics["speed_x_realtime"] = float(T / wall) if wall > 0 else float("inf")
    meta = {
        "scenario": sc.name, "description": sc.description, "environment": env.name,
        "environment_model": _env_dict(env), "operator": op.to_dict(),
        "calibration": sensor.label, "calibration_axial_gain_error":
            sensor.axial_gain_error(),
        "sensor": {"name": sm.name, "serial": sm.serial}, "seed": seed if isinstance(
            seed, (int, type(None))) else "generator",
        "settings": st.to_dict(), "params": loop.params.to_dict(), "dt": st.dt, "xm0": xm0,
        "mode": "realtime" if realtime else ("device" if timing else "lock-step"),
        "hydrolab_version": __version__,
    }
    if sup is not None:
        meta["switch"] = sup.meta()
    return TeleopResult(cols, metrics, meta, success=success, message=message, supervisor=sup)


def _resolve(scenario, settings, sensor, duration):
    """The scenario with the caller's overrides, checked: ``(scenario, settings, environment,
    operator, sensor, duration, ticks)``."""
    sc = get_scenario(scenario) if isinstance(scenario, str) else scenario
    if not isinstance(sc, Scenario):
        raise ParameterError("scenario must be a Scenario or a scenario name")
    st = sc.settings if settings is None else settings
    if not isinstance(st, TeleopSettings):
        raise ParameterError("settings must be a TeleopSettings")
    env, op = sc.environment, sc.operator
    sensor = SensorSetup() if sensor is None else sensor
    if not isinstance(sensor, SensorSetup):
        raise ParameterError("sensor must be a SensorSetup")
    T = sc.duration if duration is None else duration
    if not (isinstance(T, (int, float)) and 0 < T <= 3600):
        raise ParameterError(f"duration must be in (0, 3600] s, got {T!r}")
    n = int(round(T / st.dt))
    if n < 2:
        raise ParameterError(f"duration {T} s is shorter than two ticks")
    return sc, st, env, op, sensor, T, n


def _switch_settings(switch, *, realtime, device, supervisor):
    """``switch`` as a :class:`TeleopSwitchSettings` (``True``: the default) or None, checked
    against the other arguments."""
    if switch is None or switch is False:
        return None
    if switch is True:
        switch = TeleopSwitchSettings()
    if not isinstance(switch, TeleopSwitchSettings):
        raise ParameterError("switch must be True, False, None or a TeleopSwitchSettings")
    if realtime or device is not None:
        raise ParameterError("switch: the supervised run is lock-step with the simulated "
                             "PHANTOM only (no realtime, no other device)")
    if supervisor is not None:
        raise ParameterError("give either switch or supervisor, not both")
    return switch


def _run(loop, device, *, realtime, supervisor, sup):
    """Run the loop (lock-step with the simulated PHANTOM, else the device tick loop):
    ``(success, message, timing or None, wall-clock seconds)``."""
    success, message = True, "ok"
    timing = None
    t_wall = time.perf_counter()
    try:
        if realtime or not isinstance(device, SimulatedPhantom):
            timing = teleop.run_device(loop, device, realtime=realtime)
        else:
            teleop.run_lockstep(loop, device, supervisor=supervisor,
                                **({} if sup is None else {"segment": sup.segment}))
    except SimulationError as exc:
        success, message = False, str(exc)
    if sup is not None and success:
        sup.finish(loop.rec)
    return success, message, timing, time.perf_counter() - t_wall


def _logged_columns(loop, rng, sup) -> dict:
    """The recorded columns plus what the rig's transducers measure (``us``, ``p1``, ``p2``,
    ``ps``, ``pt``, noise drawn from ``rng`` in this order); under the switch, what it
    measured."""
    n = loop.rec.shape[0]
    cols = {name: loop.rec[:, i].copy() for i, name in enumerate(teleop.COLUMNS)}
    rig = loop.rig
    p = loop.params
    cols["us"] = rig.lvdt(np.nan_to_num(cols["us_true"]), rng)
    cols["p1"] = rig.pressure(np.nan_to_num(cols["p1_true"]), rng)
    cols["p2"] = rig.pressure(np.nan_to_num(cols["p2_true"]), rng)
    cols["ps"] = rig.pressure(np.full(n, p.ps), rng)
    cols["pt"] = rig.pressure(np.full(n, p.pt), rng)
    if sup is not None:   # what the switch measured is what is logged
        cols.update(sup.columns())
        for key, val in sup.measured.items():
            cols[key] = val.copy()
    return cols


def _timing_metrics(timing, n, dt) -> dict:
    """Jitter, compute time and deadline misses of a real-time run (µs)."""
    late = timing["tick_start_late"] * 1e6
    comp = timing["compute"] * 1e6
    return {
        "ticks": int(n), "rate_hz": 1.0 / dt,
        "jitter_p50_us": float(np.percentile(late, 50)),
        "jitter_p99_us": float(np.percentile(late, 99)),
        "jitter_max_us": float(late.max()),
        "deadline_misses": int(timing["deadline_misses"]),
        "compute_p50_us": float(np.percentile(comp, 50)),
        "compute_p99_us": float(np.percentile(comp, 99)),
        "wall_time_s": float(timing["wall_time"]),
        "scheduler": timing["scheduler"],
    }
