"""Dynamic validity test: the hydraulic slider squeezes a test ball through the F/T sensor
(docs/model.md §9.6; thesis Figs. 31–34).

The slider is hydrolab's plant (:func:`hydrolab.plant.simulate.simulate`, open loop) with a
Hunt–Crossley contact standing for the ball; the sensor sits between the slider and the ball, so
the wrench it feels is the contact force along its z axis (``Fz = F_contact ≤ 0``, compression,
ATI sign convention) plus the moments of a small offset of the contact point. The true (drifted)
sensor turns that wrench into gauge voltages sampled at the plant's rate; each calibration matrix
under test turns them back into a measured force, optionally low-pass filtered; the error is
measured minus true contact force (Fig. 34).

Everything about the test set-up is INFERRED — the thesis's ball (Table 10), input amplitudes and
supply pressure were not available: a reduced supply pressure (3.5 MPa) keeps the contact force
inside the Omega160 Fz range; the ball is a Hertzian contact (exponent 1.5).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hydrolab._rng import as_generator
from hydrolab.calibration.sensor import SensorModel
from hydrolab.calibration.validity import noise_control
from hydrolab.errors import ParameterError
from hydrolab.plant.model import equilibrium_state
from hydrolab.plant.params import ServoParams
from hydrolab.plant.simulate import simulate

__all__ = ["BallContact", "DynamicTestResult", "dynamic_test", "dynamic_inputs"]


@dataclasses.dataclass(frozen=True)
class BallContact:
    """The test ball as a Hunt–Crossley contact ``F = −k δⁿ (1 + lam δ̇)`` [INFERRED].

    Attributes
    ----------
    gap : float
        Distance (m) from the slider's start position to the ball surface.
    k : float
        Stiffness (N/mⁿ).
    n : float
        Exponent (1.5 = Hertz).
    lam : float
        Hunt–Crossley damping (s/m).
    offset : tuple of 3 float
        Contact point in the sensor frame (m); x, y ≠ 0 make Tx, Ty.
    """

    gap: float = 2e-3
    k: float = 2e7
    n: float = 1.5
    lam: float = 0.5
    offset: tuple = (0.004, -0.002, 0.05)

    def __post_init__(self):
        if not (self.gap >= 0 and self.k > 0 and self.n >= 1 and self.lam >= 0):
            raise ParameterError(f"BallContact needs gap >= 0, k > 0, n >= 1, lam >= 0; got "
                                 f"{self}")
        if len(self.offset) != 3:
            raise ParameterError("offset needs 3 components")


def dynamic_inputs(kind: str, t, *, amplitude: float = 0.3, start: float = 0.2,
                frequency: float = 0.5) -> np.ndarray:
    """Valve commands of the dynamic test (Fig. 33): a step or a sine (V).

    Parameters
    ----------
    kind : {"step", "sine"}
    t : array_like
        Sample times (s).
    amplitude : float
        Step height or sine amplitude (V).
    start : float
        Step time (s).
    frequency : float
        Sine frequency (Hz).
    """
    t = np.asarray(t, float)
    if kind == "step":
        return np.where(t >= start, amplitude, 0.0)
    if kind == "sine":
        return amplitude * np.sin(2 * np.pi * frequency * t)
    raise ParameterError(f"kind must be 'step' or 'sine', got {kind!r}")


@dataclasses.dataclass(frozen=True)
class DynamicTestResult:
    """One dynamic test.

    Attributes
    ----------
    kind : str
    t, u : numpy.ndarray
        Time (s) and valve command (V).
    xp : numpy.ndarray
        Slider position (m).
    true_force : numpy.ndarray
        Contact force along the sensor z axis (N, ≤ 0 in compression).
    measured : dict
        Matrix label -> measured Fz (N), filtered if ``cutoff_hz`` was given.
    error : dict
        Matrix label -> measured − true (N).
    full_scale : float
        Fz full scale (N) for % FS.
    """

    kind: str
    t: np.ndarray
    u: np.ndarray
    xp: np.ndarray
    true_force: np.ndarray
    measured: dict
    error: dict
    full_scale: float

    def error_pct_fs(self, label: str) -> np.ndarray:
        """Error of ``label`` in % of the Fz full scale."""
        return 100 * self.error[label] / self.full_scale

    def summary(self) -> str:
        lines = [f"dynamic test ({self.kind}): peak contact force "
                 f"{-self.true_force.min():.1f} N over {self.t[-1] - self.t[0]:.2f} s"]
        for k, e in self.error.items():
            mx = float(np.max(np.abs(e)))
            lines.append(f"  {k}: RMS error {np.sqrt(np.mean(e ** 2)):.2f} N, max |error| "
                         f"{mx:.2f} N ({100 * mx / self.full_scale:.3f} % FS)")
        return "\n".join(lines)


def dynamic_test(sensor: SensorModel, matrices: dict, *, kind: str = "sine",
                 duration: float = 3.0, dt: float = 1e-3, ball: BallContact | None = None,
                 params: ServoParams | None = None, supply_pressure: float = 3.5e6,
                 cutoff_hz: float | None = 30.0, seed=None, **input_kw) -> DynamicTestResult:
    """Run the slider-squeezes-ball test (Figs. 32–34).

    Parameters
    ----------
    sensor : SensorModel
        The true sensor (e.g. drifted from its factory matrix).
    matrices : dict
        Label -> 6×6 calibration matrix under test (e.g. ``{"prior": C0, "recalibrated": C}``).
    kind : {"step", "sine"}
        Input (Fig. 33).
    duration, dt : float
        Seconds and sample period (the DAQ and the simulator share ``dt``).
    ball : BallContact, optional
    params : ServoParams, optional
        Plant parameters (default thesis values) with ``ps`` replaced by ``supply_pressure``.
    supply_pressure : float
        Pa; reduced so the contact force stays inside the sensor's range.
    cutoff_hz : float or None
        Zero-phase low-pass of the measured force (noise control); None for raw.
    seed : int, Generator or None
        Sensor noise.
    **input_kw
        Passed to :func:`dynamic_inputs`.

    Returns
    -------
    DynamicTestResult

    Raises
    ------
    ParameterError
        If the contact wrench leaves the sensor's envelope.
    """
    ball = ball or BallContact()
    p = (params or ServoParams()).replace(ps=supply_pressure)
    t = np.arange(int(round(duration / dt))) * dt
    u = dynamic_inputs(kind, t, **input_kw)
    x_start = 0.5 * p.L
    x0 = equilibrium_state(p, x_start)
    # the plant's law is F = k δⁿ + λ δⁿ δ̇: λ = k·lam for the Hunt–Crossley α = lam (s/m)
    res = simulate(u, p, dt=dt, x0=x0,
                   contact=(x_start + ball.gap, ball.k, ball.n, ball.k * ball.lam))
    Fz = np.asarray(res.F, float)                       # ≤ 0: the ball pushes back
    r = np.asarray(ball.offset, float)
    F = np.column_stack([np.zeros_like(Fz), np.zeros_like(Fz), Fz])
    U = np.column_stack([F, np.cross(r, F)])
    rng = as_generator(seed)
    bias = sensor.voltages(np.zeros(6), seed=rng)[0]
    V = sensor.voltages(U, seed=rng)
    measured, error = {}, {}
    for label, C in matrices.items():
        C = np.asarray(C, float)
        if C.shape != (6, 6):
            raise ParameterError(f"matrix {label!r} must be 6×6, got {C.shape}")
        fz = ((V - bias) @ C.T)[:, 2]
        if cutoff_hz is not None:
            fz = noise_control(fz[:, None], 1 / dt, cutoff_hz=cutoff_hz, bias_samples=None)[:, 0]
        measured[label] = fz
        error[label] = fz - Fz
    return DynamicTestResult(kind=kind, t=t, u=u, xp=np.asarray(res.xp), true_force=Fz,
                             measured=measured, error=error,
                             full_scale=float(sensor.ranges.fz))
