"""A compiled bound check: the one per-iteration vector test the sampler loop cannot batch."""

from __future__ import annotations

import numba


@numba.njit(cache=True, nogil=True)
def inside(y, lower, upper):
    """True if ``lower[i] <= y[i] <= upper[i]`` for every ``i`` (NaN is outside)."""
    for i in range(y.shape[0]):
        v = y[i]
        if not (v >= lower[i] and v <= upper[i]):
            return False
    return True
