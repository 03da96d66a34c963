"""The traditional laboratory calibration: one axis at a time, several load levels, loaded and
unloaded (thesis §5.2, the "12–20 loadings" of Table 9 and Table 11; issue 15 item 1).

A laboratory calibrates a 6-axis sensor dismounted on a rig, one axis at a time: for each axis
and each sign it steps the dead-weight (or lever) load up through ``levels`` levels and back
down, reads the sensor at every step, and reads it again unloaded at the end of each branch
(the return to zero checks the bias). The calibration matrix is then the least-squares fit of
all readings (:func:`~hydrolab.calibration.fits.fit_traditional`). The thesis does not print its
protocol; the level spacing (equal steps up to ``fill`` of the single-axis range), the unloading
branch and the zero reading after each branch are INFERRED from common practice (ATI's and
ISO 376-style step loading).

Counting: a *loading* is a reading under a non-zero applied load; zero readings are tare rows.
With ``levels = L``, both signs and unloading the protocol has ``12·(2L − 1)`` loadings (top
level read once per branch), ``12·L`` without unloading; half as many with one sign.
"""

from __future__ import annotations

import numpy as np

from hydrolab.calibration.envelope import SensorRanges
from hydrolab.errors import ParameterError
from hydrolab.io.atical import AXES

__all__ = ["SWEEP", "axes_protocol", "axes_protocol_loadings"]


#: the protocols of the Table 9 sweep, (signs, levels, unload), in order of their loadings:
#: 6, 12, 18, 36, 60 (one sign and one level is the smallest protocol a fit without a prior can
#: use; ± on each axis at one level is the usual minimum, 12)
SWEEP = ((1, 1, True), (2, 1, True), (1, 2, True), (2, 2, True), (2, 3, True))


def axes_protocol_loadings(levels: int, *, signs: int = 2, unload: bool = True) -> int:
    """Number of loadings (non-zero readings) of :func:`axes_protocol`:
    ``6·signs·(2·levels − 1)`` with unloading, ``6·signs·levels`` without."""
    if not (isinstance(levels, int | np.integer) and levels >= 1):
        raise ParameterError(f"levels must be a positive int, got {levels!r}")
    if signs not in (1, 2):
        raise ParameterError(f"signs must be 1 (positive only) or 2 (±), got {signs!r}")
    return 6 * signs * (2 * int(levels) - 1 if unload else int(levels))


def axes_protocol(levels: int, ranges: SensorRanges, *, signs: int = 2, fill: float = 0.9,
                  unload: bool = True):
    """Loads of the one-axis-at-a-time step protocol, in the order a laboratory applies them.

    Parameters
    ----------
    levels : int
        Load levels per axis and sign: ``fill·k/levels`` of the axis range, k = 1..levels.
    ranges : SensorRanges
        Single-axis ranges of the sensor.
    fill : float
        Top level as a fraction of the single-axis range (0 < fill ≤ 1).
    signs : {1, 2}
        Load each axis in the positive direction only, or both ways.
    unload : bool
        Also read on the way down (levels − 1 .. 1) before the zero reading.

    Returns
    -------
    loads : numpy.ndarray, shape (m, 6)
        Applied loads (N, N·m); rows of zeros are the unloaded (tare) readings closing each
        branch.
    run_ids : tuple of str
        ``"Fz+2/3↑"``-style labels (axis, sign, level, up/down); ``"zero"`` for tare readings.
    """
    axes_protocol_loadings(levels, signs=signs, unload=unload)  # validates
    if not (0 < fill <= 1):
        raise ParameterError(f"fill must be in (0, 1], got {fill}")
    L = int(levels)
    up = list(range(1, L + 1))
    steps = [(k, "up") for k in up] + ([(k, "down") for k in reversed(up[:-1])] if unload else [])
    rows, ids = [], []
    for j, a in enumerate(AXES):
        for sg in (1, -1)[:signs]:
            for k, d in steps:
                r = np.zeros(6)
                r[j] = sg * fill * k / L * ranges.vector[j]
                rows.append(r)
                ids.append(f"{a}{'+' if sg > 0 else '-'}{k}/{L}{'↑' if d == 'up' else '↓'}")
            rows.append(np.zeros(6))
            ids.append("zero")
    return np.array(rows), tuple(ids)
