"""Atomic file writes for the readers and writers of :mod:`hydrolab.io`.

The implementation lives in the base layer, :mod:`hydrolab._atomic` (so that the engines can
use it as well); this module keeps the public names where they have always been imported from.
"""

from __future__ import annotations

from hydrolab._atomic import atomic_path, write_bytes_atomic, write_text_atomic

__all__ = ["atomic_path", "write_bytes_atomic", "write_text_atomic"]
