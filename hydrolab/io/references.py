"""Position-reference files: an experiment log with an ``xref`` column, or a two-column CSV
with the header ``t,xref`` (s, m). Parsed here because :mod:`hydrolab.io` is the only package
that reads formats (DESIGN.md)."""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from hydrolab._files import read_text
from hydrolab.errors import DataError


def read_reference(path) -> tuple[np.ndarray, np.ndarray]:
    """Read ``(t, xref)`` samples from ``path``.

    Raises
    ------
    DataError
        Malformed file: the message names the file and the line; also for a missing file, a
        directory or a file that is not UTF-8 text.
    """
    path = Path(path)
    text = None if path.suffix.lower() == ".mat" else read_text(path, "reference CSV (t,xref)")
    if text is None or text.lstrip().startswith("#"):
        from hydrolab.io.logs import read_log

        log = read_log(path)
        if not log.has("xref"):
            raise DataError("the log has no xref column", path=path)
        return np.asarray(log["t"]), np.asarray(log["xref"])
    try:
        rows = [(i, r) for i, r in enumerate(csv.reader(text.splitlines()), start=1)
                if r and any(c.strip() for c in r)]
    except csv.Error as exc:
        raise DataError(f"not a readable CSV ({exc}); expected a header row 't,xref' and two "
                        "numbers per row", path=path) from None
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
