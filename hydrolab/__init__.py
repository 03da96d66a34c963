"""hydrolab — research workbench for teleoperated electro-hydraulic servo systems.

Built from the methods of H. Roozbahani, *Novel control, haptic and calibration methods for
teleoperated electrohydraulic servo systems*, Acta Universitatis Lappeenrantaensis 650, LUT, 2015.

The most used entry points are re-exported lazily here (importing :mod:`hydrolab` does not
compile the numba kernels): :func:`simulate`, :func:`simulate_batch`, :class:`ServoParams`.
"""

from __future__ import annotations

import importlib

from hydrolab._version import __version__

_LAZY = {
    "simulate": "hydrolab.plant.simulate",
    "simulate_batch": "hydrolab.plant.simulate",
    "SimResult": "hydrolab.plant.simulate",
    "BatchResult": "hydrolab.plant.simulate",
    "ServoParams": "hydrolab.plant.params",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'hydrolab' has no attribute {name!r}")
