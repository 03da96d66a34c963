"""A position-sensor consistency check: a jump of the reading that the piston cannot make is a
sensor fault, and its size is the sensor's new offset [INFERRED: the thesis has no sensor-fault
handling; this is analytical redundancy in its simplest form].

The piston's acceleration is bounded by the largest force the supply can put on it,
``|a| ≤ a_max = ps · max(A1, A2) / m`` (Eq. 2 without friction, the chamber pressures between 0
and ``ps``), so over one sample the reading's departure from a constant-velocity extrapolation,
``d_k = y_k − (2 y_{k−1} − y_{k−2})``, is at most ``a_max · dt²`` plus the sensor noise's
contribution (standard deviation ``√6 σ`` for white noise of standard deviation ``σ``). A larger
``d_k`` is not motion: it is taken as a step of the sensor's offset, added to the offset
estimate, and removed from this and every later reading. With Table 1's values (ps 14 MPa,
A1 8.04 cm², m 210 kg) ``a_max dt² = 54 µm`` at 1 kHz, and with a 5 µm encoder noise and
``n_sigma = 10`` the threshold is 0.18 mm: a 2 mm offset step is found at once and its size
estimated to within a few µm (the noise of one second difference, ``√6 σ``).

What this cannot see: an offset that grows slowly (every sample's change below the threshold)
or that is there from the start — a constant offset of a position sensor is unobservable from
the signals the rig logs (the equation of motion and the flow balances use only velocity and
acceleration; the chamber volumes use the position, but with too small an effect). A single
outlier is taken as a step and undone by the jump back one sample later.

References
----------
.. [1] R. Isermann, *Fault-Diagnosis Systems*, Springer, 2006 (ch. 10: parity equations;
       limit checking of a signal's change).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hydrolab._checks import check_bool, check_positive
from hydrolab.plant.params import ServoParams


@dataclass(frozen=True)
class SensorCheckSettings:
    """Settings of :class:`SensorJumpCheck` [INFERRED].

    Parameters
    ----------
    enabled : bool
        ``False``: the readings pass unchanged (a fixed-gain run has no supervisor).
    noise : float
        Standard deviation of the position sensor's noise (m) as its data sheet gives it;
        default 5 µm.
    n_sigma : float
        Noise allowance of the threshold in standard deviations of a second difference;
        default 10.
    """

    enabled: bool = True
    noise: float = 5e-6
    n_sigma: float = 10.0

    def __post_init__(self):
        check_bool("SensorCheckSettings.enabled", self.enabled)
        check_positive("SensorCheckSettings.noise", self.noise)
        check_positive("SensorCheckSettings.n_sigma", self.n_sigma)


class SensorJumpCheck:
    """Removes offset steps from a position sensor's readings (see the module docstring).

    Parameters
    ----------
    params : ServoParams
        The simulator's parameters (``ps``, ``A1``, ``A2``, ``m`` of the acceleration bound).
    dt : float
        Sample period (s).
    settings : SensorCheckSettings, optional

    Attributes
    ----------
    offset : float
        The estimated sensor offset (m), removed from the readings.
    threshold : float
        Largest second difference taken as motion (m).
    faults : list of (float, float)
        ``(t, offset after the step)`` of every step found.
    """

    def __init__(self, params: ServoParams, dt: float, settings: SensorCheckSettings | None = None):
        check_positive("dt", dt)
        self.s = SensorCheckSettings() if settings is None else settings
        a_max = params.ps * max(params.A1, params.A2) / params.m
        self.threshold = a_max * dt * dt + self.s.n_sigma * math.sqrt(6.0) * self.s.noise
        self.offset = 0.0
        self.faults: list[tuple[float, float]] = []
        self._y1 = self._y2 = 0.0
        self._n = 0

    def correct(self, xp: float, t: float) -> float:
        """The reading ``xp`` taken at time ``t`` without the estimated offset."""
        if not self.s.enabled:
            return xp
        y = xp - self.offset
        if self._n >= 2:
            d = y - (2.0 * self._y1 - self._y2)
            if abs(d) > self.threshold:
                self.offset += d
                y -= d
                self.faults.append((float(t), float(self.offset)))
        self._y2, self._y1 = self._y1, y
        self._n += 1
        return y


__all__ = ["SensorCheckSettings", "SensorJumpCheck"]
