"""The 6-axis strain-gauge F/T sensor model and a synthetic ATI Omega160 (docs/model.md §9.2, §9.3,
§10).

Forward (application) model, docs/model.md §9.2::

    V = V0 + K·U + Q·q(U/FS) + r·t + E,      K = C⁻¹

with ``V`` the six gauge voltages, ``U = (Fx, Fy, Fz, Tx, Ty, Tz)`` the load (SI), ``V0`` the
no-load bias, ``C`` the 6×6 calibration ("UserAxis") matrix the user applies as
``U = C·(V − V0)``, ``q`` the 21 second-order products ``(U_j/FS_j)(U_l/FS_l), j ≤ l`` with
coefficients ``Q`` (V), ``r`` a slow zero drift (V/s), ``E`` Gaussian noise; the result is
clipped to ±10 V and quantised to 16 bits (ATI DAQ). The equations are INFERRED from the thesis
notation.

The synthetic Omega160 follows ATI's 6-gauge sparsity pattern read off public ``.cal`` files
(docs/model.md §9.3) scaled to the Omega160 ranges of docs/model.md §10.1. **No Omega160 datasheet
or ``.cal`` file
was available**: every Omega160 number here is a placeholder (``SPEC_UNVERIFIED = True``).
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from hydrolab._rng import as_generator
from hydrolab.calibration.envelope import (
    ATI_COMPOUND_LIMIT,
    SensorRanges,
    require_in_envelope,
)
from hydrolab.errors import ParameterError
from hydrolab.io.atical import AXES, CalFile, tool_transform_matrix
from hydrolab.io.calsession import CalibrationSession

__all__ = [
    "SPEC_UNVERIFIED", "OMEGA160_RANGES", "OMEGA160_SPECS", "SensorModel", "synthetic_omega160",
    "ati_pattern", "tool_transform", "drift_matrix", "drifted", "worst_case_gauge_volts",
    "second_order_products", "N_SECOND_ORDER",
]

#: The Omega160 numbers below come from memory of ATI's catalogue and one public driver comment,
#: not from a datasheet (docs/model.md §10.1, open question Q9). Verify before quoting them.
SPEC_UNVERIFIED = True

#: Calibrated ranges of the three standard Omega160 calibrations (docs/model.md §10.1). SI-2500-400
#: is
#: confirmed by a public ROS driver (S10); the other two are INFERRED / unverified.
OMEGA160_RANGES = {
    "SI-1000-120": SensorRanges(1000, 1000, 2500, 120, 120, 120, name="SI-1000-120"),
    "SI-1500-240": SensorRanges(1500, 1500, 3750, 240, 240, 240, name="SI-1500-240"),
    "SI-2500-400": SensorRanges(2500, 2500, 6250, 400, 400, 400, name="SI-2500-400"),
}

#: Table 5/6 placeholders (docs/model.md §10.1, all unverified): resolution per calibration (N, N·m
#: with
#: the 16-bit DAQ), single-axis overload, mass, diameter.
OMEGA160_SPECS = {
    "resolution": {
        "SI-1000-120": (0.25, 0.25, 0.375, 0.025, 0.025, 0.025),
        "SI-1500-240": (0.5, 0.5, 0.75, 0.05, 0.05, 0.05),
        "SI-2500-400": (0.5, 0.5, 0.75, 0.05, 0.05, 0.05),
    },
    "overload": {"Fxy_N": 18000.0, "Fz_N": 48000.0, "Txy_Nm": 1700.0, "Tz_Nm": 1900.0},
    "mass_kg": 2.7,
    "diameter_m": 0.157,
    "gauge_range_V": 10.0,
    "adc_bits": 16,
    "uncertainty_pct_fs": (1.0, 1.0, 1.0, 1.5, 1.5, 1.5),
}

#: Number of second-order products U_j·U_l, j ≤ l, of six components.
N_SECOND_ORDER = 21
_PAIRS = tuple(itertools.combinations_with_replacement(range(6), 2))


def second_order_products(U, full_scale) -> np.ndarray:
    """The 21 products ``(U_j/FS_j)(U_l/FS_l)``, j ≤ l, per load (docs/model.md §9.2 second-order
    terms).

    Parameters
    ----------
    U : array_like, shape (n, 6)
    full_scale : array_like, shape (6,)

    Returns
    -------
    numpy.ndarray, shape (n, 21)
    """
    u = np.atleast_2d(np.asarray(U, float)) / np.asarray(full_scale, float)
    return np.column_stack([u[:, j] * u[:, l] for j, l in _PAIRS])


def ati_pattern() -> np.ndarray:
    """ATI's 6-gauge sparsity pattern of the calibration matrix, unit weights (docs/model.md §9.3).

    Rows Fx..Tz, columns gauges g0..g5: Fx = (g3 − g5), Fy = (−2 g1 + g3 + g5),
    Fz = (g0 + g2 + g4), Tx = (g2 − g4), Ty = (−2 g0 + g2 + g4), Tz = (g1 + g3 + g5).
    [pattern read off FT24092 and other public ATI files; reading INFERRED]
    """
    P = np.zeros((6, 6))
    P[0, [3, 5]] = (1, -1)
    P[1, [1, 3, 5]] = (-2, 1, 1)
    P[2, [0, 2, 4]] = (1, 1, 1)
    P[3, [2, 4]] = (1, -1)
    P[4, [0, 2, 4]] = (-2, 1, 1)
    P[5, [1, 3, 5]] = (1, 1, 1)
    return P


def tool_transform(offset_m=(0.0, 0.0, 0.0), angles_rad=(0.0, 0.0, 0.0)) -> np.ndarray:
    """The 6×6 wrench transform to a tool point, SI (docs/model.md §9.3).

    ``C_user = T · C_sensor``: force unchanged, moment about the tool point
    ``M' = M − D × F`` for a tool point at ``D`` (m) from the sensor origin, then the rotation
    (INFERRED convention, see :func:`hydrolab.io.atical.tool_transform_matrix`).

    Parameters
    ----------
    offset_m : sequence of 3 float
        Tool point (Dx, Dy, Dz) in metres.
    angles_rad : sequence of 3 float
        Rx, Ry, Rz in radians.
    """
    return tool_transform_matrix(list(offset_m) + list(angles_rad), dist_to_torque_length=1.0)


def worst_case_gauge_volts(K, ranges: SensorRanges, limit: float = ATI_COMPOUND_LIMIT):
    """Largest |ΔV| each gauge reaches over the compound-load envelope (exact).

    The envelope is the product of the set ``|Fxy|/Fxy_r + |Tz|/Tz_r ≤ L`` in (Fx, Fy, Tz) and
    ``|Fz|/Fz_r + |Txy|/Txy_r ≤ L`` in (Fz, Tx, Ty); the maximum of a linear form over a
    weighted sum-of-norms ball is ``L`` times the dual (max) norm, summed over the two sets.
    """
    K = np.asarray(K, float)
    a = np.maximum(np.hypot(K[:, 0], K[:, 1]) * ranges.fxy, np.abs(K[:, 5]) * ranges.tz)
    b = np.maximum(np.abs(K[:, 2]) * ranges.fz, np.hypot(K[:, 3], K[:, 4]) * ranges.txy)
    return limit * (a + b)


def _frozen(a, shape, name):
    a = np.array(a, dtype=float)
    if a.shape != shape or not np.all(np.isfinite(a)):
        raise ParameterError(f"{name} must be a finite array of shape {shape}, got {a.shape}")
    a.setflags(write=False)
    return a


@dataclasses.dataclass(frozen=True)
class SensorModel:
    """A 6-axis strain-gauge F/T sensor (docs/model.md §9.2): the hidden truth of a simulated
    sensor.

    Attributes
    ----------
    matrix : numpy.ndarray, shape (6, 6)
        True calibration (UserAxis) matrix ``C``: N or N·m per gauge volt; ``U = C·(V − V0)``.
    bias : numpy.ndarray, shape (6,)
        No-load gauge voltages ``V0`` (V).
    ranges : SensorRanges
        Calibrated full scale (N, N·m); used for % FS and the envelope.
    noise_std : float
        Standard deviation of the gauge noise (V); docs/model.md §10.3 uses 1 mV.
    adc_bits : int or None
        ADC resolution over ``±v_range`` (16 for ATI DAQs); None disables quantisation.
    v_range : float
        Gauge output limit (V); outputs are clipped to ±v_range.
    second_order : numpy.ndarray, shape (6, 21) or None
        Coefficients ``Q`` (V) of the products of :func:`second_order_products`.
    drift_rate : numpy.ndarray, shape (6,)
        Zero drift of the gauges (V/s), applied with the time ``t`` of each sample.
    name, serial : str
        Labels written into sessions and ``.cal`` files.
    """

    matrix: np.ndarray
    bias: np.ndarray
    ranges: SensorRanges
    noise_std: float = 1e-3
    adc_bits: int | None = 16
    v_range: float = 10.0
    second_order: np.ndarray | None = None
    drift_rate: np.ndarray | None = None
    name: str = "sensor"
    serial: str = ""

    def __post_init__(self):
        object.__setattr__(self, "matrix", _frozen(self.matrix, (6, 6), "matrix"))
        object.__setattr__(self, "bias", _frozen(self.bias, (6,), "bias"))
        if self.second_order is not None:
            object.__setattr__(self, "second_order",
                               _frozen(self.second_order, (6, N_SECOND_ORDER), "second_order"))
        dr = np.zeros(6) if self.drift_rate is None else self.drift_rate
        object.__setattr__(self, "drift_rate", _frozen(dr, (6,), "drift_rate"))
        if not isinstance(self.ranges, SensorRanges):
            raise ParameterError("ranges must be a SensorRanges")
        if not (np.isfinite(self.noise_std) and self.noise_std >= 0):
            raise ParameterError(f"noise_std must be >= 0, got {self.noise_std}")
        if self.adc_bits is not None and not (isinstance(self.adc_bits, int)
                                              and 2 <= self.adc_bits <= 32):
            raise ParameterError(f"adc_bits must be an int in [2, 32] or None, got "
                                 f"{self.adc_bits!r}")
        if not self.v_range > 0:
            raise ParameterError(f"v_range must be > 0, got {self.v_range}")
        cond = np.linalg.cond(self.matrix)
        if not np.isfinite(cond) or cond > 1e12:
            raise ParameterError(f"matrix is singular or nearly so (condition number {cond:.3g})")

    @property
    def sensitivity(self) -> np.ndarray:
        """Forward matrix ``K = C⁻¹`` (V per N or N·m)."""
        return np.linalg.inv(self.matrix)

    @property
    def lsb(self) -> float:
        """Quantisation step (V); 0 without quantisation."""
        return 0.0 if self.adc_bits is None else 2 * self.v_range / 2 ** self.adc_bits

    def ideal_voltages(self, loads, t=None) -> np.ndarray:
        """Noise-free, unquantised, unclipped gauge voltages for ``loads`` (n, 6)."""
        U = np.atleast_2d(np.asarray(loads, float))
        if U.shape[-1] != 6:
            raise ParameterError(f"loads must have 6 columns, got shape {U.shape}")
        V = self.bias + U @ self.sensitivity.T
        if self.second_order is not None:
            V = V + second_order_products(U, self.ranges.vector) @ self.second_order.T
        if t is not None:
            V = V + np.asarray(t, float).reshape(-1, 1) * self.drift_rate
        return V

    def voltages(self, loads, *, seed=None, t=None, noise: bool = True,
                 check_envelope: bool = True) -> np.ndarray:
        """Simulated gauge voltages (V) for ``loads``: noise, ±v_range clip, ADC quantisation.

        Parameters
        ----------
        loads : array_like, shape (n, 6) or (6,)
            Applied loads (SI).
        seed : int, Generator or None
            Noise stream.
        t : array_like, shape (n,), optional
            Sample times (s) for the zero drift.
        noise : bool
            False gives the exact (still quantised if ``adc_bits``) output.
        check_envelope : bool
            Refuse loads outside the compound-load envelope (docs/model.md §9.4).

        Returns
        -------
        numpy.ndarray, shape (n, 6)

        Raises
        ------
        ParameterError
            If a load is outside the envelope (with ``check_envelope``).
        """
        U = np.atleast_2d(np.asarray(loads, float))
        if check_envelope:
            require_in_envelope(U, self.ranges)
        V = self.ideal_voltages(U, t)
        if noise and self.noise_std > 0:
            V = V + as_generator(seed).normal(0.0, self.noise_std, V.shape)
        V = np.clip(V, -self.v_range, self.v_range)
        if self.adc_bits is not None:
            V = np.clip(np.round(V / self.lsb) * self.lsb, -self.v_range,
                        self.v_range - self.lsb)
        return V

    def read_loads(self, voltages) -> np.ndarray:
        """The load the true matrix gives for ``voltages``: ``C·(V − V0)``."""
        return (np.atleast_2d(voltages) - self.bias) @ self.matrix.T

    def session(self, loads, *, seed=None, tare_rows: int = 1, run_ids=None, t=None,
                metadata=None, load_error_pct_fs: float = 0.0) -> CalibrationSession:
        """A calibration session: ``tare_rows`` no-load rows then one row per load.

        Loads that are exactly zero (e.g. CCD centre points) are tare rows too.

        Parameters
        ----------
        loads : array_like, shape (n, 6)
        seed : int, Generator or None
        tare_rows : int
            Number of zero-load rows at the start (bias measurement; not loadings).
        run_ids : sequence of str, optional
            One per load; tare rows get ``"tare-<i>"``.
        t : array_like, optional
            Times of the rows (tare rows included) for the zero drift.
        metadata : dict, optional
            Extra ``# key: value`` entries.
        load_error_pct_fs : float
            Uncertainty of the applied standard loads: the sensor feels the nominal load plus
            ``N(0, (load_error_pct_fs/100·FS)²)`` per component (alignment, mass and lever-arm
            errors of the loading equipment) while the session records the nominal load.

        Returns
        -------
        CalibrationSession
            Loads as recorded (nominal), voltages as measured.
        """
        U = np.atleast_2d(np.asarray(loads, float))
        if tare_rows < 0:
            raise ParameterError(f"tare_rows must be >= 0, got {tare_rows}")
        if not (np.isfinite(load_error_pct_fs) and load_error_pct_fs >= 0):
            raise ParameterError(f"load_error_pct_fs must be >= 0, got {load_error_pct_fs}")
        rng = as_generator(seed)
        full = np.vstack([np.zeros((tare_rows, 6)), U]) if tare_rows else U
        require_in_envelope(full, self.ranges)
        felt = full
        if load_error_pct_fs > 0:
            err = rng.normal(0.0, load_error_pct_fs / 100.0, full.shape) * self.ranges.vector
            err[np.all(full == 0, axis=1)] = 0.0          # a tare is exactly no load
            felt = full + err
        V = self.voltages(felt, seed=rng, t=t, check_envelope=False)
        md = {"sensor": self.name, "serial": self.serial, "units": "N, N-m"}
        md.update(metadata or {})
        ids = None
        if run_ids is not None:
            run_ids = list(run_ids)
            if len(run_ids) != U.shape[0]:
                raise ParameterError("run_ids needs one entry per load")
            ids = [f"tare-{i}" for i in range(tare_rows)] + [str(r) for r in run_ids]
        return CalibrationSession(full, V, md, ids)

    def to_calfile(self, *, matrix=None, part_number=None, **kw) -> CalFile:
        """An ATI ``.cal`` description of this sensor (or of ``matrix``, SI), N and N-m units."""
        return CalFile.from_matrix_si(
            self.matrix if matrix is None else matrix, self.ranges.vector, serial=self.serial,
            body_style=self.name, part_number=part_number or self.ranges.name, **kw)

    @classmethod
    def from_calfile(cls, cal: CalFile, *, bias=None, **kw) -> SensorModel:
        """A sensor whose true matrix is the file's UserAxis matrix (SI), FS from ``max``."""
        return cls(matrix=cal.matrix_si, bias=np.zeros(6) if bias is None else bias,
                   ranges=SensorRanges.from_vector(cal.full_scale_si, name=cal.part_number),
                   v_range=cal.output_range / 2, name=cal.body_style or "sensor",
                   serial=cal.serial, **kw)

    def summary(self) -> str:
        lines = [f"sensor {self.name} {self.serial}: {self.ranges.summary()}; noise "
                 f"{self.noise_std * 1e3:.3g} mV; ADC {self.adc_bits} bit over ±{self.v_range} V"
                 f"; second-order {'yes' if self.second_order is not None else 'no'}",
                 "  C (N, N·m per V):"]
        for a, row in zip(AXES, self.matrix, strict=True):
            lines.append(f"  {a}: " + " ".join(f"{x:10.3f}" for x in row))
        return "\n".join(lines)


def synthetic_omega160(calibration: str = "SI-1500-240", *, seed=0, off_pattern: float = 0.02,
                       bias_std: float = 0.05, noise_std: float = 1e-3,
                       second_order: float = 0.0, tool_offset_m=(0.0, 0.0, 0.0),
                       headroom_volts: float = 9.0, serial: str | None = None) -> SensorModel:
    """A synthetic ATI Omega160 with ATI's sparsity pattern (docs/model.md §9.3, §10.1, §10.3).

    Construction [INFERRED]: start from :func:`ati_pattern`, scale each column of the forward
    matrix so that a single-axis full-scale load gives equal gauge amplitude, add off-pattern
    entries ``N(0, off_pattern²)`` relative to each row's largest entry (real ATI matrices carry
    1–3 %), apply the tool transform, then scale the whole forward matrix so that the worst gauge
    over the compound envelope reaches ``headroom_volts`` (±10 V minus room for bias and drift).

    Parameters
    ----------
    calibration : {"SI-1000-120", "SI-1500-240", "SI-2500-400"}
        Range set (docs/model.md §10.1; unverified except SI-2500-400).
    seed : int or Generator
        Off-pattern entries and bias.
    off_pattern : float
        Relative size of off-pattern entries.
    bias_std : float
        Standard deviation of the no-load gauge voltages (V).
    noise_std : float
        Gauge noise (V).
    second_order : float
        Size (V at full scale) of random second-order coefficients; 0 gives a linear sensor.
    tool_offset_m : sequence of 3 float
        Tool point of the user frame (m).
    headroom_volts : float
        Worst-case gauge |ΔV| over the envelope.
    serial : str, optional
        Default ``"SYN-OMEGA160-<seed>"``.

    Returns
    -------
    SensorModel
        ``name="Omega160"``; the numbers are placeholders (``SPEC_UNVERIFIED``).
    """
    if calibration not in OMEGA160_RANGES:
        raise ParameterError(f"calibration must be one of {sorted(OMEGA160_RANGES)}, got "
                             f"{calibration!r}")
    if not 0 < headroom_volts < 10:
        raise ParameterError(f"headroom_volts must be in (0, 10), got {headroom_volts}")
    rng = as_generator(seed)
    ranges = OMEGA160_RANGES[calibration]
    fs = ranges.vector
    K = np.linalg.inv(ati_pattern())
    K = K / (np.max(np.abs(K), axis=0) * fs)          # unit gauge amplitude per FS load
    C = np.linalg.inv(K)
    rowmax = np.max(np.abs(C), axis=1, keepdims=True)
    C = C + off_pattern * rowmax * rng.standard_normal((6, 6))
    C = tool_transform(tool_offset_m) @ C
    K = np.linalg.inv(C)
    K = K * (headroom_volts / np.max(worst_case_gauge_volts(K, ranges)))
    Q = None
    if second_order:
        Q = second_order * rng.standard_normal((6, N_SECOND_ORDER))
    bias = bias_std * rng.standard_normal(6)
    if serial is None:
        serial = f"SYN-OMEGA160-{seed if isinstance(seed, int) else 'rng'}"
    return SensorModel(matrix=np.linalg.inv(K), bias=bias, ranges=ranges, noise_std=noise_std,
                       second_order=Q, name="Omega160", serial=serial)


def drift_matrix(C, pct: float, *, mode: str = "element", seed=None) -> np.ndarray:
    """A calibration matrix drifted by about ``pct`` percent (docs/model.md §10.3).

    Parameters
    ----------
    C : array_like, shape (6, 6)
    pct : float
        Drift size in percent (standard deviation of the relative change), ≥ 0.
    mode : {"element", "gauge", "mixed"}
        ``"element"``: every entry ``c_ij·(1 + ε_ij)``, ``ε ~ N(0, (pct/100)²)`` (docs/model.md
        §10.3);
        ``"gauge"``: one gain change per gauge, ``C·diag(1 + ε_j)`` (a strain-gauge factor or
        amplifier drift; 6 unknowns) [INFERRED]; ``"mixed"``: gauge gains at ``pct`` plus element
        changes at ``pct/4``.
    seed : int, Generator or None

    Returns
    -------
    numpy.ndarray, shape (6, 6)
    """
    C = np.asarray(C, float)
    if C.shape != (6, 6):
        raise ParameterError(f"C must be 6×6, got {C.shape}")
    if not (np.isfinite(pct) and pct >= 0):
        raise ParameterError(f"pct must be >= 0, got {pct}")
    rng = as_generator(seed)
    s = pct / 100.0
    if mode == "element":
        return C * (1 + s * rng.standard_normal((6, 6)))
    if mode == "gauge":
        return C * (1 + s * rng.standard_normal(6))[None, :]
    if mode == "mixed":
        g = 1 + s * rng.standard_normal(6)
        return C * g[None, :] * (1 + 0.25 * s * rng.standard_normal((6, 6)))
    raise ParameterError(f"mode must be 'element', 'gauge' or 'mixed', got {mode!r}")


def drifted(sensor: SensorModel, pct: float, *, mode: str = "element", bias_shift: float = 0.02,
            seed=None) -> SensorModel:
    """The sensor after drifting: matrix by :func:`drift_matrix`, bias by ``N(0, bias_shift²)``.

    A drift of the sensor's true matrix away from the prior (factory) matrix is what in-place
    re-calibration corrects (docs/model.md §9.1, §10.3).
    """
    rng = as_generator(seed)
    C = drift_matrix(sensor.matrix, pct, mode=mode, seed=rng)
    b = sensor.bias + bias_shift * rng.standard_normal(6)
    return dataclasses.replace(sensor, matrix=C, bias=b)
