"""The haptic master: a device protocol in OpenHaptics terms, a simulated PHANTOM Premium 1.5
6DOF, scripted operators and an optional adapter to real hardware (docs/model.md §12.1–12.2).

OpenHaptics' HDAPI runs a *servo loop* at 1 kHz; inside each tick a callback brackets its calls
with ``hdBeginFrame``/``hdEndFrame``, reads ``HD_CURRENT_POSITION`` (mm),
``HD_CURRENT_JOINT_ANGLES`` and ``HD_CURRENT_GIMBAL_ANGLES`` (rad) and
writes ``HD_CURRENT_FORCE`` (N) [FOUND: S12].
:class:`HapticDevice` is that tick as a Python protocol, in SI units: every implementation
converts at its boundary (HDAPI millimetres → metres), so nothing above it sees device units.

:class:`SimulatedPhantom` is a stylus of the PHANTOM's apparent mass with viscous and (smoothed)
Coulomb friction, held by a *scripted operator* — a hand impedance (spring–damper) pulled along a
position profile (:class:`ScriptedOperator`) — and pushed by the commanded force after the
device's force saturation and a continuous-force thermal limit (an I²t model). Its figures are
those of docs/model.md §12.1, from memory of the SensAble sheet, **unverified**
(``SPEC_UNVERIFIED``).
The per-tick arithmetic lives in compiled functions (:func:`device_tick`) shared with the
lock-step teleoperation kernel of :mod:`hydrolab.haptics.teleop`, so the protocol path and the
fast path compute the same numbers.

:class:`OpenHapticsDevice` wraps the ``pyOpenHaptics`` package (PyPI ``pyopenhaptics``) when it is
installed; it is import-guarded and exercised only against a fake of that module in the tests.

References
----------
.. [1] SensAble Technologies, *OpenHaptics Toolkit Programmer's Guide* (HDAPI servo loop,
       frames, ``HD_CURRENT_POSITION`` in mm, ``HD_CURRENT_FORCE`` in N); S12 of docs/model.md §0.2.
.. [2] M. C. Çavuşoğlu, D. Feygin, F. Tendick, "A critical study of the mechanical and
       electrical properties of the PHANToM haptic interface and improvements for high
       performance control", *Presence* 11(6), 555–568, 2002 (kinematics of the model 1.5).
.. [3] N. Hogan, "Impedance control: an approach to manipulation", *J. Dyn. Syst. Meas.
       Control* 107, 1–24, 1985 (the operator's hand as an impedance).
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.util
import math
import sys
from typing import Protocol, runtime_checkable

import numba as nb
import numpy as np

from hydrolab._checks import check_positive
from hydrolab._layout import layout
from hydrolab.errors import HydrolabError, ParameterError

__all__ = [
    "SPEC_UNVERIFIED", "PHANTOM_PREMIUM_15_6DOF", "PhantomSpec", "HapticDevice",
    "SimulatedPhantom", "ScriptedOperator", "OPERATOR_KINDS", "OpenHapticsDevice",
    "forward_kinematics", "inverse_kinematics", "device_tick",
]

#: Every PHANTOM figure here is docs/model.md §12.1 "as remembered", not read off a datasheet (Q10).
SPEC_UNVERIFIED = True

_jit_inline = nb.njit(cache=True, fastmath=False, error_model="numpy", inline="always")
_jit = nb.njit(cache=True, fastmath=False, error_model="numpy")

#: Device parameter vector of the compiled tick (:meth:`PhantomSpec.pack`): apparent mass (kg),
#: viscous damping (N s/m), Coulomb friction (N) and its tanh velocity (m/s), workspace-limit
#: stiffness (N/m) and damping (N s/m), half workspace (3, m), encoder resolution (m), peak and
#: continuous force (N), thermal time constant (s) and release fraction, sub-steps per tick.
DP = layout("DevicePack", ("mass", "damp", "fric", "vfric", "kws", "bws", ("half", 3), "res",
                           "peak", "cont", "tau", "hyst", "nsub"))
#: Device state: position (3, m), velocity (3, m/s), thermal state q (N²), limited flag, force
#: output in the last tick (3, N).
DS = layout("DeviceState", (("x", 3), ("v", 3), "q", "lim", ("f", 3)))


@dataclasses.dataclass(frozen=True)
class PhantomSpec:
    """Mechanical and electrical figures of a PHANTOM (defaults: Premium 1.5 6DOF, Table 4).

    All values SI. Sources: docs/model.md §12.1 [INFERRED from memory of the SensAble sheet,
    unverified]
    unless marked otherwise.

    Parameters
    ----------
    workspace : tuple of 3 float
        Translational force-feedback workspace W × H × D (m), centred on the HDAPI origin
        (0.381 × 0.267 × 0.191).
    rotation_range : tuple of 3 float
        Yaw, pitch, roll ranges of the gimbal (rad) (297°, 260°, 335°).
    resolution : float
        Nominal position resolution (m), 0.03 mm (~860 dpi); readings are quantised to it.
    peak_force : float
        Maximum exertable force at the nominal position (N), 8.5.
    continuous_force : float
        Continuous (24 h) force (N), 1.4; the thermal limit's target.
    peak_torque, continuous_torque : tuple of 3 float
        Yaw, pitch, roll torques (N·m): 0.515/0.515/0.170 peak, 0.188/0.188/0.048 continuous.
    stiffness : float
        Largest stable rendered stiffness (N/m), 3.5 N/mm; also the stiffness of the mechanical
        limits of the workspace in the simulation.
    apparent_mass : float
        Apparent mass at the tip (kg), < 75 g (taken as 0.075).
    friction : float
        Back-drive (Coulomb) friction (N), 0.04.
    damping : float
        Viscous damping of the mechanism (N·s/m) [INFERRED: 0.5, motor back-EMF and bearings].
    friction_velocity : float
        Velocity (m/s) of the ``tanh`` smoothing of the Coulomb friction [INFERRED, 1 mm/s]: a
        smooth law carries no stick memory, so a resting stylus feels no friction.
    thermal_time_constant : float
        Time constant ``τ`` (s) of the I²t model [INFERRED: 20 s, motor windings].
    thermal_release : float
        The limit is released when the thermal state falls below ``thermal_release²·F_cont²``
        (hysteresis; [INFERRED] 0.8).
    link_lengths : tuple of 2 float
        Upper- and fore-arm lengths (m) of the kinematic model of Çavuşoğlu et al. (2002)
        [INFERRED: 0.215 m each, as remembered for the model 1.5; unverified].
    name : str
    """

    workspace: tuple = (0.381, 0.267, 0.191)
    rotation_range: tuple = (math.radians(297), math.radians(260), math.radians(335))
    resolution: float = 0.03e-3
    peak_force: float = 8.5
    continuous_force: float = 1.4
    peak_torque: tuple = (0.515, 0.515, 0.170)
    continuous_torque: tuple = (0.188, 0.188, 0.048)
    stiffness: float = 3500.0
    apparent_mass: float = 0.075
    friction: float = 0.04
    damping: float = 0.5
    friction_velocity: float = 1e-3
    thermal_time_constant: float = 20.0
    thermal_release: float = 0.8
    link_lengths: tuple = (0.215, 0.215)
    name: str = "PHANTOM Premium 1.5 6DOF"

    def __post_init__(self):
        for name in ("workspace", "rotation_range", "peak_torque", "continuous_torque"):
            v = tuple(float(x) for x in getattr(self, name))
            if len(v) != 3 or not all(math.isfinite(x) and x > 0 for x in v):
                raise ParameterError(f"PhantomSpec.{name} needs 3 positive numbers, got {v}")
            object.__setattr__(self, name, v)
        ll = tuple(float(x) for x in self.link_lengths)
        if len(ll) != 2 or not all(math.isfinite(x) and x > 0 for x in ll):
            raise ParameterError(f"PhantomSpec.link_lengths needs 2 positive numbers, got {ll}")
        object.__setattr__(self, "link_lengths", ll)
        for name in ("resolution", "peak_force", "continuous_force", "stiffness",
                     "apparent_mass", "friction_velocity", "thermal_time_constant"):
            value = check_positive(f"PhantomSpec.{name}", getattr(self, name))
            object.__setattr__(self, name, value)
        for name in ("friction", "damping"):
            value = check_positive(f"PhantomSpec.{name}", getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, value)
        if self.continuous_force > self.peak_force:
            raise ParameterError("PhantomSpec.continuous_force must not exceed peak_force")
        if not 0 < self.thermal_release < 1:
            raise ParameterError("PhantomSpec.thermal_release must lie in (0, 1)")

    def pack(self, substeps: int = 4) -> np.ndarray:
        """The parameter vector of the compiled device tick (layout :data:`DP`)."""
        return DP.pack(
            mass=self.apparent_mass, damp=self.damping, fric=self.friction,
            vfric=self.friction_velocity, kws=self.stiffness,
            # critically damped mechanical limit (INFERRED)
            bws=2.0 * math.sqrt(self.stiffness * self.apparent_mass),
            half=0.5 * np.asarray(self.workspace), res=self.resolution, peak=self.peak_force,
            cont=self.continuous_force, tau=self.thermal_time_constant,
            hyst=self.thermal_release, nsub=float(substeps))

    def peak_duration(self, force: float | None = None) -> float:
        """Seconds a cold device can hold ``force`` (default the peak) before the I²t limit.

        From ``q(t) = F²(1 − e^{−t/τ})`` reaching ``F_cont²``; ``inf`` if ``F ≤ F_cont``.
        """
        f = self.peak_force if force is None else float(force)
        if f <= self.continuous_force:
            return math.inf
        return -self.thermal_time_constant * math.log(1.0 - (self.continuous_force / f) ** 2)

    def table(self) -> list[tuple[str, str]]:
        """Table 4 rows (quantity, value) — the values are unverified (docs/model.md §12.1)."""
        w = self.workspace
        r = [math.degrees(a) for a in self.rotation_range]
        return [
            ("Force-feedback workspace", f"{w[0] * 1e3:.0f} × {w[1] * 1e3:.0f} × "
                                         f"{w[2] * 1e3:.0f} mm"),
            ("Rotational range (yaw, pitch, roll)", f"{r[0]:.0f}°, {r[1]:.0f}°, {r[2]:.0f}°"),
            ("Nominal position resolution", f"{self.resolution * 1e3:.2f} mm"),
            ("Maximum exertable force", f"{self.peak_force:g} N"),
            ("Continuous exertable force (24 h)", f"{self.continuous_force:g} N"),
            ("Maximum torque (yaw/pitch, roll)", f"{self.peak_torque[0] * 1e3:.0f} / "
                                                  f"{self.peak_torque[2] * 1e3:.0f} mN·m"),
            ("Continuous torque (yaw/pitch, roll)", f"{self.continuous_torque[0] * 1e3:.0f} / "
                                                     f"{self.continuous_torque[2] * 1e3:.0f} "
                                                     "mN·m"),
            ("Stiffness", f"{self.stiffness / 1e3:g} N/mm"),
            ("Apparent mass at tip", f"< {self.apparent_mass * 1e3:.0f} g"),
            ("Back-drive friction", f"{self.friction:g} N"),
        ]


#: The Premium 1.5 6DOF of the thesis (Fig. 40, Table 4), docs/model.md §12.1 values (unverified).
PHANTOM_PREMIUM_15_6DOF = PhantomSpec()


# ------------------------------------------------------------------------------------------
# kinematics (Fig. 42)
def forward_kinematics(joints, link_lengths=(0.215, 0.215)) -> np.ndarray:
    """Tip position (m) of the PHANTOM 1.5 arm for joint angles ``(θ1, θ2, θ3)`` (rad).

    Çavuşoğlu et al. (2002): ``x = sin θ1 (l1 cos θ2 + l2 sin θ3)``,
    ``y = l2 − l2 cos θ3 + l1 sin θ2``, ``z = −l1 + cos θ1 (l1 cos θ2 + l2 sin θ3)``; the origin
    is the home position ``θ = 0`` (taken as the centre of the workspace [INFERRED]). θ1 is the
    base yaw, θ2 the upper arm, θ3 the fore-arm (absolute, through the parallelogram).

    Parameters
    ----------
    joints : array_like, shape (..., 3)
    link_lengths : (l1, l2)

    Returns
    -------
    numpy.ndarray, shape (..., 3)
    """
    q = np.asarray(joints, float)
    l1, l2 = link_lengths
    r = l1 * np.cos(q[..., 1]) + l2 * np.sin(q[..., 2])
    return np.stack([np.sin(q[..., 0]) * r, l2 - l2 * np.cos(q[..., 2]) + l1 * np.sin(q[..., 1]),
                     -l1 + np.cos(q[..., 0]) * r], axis=-1)


def inverse_kinematics(position, link_lengths=(0.215, 0.215)) -> np.ndarray:
    """Joint angles ``(θ1, θ2, θ3)`` (rad) for tip positions (m); inverse of
    :func:`forward_kinematics` on the elbow-up branch. Positions beyond the arm's reach are
    projected onto its boundary (the workspace box's corners lie outside it).
    """
    p = np.asarray(position, float)
    l1, l2 = link_lengths
    x, y, z = p[..., 0], p[..., 1], p[..., 2]
    th1 = np.arctan2(x, z + l1)
    R = np.hypot(x, z + l1)
    Y = y - l2
    D = np.clip(np.hypot(R, Y), abs(l1 - l2) + 1e-12, l1 + l2)
    gam = np.arctan2(Y, R)
    beta = np.arccos(np.clip((D ** 2 + l1 ** 2 - l2 ** 2) / (2 * l1 * D), -1.0, 1.0))
    th2 = gam + beta
    Ds = np.hypot(R, Y)
    scale = np.where(Ds > 0, D / np.maximum(Ds, 1e-300), 1.0)
    Rr, Yr = R * scale, Y * scale
    phi = np.arctan2(Yr - l1 * np.sin(th2), Rr - l1 * np.cos(th2))
    return np.stack([th1, th2, phi + 0.5 * np.pi], axis=-1)


# ------------------------------------------------------------------------------------------
# compiled device tick
@_jit_inline
def device_force_output(f_cmd, dp, ds, h):
    """Force the device actually exerts for a commanded ``f_cmd`` (3,) (N), and the I²t update.

    The magnitude is clipped to the peak force, or to the continuous force while the thermal
    limit is engaged; the thermal state ``q`` (N²) follows ``q' = (|F|² − q)/τ``; the limit
    engages at ``q ≥ F_cont²`` and releases below ``(release·F_cont)²``. Writes the output into
    ``ds[DS.f:DS.f+3]``. Returns 1 if the force was clipped this tick, else 0.
    """
    fx = f_cmd[0]
    fy = f_cmd[1]
    fz = f_cmd[2]
    mag = math.sqrt(fx * fx + fy * fy + fz * fz)
    lim = dp[DP.cont] if ds[DS.lim] != 0.0 else dp[DP.peak]
    clipped = 0
    if mag > lim:
        s = lim / mag
        fx *= s
        fy *= s
        fz *= s
        mag = lim
        clipped = 1
    ds[DS.f] = fx
    ds[DS.f + 1] = fy
    ds[DS.f + 2] = fz
    q = ds[DS.q] + h / dp[DP.tau] * (mag * mag - ds[DS.q])
    ds[DS.q] = q
    c2 = dp[DP.cont] * dp[DP.cont]
    if ds[DS.lim] == 0.0 and q >= c2:
        ds[DS.lim] = 1.0
    elif ds[DS.lim] != 0.0 and q <= dp[DP.hyst] * dp[DP.hyst] * c2:
        ds[DS.lim] = 0.0
    return clipped


@_jit_inline
def device_tick(f_cmd, xh, vh, kh, bh, dp, ds, h):
    """Advance the simulated stylus over one servo tick of length ``h`` (s).

    ``f_cmd`` (3,) is the force commanded for this tick (held, as HDAPI holds
    ``HD_CURRENT_FORCE`` until the next frame); the operator's hand pulls with
    ``kh (xh − x) + bh (vh − v)`` toward the profile point ``xh`` (3,) moving at ``vh``; the
    stylus (apparent mass) feels viscous damping, ``tanh``-smoothed Coulomb friction and the
    stiff, critically damped mechanical limits of the workspace box. Semi-implicit Euler with
    ``dp[DP.nsub]`` sub-steps. Returns 1 if the force output was clipped.
    """
    clipped = device_force_output(f_cmd, dp, ds, h)
    n = int(dp[DP.nsub])
    hs = h / n
    m = dp[DP.mass]
    for _ in range(n):
        for i in range(3):
            x = ds[DS.x + i]
            v = ds[DS.v + i]
            f = ds[DS.f + i] + kh * (xh[i] - x) + bh * (vh[i] - v) - dp[DP.damp] * v
            f -= dp[DP.fric] * math.tanh(v / dp[DP.vfric])
            half = dp[DP.half + i]
            if x > half:
                f -= dp[DP.kws] * (x - half) + dp[DP.bws] * v
            elif x < -half:
                f -= dp[DP.kws] * (x + half) + dp[DP.bws] * v
            v += hs * f / m
            ds[DS.v + i] = v
            ds[DS.x + i] = x + hs * v
    return clipped


@_jit_inline
def quantise(x, q):
    """Encoder reading of ``x`` with quantum ``q`` (round to nearest)."""
    return math.floor(x / q + 0.5) * q


@_jit
def device_tick_py(f_cmd, xh, vh, kh, bh, dp, ds, h):
    """Callable-from-Python :func:`device_tick` (the protocol path)."""
    return device_tick(f_cmd, xh, vh, kh, bh, dp, ds, h)


# ------------------------------------------------------------------------------------------
OPERATOR_KINDS = ("contact", "sweep", "step", "hold", "contact-sweep")


@dataclasses.dataclass(frozen=True)
class ScriptedOperator:
    """A scripted operator: a hand impedance pulled along a position profile (docs/model.md §12.2,
    §12.4).

    The hand holds the stylus with a spring ``hand_stiffness`` and damper ``hand_damping``
    [INFERRED: 300 N/m, 3 N·s/m, a relaxed grasp in Hogan's impedance picture] whose other end
    follows the profile ``x_h(t)`` along the device x axis (the axis mapped onto the slider);
    y and z are held at 0.

    Parameters
    ----------
    kind : {"contact", "sweep", "step", "hold"}
        ``contact``: a simple contact with forward and backward movement (Figs. 44–45) —
        cosine ramp from 0 to ``amplitude`` over ``ramp`` s from ``t_start``, hold ``hold`` s,
        ramp back, rest; ``sweep``: ``amplitude·sin(2π φ(t))`` with the frequency rising
        linearly from ``f0`` to ``f1`` Hz between ``t_start`` and the end (high-frequency
        test, §7.8), faded in over one period of ``f0``; ``step``: a step of ``amplitude`` at
        ``t_start`` with a 10 ms cosine edge (a hand cannot jump), held; ``hold``: no motion;
        ``contact-sweep``: the high-frequency test in contact (§7.8, Fig. 45) — the
        ``contact`` ramp to ``amplitude`` (pressing into the environment), then, from
        ``t_start + ramp + 0.5`` s to the end, a sweep of ``sweep_amplitude`` around the held
        position with the frequency rising from ``f0`` to ``f1`` (no backward movement).
    amplitude : float
        Profile amplitude (m, device coordinates).
    sweep_amplitude : float
        Amplitude of the sweep of ``contact-sweep`` (m).
    t_start, ramp, hold : float
        Seconds.
    f0, f1 : float
        Sweep start and end frequencies (Hz).
    hand_stiffness, hand_damping : float
        N/m and N·s/m.
    """

    kind: str = "contact"
    amplitude: float = 0.02
    t_start: float = 0.2
    ramp: float = 1.0
    hold: float = 2.0
    f0: float = 0.2
    f1: float = 4.0
    hand_stiffness: float = 300.0
    sweep_amplitude: float = 0.0
    hand_damping: float = 3.0

    def __post_init__(self):
        if self.kind not in OPERATOR_KINDS:
            raise ParameterError(f"operator kind must be one of {', '.join(OPERATOR_KINDS)}, "
                                 f"got {self.kind!r}")
        a = self.amplitude
        if not (isinstance(a, (int, float)) and math.isfinite(a) and abs(a) <= 0.2):
            raise ParameterError(f"operator amplitude must be a finite number within ±0.2 m, "
                                 f"got {a!r}")
        for name in ("t_start", "hold"):
            check_positive(f"operator {name}", getattr(self, name), allow_zero=True)
        for name in ("ramp", "f0", "f1", "hand_stiffness"):
            check_positive(f"operator {name}", getattr(self, name))
        check_positive("operator hand_damping", self.hand_damping, allow_zero=True)
        if self.f1 < self.f0:
            raise ParameterError(f"operator sweep needs f1 >= f0, got {self.f0}, {self.f1}")
        sa = self.sweep_amplitude
        if not (isinstance(sa, (int, float)) and math.isfinite(sa) and 0 <= sa <= 0.1):
            raise ParameterError(f"operator sweep_amplitude must be in [0, 0.1] m, got {sa!r}")

    def profile(self, t) -> tuple[np.ndarray, np.ndarray]:
        """Hand positions and velocities along the profile at times ``t``: two (n, 3) arrays."""
        t = np.asarray(t, float)
        x = np.zeros(t.shape + (3,))
        v = np.zeros(t.shape + (3,))
        a, t0 = float(self.amplitude), self.t_start
        if self.kind == "contact":
            r = self.ramp

            def ramp(s):  # 0 -> 1 cosine ramp and its derivative
                s = np.clip(s, 0.0, 1.0)
                return 0.5 * (1 - np.cos(np.pi * s)), 0.5 * np.pi * np.sin(np.pi * s)

            s1, d1 = ramp((t - t0) / r)
            s2, d2 = ramp((t - t0 - r - self.hold) / r)
            x[..., 0] = a * (s1 - s2)
            v[..., 0] = a * (d1 - d2) / r
        elif self.kind == "contact-sweep":
            r = self.ramp
            s = np.clip((t - t0) / r, 0.0, 1.0)
            x[..., 0] = a * 0.5 * (1 - np.cos(np.pi * s))
            v[..., 0] = a * 0.5 * np.pi * np.sin(np.pi * s) / r
            xs, vs = dataclasses.replace(self, kind="sweep", amplitude=self.sweep_amplitude,
                                         t_start=t0 + r + 0.5).profile(t)
            x[..., 0] += xs[..., 0]
            v[..., 0] += vs[..., 0]
        elif self.kind == "sweep":
            T = max(float(t.max()) - t0, 1e-9) if t.size else 1.0
            tau = np.clip(t - t0, 0.0, None)
            k = (self.f1 - self.f0) / T
            f = self.f0 + k * tau
            phase = 2 * np.pi * (self.f0 * tau + 0.5 * k * tau ** 2)
            tf = 1.0 / self.f0
            w = np.clip(tau / tf, 0.0, 1.0)
            env = 0.5 * (1 - np.cos(np.pi * w))
            denv = np.where((tau > 0) & (tau < tf), 0.5 * np.pi / tf * np.sin(np.pi * w), 0.0)
            x[..., 0] = a * env * np.sin(phase)
            v[..., 0] = a * (denv * np.sin(phase) + env * 2 * np.pi * f * np.cos(phase))
        elif self.kind == "step":
            edge = 0.01
            s = np.clip((t - t0) / edge, 0.0, 1.0)
            x[..., 0] = a * 0.5 * (1 - np.cos(np.pi * s))
            v[..., 0] = np.where((s > 0) & (s < 1), a * 0.5 * np.pi / edge * np.sin(np.pi * s),
                                 0.0)
        return x, v

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


# ------------------------------------------------------------------------------------------
@runtime_checkable
class HapticDevice(Protocol):
    """One servo tick of a haptic device, in SI units (OpenHaptics HDAPI terms, docs/model.md
    §12.2).

    A tick is ``begin_frame()``; reads of :meth:`position` (m), :meth:`velocity` (m/s),
    :meth:`joint_angles` and :meth:`gimbal_angles` (rad); one :meth:`set_force` (N, device
    frame); ``end_frame()``. ``scheduler_rate`` is the servo rate (Hz, HDAPI default 1000) and
    ``spec`` the device's :class:`PhantomSpec` (force limits). Implementations convert units at
    their boundary (HDAPI: mm, mm/s, N).
    """

    scheduler_rate: float
    spec: PhantomSpec

    def begin_frame(self) -> None: ...

    def position(self) -> np.ndarray: ...

    def velocity(self) -> np.ndarray: ...

    def joint_angles(self) -> np.ndarray: ...

    def gimbal_angles(self) -> np.ndarray: ...

    def set_force(self, force) -> None: ...

    def end_frame(self) -> None: ...


class SimulatedPhantom:
    """A simulated PHANTOM held by a scripted operator (implements :class:`HapticDevice`).

    Parameters
    ----------
    spec : PhantomSpec, optional
        Default :data:`PHANTOM_PREMIUM_15_6DOF`.
    operator : ScriptedOperator, optional
        Default: a ``hold`` operator (hand at rest at the origin).
    scheduler_rate : float
        Servo rate (Hz), default 1000 (``hdSetSchedulerRate(1000)``).
    duration : float
        Length (s) of the precomputed operator profile; after it the hand holds its last point.
    substeps : int
        Sub-steps of the stylus integration per tick.

    Notes
    -----
    ``end_frame`` advances the stylus by one tick under the force set in the frame; the reading
    of the next frame is the quantised position (``spec.resolution``) — what HDAPI's encoders
    give. The true state is :attr:`true_position` / :attr:`true_velocity`.
    """

    def __init__(self, spec: PhantomSpec | None = None, operator: ScriptedOperator | None = None,
                 *, scheduler_rate: float = 1000.0, duration: float = 10.0, substeps: int = 4):
        self.spec = PHANTOM_PREMIUM_15_6DOF if spec is None else spec
        if not isinstance(self.spec, PhantomSpec):
            raise ParameterError("spec must be a PhantomSpec")
        self.operator = ScriptedOperator(kind="hold") if operator is None else operator
        if not isinstance(self.operator, ScriptedOperator):
            raise ParameterError("operator must be a ScriptedOperator")
        self.scheduler_rate = check_positive("scheduler_rate", scheduler_rate)
        if not isinstance(substeps, int) or substeps < 1:
            raise ParameterError(f"substeps must be a positive int, got {substeps!r}")
        self.h = 1.0 / self.scheduler_rate
        n = int(round(check_positive("duration", duration) * self.scheduler_rate)) + 1
        self._xh, self._vh = self.operator.profile(np.arange(n) * self.h)
        self.dp = self.spec.pack(substeps)
        self.reset()

    def reset(self) -> None:
        """Stylus at rest at the hand's first profile point, cold motors, no force."""
        self.ds = DS.zeros()
        self.ds[DS.x:DS.x + 3] = self._xh[0]
        self._f = np.zeros(3)
        self.k = 0
        self.clipped = 0
        self._in_frame = False

    # -- the protocol ------------------------------------------------------------------------
    def begin_frame(self) -> None:
        if self._in_frame:
            raise HydrolabError("begin_frame called twice without end_frame")
        self._in_frame = True

    def position(self) -> np.ndarray:
        r = self.spec.resolution
        return np.floor(self.ds[DS.x:DS.x + 3] / r + 0.5) * r

    def velocity(self) -> np.ndarray:
        return self.ds[DS.v:DS.v + 3].copy()

    def joint_angles(self) -> np.ndarray:
        return inverse_kinematics(self.position(), self.spec.link_lengths)

    def gimbal_angles(self) -> np.ndarray:
        return np.zeros(3)      # the scripted hand keeps the stylus orientation

    def set_force(self, force) -> None:
        f = np.asarray(force, float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ParameterError(f"force must be 3 finite numbers (N), got {force!r}")
        self._f = f.copy()

    def end_frame(self) -> None:
        if not self._in_frame:
            raise HydrolabError("end_frame called without begin_frame")
        k = min(self.k, self._xh.shape[0] - 1)
        self.clipped += int(device_tick_py(self._f, self._xh[k], self._vh[k],
                                           self.operator.hand_stiffness,
                                           self.operator.hand_damping, self.dp, self.ds, self.h))
        self.k += 1
        self._in_frame = False

    # -- extras ------------------------------------------------------------------------------
    @property
    def true_position(self) -> np.ndarray:
        return self.ds[DS.x:DS.x + 3].copy()

    @property
    def true_velocity(self) -> np.ndarray:
        return self.ds[DS.v:DS.v + 3].copy()

    @property
    def force_output(self) -> np.ndarray:
        """Force exerted in the last tick after saturation and the thermal limit (N)."""
        return self.ds[DS.f:DS.f + 3].copy()

    @property
    def thermally_limited(self) -> bool:
        return bool(self.ds[DS.lim])

    def hand_profile(self):
        """The precomputed hand profile: positions and velocities (n, 3)."""
        return self._xh, self._vh


# ------------------------------------------------------------------------------------------
def _import_openhaptics():
    """The ``hd`` module of pyOpenHaptics (PyPI ``pyopenhaptics``), or None if not installed."""
    for name in ("pyOpenHaptics", "pyopenhaptics"):
        if name in sys.modules or importlib.util.find_spec(name) is not None:
            try:
                return importlib.import_module(f"{name}.hd")
            except (ImportError, OSError):   # OSError: the package is there, libHD is not
                return None
    return None


class OpenHapticsDevice:
    """A real PHANTOM through pyOpenHaptics (HDAPI), converted to SI (implements
    :class:`HapticDevice`).

    Parameters
    ----------
    device_name : str
        HDAPI device name (``hdInitDevice``), default ``"Default Device"``.
    spec : PhantomSpec, optional
        Limits used to clip the commanded force before it reaches HDAPI.
    hd : module, optional
        The ``hd`` module to use (tests pass a fake); default ``pyOpenHaptics.hd``.

    Raises
    ------
    HydrolabError
        If pyOpenHaptics is not installed (or libHD cannot be loaded), or the device does not
        initialise.

    Notes
    -----
    HDAPI reports the tip in the 4×4 ``HD_CURRENT_TRANSFORM`` (translation in mm, row 3), joint
    and gimbal angles in rad; forces are N. The frames are begun and ended by the caller's tick;
    on hardware the tick must run inside an HDAPI scheduler callback. This adapter is tested
    against a fake module only — not on hardware [INFERRED].
    """

    def __init__(self, device_name: str = "Default Device", *, spec: PhantomSpec | None = None,
                 hd=None):
        self.hd = _import_openhaptics() if hd is None else hd
        if self.hd is None:
            raise HydrolabError("OpenHapticsDevice needs the pyopenhaptics package (and the "
                                "OpenHaptics libHD); install it or use SimulatedPhantom")
        self.spec = PHANTOM_PREMIUM_15_6DOF if spec is None else spec
        self.scheduler_rate = 1000.0
        self.id = self.hd.init_device(device_name)
        if self.id is None:
            raise HydrolabError(f"OpenHaptics device {device_name!r} did not initialise")
        self.hd.enable_force()
        self.hd.start_scheduler()
        self._open = True

    def begin_frame(self) -> None:
        self.hd.begin_frame(self.id)

    def position(self) -> np.ndarray:
        T = self.hd.get_transform()
        return np.array([float(T[3][0]), float(T[3][1]), float(T[3][2])]) * 1e-3   # mm -> m

    def velocity(self) -> np.ndarray:
        get = getattr(self.hd, "get_velocity", None)
        if get is None:
            return np.full(3, np.nan)
        return np.array([float(c) for c in get()]) * 1e-3                         # mm/s -> m/s

    def joint_angles(self) -> np.ndarray:
        return np.array([float(c) for c in self.hd.get_joints()])

    def gimbal_angles(self) -> np.ndarray:
        return np.array([float(c) for c in self.hd.get_gimbals()])

    def set_force(self, force) -> None:
        f = np.asarray(force, float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise ParameterError(f"force must be 3 finite numbers (N), got {force!r}")
        mag = float(np.linalg.norm(f))
        if mag > self.spec.peak_force:
            f = f * (self.spec.peak_force / mag)
        self.hd.set_force([float(c) for c in f])                                   # N

    def end_frame(self) -> None:
        self.hd.end_frame(self.id)

    def close(self) -> None:
        """Zero the force, stop the scheduler and release the device."""
        if self._open:
            self.hd.stop_scheduler()
            self.hd.close_device(self.id)
            self._open = False
