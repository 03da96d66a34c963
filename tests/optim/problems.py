"""Test problems with known answers for the optimiser tests (batch form)."""

from __future__ import annotations

import numpy as np

SHIFT = np.array([3.0, -2.0])


def shifted_sphere(X):
    """2-D sphere with its minimum 0 at (3, -2); box [-10, 10]^2 (docs/model.md §7.4 check)."""
    return np.sum((X - SHIFT) ** 2, axis=1)


def rosenbrock(X):
    """2-D Rosenbrock, minimum 0 at (1, 1); box [-2, 2]^2 (docs/model.md §7.4 check)."""
    return 100.0 * (X[:, 1] - X[:, 0] ** 2) ** 2 + (1.0 - X[:, 0]) ** 2


SPHERE_BOX = [(-10.0, 10.0)] * 2
ROSEN_BOX = [(-2.0, 2.0)] * 2


class Counting:
    """Wraps a batch cost; records every batch (to check budgets, batching and bounds)."""

    def __init__(self, f=shifted_sphere):
        self.f = f
        self.batches: list[np.ndarray] = []

    @property
    def n(self):
        return sum(len(b) for b in self.batches)

    def __call__(self, X):
        self.batches.append(np.array(X, copy=True))
        return self.f(X)
