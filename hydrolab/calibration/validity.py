"""Validity tests of a calibration (docs/model.md §9.6, §10.2; Figs. 26–27, 30, 35–36; Table 6).

* :func:`raw_record` — raw gauge outputs sampled in time (Fig. 26): white noise, mains hum and the
  ADC; :func:`noise_control` — low-pass filter and bias removal (Fig. 27).
* :func:`resolution_table` — noise floor per axis, raw and filtered, and the load of one ADC
  count, against the (unverified) Omega160 resolution (Table 6).
* :func:`applied_vs_measured` — outputs of the calibrated sensor for known loads (Fig. 30).
* :func:`repetition_test` — the same load applied and removed repeatedly along Fz or Tz; error per
  repetition, repeatability (Figs. 35–36).

The signal-processing choices (2nd-order Butterworth at 10–50 Hz, 50 Hz hum) are INFERRED
(docs/model.md §10.2).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy import signal

from hydrolab._rng import as_generator
from hydrolab.calibration.sensor import OMEGA160_SPECS, SensorModel
from hydrolab.errors import ParameterError
from hydrolab.io.atical import AXES

__all__ = ["RawRecord", "raw_record", "noise_control", "ResolutionTable", "resolution_table",
           "AppliedVsMeasured", "applied_vs_measured", "applied_vs_measured_session",
           "RepetitionResult", "repetition_test"]


@dataclasses.dataclass(frozen=True)
class RawRecord:
    """Gauge voltages sampled in time.

    Attributes
    ----------
    t : numpy.ndarray, shape (n,)
        Time (s).
    loads : numpy.ndarray, shape (n, 6)
        Applied load (SI).
    voltages : numpy.ndarray, shape (n, 6)
        Raw gauge voltages (V).
    sample_rate : float
        Hz.
    """

    t: np.ndarray
    loads: np.ndarray
    voltages: np.ndarray
    sample_rate: float


def raw_record(sensor: SensorModel, load_profile, *, duration: float = 2.0,
               sample_rate: float = 1000.0, hum_volts: float = 2e-3, hum_hz: float = 50.0,
               seed=None) -> RawRecord:
    """Simulate a raw time record of the six gauges (Fig. 26).

    Parameters
    ----------
    sensor : SensorModel
    load_profile : callable or array_like
        ``f(t) -> (n, 6)`` loads at the sample times, or a constant 6-vector.
    duration, sample_rate : float
        Seconds and Hz (1 kHz like the thesis's DAQ).
    hum_volts, hum_hz : float
        Amplitude (V) and frequency of mains interference added before the ADC (random phase per
        gauge).
    seed : int, Generator or None
    """
    if not (duration > 0 and sample_rate > 0):
        raise ParameterError("duration and sample_rate must be > 0")
    rng = as_generator(seed)
    t = np.arange(int(round(duration * sample_rate))) / sample_rate
    if callable(load_profile):
        U = np.asarray(load_profile(t), float).reshape(t.size, 6)
    else:
        U = np.tile(np.asarray(load_profile, float).reshape(1, 6), (t.size, 1))
    phase = rng.uniform(0, 2 * np.pi, 6)
    hum = hum_volts * np.sin(2 * np.pi * hum_hz * t[:, None] + phase)
    ideal = sensor.ideal_voltages(U, t)
    V = ideal + hum + rng.normal(0, sensor.noise_std, ideal.shape)
    V = np.clip(V, -sensor.v_range, sensor.v_range)
    if sensor.adc_bits is not None:
        V = np.round(V / sensor.lsb) * sensor.lsb
    return RawRecord(t=t, loads=U, voltages=V, sample_rate=float(sample_rate))


def noise_control(voltages, sample_rate: float, *, cutoff_hz: float = 20.0, order: int = 2,
                  bias_samples: int | None = 200, causal: bool = False) -> np.ndarray:
    """Low-pass filter and bias removal of gauge records (Fig. 27, docs/model.md §10.2).

    Parameters
    ----------
    voltages : array_like, shape (n, 6)
    sample_rate : float
        Hz.
    cutoff_hz : float
        Butterworth cut-off (Hz), below Nyquist.
    order : int
        Filter order.
    bias_samples : int or None
        Subtract the mean of the first ``bias_samples`` filtered samples (taken unloaded);
        None keeps the bias.
    causal : bool
        True: one-pass ``sosfilt`` (what an on-line system can do); False: zero-phase
        ``sosfiltfilt`` (offline analysis).

    Returns
    -------
    numpy.ndarray, shape (n, 6)
    """
    V = np.asarray(voltages, float)
    if not 0 < cutoff_hz < sample_rate / 2:
        raise ParameterError(f"cutoff_hz must be in (0, {sample_rate / 2}), got {cutoff_hz}")
    sos = signal.butter(order, cutoff_hz, fs=sample_rate, output="sos")
    F = signal.sosfilt(sos, V, axis=0) if causal else signal.sosfiltfilt(sos, V, axis=0)
    if bias_samples:
        if bias_samples > V.shape[0]:
            raise ParameterError("bias_samples exceeds the record length")
        F = F - F[:bias_samples].mean(axis=0)
    return F


@dataclasses.dataclass(frozen=True)
class ResolutionTable:
    """Table 6: sensing range and resolution per axis.

    Attributes
    ----------
    full_scale : numpy.ndarray, shape (6,)
    noise_raw, noise_filtered : numpy.ndarray, shape (6,)
        Standard deviation of the unloaded output through the matrix (N, N·m).
    count : numpy.ndarray, shape (6,)
        Load of one ADC count on the most sensitive gauge of each axis, ``max_j|C_ij|·LSB``.
    spec : numpy.ndarray, shape (6,) or None
        Omega160 resolution placeholder (``SPEC_UNVERIFIED``).
    """

    full_scale: np.ndarray
    noise_raw: np.ndarray
    noise_filtered: np.ndarray
    count: np.ndarray
    spec: np.ndarray | None = None

    def summary(self) -> str:
        lines = ["Table 6: sensing range and resolution (N, N·m)",
                 f"  {'axis':<4} {'range':>8} {'noise raw':>10} {'filtered':>10} {'1 count':>9}"
                 + (f" {'ATI spec*':>10}" if self.spec is not None else "")]
        for i, a in enumerate(AXES):
            lines.append(f"  {a:<4} {self.full_scale[i]:8.0f} {self.noise_raw[i]:10.4f} "
                         f"{self.noise_filtered[i]:10.4f} {self.count[i]:9.4f}"
                         + (f" {self.spec[i]:10.4f}" if self.spec is not None else ""))
        if self.spec is not None:
            lines.append("  * unverified placeholder (docs/model.md §10.1)")
        return "\n".join(lines)


def resolution_table(sensor: SensorModel, matrix=None, *, duration: float = 2.0,
                     sample_rate: float = 1000.0, cutoff_hz: float = 20.0, seed=None,
                     hum_volts: float = 2e-3) -> ResolutionTable:
    """Estimate the noise floor of each axis from an unloaded record (Table 6, docs/model.md §10.2
    step 2).

    Parameters
    ----------
    sensor : SensorModel
        The sensor (true model) producing the record.
    matrix : array_like, shape (6, 6), optional
        Calibration matrix used to turn volts into loads (default the sensor's own).
    """
    C = sensor.matrix if matrix is None else np.asarray(matrix, float)
    rec = raw_record(sensor, np.zeros(6), duration=duration, sample_rate=sample_rate,
                     seed=seed, hum_volts=hum_volts)
    raw = (rec.voltages - rec.voltages.mean(0)) @ C.T
    filt = noise_control(rec.voltages, sample_rate, cutoff_hz=cutoff_hz,
                         bias_samples=rec.t.size) @ C.T
    count = np.max(np.abs(C), axis=1) * (sensor.lsb or 0.0)
    spec = OMEGA160_SPECS["resolution"].get(sensor.ranges.name)
    return ResolutionTable(full_scale=sensor.ranges.vector, noise_raw=raw.std(0),
                           noise_filtered=filt.std(0), count=count,
                           spec=None if spec is None or sensor.name != "Omega160"
                           else np.array(spec, float))


@dataclasses.dataclass(frozen=True)
class AppliedVsMeasured:
    """Known loads and what the calibrated sensor reports (Fig. 30).

    Attributes
    ----------
    applied, measured, error : numpy.ndarray, shape (n, 6)
        SI; ``error = measured − applied``.
    error_pct_fs : numpy.ndarray, shape (n, 6)
    """

    applied: np.ndarray
    measured: np.ndarray
    error: np.ndarray
    error_pct_fs: np.ndarray

    def summary(self) -> str:
        m = np.max(np.abs(self.error_pct_fs), axis=0)
        return ("max |error| (% FS): " + ", ".join(f"{a} {x:.3f}" for a, x in
                                                  zip(AXES, m, strict=True)))


def applied_vs_measured(sensor: SensorModel, matrix, loads, *, bias=None,
                        seed=None) -> AppliedVsMeasured:
    """Apply known loads to the (true) sensor and read them with ``matrix`` (Fig. 30).

    The bias is measured with one tare reading first unless ``bias`` is given.
    """
    C = np.asarray(matrix, float)
    rng = as_generator(seed)
    if bias is None:
        bias = sensor.voltages(np.zeros(6), seed=rng)[0]
    U = np.atleast_2d(np.asarray(loads, float))
    V = sensor.voltages(U, seed=rng)
    meas = (V - bias) @ C.T
    err = meas - U
    return AppliedVsMeasured(applied=U, measured=meas, error=err,
                             error_pct_fs=100 * err / sensor.ranges.vector)


def applied_vs_measured_session(matrix, session, ranges, *, bias=None) -> AppliedVsMeasured:
    """Fig. 30 from a recorded session (e.g. a real DAQ file): its loads against ``matrix``'s
    reading of its voltages; the bias from the session's tare rows unless given."""
    C = np.asarray(matrix, float)
    if bias is None:
        bias = session.bias()
        if bias is None:
            raise ParameterError("the session has no tare rows; pass bias=")
    ld = session.loaded()
    meas = (ld.voltages - bias) @ C.T
    err = meas - ld.loads
    return AppliedVsMeasured(applied=ld.loads, measured=meas, error=err,
                             error_pct_fs=100 * err / ranges.vector)


@dataclasses.dataclass(frozen=True)
class RepetitionResult:
    """Repeated application of one load (Figs. 35–36).

    Attributes
    ----------
    axis : str
    level : float
        Applied load on ``axis`` (N or N·m).
    errors : numpy.ndarray, shape (cycles, 6)
        Output error per repetition on every axis (SI), the sensor biased before each cycle.
    std, max_abs : numpy.ndarray, shape (6,)
        Repeatability (std over cycles) and largest |error|, SI.
    pct_fs : numpy.ndarray, shape (6,)
        ``max_abs`` in % FS.
    """

    axis: str
    level: float
    errors: np.ndarray
    std: np.ndarray
    max_abs: np.ndarray
    pct_fs: np.ndarray

    def summary(self) -> str:
        i = AXES.index(self.axis)
        return (f"repetition test {self.axis} = {self.level:g} over {self.errors.shape[0]} "
                f"cycles: error on {self.axis} mean {self.errors[:, i].mean():+.4g}, std "
                f"{self.std[i]:.4g}, max |e| {self.max_abs[i]:.4g} ({self.pct_fs[i]:.3f} % FS); "
                f"worst other axis {np.delete(self.pct_fs, i).max():.3f} % FS")


def repetition_test(sensor: SensorModel, matrix, *, axis: str = "Fz", level: float = 0.5,
                    cycles: int = 10, load_error_pct_fs: float = 0.0,
                    seed=None) -> RepetitionResult:
    """Apply and remove the same load ``cycles`` times and record the output error (Figs. 35–36).

    Parameters
    ----------
    sensor : SensorModel
        The sensor (truth).
    matrix : array_like, shape (6, 6)
        Calibration matrix under test.
    axis : str
        One of Fx..Tz (the thesis shows Fz and Tz).
    level : float
        Load as a fraction of the axis's full scale.
    cycles : int
    load_error_pct_fs : float
        Repeatability of the loading equipment itself (% FS).
    seed : int, Generator or None
    """
    if axis not in AXES:
        raise ParameterError(f"axis must be one of {AXES}, got {axis!r}")
    if not (isinstance(cycles, int) and cycles >= 2):
        raise ParameterError(f"cycles must be an int >= 2, got {cycles!r}")
    C = np.asarray(matrix, float)
    rng = as_generator(seed)
    i = AXES.index(axis)
    U = np.zeros(6)
    U[i] = level * sensor.ranges.vector[i]
    errs = []
    for _ in range(cycles):
        ses = sensor.session(U[None, :], seed=rng, load_error_pct_fs=load_error_pct_fs)
        meas = (ses.voltages[1] - ses.voltages[0]) @ C.T
        errs.append(meas - U)
    E = np.array(errs)
    mx = np.max(np.abs(E), axis=0)
    return RepetitionResult(axis=axis, level=float(U[i]), errors=E, std=E.std(axis=0, ddof=1),
                            max_abs=mx, pct_fs=100 * mx / sensor.ranges.vector)
