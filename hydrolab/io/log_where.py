"""Where a problem in a log is: file lines for CSV, sample indices otherwise, for the messages
of :class:`~hydrolab.errors.DataError`."""

from __future__ import annotations

from hydrolab.errors import DataError
from hydrolab.io.log_contract import META_KEY_MAT


class Where:
    """Turn a sample index or a metadata key into the place it came from, for error messages."""

    def __init__(self, path=None, *, kind="memory", row_lines=None, meta_lines=None,
                 header_line=None):
        self.path = None if path is None else str(path)
        self.kind = kind
        self.row_lines = row_lines
        self.meta_lines = meta_lines or {}
        self.header_line = header_line

    def ref(self, i: int) -> str:
        """Human reference to sample ``i``: a file line or a 0-based sample index."""
        if self.row_lines is not None:
            return f"line {int(self.row_lines[i])}"
        return f"sample {i}"

    def sample(self, i: int, message: str, column=None) -> DataError:
        if self.row_lines is not None:
            return DataError(message, path=self.path, line=int(self.row_lines[i]), column=column)
        return DataError(f"{message} (sample {i})", path=self.path, column=column)

    def meta(self, key: str, message: str) -> DataError:
        return DataError(message, path=self.path, line=self.meta_lines.get(key))

    def header(self, message: str, column=None) -> DataError:
        return DataError(message, path=self.path, line=self.header_line, column=column)

    def missing_meta_hint(self, key: str) -> str:
        if self.kind == "csv":
            return f"expected a line '# {key}: VALUE' before the header"
        if self.kind == "mat":
            name = META_KEY_MAT[key]
            return f"expected a variable {name} or a field meta.{name}"
        return "expected it in meta"
