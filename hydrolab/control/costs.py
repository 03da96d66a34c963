"""Cost functions of the tuning and of the switch (docs/model.md §4.1, §4.3).

The thesis criterion is the integral of squared error, Eq. 12, ``J = ∫_0^T e(t)² dt``,
discretised ``J = Ts Σ_k e_k²`` (over a moving window for the switch). IAE and ITAE are the
usual alternatives; the overshoot term is that of the BF-PSO script's ``tracklsq`` (docs/model.md
§0.2, source S2: ``F = β ISE + α overshoot``, α = β = 10 there); the saturation penalty
``λ Ts Σ max(0, |v_k| − u_max)²`` (docs/model.md §4.3) steers the optimizer away from gain sets that
live in saturation. The compiled kernels compute the same sums
(:mod:`hydrolab.control.loop`); the functions here are the plain-numpy versions used on logged
(real) data and as the reference in the tests.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolab._checks import check_real
from hydrolab.control import loop
from hydrolab.errors import ParameterError

CRITERIA = ("ise", "iae", "itae")


def ise(e, dt: float) -> float:
    """Integral of squared error, Eq. 12: ``dt Σ e_k²`` (m² s)."""
    e = np.asarray(e, dtype=float)
    return float(dt * np.sum(e * e))


def iae(e, dt: float) -> float:
    """Integral of absolute error ``dt Σ |e_k|`` (m s)."""
    return float(dt * np.sum(np.abs(np.asarray(e, dtype=float))))


def itae(e, dt: float, t0: float = 0.0) -> float:
    """Integral of time-weighted absolute error ``dt Σ (t0 + k dt) |e_k|`` (m s²)."""
    e = np.abs(np.asarray(e, dtype=float))
    return float(dt * np.sum((t0 + dt * np.arange(e.size)) * e))


def windowed_ise(e, dt: float, n_window: int) -> np.ndarray:
    """Moving-window ISE ``J_w(k) = dt Σ_{j=k−N+1..k} e_j²`` (shorter at the start)."""
    e2 = np.asarray(e, dtype=float) ** 2
    c = np.concatenate([[0.0], np.cumsum(e2)])
    k = np.arange(1, e2.size + 1)
    return dt * (c[k] - c[np.maximum(k - int(n_window), 0)])


def overshoot(y, r_final: float, direction: float) -> float:
    """Largest excursion of ``y`` beyond ``r_final`` in the step direction (m; ≥ 0).

    For a unit step this is the script's ``max(y) − 1`` (clipped at 0).
    """
    y = np.asarray(y, dtype=float)
    return float(max(0.0, np.max(np.sign(direction) * (y - r_final)))) if direction else 0.0


def saturation_penalty(v, u_max: float, dt: float) -> float:
    """``dt Σ max(0, |v_k| − u_max)²`` of the raw (unsaturated) commands (V² s)."""
    exc = np.maximum(np.abs(np.asarray(v, dtype=float)) - u_max, 0.0)
    return float(dt * np.sum(exc * exc))


def saturation_share(v, u_max: float) -> float:
    """Fraction of samples with the valve command at or beyond its limit."""
    v = np.asarray(v, dtype=float)
    return float(np.mean(np.abs(v) >= u_max)) if v.size else 0.0


@dataclass(frozen=True)
class CostSettings:
    """The cost ``J = β·C + α·overshoot + λ·saturation penalty`` of a closed-loop window.

    Parameters
    ----------
    criterion : {"ise", "iae", "itae"}
        The error integral ``C``; default ISE (Eq. 12, the thesis choice).
    weight : float
        β (default 1).
    overshoot_weight : float
        α (default 0; the script's value is 10, with β = 10).
    saturation_weight : float
        λ (default 0).

    Raises
    ------
    ParameterError
        Unknown criterion or a negative/non-finite weight.
    """

    criterion: str = "ise"
    weight: float = 1.0
    overshoot_weight: float = 0.0
    saturation_weight: float = 0.0

    def __post_init__(self):
        if self.criterion not in CRITERIA:
            raise ParameterError(f"criterion must be one of {', '.join(CRITERIA)}, "
                                 f"got {self.criterion!r}")
        for name in ("weight", "overshoot_weight", "saturation_weight"):
            object.__setattr__(self, name, check_real(name, getattr(self, name), low=0))

    @classmethod
    def script(cls) -> CostSettings:
        """The BF-PSO script's ``tracklsq`` cost: ``10·ISE + 10·overshoot`` (docs/model.md §0.2,
        S2)."""
        return cls("ise", 10.0, 10.0, 0.0)

    def pack(self, ref, n: int, t0: float = 0.0) -> np.ndarray:
        """Weight array of the kernels for a window of ``n`` samples of ``ref``.

        The overshoot direction is the sign of ``ref[n−1] − ref[0]`` (0 for a constant
        reference); the ITAE time origin is ``t0``.
        """
        ref = np.asarray(ref, dtype=float)
        criteria = {c: (self.weight if c == self.criterion else 0.0) for c in CRITERIA}
        return loop.W.pack(**criteria, overshoot=self.overshoot_weight,
                           saturation=self.saturation_weight,
                           os_direction=float(np.sign(ref[n - 1] - ref[0])),
                           r_final=float(ref[n - 1]), t0=float(t0))

    def evaluate(self, e, y, v, dt: float, u_max: float = 10.0, r=None, t0: float = 0.0) -> float:
        """The cost of logged signals (numpy): error ``e``, output ``y``, raw command ``v``,
        reference ``r`` (for the overshoot)."""
        c = {"ise": ise(e, dt), "iae": iae(e, dt), "itae": itae(e, dt, t0)}[self.criterion]
        j = self.weight * c + self.saturation_weight * saturation_penalty(v, u_max, dt)
        if self.overshoot_weight and r is not None:
            r = np.asarray(r, dtype=float)
            j += self.overshoot_weight * overshoot(y, r[-1], r[-1] - r[0])
        return float(j)

    def to_dict(self) -> dict:
        return {"criterion": self.criterion, "weight": self.weight,
                "overshoot_weight": self.overshoot_weight,
                "saturation_weight": self.saturation_weight}
