"""Channel-mapping files: read another DAQ's export (its column names, units, delimiter) as an
:class:`~hydrolab.io.logs.ExperimentLog`.

A rig's data acquisition (dSPACE ControlDesk, Speedgoat, a PLC historian) rarely writes
hydrolab's column names in SI units. A mapping file, TOML, says once per DAQ layout which
column is which and in what unit; :func:`read_mapped` applies it::

    hydrolab-channels = 1

    [file]
    delimiter = ";"          # default ","
    comment = "%"            # lines starting with it are skipped (default "#")
    skip_rows = 2            # lines skipped before the header (default 0)

    [meta]                   # the log's metadata (hydrolab-log keys)
    mass_kg = 320.0
    supply_pressure_pa = 16e6
    tank_pressure_pa = 2e5
    source = "rig B, ControlDesk export 2025-04-02"

    [columns]                # hydrolab name = the file's column and its unit (or scale/offset)
    t  = { column = "time", unit = "ms" }
    u  = { column = "AO1_valve", unit = "V" }
    us = { column = "AI3_lvdt", unit = "V" }
    xp = { column = "pos", unit = "mm" }
    p1 = { column = "pA", unit = "bar", offset = 1.01325 }   # gauge bar -> absolute
    p2 = { column = "pB", unit = "bar", offset = 1.01325 }
    ps = { column = "pP", unit = "bar", offset = 1.01325 }
    pt = { value = 2e5 }     # not logged: a constant (SI)

A value in SI is ``(raw + offset) * factor(unit) * scale`` (``offset`` in the file's unit,
``scale`` default 1). Units: s, ms, us; m, cm, mm, um; V, mV; Pa, kPa, MPa, bar, mbar, psi; N,
kN; N m, N·m; m/s, mm/s. ``sample_rate_hz`` is derived from ``t`` when absent. Every column of
the file not mapped is ignored. The resulting log is validated like any other
(:mod:`hydrolab.io.logs`); errors name the mapping file or the data file and the line.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

import numpy as np

from hydrolab.errors import DataError
from hydrolab.io.logs import ExperimentLog

__all__ = ["UNITS", "ChannelMap", "read_channel_map", "read_mapped"]

#: unit -> factor to SI
UNITS = {
    "s": 1.0, "ms": 1e-3, "us": 1e-6,
    "m": 1.0, "cm": 1e-2, "mm": 1e-3, "um": 1e-6,
    "V": 1.0, "mV": 1e-3,
    "Pa": 1.0, "kPa": 1e3, "MPa": 1e6, "bar": 1e5, "mbar": 1e2, "psi": 6894.757293168,
    "N": 1.0, "kN": 1e3, "N m": 1.0, "N·m": 1.0, "Nm": 1.0,
    "m/s": 1.0, "mm/s": 1e-3,
}
_FILE_KEYS = {"delimiter", "comment", "skip_rows"}
_COL_KEYS = {"column", "unit", "scale", "offset", "value"}


class ChannelMap:
    """A parsed mapping file (see the module docstring).

    Attributes
    ----------
    delimiter, comment : str
    skip_rows : int
    meta : dict of str
    columns : dict
        hydrolab name -> ``{"column", "factor", "offset"}`` or ``{"value"}``.
    path : str
    """

    def __init__(self, *, delimiter, comment, skip_rows, meta, columns, path):
        self.delimiter, self.comment, self.skip_rows = delimiter, comment, skip_rows
        self.meta, self.columns, self.path = meta, columns, path


def _num(v, where, path):
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise DataError(f"{where}: expected a finite number, got {v!r}", path=path)
    return float(v)


def read_channel_map(path) -> ChannelMap:
    """Read and check a mapping file.

    Raises
    ------
    DataError
        Naming the file and the offending key: not TOML, wrong version, unknown keys or units,
        a column given neither a ``column`` nor a ``value``.
    """
    path = str(path)
    doc = _load_map(path)
    delimiter, comment, skip = _file_options(doc.get("file", {}), path)
    meta = {}
    for k, v in doc.get("meta", {}).items():
        if isinstance(v, (dict, list)):
            raise DataError(f"[meta] {k}: expected a number or a string", path=path)
        meta[k] = str(v) if not isinstance(v, float) else repr(v)
    cols = doc.get("columns")
    if not isinstance(cols, dict) or not cols:
        raise DataError("[columns]: missing; map at least t, u, us, xp, p1, p2, ps, pt",
                        path=path)
    columns = {name: _column(name, spec, path) for name, spec in cols.items()}
    return ChannelMap(delimiter=delimiter, comment=comment, skip_rows=skip, meta=meta,
                      columns=columns, path=path)


def _load_map(path: str) -> dict:
    """The TOML document of a channel map, with its version and tables checked."""
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise DataError("file not found", path=path) from None
    try:
        doc = tomllib.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise DataError(f"not a TOML channel map: {exc}", path=path) from None
    if doc.get("hydrolab-channels") != 1:
        raise DataError("expected 'hydrolab-channels = 1' at the top of the channel map",
                        path=path)
    unknown = set(doc) - {"hydrolab-channels", "file", "meta", "columns"}
    if unknown:
        raise DataError(f"unknown table(s) {sorted(unknown)}; expected [file], [meta], "
                        "[columns]", path=path)
    return doc


def _file_options(f: dict, path: str):
    """``(delimiter, comment, skip_rows)`` of the ``[file]`` table, checked."""
    if set(f) - _FILE_KEYS:
        raise DataError(f"[file]: unknown key(s) {sorted(set(f) - _FILE_KEYS)}; expected "
                        f"{sorted(_FILE_KEYS)}", path=path)
    delimiter = f.get("delimiter", ",")
    comment = f.get("comment", "#")
    skip = f.get("skip_rows", 0)
    if not (isinstance(delimiter, str) and len(delimiter) == 1):
        raise DataError(f"[file] delimiter: expected one character, got {delimiter!r}",
                        path=path)
    if not (isinstance(comment, str) and comment):
        raise DataError(f"[file] comment: expected a non-empty string, got {comment!r}",
                        path=path)
    if isinstance(skip, bool) or not isinstance(skip, int) or skip < 0:
        raise DataError(f"[file] skip_rows: expected an integer >= 0, got {skip!r}", path=path)
    return delimiter, comment, skip


def _column(name: str, spec, path: str) -> dict:
    """One ``[columns]`` entry: ``{"value"}`` (a constant in SI) or ``{"column", "factor",
    "offset"}`` (the unit's factor times ``scale``)."""
    where = f"[columns] {name}"
    if isinstance(spec, str):
        spec = {"column": spec}
    if not isinstance(spec, dict):
        raise DataError(f"{where}: expected {{ column = ..., unit = ... }} or "
                        "{ value = ... }", path=path)
    if set(spec) - _COL_KEYS:
        raise DataError(f"{where}: unknown key(s) {sorted(set(spec) - _COL_KEYS)}; "
                        f"expected {sorted(_COL_KEYS)}", path=path)
    if "value" in spec:
        if "column" in spec:
            raise DataError(f"{where}: give either column or value, not both", path=path)
        return {"value": _num(spec["value"], f"{where} value", path)}
    if not isinstance(spec.get("column"), str):
        raise DataError(f"{where}: expected column = \"name in the file\" (or value = "
                        "a constant in SI)", path=path)
    unit = spec.get("unit")
    if unit is not None and unit not in UNITS:
        raise DataError(f"{where}: unknown unit {unit!r}; known: {', '.join(UNITS)}",
                        path=path)
    factor = (UNITS[unit] if unit else 1.0) * _num(spec.get("scale", 1.0),
                                                   f"{where} scale", path)
    return {"column": spec["column"], "factor": factor,
            "offset": _num(spec.get("offset", 0.0), f"{where} offset", path)}


def read_mapped(path, mapping) -> ExperimentLog:
    """Read a DAQ export through a channel map and return a validated log.

    Parameters
    ----------
    path : path
        The export (delimited text with a header row).
    mapping : ChannelMap or path
        The channel map (:func:`read_channel_map`).

    Raises
    ------
    DataError
        Naming the file and line: a mapped column missing from the header, a non-numeric
        cell, a ragged row; then every check of :class:`~hydrolab.io.logs.ExperimentLog`.
    """
    cmap = mapping if isinstance(mapping, ChannelMap) else read_channel_map(mapping)
    path = str(path)
    try:
        text = Path(path).read_bytes().decode("utf-8-sig")
    except FileNotFoundError:
        raise DataError("file not found", path=path) from None
    except UnicodeDecodeError as exc:
        raise DataError(f"not UTF-8 text ({exc.reason} at byte {exc.start})", path=path) from None
    lines = text.splitlines()
    body = [(i + 1, ln) for i, ln in enumerate(lines) if i >= cmap.skip_rows and ln.strip()
            and not ln.lstrip().startswith(cmap.comment)]
    if not body:
        raise DataError("no header row", path=path)
    hline, header = body[0]
    names = [h.strip() for h in header.split(cmap.delimiter)]
    index = {}
    for name, spec in cmap.columns.items():
        if "column" in spec:
            if spec["column"] not in names:
                raise DataError(f"column {spec['column']!r} (mapped to {name} by "
                                f"{cmap.path}) is not in the header; the header has "
                                f"{', '.join(names)}", path=path, line=hline)
            index[name] = names.index(spec["column"])
    rows = body[1:]
    if not rows:
        raise DataError("no data rows after the header", path=path, line=hline)
    raw = np.empty((len(rows), len(names)))
    for r, (lineno, ln) in enumerate(rows):
        cells = ln.split(cmap.delimiter)
        if len(cells) != len(names):
            raise DataError(f"{len(cells)} cells, the header has {len(names)}", path=path,
                            line=lineno)
        for c in index.values():
            try:
                raw[r, c] = float(cells[c])
            except ValueError:
                raise DataError(f"column {names[c]!r}: not a number: {cells[c].strip()!r}",
                                path=path, line=lineno) from None
    data = {}
    for name, spec in cmap.columns.items():
        if "value" in spec:
            data[name] = np.full(len(rows), spec["value"])
        else:
            data[name] = (raw[:, index[name]] + spec["offset"]) * spec["factor"]
    meta = {"hydrolab-log": "1", **cmap.meta}
    if "sample_rate_hz" not in meta and "t" in data and len(rows) > 1:
        meta["sample_rate_hz"] = repr(float(1.0 / np.median(np.diff(data["t"]))))
    meta.setdefault("source", f"{Path(path).name} via channel map {Path(cmap.path).name}")
    meta["channel_map"] = Path(cmap.path).name
    return ExperimentLog(data=data, meta=meta, path=path)
