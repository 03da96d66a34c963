"""Sensing ranges and the compound-load envelope of a 6-axis F/T sensor (docs/model.md §9.4, Figs.
20, 28).

ATI's rule [FOUND: S11, Axia80 manual]: the sensing range is exceeded when

    |Fxy| / Fxy_range + |Tz| / Tz_range > 1.05     or     |Fz| / Fz_range + |Txy| / Txy_range > 1.05

with ``Fxy = sqrt(Fx² + Fy²)`` and ``Txy = sqrt(Tx² + Ty²)``. Both sums are norms, so the envelope
is convex and the utilisation is homogeneous of degree one in the load: scaling a load by ``s``
scales its utilisation by ``s``. Designs use that to fit exactly into the envelope.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from hydrolab.errors import ParameterError

__all__ = ["SensorRanges", "CompoundLoadCheck", "check_compound_load", "require_in_envelope",
           "compound_utilisation", "envelope_boundary", "ATI_COMPOUND_LIMIT"]

#: ATI's compound-load limit (105 % of the combined range) [FOUND: S11].
ATI_COMPOUND_LIMIT = 1.05


@dataclasses.dataclass(frozen=True)
class SensorRanges:
    """Calibrated sensing ranges (full scale) of a 6-axis sensor, SI units.

    Attributes
    ----------
    fx, fy, fz : float
        Force full scale (N), > 0.
    tx, ty, tz : float
        Torque full scale (N·m), > 0.
    name : str
        Label, e.g. ``"SI-1500-240"``.

    Notes
    -----
    The compound rule uses ``Fxy_range = fx`` and ``Txy_range = tx`` (ATI quotes one in-plane
    range); when fx ≠ fy the smaller of the two is used, which is conservative.
    """

    fx: float
    fy: float
    fz: float
    tx: float
    ty: float
    tz: float
    name: str = ""

    def __post_init__(self):
        for k in ("fx", "fy", "fz", "tx", "ty", "tz"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v > 0):
                raise ParameterError(f"SensorRanges.{k} must be a positive finite number, "
                                     f"got {v!r}")
            object.__setattr__(self, k, float(v))

    @classmethod
    def from_vector(cls, fs, name: str = "") -> SensorRanges:
        """From a 6-vector (Fx..Tz full scale, SI)."""
        fs = np.asarray(fs, dtype=float).ravel()
        if fs.shape != (6,):
            raise ParameterError(f"full scale needs 6 values, got {fs.shape}")
        return cls(*fs, name=name)

    @property
    def vector(self) -> np.ndarray:
        """Full scale per axis as a 6-vector (N, N, N, N·m, N·m, N·m)."""
        return np.array([self.fx, self.fy, self.fz, self.tx, self.ty, self.tz])

    @property
    def fxy(self) -> float:
        """In-plane force range used by the compound rule (N)."""
        return min(self.fx, self.fy)

    @property
    def txy(self) -> float:
        """In-plane torque range used by the compound rule (N·m)."""
        return min(self.tx, self.ty)

    def summary(self) -> str:
        return (f"ranges {self.name or ''}: Fx {self.fx:g} N, Fy {self.fy:g} N, Fz {self.fz:g} N, "
                f"Tx {self.tx:g} N·m, Ty {self.ty:g} N·m, Tz {self.tz:g} N·m")


def _loads(U) -> np.ndarray:
    U = np.asarray(U, dtype=float)
    single = U.ndim == 1
    U = np.atleast_2d(U)
    if U.shape[-1] != 6:
        raise ParameterError(f"loads must have 6 components (Fx..Tz), got shape {U.shape}")
    if not np.all(np.isfinite(U)):
        raise ParameterError("loads must be finite")
    return U, single


def compound_utilisation(U, ranges: SensorRanges) -> np.ndarray:
    """The two compound-rule sums for each load.

    Parameters
    ----------
    U : array_like, shape (6,) or (n, 6)
        Loads Fx..Tz (SI).
    ranges : SensorRanges

    Returns
    -------
    numpy.ndarray, shape (n, 2)
        Column 0: ``|Fxy|/Fxy_range + |Tz|/Tz_range``; column 1: ``|Fz|/Fz_range +
        |Txy|/Txy_range``. The load is inside the envelope when both are ≤ 1.05.
    """
    U, _ = _loads(U)
    fxy = np.hypot(U[:, 0], U[:, 1])
    txy = np.hypot(U[:, 3], U[:, 4])
    a = fxy / ranges.fxy + np.abs(U[:, 5]) / ranges.tz
    b = np.abs(U[:, 2]) / ranges.fz + txy / ranges.txy
    return np.column_stack([a, b])


@dataclasses.dataclass(frozen=True)
class CompoundLoadCheck:
    """Result of :func:`check_compound_load`.

    Attributes
    ----------
    ok : numpy.ndarray of bool, shape (n,)
        True where the load is inside the envelope.
    utilisation : numpy.ndarray, shape (n, 2)
        The two compound sums (see :func:`compound_utilisation`).
    limit : float
        The limit used (ATI: 1.05).
    """

    ok: np.ndarray
    utilisation: np.ndarray
    limit: float

    @property
    def all_ok(self) -> bool:
        """True if every load is inside the envelope."""
        return bool(np.all(self.ok))

    @property
    def max_utilisation(self) -> float:
        """Largest compound sum over all loads (≤ limit means all inside)."""
        return float(np.max(self.utilisation)) if self.utilisation.size else 0.0

    def summary(self) -> str:
        bad = np.flatnonzero(~self.ok)
        return (f"compound-load check: {self.ok.size - bad.size}/{self.ok.size} loads inside "
                f"(limit {self.limit}); max utilisation {self.max_utilisation:.3f}"
                + (f"; outside: rows {bad.tolist()[:10]}" if bad.size else ""))


def check_compound_load(U, ranges: SensorRanges, *,
                        limit: float = ATI_COMPOUND_LIMIT) -> CompoundLoadCheck:
    """Apply ATI's compound-load rule (docs/model.md §9.4) to one load or a set of loads.

    Parameters
    ----------
    U : array_like, shape (6,) or (n, 6)
        Loads Fx, Fy, Fz (N), Tx, Ty, Tz (N·m).
    ranges : SensorRanges
        Calibrated ranges of the sensor.
    limit : float
        Allowed value of each compound sum; ATI's rule is 1.05.

    Returns
    -------
    CompoundLoadCheck

    References
    ----------
    ATI Industrial Automation, Axia80 F/T sensor manual, "sensing range exceeded" rule (S11).
    """
    if not limit > 0:
        raise ParameterError(f"limit must be > 0, got {limit}")
    util = compound_utilisation(U, ranges)
    return CompoundLoadCheck(ok=np.all(util <= limit * (1 + 1e-12), axis=1), utilisation=util,
                             limit=float(limit))


def require_in_envelope(U, ranges: SensorRanges, *, limit: float = ATI_COMPOUND_LIMIT,
                        what: str = "load") -> None:
    """Raise :class:`ParameterError` if any load breaks the compound-load rule."""
    chk = check_compound_load(U, ranges, limit=limit)
    if not chk.all_ok:
        i = int(np.flatnonzero(~chk.ok)[0])
        raise ParameterError(
            f"{what} row {i} is outside the sensor's compound-load envelope "
            f"(utilisation {chk.utilisation[i].max():.3f} > {limit}); " + chk.summary())


def envelope_boundary(ranges: SensorRanges, which: str = "fxy-tz", *,
                      limit: float = ATI_COMPOUND_LIMIT):
    """Boundary of one compound envelope in its loading graph (Figs. 20, 28).

    Parameters
    ----------
    ranges : SensorRanges
    which : {"fxy-tz", "fz-txy"}
        ``"fxy-tz"``: |Fxy| (N, ≥ 0) against Tz (N·m); ``"fz-txy"``: |Txy| (N·m, ≥ 0) against
        Fz (N) — each graph's allowed region is the triangle the rule leaves.
    limit : float
        Compound limit (ATI 1.05).

    Returns
    -------
    x, y : numpy.ndarray
        Closed polygon; x is the magnitude axis (|Fxy| or |Txy|), y the signed axis (Tz or Fz).
    """
    if which == "fxy-tz":
        xr, yr = ranges.fxy, ranges.tz
    elif which == "fz-txy":
        xr, yr = ranges.txy, ranges.fz
    else:
        raise ParameterError(f"which must be 'fxy-tz' or 'fz-txy', got {which!r}")
    x = np.array([0.0, limit * xr, 0.0, 0.0])
    y = np.array([limit * yr, 0.0, -limit * yr, limit * yr])
    return x, y
