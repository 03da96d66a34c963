"""Helpers of the interrupt-and-resume tests (test_checkpoint, test_damaged_checkpoint,
test_imh): an interruption inside a run and the bit-for-bit comparison of two runs."""

from __future__ import annotations

import numpy as np

#: The arrays of an MCMCResult that a resumed run must reproduce bit for bit.
RUN_ARRAYS = ("draws", "lp", "dr_stage", "evals", "sigma2", "ss", "n_accept", "n_evals",
              "proposal_cov")


def same_run(a, b, names=RUN_ARRAYS):
    """Assert that two MCMC results hold the same ``names`` arrays, bit for bit."""
    for name in names:
        assert np.array_equal(getattr(a, name), getattr(b, name)), name


class CrashAfter:
    """A target that raises ``KeyboardInterrupt`` after ``n`` calls (an interruption inside a
    block); with ``batch``, a row-by-row batch function of ``target``."""

    def __init__(self, target, n, *, batch=False):
        self.target, self.n, self.batch, self.calls = target, n, batch, 0

    def __call__(self, x):
        self.calls += 1
        if self.calls > self.n:
            raise KeyboardInterrupt
        if self.batch:
            return np.array([self.target(t) for t in x])
        return self.target(x)
