"""The CSV format of experiment logs: :func:`read_csv_log` and :func:`write_log` (format in
:mod:`hydrolab.io.logs`)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from hydrolab._atomic import write_text_atomic
from hydrolab._files import decode_text, read_bytes
from hydrolab.errors import DataError, ParameterError
from hydrolab.io.experiment_log import ExperimentLog
from hydrolab.io.log_checks import validate
from hydrolab.io.log_contract import NUMBER
from hydrolab.io.log_where import Where


def meta_line(line: str):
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
            if not NUMBER.fullmatch(text):
                message = ("empty cell; expected a number" if not text
                           else f"non-numeric cell {text!r}; expected a number")
                raise DataError(message, path=path, line=lineno, column=name)
    raise DataError(f"cannot parse the data rows: {exc}", path=path) from exc


def parse_csv(text: str, path):
    """Parse CSV text into (columns, meta, where) without the content checks of validate.

    Steps: :func:`_split_lines`, :func:`_parse_meta` (the ``#`` lines before the header),
    :func:`_parse_header`, :func:`_data_rows`, then the numbers (``np.loadtxt``; a cell that
    is not a number is located and named).
    """
    lines = _split_lines(text)
    meta, meta_lines, header_index = _parse_meta(lines, path)
    header_line = header_index + 1
    names = _parse_header(lines[header_index], path, header_line)
    ncols = len(names)
    rows, linenos = _data_rows(lines, header_index, ncols, path)
    if rows:
        try:
            values = np.loadtxt(io.StringIO("\n".join(rows)), delimiter=",", comments=None,
                                dtype=np.float64, ndmin=2)
        except ValueError as exc:
            _locate_bad_cell(rows, linenos, names, path, exc)
    else:
        values = np.empty((0, ncols))
    columns = {name: values[:, j] for j, name in enumerate(names)}
    where = Where(path, kind="csv", row_lines=np.asarray(linenos), meta_lines=meta_lines,
                   header_line=header_line)
    return columns, meta, where


def _split_lines(text: str) -> list:
    """Lines of ``text`` with any of the three line endings (old-Mac ``\\r`` alone too)."""
    if "\n" not in text and "\r" in text:
        return text.split("\r")
    return text.replace("\r\n", "\n").split("\n")


def _parse_meta(lines, path):
    """The ``# key: value`` lines before the header: ``(meta, line of each key, index of the
    header line)``; an empty or repeated key is an error, other ``#`` lines are comments."""
    meta, meta_lines = {}, {}
    for index, line in enumerate(lines):
        stripped = line.strip()
        if not stripped:
            continue
        if stripped[0] != "#":
            return meta, meta_lines, index
        pair = meta_line(line.lstrip())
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
    raise DataError(
        "no header row: expected a line of column names (t,u,us,xp,p1,p2,ps,pt) after the"
        " '#' metadata lines",
        path=path,
    )


def _parse_header(line: str, path, header_line: int) -> list:
    """Column names of the header row: not numbers, none empty, none repeated."""
    names = [name.strip() for name in line.split(",")]
    if all(NUMBER.fullmatch(name) for name in names):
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
    return names


def _data_rows(lines, header_index: int, ncols: int, path):
    """The data rows after the header (blank lines and ``#`` comments skipped) and their line
    numbers; a metadata line there, or a row with another cell count, is an error."""
    header_line = header_index + 1
    rows, linenos = [], []
    for index in range(header_index + 1, len(lines)):
        line = lines[index]
        stripped = line.strip()
        if not stripped:
            continue
        if stripped[0] == "#":
            if meta_line(line.lstrip()) is not None:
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
    return rows, linenos


def read_csv_log(path) -> ExperimentLog:
    """Read a CSV experiment log (format in :mod:`hydrolab.io.logs`).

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
    text = decode_text(read_bytes(path, "log file"), path, "log file")
    columns, meta, where = parse_csv(text, path)
    validate(columns, meta, where)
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
    if not all(NUMBER.fullmatch(text.strip()) for text in samples):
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
        columns, meta, where = parse_csv(text, path)
        validate(columns, meta, where)
    except DataError as exc:
        place = f" (line {exc.line} of the output)" if exc.line is not None else ""
        raise ParameterError(
            f"cannot write {str(path)!r} with float_format {float_format!r}: after rounding, "
            f"{exc.bare_message}{place}"
        ) from None
    write_text_atomic(path, text)
