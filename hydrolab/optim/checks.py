"""Argument checks used by the option dataclasses of the engines.

Each check raises :class:`hydrolab.errors.ParameterError` naming the option, the value and what
was expected (DESIGN.md habit 6).
"""

from __future__ import annotations

import numbers

import numpy as np

from hydrolab.errors import ParameterError


def check_int(name, value, *, minimum=1, optional=False):
    """``value`` is an int ``>= minimum`` (or ``None`` when ``optional``)."""
    if value is None and optional:
        return
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        extra = " or None" if optional else ""
        raise ParameterError(f"{name} must be an int >= {minimum}{extra}, got {value!r}")


def check_real(name, value, *, low=None, high=None, low_open=False, optional=False):
    """``value`` is a finite real number in the given (closed unless ``low_open``) range."""
    if value is None and optional:
        return
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and np.isfinite(value)
    if ok and low is not None:
        ok = value > low if low_open else value >= low
    if ok and high is not None:
        ok = value <= high
    if not ok:
        lo = "" if low is None else (f" > {low}" if low_open else f" >= {low}")
        hi = "" if high is None else f" <= {high}"
        extra = " or None" if optional else ""
        raise ParameterError(f"{name} must be a finite number{lo}{hi}{extra}, got {value!r}")


def check_bool(name, value):
    """``value`` is a bool."""
    if not isinstance(value, (bool, np.bool_)):
        raise ParameterError(f"{name} must be True or False, got {value!r}")


def check_choice(name, value, choices):
    """``value`` is one of ``choices``."""
    if value not in choices:
        allowed = ", ".join(map(repr, choices))
        raise ParameterError(f"{name} must be one of {allowed}; got {value!r}")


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
