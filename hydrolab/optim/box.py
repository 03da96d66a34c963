"""The search box: validation of scipy-style bounds and the bound-handling rules.

Every engine keeps its positions inside the box; a candidate is never evaluated outside it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolab.errors import ParameterError

#: Bound-handling rules understood by :meth:`Box.enforce`.
BOUNDARY_RULES = ("clip", "reflect", "random")


@dataclass(frozen=True, eq=False)
class Box:
    """An axis-aligned search box ``low <= x <= high``.

    Parameters
    ----------
    low, high : ndarray, shape (d,)
        Finite lower and upper bounds with ``low < high`` element-wise (read-only arrays).
    """

    low: np.ndarray
    high: np.ndarray

    @property
    def dim(self) -> int:
        """Number of decision variables ``d``."""
        return self.low.size

    @property
    def width(self) -> np.ndarray:
        """Box edge lengths ``high - low``, shape (d,)."""
        return self.high - self.low

    def uniform(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Draw ``n`` points uniformly in the box, shape (n, d)."""
        return self.low + rng.random((n, self.dim)) * self.width

    def population(self, rng: np.random.Generator, n: int, x0=None) -> np.ndarray:
        """The initial population of an engine: ``n`` uniform points (:meth:`uniform`, so the
        stream is consumed the same way with or without ``x0``), the first ``len(x0)`` of
        them replaced by the given points ``x0`` (shape (m, d))."""
        X = self.uniform(rng, n)
        if x0 is not None:
            X[: len(x0)] = x0
        return X

    def contains(self, X: np.ndarray) -> np.ndarray:
        """Boolean mask of the rows of ``X`` that lie inside the closed box."""
        return np.all((X >= self.low) & (X <= self.high), axis=-1)

    def enforce(self, X, V=None, rule="clip", rng=None):
        """Bring positions back into the box (in place) and adjust their velocities.

        Parameters
        ----------
        X : ndarray, shape (n, d)
            Positions, modified in place.
        V : ndarray, shape (n, d), optional
            Velocities, modified in place: ``"clip"`` zeroes the violating component (absorbing
            wall), ``"reflect"`` reverses it, ``"random"`` zeroes it.
        rule : {"clip", "reflect", "random"}
            ``"clip"`` puts a violating coordinate on the bound; ``"reflect"`` mirrors it at the
            bound (folded back into the box if it overshoots by more than a width); ``"random"``
            re-inserts it inside the violated bound by a random 0-30 % of the box width (the rule
            of the derived Mansour/Korani PSO script, docs/model.md §5 step 4).
        rng : numpy.random.Generator
            Needed by ``"random"``.

        Returns
        -------
        ndarray
            ``X`` (the same array).
        """
        lo_bad = X < self.low
        hi_bad = X > self.high
        bad = lo_bad | hi_bad
        if not bad.any():
            return X
        if rule == "clip":
            np.clip(X, self.low, self.high, out=X)
        elif rule == "reflect":
            w = np.broadcast_to(self.width, X.shape)
            y = np.mod(X - self.low, 2.0 * w)
            y = np.where(y > w, 2.0 * w - y, y)
            X[bad] = (self.low + y)[bad]
            np.clip(X, self.low, self.high, out=X)
        elif rule == "random":
            margin = rng.random(X.shape) * 0.3 * self.width
            X[:] = np.where(lo_bad, self.low + margin, X)
            X[:] = np.where(hi_bad, self.high - margin, X)
        else:  # validated by the option classes; kept as a guard for direct callers
            raise ParameterError(f"boundary must be one of {BOUNDARY_RULES}, got {rule!r}")
        if V is not None:
            if rule == "reflect":
                V[bad] = -V[bad]
            else:
                V[bad] = 0.0
        return X


def as_box(bounds) -> Box:
    """Validate scipy-style ``bounds`` and return a :class:`Box`.

    Parameters
    ----------
    bounds : sequence of (low, high) pairs, or an array of shape (d, 2)
        One finite pair per decision variable with ``low < high``.

    Returns
    -------
    Box

    Raises
    ------
    ParameterError
        If ``bounds`` is empty, not of shape (d, 2), non-finite or has ``low >= high``.
    """
    if isinstance(bounds, Box):
        return bounds
    try:
        arr = np.array(bounds, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(
            f"bounds must be a sequence of (low, high) number pairs, got {bounds!r}"
        ) from exc
    if arr.ndim != 2 or arr.shape[1] != 2 or arr.shape[0] == 0:
        raise ParameterError(
            "bounds must be a non-empty sequence of (low, high) pairs, one per variable; "
            f"got an array of shape {arr.shape}"
        )
    if not np.all(np.isfinite(arr)):
        i = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise ParameterError(f"bounds[{i}] = {tuple(arr[i])} must be finite")
    bad = np.flatnonzero(arr[:, 0] >= arr[:, 1])
    if bad.size:
        i = int(bad[0])
        raise ParameterError(f"bounds[{i}] = {tuple(arr[i])}: low must be < high")
    low = arr[:, 0].copy()
    high = arr[:, 1].copy()
    low.flags.writeable = False
    high.flags.writeable = False
    return Box(low, high)
