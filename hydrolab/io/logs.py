"""Experiment logs: :class:`ExperimentLog` and its CSV and MATLAB ``.mat`` files.

This module is the data contract of DESIGN.md ("Data contract"). A log is a set of equally long,
evenly sampled columns in SI units plus string metadata.

CSV format (what :func:`write_log` writes and :func:`read_csv_log` reads)::

    # hydrolab-log: 1
    # mass_kg: 210
    # supply_pressure_pa: 11000000
    # tank_pressure_pa: 100000
    # sample_rate_hz: 1000
    # source: rig A, 2015-03-02
    t,u,us,xp,p1,p2,ps,pt
    0,0,0,0.5,3000000,3500000,11000000,100000
    0.001,0.1,0.002,0.5,3000100,3499800,11000000,100000
    ...

* The file is UTF-8; a UTF-8 byte-order mark is accepted. Line endings ``\\n`` or ``\\r\\n``.
* Before the header, a line starting with ``#`` is metadata ``# key: value`` (split at the first
  ``': '``; key and value are stripped of surrounding spaces; an empty value is written as
  ``# key: `` with the trailing space). A ``#`` line without ``': '`` is a comment and ignored.
  A key may appear only once.
* Blank lines are ignored anywhere.
* The first other line is the header: comma-separated column names (spaces around them stripped).
* Then one row per sample, one number per column. After the header, ``#`` lines are comments; a
  ``# key: value`` line there is rejected (metadata belongs above the header).

Columns (SI units): required ``t`` (s), ``u`` (V, valve command), ``us`` (V, spool LVDT),
``xp`` (m), ``p1``, ``p2``, ``ps``, ``pt`` (Pa, absolute); optional ``xref`` (m), ``F`` (N),
``vp`` (m/s); any other numeric column is kept. Required metadata: ``hydrolab-log`` (format
version, must be 1), ``mass_kg``, ``supply_pressure_pa``, ``tank_pressure_pa``,
``sample_rate_hz`` (positive finite numbers) and ``source`` (free text; a source starting with
"synthetic" marks a simulated log).

MATLAB files (:func:`read_mat_log`, MATLAB v4/v5/v7 as read by :func:`scipy.io.loadmat`; v7.3 is
HDF5 and must be re-saved with ``save(..., '-v7')``): variables named like the columns, as row or
column vectors. Metadata come from scalar or char variables named like the required keys
(``hydrolab_log`` for ``hydrolab-log``) and/or from a variable ``meta`` that is a struct (fields
are keys, ``hydrolab_log`` meaning ``hydrolab-log``) or a char array of ``key: value`` lines. Any
other numeric vector as long as ``t`` becomes an extra column; other variables are ignored. Because
MATLAB logs from a rig rarely carry the hydrolab header, a ``.mat`` file may omit some metadata:

* ``hydrolab-log`` defaults to ``1`` and ``source`` to ``"MATLAB file NAME"``;
* ``sample_rate_hz`` is derived as 1 / median time step of ``t``;
* ``supply_pressure_pa`` and ``tank_pressure_pa`` are the medians of the ``ps`` and ``pt`` columns;
* ``mass_kg`` cannot be derived and stays required;
* derived keys are listed in the extra metadata key ``derived_meta`` (comma separated).

Validation (each failure is a :class:`hydrolab.errors.DataError` naming the file, the 1-based file
line where there is one, and the column): missing or duplicate columns, ragged rows, non-numeric
cells, NaN/inf, time not strictly increasing, sampling jitter beyond 1 % of the median step,
pressure below 0 or above 50 MPa, supply pressure ``ps`` below 0.5 MPa (with a hint when the values
look like bar, MPa, kPa or psi), ``|u| > 10.5 V``, fewer than 2 samples, missing or unparseable
metadata, ``sample_rate_hz`` more than 1 % away from 1 / median step, a supply pressure in the
metadata outside 0.5..50 MPa or a tank pressure not below it, and an unsupported format version.
Checks run in this order: metadata, columns, non-finite values, time, sampling, sample rate,
physical ranges (the earliest offending sample first).
"""

from __future__ import annotations

import io
import math
import operator
import re
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from types import MappingProxyType

import numpy as np

from hydrolab._files import decode_text, read_bytes
from hydrolab.errors import DataError, ParameterError
from hydrolab.io.atomic import write_text_atomic

__all__ = [
    "LOG_FORMAT_VERSION",
    "SUPPORTED_VERSIONS",
    "REQUIRED_COLUMNS",
    "OPTIONAL_COLUMNS",
    "REQUIRED_META",
    "NUMERIC_META",
    "PRESSURE_COLUMNS",
    "MAX_PRESSURE_PA",
    "MIN_SUPPLY_PRESSURE_PA",
    "MAX_COMMAND_V",
    "MAX_SAMPLING_JITTER",
    "ExperimentLog",
    "read_log",
    "read_csv_log",
    "read_mat_log",
    "write_log",
]

#: Version of the format written by :func:`write_log` (metadata key ``hydrolab-log``).
LOG_FORMAT_VERSION = 1
#: Versions the readers accept.
SUPPORTED_VERSIONS = (1,)
#: Columns every log has: t (s), u (V), us (V), xp (m), p1, p2, ps, pt (Pa, absolute).
REQUIRED_COLUMNS = ("t", "u", "us", "xp", "p1", "p2", "ps", "pt")
#: Known optional columns: xref (m), F (N), vp (m/s). Other numeric columns are allowed too.
OPTIONAL_COLUMNS = ("xref", "F", "vp")
#: Metadata keys every log has.
REQUIRED_META = (
    "hydrolab-log", "mass_kg", "supply_pressure_pa", "tank_pressure_pa", "sample_rate_hz", "source",
)
#: Metadata keys that must be positive finite numbers, with their units.
NUMERIC_META = {"mass_kg": "kg", "supply_pressure_pa": "Pa", "tank_pressure_pa": "Pa",
                "sample_rate_hz": "Hz"}
#: Absolute-pressure columns.
PRESSURE_COLUMNS = ("p1", "p2", "ps", "pt")
#: Highest pressure accepted anywhere (Pa).
MAX_PRESSURE_PA = 50e6
#: Lowest supply pressure accepted, in ``ps`` and in ``supply_pressure_pa`` (Pa).
MIN_SUPPLY_PRESSURE_PA = 0.5e6
#: Largest valve command magnitude accepted (V).
MAX_COMMAND_V = 10.5
#: Largest relative deviation of a time step from the median step.
MAX_SAMPLING_JITTER = 0.01

_META_KEY_MAT = {key: key.replace("-", "_") for key in REQUIRED_META}
_NUMBER = re.compile(
    r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)",
    re.IGNORECASE,
)
#: Units a pressure file is sometimes written in, with their factor to Pa.
_PRESSURE_UNITS = (("MPa", 1e6), ("bar", 1e5), ("psi", 6894.757293168361), ("kPa", 1e3))
#: A supply pressure in this band (Pa) is what a hydraulic test bed plausibly runs at.
_PLAUSIBLE_SUPPLY = (2e6, 40e6)


# --------------------------------------------------------------------------------------------
# Where a problem is: file lines for CSV, sample indices otherwise
# --------------------------------------------------------------------------------------------


class _Where:
    """Turn a sample index or a metadata key into the place it came from, for error messages."""

    def __init__(self, path=None, *, kind="memory", row_lines=None, meta_lines=None,
                 header_line=None):
        self.path = None if path is None else str(path)
        self.kind = kind
        self.row_lines = row_lines
        self.meta_lines = meta_lines or {}
        self.header_line = header_line

    def ref(self, i: int) -> str:
        """Human reference to sample ``i``: a file line or a 0-based sample index."""
        if self.row_lines is not None:
            return f"line {int(self.row_lines[i])}"
        return f"sample {i}"

    def sample(self, i: int, message: str, column=None) -> DataError:
        if self.row_lines is not None:
            return DataError(message, path=self.path, line=int(self.row_lines[i]), column=column)
        return DataError(f"{message} (sample {i})", path=self.path, column=column)

    def meta(self, key: str, message: str) -> DataError:
        return DataError(message, path=self.path, line=self.meta_lines.get(key))

    def header(self, message: str, column=None) -> DataError:
        return DataError(message, path=self.path, line=self.header_line, column=column)

    def missing_meta_hint(self, key: str) -> str:
        if self.kind == "csv":
            return f"expected a line '# {key}: VALUE' before the header"
        if self.kind == "mat":
            name = _META_KEY_MAT[key]
            return f"expected a variable {name} or a field meta.{name}"
        return "expected it in meta"


# --------------------------------------------------------------------------------------------
# Small helpers
# --------------------------------------------------------------------------------------------


def _fmt(value: float) -> str:
    """Short, exact-enough text of a number for messages."""
    return f"{float(value):.6g}"


def _parse_float(text: str):
    """Return ``text`` as a finite float, or None."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _parse_version(text: str):
    value = _parse_float(text)
    if value is None or not value.is_integer():
        return None
    return int(value)


def _number_text(value) -> str:
    """Metadata text of a value: ints plainly, floats with repr (exact round trip)."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


def _derived_text(value: float) -> str:
    """Text of a derived metadata number (10 significant digits, integers plainly)."""
    return f"{float(value):.10g}"


def _pressure_unit_hint(median_ps) -> str:
    """A hint naming the unit the pressures seem to be in, judged from the median of ``ps``."""
    if median_ps is None or not math.isfinite(median_ps) or median_ps <= 0:
        return ""
    low, high = _PLAUSIBLE_SUPPLY
    fits = sorted(
        (abs(math.log(median_ps * factor / 15e6)), name, factor)
        for name, factor in _PRESSURE_UNITS
        if low <= median_ps * factor <= high
    )
    if not fits:
        return ""
    names = " or ".join(name for _, name, _ in fits)
    _, best, factor = fits[0]
    return (f"; the file looks like it is in {names} (median ps = {_fmt(median_ps)}), but hydrolab "
            f"logs use Pa: multiply {best} by {factor:.10g}")


def _command_unit_hint(max_abs: float) -> str:
    if 20 < max_abs <= 105:
        return (f"; the command looks like percent of the rated signal (max |u| = {_fmt(max_abs)}),"
                " but hydrolab logs use volts")
    if 105 < max_abs <= 1.05 * MAX_COMMAND_V * 1000:
        return (f"; the command looks like millivolts (max |u| = {_fmt(max_abs)}), but hydrolab "
                "logs use volts")
    return ""


def _check_column_name(name) -> None:
    if not isinstance(name, str):
        raise DataError(f"column names must be strings, got {name!r}")
    bad = (not name or name != name.strip() or name.startswith("#")
           or any(ch in name for ch in ",\n\r"))
    if bad:
        raise DataError(
            f"invalid column name {name!r}: expected a non-empty name without commas, line breaks,"
            " surrounding spaces or a leading '#'"
        )


def _check_meta_key(key) -> None:
    if not isinstance(key, str):
        raise DataError(f"metadata keys must be strings, got {key!r}")
    if not key or key != key.strip() or ": " in key or "\n" in key or "\r" in key:
        raise DataError(
            f"invalid metadata key {key!r}: expected a non-empty key without ': ', line breaks or"
            " surrounding spaces"
        )


def _as_column(name: str, values) -> np.ndarray:
    """A read-only float64 1-D copy of ``values``."""
    array = np.asarray(values)
    if array.dtype.kind not in "biuf":
        if array.dtype.kind != "O":
            raise DataError(f"column {name!r} is not numeric (dtype {array.dtype})", column=name)
        try:
            array = array.astype(np.float64)
        except (TypeError, ValueError):
            raise DataError(f"column {name!r} is not numeric", column=name) from None
    if array.ndim != 1:
        raise DataError(
            f"column {name!r} must be one-dimensional, got shape {array.shape}", column=name
        )
    out = np.array(array, dtype=np.float64, copy=True)
    out.flags.writeable = False
    return out


# --------------------------------------------------------------------------------------------
# Validation (shared by the dataclass and the readers, which add file lines)
# --------------------------------------------------------------------------------------------


def _normalise(data, meta):
    """Check types and names; return (columns dict of read-only float64 arrays, meta dict)."""
    if not isinstance(meta, Mapping):
        raise DataError(f"meta must be a mapping of str to str, got {type(meta).__name__}")
    meta_out = {}
    for key, value in meta.items():
        _check_meta_key(key)
        if not isinstance(value, str):
            raise DataError(
                f"metadata {key!r} must be a str, got {type(value).__name__} {value!r} "
                "(ExperimentLog.from_arrays and with_meta convert numbers)"
            )
        if "\n" in value or "\r" in value:
            raise DataError(f"metadata {key!r} must be a single line, got {value!r}")
        meta_out[key] = value.strip()
    if not isinstance(data, Mapping):
        raise DataError(
            f"data must be a mapping of column name to array, got {type(data).__name__}"
        )
    columns = {}
    for name, values in data.items():
        _check_column_name(name)
        columns[name] = _as_column(name, values)
    return columns, meta_out


def _check_meta(meta: Mapping, where: _Where) -> dict:
    """Validate the required metadata; return the numeric ones as floats."""
    missing = [key for key in REQUIRED_META if key not in meta]
    if missing:
        names = ", ".join(repr(k) for k in missing)
        found = ", ".join(meta) or "none"
        raise DataError(
            f"missing required metadata key{'s' if len(missing) > 1 else ''} {names}; "
            f"{where.missing_meta_hint(missing[0])} (keys found: {found})",
            path=where.path,
        )
    version = _parse_version(meta["hydrolab-log"])
    if version not in SUPPORTED_VERSIONS:
        supported = ", ".join(str(v) for v in SUPPORTED_VERSIONS)
        raise where.meta(
            "hydrolab-log",
            f"unsupported hydrolab-log version {meta['hydrolab-log']!r}; this hydrolab reads "
            f"version {supported}",
        )
    numbers = {}
    for key, unit in NUMERIC_META.items():
        value = _parse_float(meta[key])
        if value is None or value <= 0:
            raise where.meta(
                key,
                f"metadata {key} = {meta[key]!r} is not a positive finite number; expected a value"
                f" in {unit}",
            )
        numbers[key] = value
    supply = numbers["supply_pressure_pa"]
    if not MIN_SUPPLY_PRESSURE_PA <= supply <= MAX_PRESSURE_PA:
        raise where.meta(
            "supply_pressure_pa",
            f"supply_pressure_pa = {_fmt(supply)} Pa is outside 0.5..50 MPa"
            + _pressure_unit_hint(supply),
        )
    if numbers["tank_pressure_pa"] >= supply:
        raise where.meta(
            "tank_pressure_pa",
            f"tank_pressure_pa = {_fmt(numbers['tank_pressure_pa'])} Pa is not below "
            f"supply_pressure_pa = {_fmt(supply)} Pa",
        )
    return numbers


def _check_columns(columns: Mapping, where: _Where) -> None:
    """Required columns, equal lengths, at least 2 samples, finite values, even time steps."""
    missing = [name for name in REQUIRED_COLUMNS if name not in columns]
    if missing:
        raise where.header(
            f"missing required column {missing[0]!r}"
            + (f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else "")
            + f"; columns found: {', '.join(columns) or 'none'}",
            column=missing[0],
        )
    n = columns["t"].shape[0]
    for name, array in columns.items():
        if array.shape[0] != n:
            raise DataError(
                f"column {name!r} has {array.shape[0]} samples, expected {n} (the length of t)",
                path=where.path, column=name,
            )
    if n < 2:
        raise where.header(f"a log needs at least 2 samples, found {n}")
    first_bad = None
    for order, (name, array) in enumerate(columns.items()):
        bad = ~np.isfinite(array)
        if bad.any():
            i = int(np.argmax(bad))
            if first_bad is None or (i, order) < first_bad[:2]:
                first_bad = (i, order, name)
    if first_bad is not None:
        i, _, name = first_bad
        raise where.sample(
            i, f"value {float(columns[name][i])!r} is not finite; expected a finite number", name
        )
    t = columns["t"]
    steps = np.diff(t)
    if not (steps > 0).all():
        i = int(np.argmax(steps <= 0)) + 1
        raise where.sample(
            i,
            f"time is not strictly increasing: t = {float(t[i])!r} s follows "
            f"t = {float(t[i - 1])!r} s "
            f"({where.ref(i - 1)})",
            "t",
        )
    median = float(np.median(steps))
    uneven = np.abs(steps - median) > MAX_SAMPLING_JITTER * median
    if uneven.any():
        j = int(np.argmax(uneven))
        raise where.sample(
            j + 1,
            f"uneven sampling: the time step from {where.ref(j)} to {where.ref(j + 1)} is "
            f"{_fmt(steps[j])} s, the median step is {_fmt(median)} s (allowed jitter 1 %)",
            "t",
        )


def _check_agreement(columns: Mapping, numbers: Mapping, where: _Where) -> None:
    """The declared sample rate against the time column."""
    median = float(np.median(np.diff(columns["t"])))
    rate = numbers["sample_rate_hz"]
    if abs(rate * median - 1.0) > MAX_SAMPLING_JITTER:
        raise where.meta(
            "sample_rate_hz",
            f"sample_rate_hz = {_fmt(rate)} Hz disagrees with the time column: 1 / median step = "
            f"{_fmt(1.0 / median)} Hz (allowed difference 1 %)",
        )


def _check_ranges(columns: Mapping, where: _Where) -> None:
    """Physical ranges; the earliest offending sample is reported."""
    median_ps = float(np.median(columns["ps"]))
    unit_hint = _pressure_unit_hint(median_ps)
    found = []  # (sample, check order, column, message builder)

    def first(mask):
        return int(np.argmax(mask)) if mask.any() else None

    for name in PRESSURE_COLUMNS:
        array = columns[name]
        i = first(array < 0)
        if i is not None:
            value = array[i]
            hint = unit_hint
            if not hint and value > -1.5 * 101325.0:
                hint = ("; hydrolab logs absolute pressure (a gauge-pressure file reads about "
                        "101325 Pa too low)")
            found.append((i, 0, name, f"negative absolute pressure {name} = {_fmt(value)} Pa; "
                                      f"expected a value >= 0" + hint))
        i = first(array > MAX_PRESSURE_PA)
        if i is not None:
            found.append((i, 1, name, f"pressure {name} = {_fmt(array[i])} Pa is above the 50 MPa"
                                      " limit" + unit_hint))
    ps = columns["ps"]
    i = first(ps < MIN_SUPPLY_PRESSURE_PA)
    if i is not None:
        found.append((i, 2, "ps", f"supply pressure ps = {_fmt(ps[i])} Pa is below the 0.5 MPa "
                                  "minimum" + unit_hint))
    u = columns["u"]
    i = first(np.abs(u) > MAX_COMMAND_V)
    if i is not None:
        found.append((i, 3, "u", f"valve command u = {_fmt(u[i])} V is outside +-10.5 V"
                                 + _command_unit_hint(float(np.max(np.abs(u))))))
    if found:
        i, _, name, message = min(found, key=lambda item: item[:2])
        raise where.sample(i, message, name)


def _validate(columns: Mapping, meta: Mapping, where: _Where) -> None:
    numbers = _check_meta(meta, where)
    _check_columns(columns, where)
    _check_agreement(columns, numbers, where)
    _check_ranges(columns, where)


# --------------------------------------------------------------------------------------------
# The log
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class ExperimentLog:
    """One experiment: equally long, evenly sampled columns in SI units and string metadata.

    Construction validates everything in the module docstring; use :meth:`from_arrays` to build
    one from arrays and numbers, :func:`read_log` to read one.

    Parameters
    ----------
    data : Mapping[str, array_like]
        Column name -> 1-D numeric array; stored as read-only float64 copies, in the given order.
        Required: ``t`` (s), ``u`` (V), ``us`` (V), ``xp`` (m), ``p1``, ``p2``, ``ps``, ``pt``
        (Pa, absolute); optional ``xref`` (m), ``F`` (N), ``vp`` (m/s) and any other numeric
        column.
    meta : Mapping[str, str]
        Metadata; values are single-line strings (stored stripped), insertion order is kept.
    path : str, optional
        The file the log was read from (not part of equality).

    Raises
    ------
    DataError
        If a column or metadata entry is missing, malformed or out of range.

    Notes
    -----
    Two logs are equal when they have the same columns in the same order with equal arrays and
    equal metadata. Logs are not hashable.
    """

    data: Mapping[str, np.ndarray]
    meta: Mapping[str, str]
    path: str | None = None

    def __post_init__(self):
        columns, meta = _normalise(self.data, self.meta)
        _validate(columns, meta, _Where())
        object.__setattr__(self, "data", MappingProxyType(columns))
        object.__setattr__(self, "meta", MappingProxyType(meta))
        if self.path is not None:
            object.__setattr__(self, "path", str(self.path))

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_arrays(cls, *, meta: Mapping, path=None, **columns) -> ExperimentLog:
        """Build a log from keyword arrays and a metadata dict of numbers or strings.

        Parameters
        ----------
        meta : Mapping
            Metadata; values are converted to str (floats with ``repr`` so they read back
            exactly, ints plainly, booleans as ``true``/``false``). ``hydrolab-log`` defaults to
            :data:`LOG_FORMAT_VERSION` and is then put first.
        path : str, optional
            Recorded as :attr:`path`.
        **columns : array_like
            The columns, e.g. ``t=..., u=..., ...`` (use ``**{"name": ...}`` for other names).

        Returns
        -------
        ExperimentLog

        Raises
        ------
        DataError
            As for the constructor.
        """
        if not isinstance(meta, Mapping):
            raise DataError(f"meta must be a mapping, got {type(meta).__name__}")
        text = {} if "hydrolab-log" in meta else {"hydrolab-log": str(LOG_FORMAT_VERSION)}
        text.update((key, _number_text(value)) for key, value in meta.items())
        return cls(data=columns, meta=text, path=path)

    def with_meta(self, **updates) -> ExperimentLog:
        """Return a copy with metadata changed.

        Parameters
        ----------
        **updates
            ``key=value`` pairs (``**{"hydrolab-log": 1}`` for keys that are not identifiers),
            converted as in :meth:`from_arrays`. An existing key keeps its place, a new one is
            appended; a value of ``None`` removes the key.

        Returns
        -------
        ExperimentLog

        Raises
        ------
        DataError
            If the result is not a valid log (e.g. a required key removed).
        """
        meta = dict(self.meta)
        for key, value in updates.items():
            if value is None:
                meta.pop(key, None)
            else:
                meta[key] = _number_text(value)
        return ExperimentLog(data=self.data, meta=meta, path=self.path)

    def slice(self, start: int, stop: int) -> ExperimentLog:
        """Return samples ``start:stop`` (Python slice semantics, negative indices allowed).

        Parameters
        ----------
        start, stop : int
            Sample indices.

        Returns
        -------
        ExperimentLog
            Same metadata and path; time is not shifted.

        Raises
        ------
        DataError
            If fewer than 2 samples remain.
        """
        start, stop = operator.index(start), operator.index(stop)
        rows = range(self.n)[start:stop]
        if len(rows) < 2:
            raise DataError(
                f"slice({start}, {stop}) of a {self.n}-sample log leaves {len(rows)} samples; "
                "a log needs at least 2"
            )
        part = {name: array[rows.start:rows.stop] for name, array in self.data.items()}
        return ExperimentLog(data=part, meta=self.meta, path=self.path)

    # -- access -------------------------------------------------------------------------------

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[name]
        except KeyError:
            raise KeyError(
                f"no column {name!r} in the log; columns: {', '.join(self.data)}"
            ) from None

    def get(self, name: str, default=None):
        """Column ``name``, or ``default`` if the log has no such column.

        Parameters
        ----------
        name : str
            Column name.
        default : optional
            Returned when the column is absent.

        Returns
        -------
        numpy.ndarray or the default
        """
        return self.data.get(name, default)

    def has(self, name: str) -> bool:
        """Whether the log has column ``name``.

        Parameters
        ----------
        name : str
            Column name.

        Returns
        -------
        bool
        """
        return name in self.data

    def __contains__(self, name) -> bool:
        return name in self.data

    def meta_float(self, key: str, default=None):
        """Metadata ``key`` as a float.

        Parameters
        ----------
        key : str
            Metadata key.
        default : optional
            Returned when the key is absent.

        Returns
        -------
        float or the default

        Raises
        ------
        DataError
            If the value is not a finite number; the message names the key.
        """
        if key not in self.meta:
            return default
        value = _parse_float(self.meta[key])
        if value is None:
            raise DataError(
                f"metadata {key} = {self.meta[key]!r} is not a finite number", path=self.path
            )
        return value

    @property
    def columns(self) -> tuple:
        """Column names, in order."""
        return tuple(self.data)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.data["t"].shape[0])

    @cached_property
    def dt(self) -> float:
        """Median time step of ``t`` (s): the sample period of the data."""
        return float(np.median(np.diff(self.data["t"])))

    @property
    def sample_rate(self) -> float:
        """Declared sample rate ``sample_rate_hz`` (Hz); within 1 % of ``1 / dt``."""
        return self.meta_float("sample_rate_hz")

    @property
    def mass(self) -> float:
        """Moving mass ``mass_kg`` (kg)."""
        return self.meta_float("mass_kg")

    @property
    def supply_pressure(self) -> float:
        """Nominal supply pressure ``supply_pressure_pa`` (Pa, absolute)."""
        return self.meta_float("supply_pressure_pa")

    @property
    def tank_pressure(self) -> float:
        """Nominal tank pressure ``tank_pressure_pa`` (Pa, absolute)."""
        return self.meta_float("tank_pressure_pa")

    @property
    def source(self) -> str:
        """Where the log came from (free text)."""
        return self.meta["source"]

    @property
    def is_synthetic(self) -> bool:
        """Whether ``source`` starts with "synthetic" (any case): a simulated log."""
        return self.source.lower().startswith("synthetic")

    t = property(lambda self: self.data["t"], doc="Time (s).")
    u = property(lambda self: self.data["u"], doc="Valve command (V).")
    us = property(lambda self: self.data["us"], doc="Spool position, LVDT (V).")
    xp = property(lambda self: self.data["xp"], doc="Piston position (m).")
    p1 = property(lambda self: self.data["p1"], doc="Chamber 1 pressure (Pa, absolute).")
    p2 = property(lambda self: self.data["p2"], doc="Chamber 2 pressure (Pa, absolute).")
    ps = property(lambda self: self.data["ps"], doc="Supply pressure (Pa, absolute).")
    pt = property(lambda self: self.data["pt"], doc="Tank pressure (Pa, absolute).")

    def __eq__(self, other):
        if not isinstance(other, ExperimentLog):
            return NotImplemented
        return (
            self.columns == other.columns
            and dict(self.meta) == dict(other.meta)
            and all(np.array_equal(self.data[c], other.data[c]) for c in self.columns)
        )

    __hash__ = None

    def __repr__(self):
        return (f"ExperimentLog(n={self.n}, columns={self.columns!r}, source={self.source!r}, "
                f"path={self.path!r})")


# --------------------------------------------------------------------------------------------
# CSV
# --------------------------------------------------------------------------------------------


def _read_bytes(path) -> bytes:
    return read_bytes(path, "log file")


def _decode(raw: bytes, path) -> str:
    return decode_text(raw, path, "log file")


def _meta_line(line: str):
    """``(key, value)`` of a ``# key: value`` line (leading spaces removed), or None for a comment.

    Trailing spaces must not be stripped before the split: ``"# key: "`` is an empty value.
    """
    body = line[1:]
    cut = body.find(": ")
    if cut < 0:
        return None
    return body[:cut].strip(), body[cut + 2:].strip()


def _locate_bad_cell(rows, linenos, names, path, exc):
    """Find the first cell that is not a number (after np.loadtxt failed) and raise on it."""
    for row, lineno in zip(rows, linenos, strict=True):
        for name, cell in zip(names, row.split(","), strict=True):
            text = cell.strip()
            if not _NUMBER.fullmatch(text):
                message = ("empty cell; expected a number" if not text
                           else f"non-numeric cell {text!r}; expected a number")
                raise DataError(message, path=path, line=lineno, column=name)
    raise DataError(f"cannot parse the data rows: {exc}", path=path) from exc


def _parse_csv(text: str, path):
    """Parse CSV text into (columns, meta, where) without the content checks of _validate."""
    if "\n" not in text and "\r" in text:
        lines = text.split("\r")
    else:
        lines = text.replace("\r\n", "\n").split("\n")
    meta, meta_lines = {}, {}
    header_index = None
    for index, line in enumerate(lines):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped[0] == "#":
            pair = _meta_line(line.lstrip())
            if pair is None:
                continue
            key, value = pair
            if not key:
                raise DataError("metadata line with an empty key", path=path, line=index + 1)
            if key in meta:
                raise DataError(
                    f"metadata key {key!r} repeated: first on line {meta_lines[key]}, again on "
                    f"line {index + 1}",
                    path=path, line=index + 1,
                )
            meta[key] = value
            meta_lines[key] = index + 1
            continue
        header_index = index
        break
    if header_index is None:
        raise DataError(
            "no header row: expected a line of column names (t,u,us,xp,p1,p2,ps,pt) after the"
            " '#' metadata lines",
            path=path,
        )
    header_line = header_index + 1
    names = [name.strip() for name in lines[header_index].split(",")]
    if all(_NUMBER.fullmatch(name) for name in names):
        raise DataError(
            "the header row is missing: this line holds numbers, expected column names such as"
            " t,u,us,xp,p1,p2,ps,pt",
            path=path, line=header_line,
        )
    positions = {}
    for position, name in enumerate(names, start=1):
        if not name:
            raise DataError(f"empty column name (position {position} in the header)",
                            path=path, line=header_line, column=position)
        if name in positions:
            raise DataError(
                f"duplicate column {name!r} (positions {positions[name]} and {position})",
                path=path, line=header_line, column=name,
            )
        positions[name] = position
    ncols = len(names)
    rows, linenos = [], []
    for index in range(header_index + 1, len(lines)):
        line = lines[index]
        stripped = line.strip()
        if not stripped:
            continue
        if stripped[0] == "#":
            if _meta_line(line.lstrip()) is not None:
                raise DataError(
                    "metadata line after the header row; '# key: value' lines must come before"
                    " the header",
                    path=path, line=index + 1,
                )
            continue
        cells = line.count(",") + 1
        if cells != ncols:
            raise DataError(
                f"row has {cells} cells, expected {ncols} (one per column of the header on line "
                f"{header_line})",
                path=path, line=index + 1,
            )
        rows.append(line)
        linenos.append(index + 1)
    if rows:
        try:
            values = np.loadtxt(io.StringIO("\n".join(rows)), delimiter=",", comments=None,
                                dtype=np.float64, ndmin=2)
        except ValueError as exc:
            _locate_bad_cell(rows, linenos, names, path, exc)
    else:
        values = np.empty((0, ncols))
    columns = {name: values[:, j] for j, name in enumerate(names)}
    where = _Where(path, kind="csv", row_lines=np.asarray(linenos), meta_lines=meta_lines,
                   header_line=header_line)
    return columns, meta, where


def read_csv_log(path) -> ExperimentLog:
    """Read a CSV experiment log (format in the module docstring).

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    ExperimentLog
        With :attr:`ExperimentLog.path` set to ``str(path)``.

    Raises
    ------
    DataError
        If the file is missing, unreadable, not UTF-8, or violates the format or the data
        contract; the message names the file, the line and the column.
    """
    text = _decode(_read_bytes(path), path)
    columns, meta, where = _parse_csv(text, path)
    _validate(columns, meta, where)
    return ExperimentLog(data=columns, meta=meta, path=str(path))


def write_log(log: ExperimentLog, path, *, float_format: str = "%.10g") -> None:
    """Write ``log`` as a CSV experiment log, atomically.

    Metadata lines ``# key: value`` come first (in the log's order), then the header and one row
    per sample.

    Parameters
    ----------
    log : ExperimentLog
        The log.
    path : str or os.PathLike
        Destination; any suffix except ``.mat`` (the file is always CSV; :func:`read_log` reads
        ``.csv`` and ``.txt``).
    float_format : str, optional
        ``%``-format of each number; the default keeps 10 significant digits.

    Raises
    ------
    ParameterError
        If ``log`` is not an ExperimentLog, the path ends in ``.mat``, ``float_format`` does not
        format a float as a number, or the rounding it implies would make the file invalid
        (e.g. time steps that are no longer even). Nothing is written then.
    """
    if not isinstance(log, ExperimentLog):
        raise ParameterError(f"log must be an ExperimentLog, got {type(log).__name__}")
    if Path(path).suffix.lower() == ".mat":
        raise ParameterError(f"write_log writes CSV; {str(path)!r} ends in .mat (use .csv)")
    try:
        samples = [float_format % value for value in (1.5, -2.5e-7, 1.1e7)]
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"float_format {float_format!r} does not format a float ({exc}); expected e.g. '%.10g'"
        ) from None
    if not all(_NUMBER.fullmatch(text.strip()) for text in samples):
        raise ParameterError(
            f"float_format {float_format!r} formats 1.5 as {samples[0]!r}, not a plain number"
        )
    head = [f"# {key}: {value}" for key, value in log.meta.items()]
    head.append(",".join(log.columns))
    matrix = np.column_stack([log.data[name] for name in log.columns])
    row_format = ",".join([float_format] * len(log.columns))
    body = "\n".join(row_format % tuple(row) for row in matrix.tolist())
    text = "\n".join(head) + "\n" + body + "\n"
    try:
        columns, meta, where = _parse_csv(text, path)
        _validate(columns, meta, where)
    except DataError as exc:
        place = f" (line {exc.line} of the output)" if exc.line is not None else ""
        raise ParameterError(
            f"cannot write {str(path)!r} with float_format {float_format!r}: after rounding, "
            f"{exc.bare_message}{place}"
        ) from None
    write_text_atomic(path, text)


# --------------------------------------------------------------------------------------------
# MATLAB
# --------------------------------------------------------------------------------------------


def _mat_vector(name: str, value, path) -> np.ndarray:
    array = np.asarray(value)
    if array.dtype.kind not in "biuf" or array.ndim > 1 and sum(d > 1 for d in array.shape) > 1:
        shape = "x".join(str(d) for d in array.shape) or "scalar"
        raise DataError(
            f"variable {name!r} must be a numeric row or column vector, got "
            f"{'a ' + str(array.dtype) if array.dtype.kind not in 'biuf' else 'shape'} {shape}",
            path=path, column=name,
        )
    return array.reshape(-1)


def _mat_meta_value(label: str, value, path) -> str:
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, int, float, np.generic)) and not isinstance(value, np.str_):
        value = np.asarray(value)
    if isinstance(value, np.ndarray):
        if value.dtype.kind == "U":
            if value.size == 0:
                return ""
            if value.size == 1:
                return str(value.reshape(-1)[0])
        elif value.dtype.kind in "biuf" and value.size == 1:
            number = value.reshape(-1)[0]
            if value.dtype.kind == "f" and math.isfinite(number) and float(number).is_integer():
                return str(int(number))
            return _number_text(number.item())
        shape = "x".join(str(d) for d in value.shape)
        raise DataError(
            f"metadata {label} must be a scalar or a string, got an array of shape {shape}",
            path=path,
        )
    raise DataError(
        f"metadata {label} must be a scalar or a string, got {type(value).__name__}", path=path
    )


def _mat_meta_lines(text_lines, path):
    pairs = []
    for line in text_lines:
        stripped = line.strip()
        if not stripped:
            continue
        pair = _meta_line("#" + stripped.removeprefix("#"))
        if pair is not None and pair[0]:
            pairs.append(pair)
    return pairs


def read_mat_log(path) -> ExperimentLog:
    """Read an experiment log from a MATLAB ``.mat`` file (v4, v5 or v7).

    Column variables are row or column vectors named like the columns; metadata come from
    scalar/char variables named like the keys (``hydrolab_log`` for ``hydrolab-log``) and from a
    struct or char variable ``meta``. ``hydrolab-log``, ``source``, ``sample_rate_hz``,
    ``supply_pressure_pa`` and ``tank_pressure_pa`` may be absent and are then defaulted or
    derived (see the module docstring); ``mass_kg`` is required.

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Returns
    -------
    ExperimentLog
        With :attr:`ExperimentLog.path` set to ``str(path)``.

    Raises
    ------
    DataError
        If the file is missing, not a readable MAT file, a v7.3 (HDF5) file (re-save it with
        ``save(..., '-v7')``), or violates the data contract; messages name the variable and the
        0-based sample index.
    """
    import scipy.io

    raw = _read_bytes(path)
    try:
        contents = scipy.io.loadmat(io.BytesIO(raw), simplify_cells=True)
    except NotImplementedError:
        raise DataError(
            "this is a MATLAB v7.3 (HDF5) file, which hydrolab does not read; re-save it in MATLAB"
            " with save(FILE, '-v7')",
            path=path,
        ) from None
    except Exception as exc:  # scipy raises many types on a corrupt file
        raise DataError(f"not a readable MATLAB .mat file ({exc})", path=path) from None
    variables = {k: v for k, v in contents.items() if not k.startswith("__")}
    meta_vars = set(_META_KEY_MAT.values()) | {"meta"}
    columns = {}
    for name in REQUIRED_COLUMNS + OPTIONAL_COLUMNS:
        if name in variables:
            columns[name] = _mat_vector(name, variables[name], path)
    if "t" in columns:
        n = columns["t"].shape[0]
        for name, value in variables.items():
            if name in columns or name in meta_vars:
                continue
            array = np.asarray(value) if isinstance(value, np.ndarray) else None
            if array is not None and array.dtype.kind in "biuf" and array.ndim == 1 \
                    and array.shape[0] == n:
                columns[name] = array
    columns = {name: _as_column(name, values) for name, values in columns.items()}
    where = _Where(path, kind="mat")
    missing = [name for name in REQUIRED_COLUMNS if name not in columns]
    if missing:
        raise DataError(
            f"missing required variable {missing[0]!r}"
            + (f" (also missing: {', '.join(missing[1:])})" if len(missing) > 1 else "")
            + f"; variables found: {', '.join(variables) or 'none'}",
            path=path, column=missing[0],
        )

    meta, origin = {}, {}

    def put(key, value, source):
        if key in meta and meta[key] != value:
            raise DataError(
                f"metadata {key!r} given twice with different values: {meta[key]!r} in "
                f"{origin[key]} and {value!r} in {source}",
                path=path,
            )
        meta.setdefault(key, value)
        origin.setdefault(key, source)

    for key, var in _META_KEY_MAT.items():
        if var in variables:
            put(key, _mat_meta_value(f"variable {var!r}", variables[var], path).strip(),
                f"variable {var!r}")
    if "meta" in variables:
        block = variables["meta"]
        if isinstance(block, dict):
            for field, value in block.items():
                key = "hydrolab-log" if field == "hydrolab_log" else field
                put(key, _mat_meta_value(f"field meta.{field}", value, path).strip(),
                    f"field meta.{field}")
        elif isinstance(block, str) or (isinstance(block, np.ndarray) and block.dtype.kind == "U"):
            text_lines = [block] if isinstance(block, str) else [str(s) for s in block.ravel()]
            text_lines = [part for text in text_lines for part in text.splitlines()]
            for key, value in _mat_meta_lines(text_lines, path):
                key = "hydrolab-log" if key == "hydrolab_log" else key
                put(key, value, "variable 'meta'")
        else:
            raise DataError(
                f"variable 'meta' must be a struct or a char array of 'key: value' lines, got "
                f"{type(block).__name__}",
                path=path,
            )

    _check_columns(columns, where)  # derived metadata needs sound columns
    derived = []
    defaults = {"hydrolab-log": str(LOG_FORMAT_VERSION), "source": f"MATLAB file {Path(path).name}"}
    for key, value in defaults.items():
        if key not in meta:
            meta[key] = value
    if "sample_rate_hz" not in meta:
        meta["sample_rate_hz"] = _derived_text(1.0 / float(np.median(np.diff(columns["t"]))))
        derived.append("sample_rate_hz")
    for key, name in (("supply_pressure_pa", "ps"), ("tank_pressure_pa", "pt")):
        if key not in meta:
            meta[key] = _derived_text(float(np.median(columns[name])))
            derived.append(key)
    if derived:
        put("derived_meta", ", ".join(derived), "hydrolab")
    ordered = {key: meta[key] for key in REQUIRED_META if key in meta}
    ordered.update((key, value) for key, value in meta.items() if key not in ordered)
    _validate(columns, ordered, where)
    return ExperimentLog(data=columns, meta=ordered, path=str(path))


def read_log(path) -> ExperimentLog:
    """Read an experiment log, choosing the format from the suffix.

    Parameters
    ----------
    path : str or os.PathLike
        ``.csv`` or ``.txt`` (CSV, :func:`read_csv_log`) or ``.mat`` (:func:`read_mat_log`);
        the suffix is case-insensitive.

    Returns
    -------
    ExperimentLog

    Raises
    ------
    DataError
        For another suffix, a missing file, or any problem the chosen reader reports.
    """
    suffix = Path(path).suffix.lower()
    if suffix in (".csv", ".txt"):
        return read_csv_log(path)
    if suffix == ".mat":
        return read_mat_log(path)
    raise DataError(
        f"unsupported log file type {suffix or '(no suffix)'!r}; expected .csv, .txt or .mat",
        path=path,
    )
