"""Model options: choices the thesis leaves open, each documented with its source
(docs/model-options.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydrolab.errors import ParameterError

LEAKAGE_MODELS = ("printed", "four-edge")
P2_SIGNS = ("physical", "printed")
#: Default laminar band of the orifice law (Pa): Eq. 6 as printed outside ±1 kPa.
DP_LAM_PRINTED = 1.0e3
#: The wide laminar band of hydrolab before issue 10 (Pa), kept to reproduce old results.
DP_LAM_WIDE = 5.0e4


@dataclass(frozen=True)
class ModelOptions:
    """Options of the plant model that are not physical parameters.

    Parameters
    ----------
    leakage : {"printed", "four-edge"}
        ``"printed"`` (default) is Eqs. 7-8 as printed: internal leakage ``Li`` and external
        leakages ``l1``, ``l2``. ``"four-edge"`` adds the reconstructed laminar edge leakages
        ``li * f(us, usi) * Δpi`` of SPEC §2.3 on the four valve edges (P→A, A→T, P→B, B→T)
        with ``l1..l4`` and ``us1..us4`` and replaces Eq. 8. [INFERRED]
    leak_width : float
        Width ``Uw`` (V) of the clipped linear ramp ``f = max(0, 1 - |us - usi|/Uw)`` of the
        four-edge model. Default 10 V. [INFERRED]
    dp_lam : float
        Width (Pa) of the laminar band of the orifice law. Eq. 6's ``sign(Δp)·sqrt|Δp|`` is
        evaluated as ``Δp / (Δp² + dp_lam²)^(1/4)``: smooth (C∞) at Δp = 0, laminar (linear in
        Δp, slope ``1/sqrt(dp_lam)``) for |Δp| << dp_lam, and within ``(dp_lam/Δp)²/4``
        relative of the printed law above it. The default, :data:`DP_LAM_PRINTED` = 1 kPa,
        follows the printed law to 4e-5 relative at 80 kPa (a chamber near tank pressure)
        and to 1e-6 at 0.5 MPa; the band only keeps the right-hand side smooth at a balanced
        edge, where the printed law's slope is infinite. :data:`DP_LAM_WIDE` = 50 kPa, the
        default before issue 10, is 8 % below the printed flow at 80 kPa: measured against an
        independent implementation of the printed equations it moved a 6 s replay by ~10 µm
        and biased identified friction (Fc, kv) by 3-6 %; keep it only to reproduce old
        results. A narrower band makes a nearly balanced edge stiffer (slope bound
        ``1/sqrt(4|Δp| + dp_lam)``); the integrator's sub-step rule accounts for it. The
        smoothing itself is [INFERRED]; the law it approximates is Eq. 6 as printed.
    p2_sign : {"physical", "printed"}
        Sign of the ``A2·vp`` term in Eq. 9 for chamber 2. ``"physical"`` (+A2·vp, default:
        with V2 = A2(L - xp) + v02 a positive velocity compresses chamber 2); ``"printed"``
        (-A2·vp) only for regression against old results (SPEC §2.2 item 7, Q4).
    """

    leakage: str = "printed"
    leak_width: float = 10.0
    dp_lam: float = DP_LAM_PRINTED
    p2_sign: str = "physical"

    def __post_init__(self):
        if self.leakage not in LEAKAGE_MODELS:
            raise ParameterError(f"leakage must be one of {LEAKAGE_MODELS}, got {self.leakage!r}")
        if self.p2_sign not in P2_SIGNS:
            raise ParameterError(f"p2_sign must be one of {P2_SIGNS}, got {self.p2_sign!r}")
        for name in ("leak_width", "dp_lam"):
            v = getattr(self, name)
            bad = isinstance(v, bool) or not isinstance(v, (int, float))
            if bad or not math.isfinite(v) or v <= 0:
                raise ParameterError(f"{name} must be a positive finite number, got {v!r}")

    def to_array(self) -> np.ndarray:
        """Pack for the numba kernels: [four_edge, leak_width, dp_lam, p2_sign]."""
        return np.array(
            [
                1.0 if self.leakage == "four-edge" else 0.0,
                float(self.leak_width),
                float(self.dp_lam),
                1.0 if self.p2_sign == "physical" else -1.0,
            ]
        )
