"""Input programs: a CSV with at least the columns ``t`` (s) and ``u`` (V).

What ``hydrolab simulate --input`` reads when the file is not a whole experiment log. The file
follows the log format's layout (``# key: value`` metadata lines, a header row, one row per
sample); only ``t`` and ``u`` are required. Optional metadata ``mass_kg``,
``supply_pressure_pa``, ``tank_pressure_pa`` are used when present. An input file whose columns
include every required log column is read as an experiment log instead.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hydrolab._files import read_text
from hydrolab.errors import DataError
from hydrolab.io import logs
from hydrolab.io.log_csv import parse_csv
from hydrolab.io.logs import REQUIRED_COLUMNS, ExperimentLog, read_log


@dataclass(frozen=True)
class InputProgram:
    """A sampled valve-command program.

    Attributes
    ----------
    t : numpy.ndarray
        Sample times (s), strictly increasing and evenly spaced.
    u : numpy.ndarray
        Valve command (V) held from each sample.
    meta : dict
        The file's metadata (strings).
    columns : dict
        Every column of the file (e.g. ``xp``, ``p1`` for an initial state).
    log : ExperimentLog or None
        The whole log when the file was an experiment log.
    path : str or None
    """

    t: np.ndarray
    u: np.ndarray
    meta: dict = field(default_factory=dict)
    columns: dict = field(default_factory=dict)
    log: ExperimentLog | None = None
    path: str | None = None

    @property
    def dt(self) -> float:
        """Median sample period (s)."""
        return float(np.median(np.diff(self.t)))

    def meta_float(self, key: str):
        """A numeric metadata value, or None when absent."""
        if key not in self.meta:
            return None
        try:
            value = float(self.meta[key])
        except ValueError:
            raise DataError(f"metadata {key} is not a number: {self.meta[key]!r}",
                            path=self.path) from None
        if not np.isfinite(value) or value <= 0:
            raise DataError(f"metadata {key} must be a positive number, got {value}",
                            path=self.path)
        return value


def read_input(path) -> InputProgram:
    """Read an input program or an experiment log (see the module docstring).

    Raises
    ------
    DataError
        Naming the file, line and column: missing ``t`` or ``u``, non-numeric or non-finite
        cells, time not strictly increasing or unevenly sampled (1 % jitter), ``|u| > 10.5 V``,
        fewer than 2 samples; or any data-contract violation of a whole log.
    """
    text = read_text(path, "input CSV (t, u) or experiment log")
    columns, meta, where = parse_csv(text, path)
    missing = [c for c in REQUIRED_COLUMNS if c not in columns]
    if "hydrolab-log" in meta and missing:
        raise DataError(f"declares hydrolab-log: {meta['hydrolab-log']} but lacks the contract "
                        f"column(s) {', '.join(missing)} (a log has {', '.join(REQUIRED_COLUMNS)};"
                        f" an input program declares no hydrolab-log)", path=path,
                        line=where.header_line)
    if not missing:
        log = read_log(path)
        return InputProgram(t=log.t, u=log.u, meta=dict(log.meta), columns=dict(log.data),
                            log=log, path=str(path))
    for name in ("t", "u"):
        if name not in columns:
            raise DataError(f"missing column {name!r}; an input file needs columns t (s) and "
                            f"u (V); found {', '.join(columns) or 'none'}", path=path,
                            line=where.header_line)
    t, u = columns["t"], columns["u"]
    if t.size < 2:
        raise DataError("an input program needs at least 2 samples", path=path)
    for name, col in columns.items():
        bad = np.flatnonzero(~np.isfinite(col))
        if bad.size:
            raise where.sample(int(bad[0]), f"value {col[bad[0]]} is not finite", column=name)
    steps = np.diff(t)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        raise where.sample(int(bad[0]) + 1, "time is not strictly increasing", column="t")
    med = float(np.median(steps))
    bad = np.flatnonzero(np.abs(steps - med) > 0.01 * med)
    if bad.size:
        raise where.sample(int(bad[0]) + 1, f"uneven sampling: step {steps[bad[0]]:g} s vs "
                           f"median {med:g} s (allowed jitter 1 %)", column="t")
    bad = np.flatnonzero(np.abs(u) > logs.MAX_COMMAND_V)
    if bad.size:
        raise where.sample(int(bad[0]), f"valve command {u[bad[0]]:g} V outside "
                           f"±{logs.MAX_COMMAND_V:g} V", column="u")
    return InputProgram(t=t, u=u, meta=dict(meta), columns=dict(columns), path=str(path))
