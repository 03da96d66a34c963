"""Deferred imports of heavy dependencies: the one place that knows how to import them quietly.

arviz is imported only when a posterior is built, read or summarised (importing
:mod:`hydrolab` stays fast), and its import-time ``FutureWarning`` about the coming 1.0 API is
silenced here, once, rather than in every module that needs it.
"""

from __future__ import annotations

import warnings


def arviz():
    """The :mod:`arviz` module, imported on first use without its import-time FutureWarning."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        import arviz

    return arviz
