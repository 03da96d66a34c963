"""Safety limits of a closed-loop window: the gate of the intelligent switch (docs/model.md §8.2
step 3).

A predicted (or logged) run is *unsafe* when the state diverges numerically, the valve command
is saturated for more than a share ``sat_share_max`` of the window, a chamber pressure leaves
``[p_min, p_max_factor·ps]`` (below 0 Pa absolute is cavitation, outside the model's validity;
above supply pressure means the motion is being braked hydraulically), or the piston comes
closer than ``stroke_margin`` to an end stop. docs/model.md §8.2 gives the limits "[0, ps]" and "[0,
L]"
and 20 % saturation; the 5 % pressure tolerance and the 2 cm stroke margin are INFERRED.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np

from hydrolab.control import loop
from hydrolab.errors import ParameterError


@dataclass(frozen=True)
class SafetyLimits:
    """Limits a candidate's predicted window must respect.

    Parameters
    ----------
    sat_share_max : float
        Largest admissible share of samples with ``|v| ≥ u_max`` (default 0.2, docs/model.md §8.2).
    stroke_margin : float
        Closest admissible distance to either end stop (m; default 0.02).
    p_min : float
        Lowest admissible chamber pressure (Pa absolute; default 0).
    p_max_factor : float
        Highest admissible chamber pressure as a multiple of the supply pressure (default 1.05).
    """

    sat_share_max: float = 0.2
    stroke_margin: float = 0.02
    p_min: float = 0.0
    p_max_factor: float = 1.05

    def __post_init__(self):
        for name in ("sat_share_max", "stroke_margin", "p_min", "p_max_factor"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(v):
                raise ParameterError(f"SafetyLimits.{name} must be a finite number, got {v!r}")
            object.__setattr__(self, name, float(v))
        if not 0 <= self.sat_share_max <= 1:
            raise ParameterError("SafetyLimits.sat_share_max must lie in [0, 1]")
        if not 0 <= self.stroke_margin < 0.5:
            raise ParameterError("SafetyLimits.stroke_margin must lie in [0, 0.5) m")
        if self.p_max_factor <= 0:
            raise ParameterError("SafetyLimits.p_max_factor must be > 0")

    def violations(self, met, ps: float, L: float, *, recovery: bool = False) -> list[str]:
        """Reasons (text) why one run's metrics ``met`` (NMET,) break the limits; empty if
        none. ``recovery`` checks the recovery phase instead of the window."""
        out = []
        if recovery:
            st, sat, x0, x1, p0, p1 = (met[loop.M_RSTATUS], met[loop.M_RSAT], met[loop.M_RXMIN],
                                       met[loop.M_RXMAX], met[loop.M_RPMIN], met[loop.M_RPMAX])
        else:
            st, sat, x0, x1, p0, p1 = (met[loop.M_STATUS], met[loop.M_SAT], met[loop.M_XMIN],
                                       met[loop.M_XMAX], met[loop.M_PMIN], met[loop.M_PMAX])
        if st != 0:
            return ["the simulation diverged numerically"]
        if sat > self.sat_share_max:
            out.append(f"valve saturated {100 * sat:.0f} % of the time "
                       f"(limit {100 * self.sat_share_max:.0f} %)")
        if x0 < self.stroke_margin or x1 > L - self.stroke_margin:
            out.append(f"piston within {self.stroke_margin:g} m of an end stop "
                       f"(xp in [{x0:.4g}, {x1:.4g}] m)")
        if p0 < self.p_min:
            out.append(f"chamber pressure {p0 / 1e6:.3g} MPa below {self.p_min / 1e6:g} MPa")
        if p1 > self.p_max_factor * ps:
            out.append(f"chamber pressure {p1 / 1e6:.3g} MPa above "
                       f"{self.p_max_factor:g}·ps = {self.p_max_factor * ps / 1e6:.3g} MPa")
        return out

    def feasible(self, met, ps: float, L: float) -> np.ndarray:
        """Vectorised window check over metrics of any leading shape (..., NMET)."""
        met = np.asarray(met)
        return ((met[..., loop.M_STATUS] == 0)
                & (met[..., loop.M_SAT] <= self.sat_share_max)
                & (met[..., loop.M_XMIN] >= self.stroke_margin)
                & (met[..., loop.M_XMAX] <= L - self.stroke_margin)
                & (met[..., loop.M_PMIN] >= self.p_min)
                & (met[..., loop.M_PMAX] <= self.p_max_factor * ps))

    def violation(self, met, ps: float, L: float) -> np.ndarray:
        """Size of the window's limit violation, 0 where feasible (vectorised, (..., NMET)).

        The sum of the saturation-share excess, the stroke-margin intrusion over the margin,
        and the pressure excursions over ``ps``; a numerically failed run counts 10. Used to
        steer an optimizer back into the feasible set (SwarmEvaluator's penalty).
        """
        met = np.asarray(met)
        m = max(self.stroke_margin, 1e-3)
        v = (np.maximum(met[..., loop.M_SAT] - self.sat_share_max, 0.0)
             + np.maximum(self.stroke_margin - met[..., loop.M_XMIN], 0.0) / m
             + np.maximum(met[..., loop.M_XMAX] - (L - self.stroke_margin), 0.0) / m
             + np.maximum(self.p_min - met[..., loop.M_PMIN], 0.0) / ps
             + np.maximum(met[..., loop.M_PMAX] - self.p_max_factor * ps, 0.0) / ps)
        return np.where(met[..., loop.M_STATUS] != 0, 10.0, v)

    def to_dict(self) -> dict:
        return {"sat_share_max": self.sat_share_max, "stroke_margin": self.stroke_margin,
                "p_min": self.p_min, "p_max_factor": self.p_max_factor}
