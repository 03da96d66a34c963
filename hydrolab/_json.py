"""Conversion of results and settings to JSON values: the one home of ``jsonable``.

Metadata (settings, metrics, events) is stored as JSON text in CSV headers, netCDF attributes
and sidecar files; numpy scalars and arrays are not JSON, and JSON has no NaN or infinity.
"""

from __future__ import annotations

import json
import math

import numpy as np


def jsonable(obj):
    """``obj`` with numpy scalars and arrays turned into Python numbers and lists, tuples into
    lists, dict keys into strings and non-finite floats into ``None`` (JSON ``null``), so that
    ``json.dumps`` writes strict JSON. Other values are returned unchanged."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def as_read_back(obj):
    """``obj`` as :func:`json.loads` reads back what :func:`json.dumps` wrote (tuples become
    lists, integer dict keys strings; non-finite floats stay as they are), so that a value can
    be compared with one stored as JSON (the checkpoint fingerprints of :mod:`hydrolab.mcmc`)."""
    return json.loads(json.dumps(obj))
