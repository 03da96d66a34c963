"""Reading an input file's bytes or UTF-8 text, with the project's one-line errors.

Every reader of a user's file starts here, so that a missing file, a directory, an unreadable
file, a UTF-16 file or binary data given where text is expected all end in a
:class:`~hydrolab.errors.DataError` naming the file (and the line of the first bad byte)
instead of a ``UnicodeDecodeError`` or ``IsADirectoryError`` traceback.
"""

from __future__ import annotations

import gc
import json
import re
import sys
import tomllib
from pathlib import Path

from hydrolab.errors import DataError

#: Leading bytes of binary formats a user may give by mistake where text is expected.
_MAGIC = (
    (b"\x89PNG\r\n\x1a\n", "a PNG image"),
    (b"PK\x03\x04", "a zip archive (or .npz)"),
    (b"PK\x05\x06", "an empty zip archive"),
    (b"\x89HDF\r\n\x1a\n", "an HDF5/netCDF-4 file"),
    (b"CDF\x01", "a netCDF-3 file"),
    (b"CDF\x02", "a netCDF-3 file"),
    (b"\x93NUMPY", "a NumPy .npy file"),
    (b"MATLAB", "a MATLAB .mat file"),
    (b"%PDF", "a PDF document"),
    (b"\x1f\x8b", "a gzip file"),
    (b"\xff\xd8\xff", "a JPEG image"),
)


def read_bytes(path, what: str = "file") -> bytes:
    """The bytes of ``path``.

    Parameters
    ----------
    path : str or os.PathLike
    what : str
        What the file should be (``"parameter file"``), for the messages.

    Raises
    ------
    DataError
        If the file is missing, is a directory or cannot be read; the message names it.
    """
    p = Path(path)
    try:
        return p.read_bytes()
    except FileNotFoundError:
        raise DataError(f"{what} not found", path=path) from None
    except IsADirectoryError:
        raise DataError(f"is a directory, expected {_a(what)}", path=path) from None
    except OSError as exc:
        raise DataError(f"cannot read the {what}: {exc.strerror or exc}", path=path) from None


def _a(what: str) -> str:
    """``what`` with its indefinite article."""
    return f"{'an' if what[:1].lower() in 'aeiou' else 'a'} {what}"


def binary_kind(raw: bytes) -> str | None:
    """A name for the binary format ``raw`` starts with (``"a PNG image"``), or None."""
    for magic, name in _MAGIC:
        if raw.startswith(magic):
            return name
    return None


def decode_text(raw: bytes, path, what: str = "file") -> str:
    """``raw`` decoded as UTF-8 (a UTF-8 byte-order mark is dropped).

    Raises
    ------
    DataError
        For a UTF-16/32 file, a known binary format, a NUL byte or invalid UTF-8; the message
        names the file and the line of the first offending byte and says what was expected.
    """
    if raw.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise DataError(f"the file is UTF-16; expected {_a(what)} in UTF-8 (save it as UTF-8)",
                        path=path, line=1)
    kind = binary_kind(raw)
    if kind is not None:
        raise DataError(f"this is {kind}, expected {_a(what)} (UTF-8 text)", path=path, line=1)
    if raw.startswith(b"\xef\xbb\xbf"):
        raw = raw[3:]
    nul = raw.find(b"\x00")
    if nul >= 0:
        raise DataError(f"binary data (a NUL byte at byte {nul}); expected {_a(what)} (UTF-8 text)",
                        path=path, line=raw.count(b"\n", 0, nul) + 1)
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise DataError(
            f"not valid UTF-8 (byte 0x{raw[exc.start]:02x} at byte {exc.start}); expected "
            f"{_a(what)} (UTF-8 text)",
            path=path, line=line,
        ) from None


def read_text(path, what: str = "file") -> str:
    """The UTF-8 text of ``path``: :func:`read_bytes` then :func:`decode_text`."""
    return decode_text(read_bytes(path, what), path, what)


def read_json(path, what: str = "JSON file", build=None):
    """The JSON document in ``path`` (:func:`read_text`, then :func:`json.loads`), or
    ``build(document)`` when given (e.g. a result class's ``from_dict``).

    Raises
    ------
    DataError
        Missing or unreadable file, not UTF-8, or not JSON (with the line and column); a
        DataError of ``build`` is raised again naming the file.
    """
    text = read_text(path, what)
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise DataError(f"invalid JSON: {exc.msg}", path=path, line=exc.lineno,
                        column=exc.colno) from None
    if build is None:
        return doc
    try:
        return build(doc)
    except DataError as exc:
        raise DataError(exc.bare_message, path=path) from None


_TOML_WHERE = re.compile(r"\s*\(at line (\d+), column (\d+)\)\s*$")


def parse_toml(text: str, path, expected: str = "a TOML file") -> dict:
    """Parse TOML ``text`` read from ``path``.

    Raises
    ------
    DataError
        If the text is not valid TOML; the message names the file, the line and the column
        (taken from :mod:`tomllib`'s message) and says what was expected.
    """
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        where = _TOML_WHERE.search(msg)
        line = column = None
        if where:
            line, column = int(where.group(1)), int(where.group(2))
            msg = msg[:where.start()]
        elif msg.endswith("(at end of document)"):
            line = text.count("\n") + 1
            msg = msg.removesuffix("(at end of document)").strip() + " at the end of the file"
        raise DataError(f"not valid TOML ({msg}); expected {expected}", path=path, line=line,
                        column=column) from None


def read_with(read, path, what: str):
    """Call ``read()``, a third-party reader of ``path`` (netCDF, HDF5, ...); turn any
    exception it raises into a :class:`DataError` naming the file and saying what was expected.

    A reader that fails half-way can leave objects whose finalisers complain later ("Exception
    ignored in ... File.close"), which would print a traceback after the one-line error. They
    are collected here, with the unraisable-exception hook silenced during the call.
    """
    hook = sys.unraisablehook
    sys.unraisablehook = _ignore
    try:
        try:
            return read()
        except Exception as exc:  # third-party readers raise many types on a damaged file
            problem = f"{type(exc).__name__}: {' '.join(str(exc).split())[:300]}"
        gc.collect()
    finally:
        sys.unraisablehook = hook
    raise DataError(f"not a readable {what} ({problem})", path=path)


def _ignore(unraisable) -> None:
    return None
