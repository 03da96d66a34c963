"""Calibration sessions: the CSV of applied loads and gauge voltages (DESIGN.md data contract).

A session file is::

    # hydrolab-calsession: 1
    # sensor: Omega160
    # serial: SYN-0001
    # units: N, N-m
    # source: hydrolab sensor simulate --design ccd --seed 1
    Fx,Fy,Fz,Tx,Ty,Tz,g0,g1,g2,g3,g4,g5
    0,0,0,0,0,0,0.0123,...
    ...

``Fx..Tz`` are the applied load (force and torque units from ``units``, SI by default), ``g0..g5``
the six gauge voltages (V). One row per loading. Rows whose load is exactly zero are *tare* rows:
they give the no-load voltages (bias) and are not counted as loadings. An optional ``run_id``
column (text) ties each row to a design run. Any other ``# key: value`` lines are kept as metadata.

Readers reject, naming file, line and column: a missing or duplicated column, a row of the wrong
width, non-numeric, NaN or infinite cells, gauge voltages beyond ±10.5 V (a file in mV or counts
shows up this way), an unknown unit, and a file with no data rows.
"""

from __future__ import annotations

import dataclasses
import io
import math
from pathlib import Path

import numpy as np

from hydrolab._files import read_text
from hydrolab.errors import DataError, ParameterError
from hydrolab.io.atical import AXES, FORCE_UNITS, TORQUE_UNITS, si_row_factors
from hydrolab.io.atomic import write_text_atomic

__all__ = ["GAUGES", "CalibrationSession", "read_session", "write_session", "parse_session",
           "format_session", "MAX_GAUGE_VOLTS"]

#: Gauge voltage column names.
GAUGES = ("g0", "g1", "g2", "g3", "g4", "g5")
#: Largest accepted |gauge voltage| (V): ±10 V ATI output plus 5 % headroom.
MAX_GAUGE_VOLTS = 10.5


def _parse_units(text: str, path=None, line=None):
    parts = [p.strip() for p in text.replace(";", ",").split(",") if p.strip()]
    if [p.upper() for p in parts] == ["SI"]:
        return "N", "N-m"
    if len(parts) != 2 or parts[0] not in FORCE_UNITS or parts[1] not in TORQUE_UNITS:
        raise DataError(
            f"units {text!r} not understood; expected 'SI' or 'FORCE, TORQUE' with FORCE in "
            f"{sorted(FORCE_UNITS)} and TORQUE in {sorted(TORQUE_UNITS)}",
            path=path, line=line)
    return parts[0], parts[1]


@dataclasses.dataclass(frozen=True)
class CalibrationSession:
    """Applied loads and gauge voltages of one calibration session, in SI.

    Attributes
    ----------
    loads : numpy.ndarray, shape (n, 6)
        Applied load per row: Fx, Fy, Fz (N), Tx, Ty, Tz (N·m).
    voltages : numpy.ndarray, shape (n, 6)
        Gauge voltages g0..g5 (V).
    metadata : dict
        ``sensor``, ``serial``, ``units`` (as found in the file), ``source`` and any other keys.
    run_ids : tuple of str or None
        Design run IDs per row, if the file had a ``run_id`` column.
    """

    loads: np.ndarray
    voltages: np.ndarray
    metadata: dict = dataclasses.field(default_factory=dict)
    run_ids: tuple | None = None

    def __post_init__(self):
        L = np.array(self.loads, dtype=float)
        V = np.array(self.voltages, dtype=float)
        if L.ndim != 2 or L.shape[1] != 6 or V.shape != L.shape:
            raise ParameterError(f"loads and voltages must both have shape (n, 6), got "
                                 f"{L.shape} and {V.shape}")
        if not (np.all(np.isfinite(L)) and np.all(np.isfinite(V))):
            raise ParameterError("loads and voltages must be finite")
        if L.shape[0] == 0:
            raise ParameterError("a session needs at least one row")
        L.setflags(write=False)
        V.setflags(write=False)
        object.__setattr__(self, "loads", L)
        object.__setattr__(self, "voltages", V)
        object.__setattr__(self, "metadata", dict(self.metadata))
        if self.run_ids is not None:
            ids = tuple(str(r) for r in self.run_ids)
            if len(ids) != L.shape[0]:
                raise ParameterError("run_ids must have one entry per row")
            object.__setattr__(self, "run_ids", ids)

    @property
    def n_rows(self) -> int:
        """Number of rows (tare rows included)."""
        return self.loads.shape[0]

    @property
    def tare_mask(self) -> np.ndarray:
        """Boolean mask of tare rows (load exactly zero on every axis)."""
        return np.all(self.loads == 0.0, axis=1)

    @property
    def n_loadings(self) -> int:
        """Number of loaded rows (tare rows are not loadings)."""
        return int(np.count_nonzero(~self.tare_mask))

    def bias(self):
        """Mean gauge voltage of the tare rows (V), or ``None`` if there are none."""
        m = self.tare_mask
        return self.voltages[m].mean(axis=0) if m.any() else None

    def loaded(self) -> CalibrationSession:
        """The session without its tare rows."""
        return self.subset(np.flatnonzero(~self.tare_mask))

    def subset(self, rows) -> CalibrationSession:
        """A session of the given rows (indices or boolean mask), metadata kept."""
        rows = np.asarray(rows)
        if rows.dtype == bool:
            rows = np.flatnonzero(rows)
        ids = None if self.run_ids is None else tuple(self.run_ids[i] for i in rows)
        return CalibrationSession(self.loads[rows], self.voltages[rows], self.metadata, ids)

    def first_loadings(self, n: int) -> CalibrationSession:
        """Tare rows plus the first ``n`` loaded rows (the in-situ order of application)."""
        loaded = np.flatnonzero(~self.tare_mask)
        if n > loaded.size:
            raise ParameterError(f"session has {loaded.size} loadings, {n} requested")
        keep = np.sort(np.concatenate([np.flatnonzero(self.tare_mask), loaded[:n]]))
        return self.subset(keep)

    @staticmethod
    def concatenate(sessions) -> CalibrationSession:
        """Join sessions row-wise (metadata of the first)."""
        sessions = list(sessions)
        ids = None
        if all(s.run_ids is not None for s in sessions):
            ids = sum((s.run_ids for s in sessions), ())
        return CalibrationSession(np.vstack([s.loads for s in sessions]),
                                  np.vstack([s.voltages for s in sessions]),
                                  sessions[0].metadata, ids)

    def summary(self) -> str:
        """One paragraph describing the session."""
        md = ", ".join(f"{k}={v}" for k, v in self.metadata.items())
        peak = np.max(np.abs(self.loads), axis=0)
        return (f"calibration session: {self.n_rows} rows ({self.n_loadings} loadings, "
                f"{self.n_rows - self.n_loadings} tare); peak |load| "
                + ", ".join(f"{a}={p:.4g}" for a, p in zip(AXES, peak, strict=True))
                + f"; max |g| {np.max(np.abs(self.voltages)):.3f} V" + (f"; {md}" if md else ""))


def parse_session(text: str, *, path=None) -> CalibrationSession:
    """Parse the text of a session CSV; see :func:`read_session`.

    Steps: :func:`_session_lines` (metadata, header, rows), :func:`_check_header`,
    :func:`_session_values` (numbers, finite, gauge range), loads converted to SI.
    """
    metadata, header, header_line, rows, line_numbers = _session_lines(text, path)
    _check_header(header, header_line, path)
    if not rows:
        raise DataError("no data rows", path=path)
    fu, tu = _parse_units(metadata.get("units", "SI"), path=path)
    data, run_ids = _session_values(rows, line_numbers, header, path)
    loads = data[:, :6] * si_row_factors(fu, tu)
    return CalibrationSession(loads, data[:, 6:], metadata, run_ids)


def _session_lines(text: str, path):
    """``(metadata, header cells, header line, data rows as cells, their line numbers)``:
    ``# key: value`` lines before the header are metadata, other ``#`` lines comments."""
    metadata = {}
    header, header_line = None, None
    rows, line_numbers = [], []
    for lineno, raw in enumerate(io.StringIO(text), start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line[1:].strip()
            if ":" in body and header is None:
                k, v = body.split(":", 1)
                metadata[k.strip()] = v.strip()
            continue
        cells = [c.strip() for c in line.split(",")]
        if header is None:
            header, header_line = cells, lineno
            continue
        rows.append(cells)
        line_numbers.append(lineno)
    if header is None:
        raise DataError("no header row (expected Fx,Fy,Fz,Tx,Ty,Tz,g0..g5)", path=path)
    return metadata, header, header_line, rows, line_numbers


def _check_header(header, header_line: int, path) -> None:
    """No column twice, every required column present, nothing unknown but ``run_id``."""
    seen = set()
    for j, name in enumerate(header, start=1):
        if name in seen:
            raise DataError(f"column {name!r} appears twice", path=path, line=header_line,
                            column=j)
        seen.add(name)
    required = AXES + GAUGES
    missing = [c for c in required if c not in header]
    if missing:
        raise DataError(f"missing required column(s) {missing}; header is {header}", path=path,
                        line=header_line)
    unknown = [c for c in header if c not in required and c != "run_id"]
    if unknown:
        raise DataError(f"unknown column(s) {unknown}", path=path, line=header_line)


def _session_values(rows, line_numbers, header, path):
    """The ``(n, 12)`` loads and gauge voltages (file units) and the run ids (None without a
    ``run_id`` column); a ragged row, a non-numeric or non-finite cell or a gauge voltage
    beyond :data:`MAX_GAUGE_VOLTS` is named by line and column."""
    required = AXES + GAUGES
    idx = {c: header.index(c) for c in header}
    data = np.empty((len(rows), 12))
    run_ids = [] if "run_id" in idx else None
    for r, (cells, lineno) in enumerate(zip(rows, line_numbers, strict=True)):
        if len(cells) != len(header):
            raise DataError(f"row has {len(cells)} cells, header has {len(header)}", path=path,
                            line=lineno)
        for j, c in enumerate(required):
            cell = cells[idx[c]]
            try:
                x = float(cell)
            except ValueError:
                raise DataError(f"non-numeric value {cell!r}", path=path, line=lineno,
                                column=c) from None
            if not math.isfinite(x):
                raise DataError(f"non-finite value {cell!r}", path=path, line=lineno, column=c)
            if j >= 6 and abs(x) > MAX_GAUGE_VOLTS:
                raise DataError(f"gauge voltage {x:g} V outside ±{MAX_GAUGE_VOLTS} V "
                                "(a file in mV or ADC counts?)", path=path, line=lineno,
                                column=c)
            data[r, j] = x
        if run_ids is not None:
            run_ids.append(cells[idx["run_id"]])
    return data, run_ids


def read_session(path) -> CalibrationSession:
    """Read a calibration-session CSV; loads are converted to SI (N, N·m).

    Parameters
    ----------
    path : str or os.PathLike

    Returns
    -------
    CalibrationSession

    Raises
    ------
    DataError
        Malformed file, with the file, line and column named (see the module docstring); a
        missing file, a directory, or a file that is not UTF-8 text.
    """
    path = Path(path)
    text = read_text(path, "calibration session CSV")
    return parse_session(text, path=str(path))


def format_session(session: CalibrationSession, *, units: str = "N, N-m") -> str:
    """CSV text of ``session``; loads written in ``units`` (``'N, N-m'`` = SI)."""
    fu, tu = _parse_units(units)
    md = dict(session.metadata)
    md.pop("hydrolab-calsession", None)
    md["units"] = f"{fu}, {tu}"
    lines = ["# hydrolab-calsession: 1"] + [f"# {k}: {v}" for k, v in md.items()]
    header = list(AXES + GAUGES)
    if session.run_ids is not None:
        header = ["run_id"] + header
    lines.append(",".join(header))
    loads = session.loads / si_row_factors(fu, tu)
    for i in range(session.n_rows):
        cells = [repr(float(x)) for x in loads[i]] + [repr(float(x)) for x in session.voltages[i]]
        if session.run_ids is not None:
            rid = session.run_ids[i]
            if "," in rid or "\n" in rid:
                raise ParameterError(f"run_id {rid!r} may not contain a comma or newline")
            cells = [rid] + cells
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"


def write_session(path, session: CalibrationSession, *, units: str = "N, N-m") -> None:
    """Write ``session`` as CSV atomically (values at full ``repr`` precision)."""
    write_text_atomic(path, format_session(session, units=units))
