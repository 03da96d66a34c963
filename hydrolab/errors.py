"""Exceptions raised by hydrolab.

Every error is a :class:`HydrolabError` and, where one fits, also the builtin a caller would
expect (``DataError`` is a ``ValueError``), so ``except ValueError`` keeps working. Messages name
the argument or file, the value found and what was expected (DESIGN.md habit 6).
"""

from __future__ import annotations


class HydrolabError(Exception):
    """Base class of every error hydrolab raises on purpose."""


class ParameterError(HydrolabError, ValueError):
    """A parameter, option or argument has an invalid value."""


class DataError(HydrolabError, ValueError):
    """A data file (log, session, calibration, parameters) is malformed or out of range.

    Parameters
    ----------
    message : str
        What is wrong and what was expected.
    path : str, optional
        The file concerned.
    line : int, optional
        1-based line number in the file.
    column : str or int, optional
        Column name or 1-based column number.
    """

    def __init__(self, message: str, *, path=None, line=None, column=None):
        self.path = None if path is None else str(path)
        self.line = line
        self.column = column
        where = []
        if self.path is not None:
            where.append(self.path)
        if line is not None:
            where.append(f"line {line}")
        if column is not None:
            where.append(f"column {column!s}")
        self.bare_message = message
        super().__init__(f"{': '.join([', '.join(where)]) + ': ' if where else ''}{message}")


class SimulationError(HydrolabError, RuntimeError):
    """A simulation failed numerically (non-finite state, pressures far out of range)."""


class SecurityError(HydrolabError, ValueError):
    """An input file tried something unsafe (XML entity expansion, external entities)."""


class HydrolabWarning(UserWarning):
    """Base class of the warnings hydrolab issues (the CLI prints each as one line)."""


class CheckpointWarning(HydrolabWarning):
    """A damaged checkpoint was replaced by its previous generation, or its chain restarted."""
