"""Loads a re-calibration may use on a given sensor: the saturation limit of its gauges, and the
validation loads of one drifted copy (issue 11).

Shared by :mod:`~hydrolab.calibration.scenarios` (the benchmark's sessions) and
:mod:`~hydrolab.calibration.element_bound` (its closed form and design), so both draw and
limit loads by one rule.
"""

from __future__ import annotations

import numpy as np

from hydrolab._rng import as_generator
from hydrolab.calibration.designs import random_design, scale_into_envelope

__all__ = ["SATURATION_MARGIN_V", "unsaturated", "validation_loads"]

#: Gauge voltage (V) a planned load may reach on the prior sensor: real ATI matrices (the Nano17
#: FT8884, the Nano25 FT4931) reach the ±10 V ADC limit inside the compound envelope, and a
#: saturated reading is flagged by ATI's DAQ software and never used.
SATURATION_MARGIN_V = 9.5


def unsaturated(base, loads, *, limit: float = SATURATION_MARGIN_V,
                scale: bool = True) -> np.ndarray:
    """Loads kept below ``limit`` volts on every gauge of ``base`` (a
    :class:`~hydrolab.calibration.sensor.SensorModel`, bias included).

    ``scale=True`` shrinks an offending load until it fits (fixtures: the same direction,
    smaller); ``False`` drops it (validation loads).
    """
    U = np.atleast_2d(np.asarray(loads, float))
    V = np.abs(base.ideal_voltages(U))
    peak = V.max(axis=1)
    if scale:
        dv = np.abs(U @ base.sensitivity.T).max(axis=1)
        room = limit - np.abs(base.bias).max()
        f = np.where(peak > limit, room / np.maximum(dv, 1e-300), 1.0)
        return U * np.minimum(f, 1.0)[:, None]
    return U[peak <= limit]


def validation_loads(base, n: int, *, seed=None, fill: float = 0.95,
                     limit: float = SATURATION_MARGIN_V) -> np.ndarray:
    """The validation loads of one drifted copy: ``n`` uniform in the coded cube, scaled so the
    most extreme uses ``fill`` of the compound envelope, the loads that would take a gauge of
    ``base`` above ``limit`` volts dropped (:func:`unsaturated`)."""
    vl = scale_into_envelope(random_design(n, seed=as_generator(seed)), base.ranges,
                             fill=fill).physical
    return unsaturated(base, vl, limit=limit, scale=False)
