"""Validation of an experiment log's columns and metadata against the data contract (shared by
:class:`~hydrolab.io.experiment_log.ExperimentLog` and the CSV and MAT readers, which add file
lines through :class:`~hydrolab.io.log_where.Where`). The order of the checks is documented in
:mod:`hydrolab.io.logs`."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from hydrolab.errors import DataError
from hydrolab.io.log_contract import (
    MAX_COMMAND_V,
    MAX_PRESSURE_PA,
    MAX_SAMPLING_JITTER,
    MIN_SUPPLY_PRESSURE_PA,
    NUMERIC_META,
    PRESSURE_COLUMNS,
    REQUIRED_COLUMNS,
    REQUIRED_META,
    SUPPORTED_VERSIONS,
)
from hydrolab.io.log_where import Where

#: Units a pressure file is sometimes written in, with their factor to Pa.
_PRESSURE_UNITS = (("MPa", 1e6), ("bar", 1e5), ("psi", 6894.757293168361), ("kPa", 1e3))
#: A supply pressure in this band (Pa) is what a hydraulic test bed plausibly runs at.
_PLAUSIBLE_SUPPLY = (2e6, 40e6)


def _fmt(value: float) -> str:
    """Short, exact-enough text of a number for messages."""
    return f"{float(value):.6g}"


def parse_float(text: str):
    """Return ``text`` as a finite float, or None."""
    try:
        value = float(text)
    except (TypeError, ValueError):
        return None
    return value if math.isfinite(value) else None


def _parse_version(text: str):
    value = parse_float(text)
    if value is None or not value.is_integer():
        return None
    return int(value)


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


def as_column(name: str, values) -> np.ndarray:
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


def normalise(data, meta):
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
        columns[name] = as_column(name, values)
    return columns, meta_out


def _check_meta(meta: Mapping, where: Where) -> dict:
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
        value = parse_float(meta[key])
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


def check_columns(columns: Mapping, where: Where) -> None:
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


def _check_agreement(columns: Mapping, numbers: Mapping, where: Where) -> None:
    """The declared sample rate against the time column."""
    median = float(np.median(np.diff(columns["t"])))
    rate = numbers["sample_rate_hz"]
    if abs(rate * median - 1.0) > MAX_SAMPLING_JITTER:
        raise where.meta(
            "sample_rate_hz",
            f"sample_rate_hz = {_fmt(rate)} Hz disagrees with the time column: 1 / median step = "
            f"{_fmt(1.0 / median)} Hz (allowed difference 1 %)",
        )


def _check_ranges(columns: Mapping, where: Where) -> None:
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


def validate(columns: Mapping, meta: Mapping, where: Where) -> None:
    numbers = _check_meta(meta, where)
    check_columns(columns, where)
    _check_agreement(columns, numbers, where)
    _check_ranges(columns, where)
