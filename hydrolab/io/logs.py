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

from pathlib import Path

from hydrolab.errors import DataError
from hydrolab.io.experiment_log import ExperimentLog
from hydrolab.io.log_contract import (
    LOG_FORMAT_VERSION,
    MAX_COMMAND_V,
    MAX_PRESSURE_PA,
    MAX_SAMPLING_JITTER,
    MIN_SUPPLY_PRESSURE_PA,
    NUMERIC_META,
    OPTIONAL_COLUMNS,
    PRESSURE_COLUMNS,
    REQUIRED_COLUMNS,
    REQUIRED_META,
    SUPPORTED_VERSIONS,
)
from hydrolab.io.log_csv import read_csv_log, write_log
from hydrolab.io.log_mat import read_mat_log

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
