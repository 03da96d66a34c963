"""A set of candidate loads: CSV with columns ``Fx,Fy,Fz,Tx,Ty,Tz`` (N, N·m), one load a row.

Lines starting with ``#`` are comments; other columns are ignored, so a design written by
``hydrolab design ccd --ranges`` (which carries the physical loads under these names) is read as
it is. A missing column, an empty or non-numeric cell, NaN/inf or an all-zero row (a tare, not a
loading) is a :class:`~hydrolab.errors.DataError` naming the file, line and column.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from hydrolab._files import read_text
from hydrolab.errors import DataError

__all__ = ["LOAD_COLUMNS", "parse_loads", "read_loads"]

#: Required columns, in matrix-row order.
LOAD_COLUMNS = ("Fx", "Fy", "Fz", "Tx", "Ty", "Tz")


def parse_loads(text: str, *, path=None) -> np.ndarray:
    """Parse candidate-load CSV text into an array (k, 6)."""
    where = str(path) if path is not None else "<text>"
    lines = [(i + 1, ln) for i, ln in enumerate(text.splitlines())
             if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise DataError(f"{where}: no header row (expected columns {','.join(LOAD_COLUMNS)})")
    hline, header = lines[0]
    names = [h.strip() for h in next(csv.reader(io.StringIO(header)))]
    missing = [c for c in LOAD_COLUMNS if c not in names]
    if missing:
        raise DataError(f"{where}:{hline}: missing column(s) {','.join(missing)} (expected "
                        f"{','.join(LOAD_COLUMNS)})")
    idx = [names.index(c) for c in LOAD_COLUMNS]
    rows = []
    for lineno, ln in lines[1:]:
        cells = next(csv.reader(io.StringIO(ln)))
        row = []
        for c, j in zip(LOAD_COLUMNS, idx, strict=True):
            cell = cells[j].strip() if j < len(cells) else ""
            try:
                v = float(cell)
            except ValueError:
                raise DataError(f"{where}:{lineno}: column {c}: expected a number, got "
                                f"{cell!r}") from None
            if not np.isfinite(v):
                raise DataError(f"{where}:{lineno}: column {c}: expected a finite number, got "
                                f"{cell!r}")
            row.append(v)
        if not any(row):
            raise DataError(f"{where}:{lineno}: an all-zero load is a tare, not a loading")
        rows.append(row)
    if not rows:
        raise DataError(f"{where}: no loads after the header")
    return np.array(rows)


def read_loads(path) -> np.ndarray:
    """Read candidate loads from a CSV file (see :func:`parse_loads`)."""
    p = Path(path)
    return parse_loads(read_text(p, "candidate-load CSV (Fx,Fy,Fz,Tx,Ty,Tz)"), path=p)
