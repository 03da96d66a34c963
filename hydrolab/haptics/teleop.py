"""The bilateral teleoperation loop at 1 kHz: PHANTOM master, hydraulic slave, F/T sensor
force reflection, passivity observer (docs/model.md §12.3; thesis §7.4–7.8, Fig. 43).

One tick ``k`` (``t_k = k·h``, ``h`` = 1 ms), in this order, for every loop the same:

1. **Master** (servo frame of the device): read the stylus position ``x_m,k`` (quantised);
   estimate its velocity ``v̂_m`` (dirty derivative, ``τ_v``); command
   ``F_cmd = clip(F_refl − b·v̂_m, ±F_clip)`` along the mapped axis, where ``F_refl`` is the
   reflected force computed by the slave in tick ``k−1`` (one-sample delay) and ``b`` the
   virtual damping; the device then applies it for the tick (saturation, thermal limit).
2. **Position channel** (master → slave) with the reading of tick ``k−1`` (one-sample delay):
   ``x_t = x_0 + K_x (x_m,k−1 − x_m,0)``; a backlash deadband of ``K_x·d`` (tremor and encoder
   chatter); a rate limit ``|Δx_ref| ≤ r·h``; clipped to the stroke less a margin → ``x_ref,k``.
3. **Slave controller**: :func:`hydrolab.control.law.ctrl_step` — the very law of
   :class:`hydrolab.control.Controller` — on the measured slider position (encoder noise and
   quantum of :class:`hydrolab.plant.testbed.SensorModel`), with the gains of the tick (a
   supervisor such as the intelligent switch may hand over new gains between segments; the
   hand-over is blended with :func:`hydrolab.control.law.blend_weight`).
4. **Sensor** (slave → master): the contact force ``F_k`` on the slider (the environment's
   Hunt–Crossley law, :mod:`hydrolab.haptics.contact`) is the wrench ``(0, 0, F, r×F)`` on the
   F/T sensor; the sensor model (:class:`hydrolab.calibration.SensorModel`: sensitivity
   ``K = C_true⁻¹``, second-order terms, zero drift, noise, ±10 V clip, 16-bit ADC) turns it
   into six gauge voltages; the *calibration matrix in use* ``C`` and the tare ``V̄0`` (mean of
   no-load readings before the run) give the wrench ``C (V − V̄0)``; its z component, low-pass
   filtered (first order, ``f_c``), is ``F_sensor``. ``F_refl = K_f·F_sensor`` goes to the master
   at tick ``k+1``. A miscalibrated ``C`` therefore shows directly as a haptic force error.
5. **Plant**: :func:`hydrolab.plant.kernels.step_sample` integrates the slider over the tick
   with the contact force inside its RK4 sub-steps.

Signs: along the slider axis ``+x`` (the device's ``+x``); ``F ≤ 0`` is the environment pushing
the slider back; so ``F_refl = K_f F_sensor ≤ 0`` pushes the operator's hand back.

**Passivity observer** (Hannaford & Ryu 2002) at the master port: the energy the operator has put
into the teleoperator (device + loop + slave + environment, seen as a one-port),
``E_obs(k) = −h Σ_{j≤k} F_cmd,j v̂_m,j``. A passive loop keeps ``E_obs ≥ 0``; ``E_obs < −tol``
means the loop has *injected* energy into the operator's hand; the first such time is reported.

Lock-step mode runs the whole tick (simulated device, operator, slave, sensor, plant) in one
compiled kernel (:func:`run_lockstep`) — deterministic: the same seed gives the same bytes.
The protocol path (:func:`run_device`) drives any :class:`~hydrolab.haptics.device.HapticDevice`
tick by tick from Python through the same compiled slave tick, optionally against the wall clock
(``realtime=True``: each tick starts at its 1 ms deadline; jitter and deadline misses are
measured).

References
----------
.. [1] B. Hannaford, J.-H. Ryu, "Time-domain passivity control of haptic interfaces",
       *IEEE Trans. Robotics and Automation* 18(1), 1–10, 2002.
.. [2] D. A. Lawrence, "Stability and transparency in bilateral teleoperation",
       *IEEE Trans. Robotics and Automation* 9(5), 624–637, 1993 (position–force architecture,
       scaling, the transparency criterion ``x_s → K_x x_m``, ``F_m → K_f F_s``).
.. [3] J. E. Colgate, G. Schenkel, "Passivity of a class of sampled-data systems: application to
       haptic interfaces", *J. Robotic Systems* 14(1), 37–47, 1997 (virtual damping).
"""

from __future__ import annotations

import dataclasses
import gc
import math
import os
import time

import numba as nb
import numpy as np

from hydrolab._checks import check_real
from hydrolab._layout import layout
from hydrolab._rng import as_generator
from hydrolab.calibration.sensor import SensorModel, synthetic_omega160
from hydrolab.control.controllers import ControllerSpec, Gains
from hydrolab.control.law import MAX_GAINS, N_SETTINGS, N_STATE, blend_weight, ctrl_step
from hydrolab.errors import ParameterError, SimulationError
from hydrolab.haptics import device as dv
from hydrolab.haptics.contact import SENSOR_OFFSET
from hydrolab.plant import kernels as pk
from hydrolab.plant.model import equilibrium_state
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.packs import N_OPTIONS, N_PARAMS, PL
from hydrolab.plant.params import ServoParams
from hydrolab.plant.testbed import SensorModel as RigSensors

__all__ = ["TeleopSettings", "SensorSetup", "HandOver", "run_lockstep", "run_device", "prepare",
           "COLUMNS", "COL", "DEFAULT_GAINS"]

_jit_inline = nb.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
_jit = nb.njit(cache=True, fastmath=False, error_model="numpy")

#: Default slave controller: PI, Kp = 200 V/m, Ki = 2000 V/(m s) [INFERRED: well damped on the
#: thesis plant at the 3.5 MPa of the haptic tests; the integral removes the steady position
#: error a P controller keeps in contact (the valve must stay open to feed the leakage,
#: so ``e = u/Kp ≠ 0``; ≈ 0.3 mm with Kp = 200 on the test ball)].
DEFAULT_GAINS = (200.0, 2000.0)

#: Teleoperation parameters of the compiled tick (``tp``): position and force scales, slave
#: start and stylus origin (m), rate limit (m/s), deadband (m, master side), force clip (N),
#: virtual damping (N s/m), force low-pass factor, velocity-estimate time constant (s),
#: reference limits (m), blend ticks, encoder quantum and noise (m); the slave controller's law
#: code, its number of gains and its settings (layout :data:`hydrolab.control.law.CS`).
TP = layout("TeleopPack", ("kx", "kf", "x0", "xm0", "rate", "db", "clip", "bv", "af", "tauv",
                           "xmin", "xmax", "nblend", "pres", "pnoise", "kind", "n_gains",
                           ("cs", N_SETTINGS)))
#: Teleoperation state (``ts``, what the loop carries from tick to tick): delayed stylus
#: reading, reference, deadband-held target, filtered sensor force, master velocity estimate,
#: last stylus reading, pending reflected force, passivity-observer energy, blend tick,
#: commanded force, initialised flag; the slider's plant state (7), the controller state, the
#: gains applied, and the blend's start and target gains (``n_gains`` of each gain slot used).
TS = layout("TeleopState", ("xmd", "xref", "held", "fs", "vm", "xmlast", "pend", "e", "blk",
                            "fcmd", "init", ("x", 7), ("c", N_STATE), ("g", MAX_GAINS),
                            ("gfrom", MAX_GAINS), ("gto", MAX_GAINS)))
#: The F/T sensor in the loop (``sen``, :func:`sensor_pack`): sensitivity ``K`` (6×6, row
#: major), second-order coefficients (6×21, row major), bias and drift rate of the six gauges
#: (V, V/s), the z row of the calibration matrix in use, the tare (V), the full-scale wrench
#: (N, N·m), the contact point's offset from the sensor origin (m), gauge voltage range (V),
#: ADC LSB (V), quantise flag, second-order flag.
SEN = layout("SensorPack", (("K", 36), ("Q", 126), ("bias", 6), ("drift", 6), ("cz", 6),
                            ("tare", 6), ("full_scale", 6), ("offset", 3), "vr", "lsb", "quant",
                            "so"))
#: Per-tick inputs (``inputs``, one row per tick): the operator's hand target (3, m) and its
#: velocity (3, m/s), grasp stiffness (N/m) and damping (N s/m) (lock-step mode), the six
#: gauges' noise (V) and the slider encoder's standard-normal noise.
TICK = layout("TickInputs", (("xh", 3), ("vh", 3), "kh", "bh", ("gauge_noise", 6),
                             "encoder_noise"))

#: Recorded columns, in order (SI units): time; hand profile, measured and true master
#: position (m); reference, true and measured slider position (m), slider velocity (m/s);
#: raw and saturated valve command (V); spool (V); chamber pressures (Pa); true contact force,
#: calibrated sensor force (N, slider side); reflected force before damping, force commanded
#: to the device, force the device exerted (N, master side); master velocity estimate (m/s);
#: passivity-observer energy (J); device thermal state (N²) and limit flag; six gauge volts.
COLUMNS = ("t", "xh", "xm", "xm_true", "xref", "xp_true", "xp", "vp", "v", "u", "us_true",
           "p1_true", "p2_true", "F", "Fsensor", "Frefl", "Fm", "Fdev", "vm", "E", "q_thermal",
           "limited", "g0", "g1", "g2", "g3", "g4", "g5")
#: Column offsets of the record (``rec[k, COL.xref]``), from :data:`COLUMNS`.
COL = layout("RecordColumns", COLUMNS)


@dataclasses.dataclass(frozen=True)
class TeleopSettings:
    """Settings of the bilateral loop (docs/model.md §12.3) [INFERRED values unless noted].

    Parameters
    ----------
    position_scale : float
        ``K_x`` (m of slider per m of stylus); 2.5 (docs/model.md §12.3: 2.5–5).
    force_scale : float
        ``K_f`` (N on the hand per N of contact); 5·10⁻⁴, so that 2.8 kN — the largest force of
        the cylinder at 3.5 MPa (``ps·A1``) — maps to the PHANTOM's continuous 1.4 N.
    slave_start : float
        Slider start position ``x_0`` (m); mid-stroke.
    rate_limit : float
        Largest reference speed (m/s); 0.3.
    deadband : float
        Backlash deadband on the stylus position (m, master side); 0.03 mm — one encoder count,
        so the reference does not chatter on quantisation.
    force_clip : float
        Hard clip of the commanded force (N); the PHANTOM peak force 8.5 N (docs/model.md §12.3).
    virtual_damping : float
        ``b`` (N·s/m) of the master-side damping ``−b v̂_m``; 2.
    force_cutoff_hz : float
        Cut-off (Hz) of the first-order low-pass on the sensor force; 100.
    velocity_tau : float
        Time constant (s) of the stylus velocity estimate; 5 ms.
    supply_pressure : float
        Pa; 3.5 MPa as in the dynamic test of :mod:`hydrolab.calibration.dynamic` (keeps the
        cylinder's force, ≤ ps·A1 = 2.8 kN, inside the Omega160's Fz range).
    controller : ControllerSpec
        Slave position controller (default PI at 1 ms, clamping anti-windup).
    gains : tuple of float
        Its θ (default :data:`DEFAULT_GAINS`).
    stroke_margin : float
        The reference is kept this far (m) from the end stops.
    tare_samples : int
        No-load sensor readings averaged for the tare before the run.
    passivity_tolerance : float
        ``E_obs`` below ``−tol`` (J) counts as energy injected (sensor and encoder noise make
        tiny excursions of a passive loop); 1 mJ.
    blend : float
        Seconds over which a gain hand-over by a supervisor is blended (docs/model.md §8.2 step 5).
    dt : float
        Tick (s); 1 ms (the 1 kHz of HDAPI, the slider loop and the sensor, docs/model.md §12.3).
    """

    position_scale: float = 2.5
    force_scale: float = 5e-4
    slave_start: float = 0.5
    rate_limit: float = 0.3
    deadband: float = 0.03e-3
    force_clip: float = 8.5
    virtual_damping: float = 2.0
    force_cutoff_hz: float = 100.0
    velocity_tau: float = 0.005
    supply_pressure: float = 3.5e6
    controller: ControllerSpec = dataclasses.field(
        default_factory=lambda: ControllerSpec(kind="pi"))
    gains: tuple = DEFAULT_GAINS
    stroke_margin: float = 0.02
    tare_samples: int = 200
    passivity_tolerance: float = 1e-3
    blend: float = 0.2
    dt: float = 1e-3

    def __post_init__(self):
        check_real("position_scale", self.position_scale, low=0, low_open=True)
        check_real("force_scale", self.force_scale, low=0)
        check_real("slave_start", self.slave_start, low=0, low_open=True, high=1.0)
        check_real("rate_limit", self.rate_limit, low=0, low_open=True)
        check_real("deadband", self.deadband, low=0)
        check_real("force_clip", self.force_clip, low=0, low_open=True)
        check_real("virtual_damping", self.virtual_damping, low=0)
        check_real("force_cutoff_hz", self.force_cutoff_hz, low=0, low_open=True)
        check_real("velocity_tau", self.velocity_tau, low=0, low_open=True)
        check_real("supply_pressure", self.supply_pressure, low=0.5e6, high=50e6)
        check_real("stroke_margin", self.stroke_margin, low=0, high=0.4)
        check_real("passivity_tolerance", self.passivity_tolerance, low=0)
        check_real("blend", self.blend, low=0)
        check_real("dt", self.dt, low=0, low_open=True, high=0.01)
        if not isinstance(self.controller, ControllerSpec):
            raise ParameterError("controller must be a ControllerSpec")
        if abs(self.controller.dt - self.dt) > 1e-12:
            raise ParameterError(f"controller.dt = {self.controller.dt} differs from the tick "
                                 f"dt = {self.dt}")
        g = self.gains.values if isinstance(self.gains, Gains) else self.gains
        object.__setattr__(self, "gains", Gains(self.controller.kind, tuple(g)).values)
        if not (isinstance(self.tare_samples, int) and self.tare_samples >= 1):
            raise ParameterError(f"tare_samples must be a positive int, got "
                                 f"{self.tare_samples!r}")

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["controller"] = self.controller.to_dict()
        d["gains"] = list(self.gains)
        return d


@dataclasses.dataclass(frozen=True)
class SensorSetup:
    """The F/T sensor in the loop: the true sensor and the calibration matrix applied to it.

    Parameters
    ----------
    true : SensorModel
        The physical sensor (hidden truth); default a synthetic Omega160 (seed 0).
    matrix : array_like (6, 6), optional
        Calibration matrix ``C`` the loop applies; default the true one (a perfectly
        calibrated sensor).
    label : str
        Name of the calibration (e.g. ``"factory"``, ``"recalibrated"``).
    """

    true: SensorModel = dataclasses.field(default_factory=lambda: synthetic_omega160(seed=0))
    matrix: np.ndarray | None = None
    label: str = "true"

    def __post_init__(self):
        if not isinstance(self.true, SensorModel):
            raise ParameterError("SensorSetup.true must be a calibration SensorModel")
        C = self.true.matrix if self.matrix is None else self.matrix
        C = np.array(C, float)
        if C.shape != (6, 6) or not np.all(np.isfinite(C)):
            raise ParameterError(f"calibration matrix must be a finite 6×6, got {C.shape}")
        C.setflags(write=False)
        object.__setattr__(self, "matrix", C)

    def axial_gain_error(self) -> float:
        """Relative error of the z force this calibration reads for a pure axial load at the
        contact offset: ``(C K w)_z / w_z − 1`` for the unit wrench ``w`` of
        :func:`~hydrolab.haptics.contact.sensor_wrench` (linear part of the sensor)."""
        from hydrolab.haptics.contact import sensor_wrench

        w = sensor_wrench(1.0)[0]
        return float((self.matrix @ self.true.sensitivity @ w)[2] - 1.0)


# ------------------------------------------------------------------------------------------
# the compiled tick
@_jit_inline
def master_side(xm, ts, tp, h):
    """Master-side controller of one tick: velocity estimate, damping, clip, passivity observer.

    ``xm`` is the stylus reading (m) of this tick. Returns the force (N) to command along the
    mapped axis; updates ``ts`` (velocity estimate, observer energy, last reading).
    """
    if ts[TS.init] == 0.0:
        ts[TS.xmlast] = xm
        ts[TS.init] = 1.0
    tau = tp[TP.tauv]
    vm = (tau * ts[TS.vm] + (xm - ts[TS.xmlast])) / (tau + h)
    ts[TS.vm] = vm
    ts[TS.xmlast] = xm
    f = ts[TS.pend] - tp[TP.bv] * vm
    c = tp[TP.clip]
    if f > c:
        f = c
    elif f < -c:
        f = -c
    ts[TS.fcmd] = f
    ts[TS.e] -= h * f * vm
    return f


@_jit_inline
def position_channel(xm, ts, tp, h):
    """Step 2 of a tick: the reference from the delayed stylus reading (scale, deadband, rate
    limit, stroke clip); stores this tick's reading ``xm`` for the next. Returns ``x_ref``."""
    xt = tp[TP.x0] + tp[TP.kx] * (ts[TS.xmd] - tp[TP.xm0])
    db = tp[TP.db] * tp[TP.kx]
    held = ts[TS.held]
    if xt > held + db:
        held = xt - db
    elif xt < held - db:
        held = xt + db
    ts[TS.held] = held
    dx = held - ts[TS.xref]
    r = tp[TP.rate] * h
    if dx > r:
        dx = r
    elif dx < -r:
        dx = -r
    xref = ts[TS.xref] + dx
    if xref < tp[TP.xmin]:
        xref = tp[TP.xmin]
    elif xref > tp[TP.xmax]:
        xref = tp[TP.xmax]
    ts[TS.xref] = xref
    ts[TS.xmd] = xm
    return xref


@_jit_inline
def slave_controller(k, xref, ts, tp, inputs, h):
    """Step 3: the gains of the tick (blended after a hand-over), the measured slider position
    (encoder noise and quantum) and the control law. Returns ``(v, u, x_meas)``."""
    d = int(tp[TP.n_gains])
    g = ts[TS.g:TS.g + d]
    nb_ = int(tp[TP.nblend])
    bk = int(ts[TS.blk])
    if bk < nb_:
        s = blend_weight(bk, nb_)
        for i in range(d):
            g[i] = ts[TS.gfrom + i] + (ts[TS.gto + i] - ts[TS.gfrom + i]) * s
        ts[TS.blk] = bk + 1
    else:
        for i in range(d):
            g[i] = ts[TS.gto + i]
    xmeas = ts[TS.x] + tp[TP.pnoise] * inputs[k, TICK.encoder_noise]
    q = tp[TP.pres]
    if q > 0.0:
        xmeas = math.floor(xmeas / q + 0.5) * q
    v, u = ctrl_step(int(tp[TP.kind]), g, ts[TS.c:TS.c + N_STATE], xref - xmeas, xmeas, h,
                     tp[TP.cs:TP.cs + N_SETTINGS])
    return v, u, xmeas


@_jit_inline
def gauge_volts(k, F, sen, inputs, h):
    """Step 4a: the six gauge voltages of the sensor under the contact wrench
    ``(0, 0, F, r×F)`` at tick ``k`` (linear and second-order terms, drift, noise, ±range
    clip, ADC quantisation)."""
    w0 = 0.0
    w1 = 0.0
    w2 = F
    w3 = sen[SEN.offset + 1] * F
    w4 = -sen[SEN.offset] * F
    w5 = 0.0
    t = k * h
    volts = np.empty(6)
    for j in range(6):
        K = SEN.K + 6 * j
        vj = (sen[SEN.bias + j] + sen[K] * w0 + sen[K + 1] * w1 + sen[K + 2] * w2
              + sen[K + 3] * w3 + sen[K + 4] * w4 + sen[K + 5] * w5 + sen[SEN.drift + j] * t
              + inputs[k, TICK.gauge_noise + j])
        volts[j] = vj
    if sen[SEN.so] != 0.0:
        fs = SEN.full_scale
        uu = np.empty(6)
        uu[0] = w0 / sen[fs]
        uu[1] = w1 / sen[fs + 1]
        uu[2] = w2 / sen[fs + 2]
        uu[3] = w3 / sen[fs + 3]
        uu[4] = w4 / sen[fs + 4]
        uu[5] = w5 / sen[fs + 5]
        m = 0
        for a in range(6):
            for b in range(a, 6):
                p = uu[a] * uu[b]
                for j in range(6):
                    volts[j] += sen[SEN.Q + 21 * j + m] * p
                m += 1
    adc(volts, sen)
    return volts


@_jit_inline
def adc(volts, sen):
    """Clip to the gauge range and quantise to the ADC's LSB, in place."""
    vr = sen[SEN.vr]
    lsb = sen[SEN.lsb]
    for j in range(6):
        vj = volts[j]
        if vj > vr:
            vj = vr
        elif vj < -vr:
            vj = -vr
        if sen[SEN.quant] != 0.0:
            vj = math.floor(vj / lsb + 0.5) * lsb
            if vj > vr - lsb:
                vj = vr - lsb
            elif vj < -vr:
                vj = -vr
        volts[j] = vj


@_jit_inline
def reflect(volts, ts, tp, sen):
    """Step 4b: the calibrated z force ``(C (V − V̄0))_z``, low-pass filtered, and the force
    reflected to the master at the next tick. Returns the filtered sensor force."""
    fz = 0.0
    for j in range(6):
        fz += sen[SEN.cz + j] * (volts[j] - sen[SEN.tare + j])
    fs = ts[TS.fs] + tp[TP.af] * (fz - ts[TS.fs])
    ts[TS.fs] = fs
    ts[TS.pend] = tp[TP.kf] * fs
    return fs


@_jit_inline
def slave_tick(k, xm, ts, tp, pl, sen, inputs, rec):
    """Slave side of tick ``k``: position channel, controller, sensor, reflection, plant step.

    ``xm`` is the stylus reading of this tick (used by the slave at tick ``k+1``). The packs:
    ``ts`` state (:data:`TS`), ``tp`` parameters (:data:`TP`), ``pl`` the slider's plant pack
    (:data:`hydrolab.plant.packs.PL`), ``sen`` the sensor (:data:`SEN`), ``inputs`` the
    per-tick inputs (:data:`TICK`). Records row ``k`` of ``rec`` (columns :data:`COLUMNS`;
    the master-side columns are filled by the caller). Returns the plant step's status (>0
    ok, <0 failure).
    """
    P, O, h, cache = pk.plant_views(pl)
    x = ts[TS.x:TS.x + 7]
    xref = position_channel(xm, ts, tp, h)
    v, u, xmeas = slave_controller(k, xref, ts, tp, inputs, h)
    F = pk.contact_force(x[0], x[1], O)
    volts = gauge_volts(k, F, sen, inputs, h)
    fs = reflect(volts, ts, tp, sen)
    # record the slave columns of row k (state at t_k, before the command acts)
    rec[k, COL.xref] = xref
    rec[k, COL.xp_true] = x[0]
    rec[k, COL.xp] = xmeas
    rec[k, COL.vp] = x[1]
    rec[k, COL.v] = v
    rec[k, COL.u] = u
    rec[k, COL.us_true] = x[4]
    rec[k, COL.p1_true] = x[2]
    rec[k, COL.p2_true] = x[3]
    rec[k, COL.F] = F
    rec[k, COL.Fsensor] = fs
    rec[k, COL.Frefl] = ts[TS.pend]
    for j in range(6):
        rec[k, COL.g0 + j] = volts[j]
    # 5. plant (supply and tank pressure and mass of the parameter vector)
    return pk.step_sample(x, u, P[pk.SP.ps], P[pk.SP.pt], P[pk.SP.m], 0.0, P, O, h, cache)


@_jit
def slave_tick_py(k, xm, ts, tp, pl, sen, inputs, rec):
    """Callable-from-Python :func:`slave_tick` (the protocol path)."""
    return slave_tick(k, xm, ts, tp, pl, sen, inputs, rec)


@_jit
def master_side_py(xm, ts, tp, h):
    """Callable-from-Python :func:`master_side`."""
    return master_side(xm, ts, tp, h)


@_jit
def lockstep_kernel(k0, k1, dp, ds, ts, tp, pl, sen, inputs, rec):
    """Ticks ``k0 … k1−1`` of the whole loop with the simulated PHANTOM (parameters ``dp``,
    state ``ds``, layouts :data:`~hydrolab.haptics.device.DP`, :data:`~hydrolab.haptics.device.DS`)
    and the operator's hand of ``inputs``.

    It calls the compiled :func:`master_side_py`, :func:`~hydrolab.haptics.device.device_tick_py`
    and :func:`slave_tick_py` — the functions the protocol path calls from Python — so the two
    paths compute the same numbers (and the plant step is compiled once).

    Returns ``(status, k_fail)``: 0 and −1, or the plant's failure status and its tick.
    """
    h = pl[PL.h]
    res = dp[dv.DP.res]
    fcmd = np.zeros(3)
    for k in range(k0, k1):
        # 1. master frame: read, command, tick the device
        xm = dv.quantise(ds[dv.DS.x], res)
        f = master_side_py(xm, ts, tp, h)
        fcmd[0] = f
        rec[k, COL.t] = k * h
        rec[k, COL.xh] = inputs[k, TICK.xh]
        rec[k, COL.xm] = xm
        rec[k, COL.xm_true] = ds[dv.DS.x]
        dv.device_tick_py(fcmd, inputs[k, TICK.xh:TICK.xh + 3], inputs[k, TICK.vh:TICK.vh + 3],
                          inputs[k, TICK.kh], inputs[k, TICK.bh], dp, ds, h)
        rec[k, COL.Fm] = f
        rec[k, COL.Fdev] = ds[dv.DS.f]
        rec[k, COL.vm] = ts[TS.vm]
        rec[k, COL.E] = ts[TS.e]
        rec[k, COL.q_thermal] = ds[dv.DS.q]
        rec[k, COL.limited] = ds[dv.DS.lim]
        # 2.-5. slave (the same compiled function the protocol path calls)
        r = slave_tick_py(k, xm, ts, tp, pl, sen, inputs, rec)
        if r < 0:
            for kk in range(k + 1, rec.shape[0]):
                for j in range(rec.shape[1]):
                    rec[kk, j] = np.nan
            return -r, k + 1
    return 0, -1


@dataclasses.dataclass(frozen=True)
class HandOver:
    """What a supervisor may return instead of bare gains: the gains, the blend and its start.

    Parameters
    ----------
    gains : array_like
        Gains to blend to.
    blend_ticks : int, optional
        Blend length in ticks (default ``settings.blend``).
    start : array_like, optional
        Gains the blend starts from (default the gains of the last tick); a supervisor that
        books the blend itself (the intelligent switch) passes its own, so the loop applies
        exactly the gains it has on its books.
    """

    gains: object
    blend_ticks: int | None = None
    start: object = None


# ------------------------------------------------------------------------------------------
# preparation shared by both paths
class _Loop:
    """The packs of one run (built by :func:`prepare`); advanced by the two run functions.

    ``ts``, ``tp``, ``pl``, ``sen``, ``inputs`` and ``rec`` are the kernel's packs; ``x``,
    ``c``, ``g``, ``gfrom``, ``gto`` are views of the state pack (the slider's state, the
    controller state, the gains applied, the blend's start and target) and ``P``, ``O`` of the
    plant pack.
    """

    def __init__(self, **kw):
        self.__dict__.update(kw)
        d = self.spec.n_gains
        ts, pl = self.ts, self.pl
        self.x = ts[TS.x:TS.x + 7]
        self.c = ts[TS.c:TS.c + N_STATE]
        self.g = ts[TS.g:TS.g + d]
        self.gfrom = ts[TS.gfrom:TS.gfrom + d]
        self.gto = ts[TS.gto:TS.gto + d]
        self.P = pl[PL.P:PL.P + N_PARAMS]
        self.O = pl[PL.O:PL.O + N_OPTIONS]

    def slave_args(self):
        """The packs :func:`slave_tick` takes after ``(k, xm)``."""
        return (self.ts, self.tp, self.pl, self.sen, self.inputs, self.rec)

    def hand_over(self, gains, blend_ticks=None, start=None):
        """Start blending the controller gains to ``gains`` (bumpless, docs/model.md §8.2 step
        5)."""
        gnew = Gains(self.spec.kind, tuple(np.asarray(
            gains.values if isinstance(gains, Gains) else gains, float).ravel())).as_array()
        self.gfrom[:] = self.g if start is None else np.asarray(start, float).ravel()
        self.gto[:] = gnew
        self.ts[TS.blk] = 0.0
        if blend_ticks is not None:
            self.tp[TP.nblend] = float(blend_ticks)


def sensor_pack(sensor: SensorSetup, tare) -> np.ndarray:
    """The sensor pack (layout :data:`SEN`) of ``sensor`` with the tare ``tare`` (6,) (V)."""
    sm = sensor.true
    SQ = np.zeros((6, 21)) if sm.second_order is None else np.array(sm.second_order, float)
    return SEN.pack(
        K=np.asarray(sm.sensitivity, float).ravel(), Q=SQ.ravel(), bias=sm.bias,
        drift=sm.drift_rate, cz=sensor.matrix[2], tare=tare, full_scale=sm.ranges.vector,
        offset=SENSOR_OFFSET, vr=sm.v_range, lsb=sm.lsb if sm.adc_bits is not None else 1.0,
        quant=0.0 if sm.adc_bits is None else 1.0, so=0.0 if sm.second_order is None else 1.0)


def prepare(n: int, settings: TeleopSettings, environment, sensor: SensorSetup, *, seed,
            xm0: float, params: ServoParams | None = None, rig: RigSensors | None = None,
            options: ModelOptions | None = None) -> _Loop:
    """Build the arrays of an ``n``-tick run (random streams drawn here, in a fixed order).

    Parameters
    ----------
    n : int
    settings : TeleopSettings
    environment : TestBall, StiffWall or FreeSpace
    sensor : SensorSetup
    seed : int or Generator
        Drawn in this order: tare readings, gauge noise (n, 6), slider encoder noise (n,).
    xm0 : float
        Stylus reading at the start (the origin of the position mapping).
    params : ServoParams, optional
        Slider parameters (Tables 1–2) with ``ps`` set to ``settings.supply_pressure``.
    rig : plant.testbed.SensorModel, optional
        Encoder noise and quantum of the slider position (default the test bed's).
    options : ModelOptions, optional
    """
    st = settings
    h = st.dt
    p = (ServoParams() if params is None else params).replace(ps=st.supply_pressure)
    rig = RigSensors() if rig is None else rig
    rng = as_generator(seed)
    sm = sensor.true
    # tare: mean of no-load readings through the true sensor (quantised, noisy)
    tare = sm.voltages(np.zeros((st.tare_samples, 6)), seed=rng, check_envelope=False).mean(0)
    NV = rng.normal(0.0, sm.noise_std, (n, 6)) if sm.noise_std > 0 else np.zeros((n, 6))
    NX = rng.standard_normal(n)
    contact = environment.contact_tuple(st.slave_start)
    O = pk.pack_options(ModelOptions() if options is None else options, contact, 0.5)
    P = p.to_vector()
    x = equilibrium_state(p, st.slave_start)
    # pressurised rest as in hydrolab.control.rest_state (p1 A1 = p2 A2)
    x[2] = 0.4 * p.ps
    x[3] = x[2] * p.A1 / p.A2
    x[6] = 0.0
    spec = st.controller
    d = spec.n_gains
    tp = TP.pack(
        kx=st.position_scale, kf=st.force_scale, x0=st.slave_start, xm0=xm0,
        rate=st.rate_limit, db=st.deadband, clip=st.force_clip, bv=st.virtual_damping,
        af=1.0 - math.exp(-2 * math.pi * st.force_cutoff_hz * h), tauv=st.velocity_tau,
        xmin=st.stroke_margin, xmax=p.L - st.stroke_margin, nblend=round(st.blend / h),
        pres=rig.position_resolution, pnoise=rig.position_noise, kind=spec.code, n_gains=d,
        cs=spec.pack())
    ts = TS.zeros()
    ts[TS.xmd] = xm0
    ts[TS.xref] = st.slave_start
    ts[TS.held] = st.slave_start
    ts[TS.blk] = tp[TP.nblend]          # no blend at the start
    ts[TS.x:TS.x + 7] = x
    for slot in (TS.g, TS.gfrom, TS.gto):
        ts[slot:slot + d] = st.gains
    inputs = np.zeros((n, TICK.size))
    inputs[:, TICK.gauge_noise:TICK.gauge_noise + 6] = NV
    inputs[:, TICK.encoder_noise] = NX
    return _Loop(
        n=n, h=h, settings=st, params=p, environment=environment, sensor=sensor, rig=rig,
        spec=spec, ts=ts, tp=tp, pl=pk.plant_pack(P, O, h), sen=sensor_pack(sensor, tare),
        inputs=inputs, rec=np.zeros((n, COL.size)), status=0, k_fail=-1, k=0, rng=rng,
    )


def run_lockstep(loop: _Loop, device: dv.SimulatedPhantom, *, supervisor=None,
                 segment: float = 1.0) -> _Loop:
    """Run all ticks of ``loop`` in lock-step with the simulated device (compiled kernel).

    Parameters
    ----------
    loop : from :func:`prepare`
    device : SimulatedPhantom
        Its operator profile drives the hand; its state is advanced in place.
    supervisor : callable, optional
        ``supervisor(t, rec_so_far) -> gains, HandOver or None`` called every ``segment``
        seconds (the hook of the intelligent switch: new gains are blended in over
        ``settings.blend``, or as the :class:`HandOver` says).
    segment : float
        Seconds between supervisor calls (the kernel runs a segment per call).

    Raises
    ------
    SimulationError
        If the plant's integration fails (the record is NaN from the failing tick).
    """
    if not isinstance(device, dv.SimulatedPhantom):
        raise ParameterError("lock-step mode needs a SimulatedPhantom (use run_device for "
                             "another HapticDevice)")
    XH, VH = device.hand_profile()
    if XH.shape[0] < loop.n:
        raise ParameterError(f"the operator profile has {XH.shape[0]} ticks, the run {loop.n}")
    inputs = loop.inputs
    inputs[:, TICK.xh:TICK.xh + 3] = XH[:loop.n]
    inputs[:, TICK.vh:TICK.vh + 3] = VH[:loop.n]
    inputs[:, TICK.kh] = device.operator.hand_stiffness
    inputs[:, TICK.bh] = device.operator.hand_damping
    step = loop.n if supervisor is None else max(1, int(round(segment / loop.h)))
    k = loop.k
    while k < loop.n:
        k1 = min(loop.n, k + step)
        status, kf = lockstep_kernel(k, k1, device.dp, device.ds, *loop.slave_args())
        if status != 0:
            loop.status, loop.k_fail = int(status), int(kf)
            raise SimulationError(f"teleoperation: the slave plant diverged at t = "
                                  f"{kf * loop.h:g} s (status {status})")
        k = k1
        loop.k = k
        device.k = k
        if supervisor is not None and k < loop.n:
            new = supervisor(k * loop.h, loop.rec[:k])
            if isinstance(new, HandOver):
                loop.hand_over(new.gains, new.blend_ticks, new.start)
            elif new is not None:
                loop.hand_over(new)
    return loop


def run_device(loop: _Loop, device, *, realtime: bool = False, hand=None) -> dict:
    """Run ``loop`` tick by tick with any :class:`~hydrolab.haptics.device.HapticDevice`.

    Each tick: ``begin_frame``; read the position; master side; ``set_force``; ``end_frame``;
    slave tick (compiled). With ``realtime`` each tick starts at its deadline ``t0 + k·h`` of
    the wall clock (sleep, then spin for the last 0.2 ms).

    Parameters
    ----------
    loop : from :func:`prepare`
    device : HapticDevice
    realtime : bool
    hand : callable, optional
        ``hand(k) -> x_h`` recorded in column ``xh`` (the simulated operator's profile when the
        device is a SimulatedPhantom).

    Returns
    -------
    dict
        Timing: ``tick_start_late`` (s, per tick, start minus deadline), ``compute`` (s, per
        tick), ``deadline_misses`` (ticks whose work ended after the next deadline),
        ``wall_time`` (s), ``scheduler`` (``"SCHED_FIFO"`` when the process could take the
        Linux real-time scheduler for the run, else ``"default"``). Garbage collection is
        paused during a real-time run.

    Raises
    ------
    SimulationError
        If the plant's integration fails.
    """
    if not isinstance(device, dv.HapticDevice):
        raise ParameterError("device must implement the HapticDevice protocol")
    n = loop.n
    late = np.zeros(n)
    comp = np.zeros(n)
    rec = loop.rec
    args = loop.slave_args()
    xh = None
    if hand is None and isinstance(device, dv.SimulatedPhantom):
        xh = device.hand_profile()[0][:, 0]
    fvec = np.zeros(3)
    clock = time.perf_counter
    gc_was_enabled = gc.isenabled()
    old_policy = None
    if realtime:
        gc.disable()      # a collection in the tick loop is a millisecond-scale stall
        old_policy = _raise_priority()
    try:
        out = _tick_loop(loop, device, realtime, hand, xh, late, comp, rec, args, fvec, clock)
    finally:
        if gc_was_enabled:
            gc.enable()
        if old_policy is not None:
            _restore_priority(old_policy)
    out["scheduler"] = "SCHED_FIFO" if old_policy is not None else "default"
    return out


def _raise_priority():
    """Try the real-time FIFO scheduler (Linux, needs privileges); the old policy or None."""
    try:
        old = (os.sched_getscheduler(0), os.sched_getparam(0))
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(50))
        return old
    except (AttributeError, OSError):
        return None


def _restore_priority(old):
    try:
        os.sched_setscheduler(0, old[0], old[1])
    except (AttributeError, OSError):  # pragma: no cover
        pass


def _tick_loop(loop, device, realtime, hand, xh, late, comp, rec, args, fvec, clock):
    h = loop.h
    n = loop.n
    misses = 0
    t0 = clock()
    for k in range(loop.k, n):
        if realtime:
            deadline = t0 + k * h
            while True:
                now = clock()
                rest = deadline - now
                if rest <= 0:
                    break
                if rest > 3e-4:
                    time.sleep(rest - 2e-4)
            late[k] = now - deadline
        start = clock()
        device.begin_frame()
        pos = device.position()
        xm = float(pos[0])
        xtrue = float(device.true_position[0]) if hasattr(device, "true_position") else xm
        f = master_side_py(xm, loop.ts, loop.tp, h)
        fvec[0] = f
        device.set_force(fvec)
        device.end_frame()
        rec[k, COL.t] = k * h
        rec[k, COL.xh] = (xh[min(k, xh.size - 1)] if xh is not None
                     else (hand(k) if hand is not None else np.nan))
        rec[k, COL.xm] = xm
        rec[k, COL.xm_true] = xtrue
        rec[k, COL.Fm] = f
        fo = getattr(device, "force_output", None)
        rec[k, COL.Fdev] = float(fo[0]) if fo is not None else f
        rec[k, COL.vm] = loop.ts[TS.vm]
        rec[k, COL.E] = loop.ts[TS.e]
        if isinstance(device, dv.SimulatedPhantom):
            rec[k, COL.q_thermal] = device.ds[dv.DS.q]
            rec[k, COL.limited] = device.ds[dv.DS.lim]
        r = slave_tick_py(k, xm, *args)
        end = clock()
        comp[k] = end - start
        if realtime and end > t0 + (k + 1) * h:
            misses += 1
        if r < 0:
            rec[k + 1:] = np.nan
            loop.status, loop.k_fail = int(-r), k + 1
            raise SimulationError(f"teleoperation: the slave plant diverged at t = "
                                  f"{(k + 1) * h:g} s (status {-r})")
        loop.k = k + 1
    return {"tick_start_late": late, "compute": comp, "deadline_misses": misses,
            "wall_time": clock() - t0, "realtime": realtime}
