"""Position-reference files: an experiment log with an ``xref`` column, or a two-column CSV
with the header ``t,xref`` (s, m). Parsed here because :mod:`hydrolab.io` is the only package
that reads formats (DESIGN.md)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from hydrolab.errors import DataError


def read_reference(path) -> tuple[np.ndarray, np.ndarray]:
    """Read ``(t, xref)`` samples from ``path``.

    Raises
    ------
    DataError
        Malformed file: the message names the file and the line.
    FileNotFoundError
        If the file does not exist.
    """
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(2, "No such file or directory", str(path))
    text = path.read_text(encoding="utf-8-sig") if path.suffix.lower() != ".mat" else None
    if text is None or text.lstrip().startswith("#"):
        from hydrolab.io.logs import read_log

        log = read_log(path)
        if not log.has("xref"):
            raise DataError("the log has no xref column", path=path)
        return np.asarray(log["t"]), np.asarray(log["xref"])
    rows = [(i, r) for i, r in enumerate(csv.reader(text.splitlines()), start=1)
            if r and any(c.strip() for c in r)]
    if not rows or [c.strip() for c in rows[0][1]] != ["t", "xref"]:
        raise DataError("expected a header row 't,xref'", path=path, line=rows[0][0] if rows
                        else 1)
    vals = []
    for i, r in rows[1:]:
        if len(r) != 2:
            raise DataError(f"expected 2 values, got {len(r)}", path=path, line=i)
        try:
            vals.append((float(r[0]), float(r[1])))
        except ValueError:
            raise DataError(f"non-numeric cell in {r}", path=path, line=i) from None
    if len(vals) < 2:
        raise DataError("need at least 2 samples", path=path)
    t, x = np.array(vals).T
    return t, x
