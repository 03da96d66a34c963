"""The run mode every notebook honours, read once from the environment.

Three sizes of the same computation:

``"fast"``
    ``HYDROLAB_FAST=1``: small settings that still exercise every cell (the tests and CI).
``"default"``
    neither variable set: what ``make reproduce`` runs (the report within minutes).
``"full"``
    ``HYDROLAB_FULL=1``: thesis-scale settings (``make reproduce FULL=1``, ``hydrolab report
    --full``): longer runs, larger budgets and samples.

A notebook asks once, ``MODE = report.mode()``, and picks each setting with
``report.by_mode(fast=..., default=..., full=...)``, so the three sizes of every notebook are
written side by side in one place.
"""

from __future__ import annotations

import os

from hydrolab.errors import ParameterError

__all__ = ["MODES", "mode", "by_mode"]

#: the run modes, smallest first
MODES = ("fast", "default", "full")


def _flag(env, name) -> bool:
    value = env.get(name, "0").strip()
    if value not in ("", "0", "1"):
        raise ParameterError(f"environment variable {name}={value!r}: expected 0 or 1")
    return value == "1"


def mode(environ=None) -> str:
    """The run mode from ``HYDROLAB_FAST`` / ``HYDROLAB_FULL`` (``os.environ`` by default).

    Returns
    -------
    {"fast", "default", "full"}

    Raises
    ------
    ParameterError
        If a variable is neither 0 nor 1, or both are 1 (they exclude each other).
    """
    env = os.environ if environ is None else environ
    fast, full = _flag(env, "HYDROLAB_FAST"), _flag(env, "HYDROLAB_FULL")
    if fast and full:
        raise ParameterError("HYDROLAB_FAST=1 and HYDROLAB_FULL=1 exclude each other")
    return "fast" if fast else ("full" if full else "default")


def by_mode(fast, default, full, *, mode_=None):
    """The setting of the current mode: ``fast``, ``default`` or ``full``.

    Parameters
    ----------
    fast, default, full
        The value for each mode (any type). ``full`` is required, so that every notebook
        states its thesis-scale setting next to the other two (pass ``default`` again where
        the default already is the thesis's).
    mode_ : {"fast", "default", "full"}, optional
        Override the environment (tests).
    """
    m = mode() if mode_ is None else mode_
    if m not in MODES:
        raise ParameterError(f"mode {m!r}: expected one of {', '.join(MODES)}")
    return {"fast": fast, "default": default, "full": full}[m]
