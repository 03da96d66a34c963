"""Random-number generators: one way in, never the global state (DESIGN.md habit 5)."""

from __future__ import annotations

import numpy as np


def as_generator(seed=None) -> np.random.Generator:
    """Return a :class:`numpy.random.Generator` for ``seed``.

    Parameters
    ----------
    seed : None, int, numpy.random.SeedSequence or numpy.random.Generator
        ``None`` draws fresh entropy; an int or SeedSequence seeds a new PCG64 generator; a
        Generator is returned unchanged (so a caller can continue one stream).

    Returns
    -------
    numpy.random.Generator

    Raises
    ------
    TypeError
        If ``seed`` is of another type.
    ValueError
        If ``seed`` is a negative integer.

    Notes
    -----
    Layer 1 of DESIGN.md imports nothing of hydrolab, so plain builtins are raised here.
    """
    if isinstance(seed, np.random.Generator):
        return seed
    if seed is None or isinstance(seed, np.random.SeedSequence):
        return np.random.default_rng(seed)
    if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
        if seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        return np.random.default_rng(int(seed))
    raise TypeError(
        "seed must be None, a non-negative int, a SeedSequence or a Generator, "
        f"got {type(seed).__name__}"
    )
