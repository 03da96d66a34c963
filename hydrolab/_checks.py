"""Argument checks shared by every package: the one home of "must be a positive number".

Each check raises :class:`hydrolab.errors.ParameterError` naming the argument, the value and
what was expected (DESIGN.md habit 6), and returns the value converted to the builtin type, so a
dataclass's ``__post_init__`` or a public function can write ``x = check_real("x", x, low=0)``.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from hydrolab.errors import ParameterError


def _fmt(v) -> str:
    return f"{v:g}" if isinstance(v, (int, float)) and not isinstance(v, bool) else str(v)


def check_int(name, value, *, minimum=1, optional=False):
    """``value`` is an integer ``>= minimum`` (or ``None`` when ``optional``); returns ``int``."""
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        extra = " or None" if optional else ""
        raise ParameterError(f"{name} must be an integer >= {minimum}{extra}, got {value!r}")
    return int(value)


def check_real(name, value, *, low=None, high=None, low_open=False, optional=False):
    """``value`` is a finite real number in the given range (closed, or open below when
    ``low_open``), or ``None`` when ``optional``; returns ``float``."""
    if value is None and optional:
        return None
    ok = (isinstance(value, numbers.Real) and not isinstance(value, bool)
          and math.isfinite(value))
    if ok and low is not None:
        ok = value > low if low_open else value >= low
    if ok and high is not None:
        ok = value <= high
    if not ok:
        lo = "" if low is None else (f" > {_fmt(low)}" if low_open else f" >= {_fmt(low)}")
        hi = "" if high is None else f"{' and' if lo else ''} <= {_fmt(high)}"
        extra = " or None" if optional else ""
        raise ParameterError(f"{name} must be a finite number{lo}{hi}{extra}, got {value!r}")
    return float(value)


def check_positive(name, value, *, allow_zero=False):
    """``value`` is a finite number ``> 0`` (``>= 0`` with ``allow_zero``); returns ``float``."""
    return check_real(name, value, low=0.0, low_open=not allow_zero)


def check_bool(name, value):
    """``value`` is a bool; returns ``bool``."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def check_choice(name, value, choices):
    """``value`` is one of ``choices``; returns it."""
    if value not in choices:
        allowed = ", ".join(map(repr, choices))
        raise ParameterError(f"{name} must be one of {allowed}; got {value!r}")
    return value


def lookup(kind: str, name, table):
    """``table[name]``, or a :class:`ParameterError` naming the ``kind`` and what is available.

    The one lookup of a named item (scenario, experiment, environment) in its registry.
    """
    try:
        return table[name]
    except (KeyError, TypeError):
        raise ParameterError(f"unknown {kind} {name!r}; available: "
                             f"{', '.join(table)}") from None


def check_step(name, value):
    """A run length: ``None``, a positive number, or a sequence of positive numbers."""
    if value is None:
        return
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        check_real(name, value, low=0.0, low_open=True)
        return
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"{name} must be a positive number or sequence, got {value!r}"
        ) from exc
    if arr.ndim != 1 or arr.size == 0 or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ParameterError(f"{name} must be a positive number or 1-D sequence, got {value!r}")
