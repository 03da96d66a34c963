"""State of the real system from its measurements, for the candidates' windows (docs/model.md §8.2
step 2).

The rig measures ``xp``, ``p1``, ``p2``, ``ps`` and the spool LVDT ``us``; the model's state
also has ``vp``, ``dus`` and the LuGre bristle state ``z``. :class:`StateEstimator` forms
``vp`` and ``dus`` by filtered differentiation (a first-order "dirty derivative"
``d_k = (τ d_{k−1} + x_k − x_{k−1})/(τ + h)``) and ``z`` either as 0 or by integrating the
LuGre bristle equation (Eq. 4) driven by the estimated velocity — an open-loop observer,
exact in steady sliding [INFERRED: time constants chosen for 1 µm / 2 mV sensors at 1 kHz].
"""

from __future__ import annotations

import math

import numpy as np

from hydrolab._checks import check_positive
from hydrolab.errors import ParameterError
from hydrolab.plant.params import ServoParams

Z_MODES = ("estimate", "zero")


class StateEstimator:
    """Estimate ``[xp, vp, p1, p2, us, dus, z]`` and the supply pressure from measurements.

    Parameters
    ----------
    params : ServoParams
        The simulator's parameters (σ0, Fc, Fs, vs of the bristle observer).
    dt : float
        Sample period (s).
    tau_v, tau_us : float
        Time constants (s) of the differentiation filters of ``xp`` and ``us``.
    tau_ps : float
        Time constant (s) of the supply-pressure filter.
    z_mode : {"estimate", "zero"}
    """

    def __init__(self, params: ServoParams, dt: float = 1e-3, *, tau_v: float = 0.005,
                 tau_us: float = 0.002, tau_ps: float = 0.02, z_mode: str = "estimate"):
        if z_mode not in Z_MODES:
            raise ParameterError(f"z_mode must be 'estimate' or 'zero', got {z_mode!r}")
        for name, v in (("dt", dt), ("tau_v", tau_v), ("tau_us", tau_us), ("tau_ps", tau_ps)):
            check_positive(name, v)
        self.params, self.dt = params, float(dt)
        self.tau_v, self.tau_us, self.tau_ps, self.z_mode = tau_v, tau_us, tau_ps, z_mode
        self._x = np.zeros(7)
        self.ps = params.ps

    def reset(self, meas, vp: float = 0.0, dus: float = 0.0, z: float = 0.0) -> None:
        """Start from a measurement (velocities and bristle state given or 0)."""
        self._x[:] = (meas.xp, vp, meas.p1, meas.p2, meas.us, dus, z)
        self.ps = float(meas.ps)

    def update(self, meas) -> None:
        """Take the next sample's measurement."""
        h, x, p = self.dt, self._x, self.params
        vp = (self.tau_v * x[1] + (meas.xp - x[0])) / (self.tau_v + h)
        dus = (self.tau_us * x[5] + (meas.us - x[4])) / (self.tau_us + h)
        z = 0.0
        if self.z_mode == "estimate":
            r = vp / p.vs
            g = p.Fc + (p.Fs - p.Fc) * math.exp(-r * r)
            rate = abs(vp) * p.sigma0 / g
            # exact step of dz/dt = vp − rate·z for constant vp over the sample
            if rate > 0:
                zs = vp / rate
                z = zs + (x[6] - zs) * math.exp(-rate * h)
            else:
                z = x[6]
        x[:] = (meas.xp, vp, meas.p1, meas.p2, meas.us, dus, z)
        a = h / (self.tau_ps + h)
        self.ps += a * (float(meas.ps) - self.ps)

    def state(self) -> np.ndarray:
        """A copy of the estimated state."""
        x = self._x.copy()
        x[0] = min(max(x[0], 0.0), self.params.L)
        x[2] = max(x[2], 0.0)
        x[3] = max(x[3], 0.0)
        return x
