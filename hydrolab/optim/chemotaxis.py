"""One chemotactic step (tumble, then swim) of a whole population of bacteria, batched.

Shared by BFO (random unit tumble directions) and BF-PSO (PSO velocity as the direction).

Passino's loop (docs/model.md §6, step 1) runs bacterium after bacterium; here every bacterium
tumbles in
one cost batch, then every bacterium still swimming takes its next swim step in one batch, and so
on for at most ``Ns`` swim batches. For bacteria that do not interact the maths is unchanged:
each bacterium's path depends only on its own costs and its own direction, so the same direction
gives the same path (only the order of random draws and cost calls differs). The semantics kept
from Passino: the tumble is always taken, the swim goes on while the cost keeps decreasing
(``J < Jlast``), and the step that fails the test is kept too (the bacterium stays where its last
evaluation was). A step that the bound handling cancels (the bacterium sits on the wall and steps
outward) is not evaluated: that bacterium stops swimming and no evaluation is spent on a point
already known.

References
----------
.. [1] K. M. Passino, "Biomimicry of bacterial foraging for distributed optimization and
       control", IEEE Control Systems Magazine 22(3), 52-67, 2002.
"""

from __future__ import annotations

import numpy as np

from hydrolab.optim.box import Box
from hydrolab.optim.run import Run


def chemotactic_step(run: Run, box: Box, theta, J_raw, step, Ns, boundary, rng, *,
                     reevaluate=False, interaction=None, on_eval=None):
    """Tumble and swim every bacterium once.

    Parameters
    ----------
    run : Run
        Evaluation bookkeeping.
    box : Box
        Search box.
    theta : ndarray, shape (S, d)
        Positions, updated in place.
    J_raw : ndarray, shape (S,)
        Cost at the current positions, updated in place (ignored on entry if ``reevaluate``).
    step : ndarray, shape (S, d)
        Tumble/swim step of each bacterium (``C(i) Delta(i) / |Delta(i)|`` for BFO).
    Ns : int
        Maximum number of swim steps.
    boundary : str
        Bound-handling rule.
    rng : numpy.random.Generator
        Used by the ``"random"`` bound rule.
    reevaluate : bool
        Evaluate the current positions first (Passino's and Korani's ``J(i, j)`` at the start of
        every chemotactic step; one extra batch, useful for noisy costs).
    interaction : callable, optional
        ``interaction(X) -> (m,)`` added to the cost for the bacteria's decisions (Passino's
        cell-to-cell term ``Jcc``), not to the recorded cost.
    on_eval : callable, optional
        ``on_eval(idx, X, J)`` after each batch (BF-PSO updates personal bests there).

    Returns
    -------
    J_start, J_end : ndarray, shape (S,)
        Decision cost (cost plus interaction) at the start and at the end of the step.
    """
    S = theta.shape[0]
    idx = np.arange(S)

    def inter(X):
        return 0.0 if interaction is None else interaction(X)

    if reevaluate:
        J_raw[:] = run.evaluate(theta, idx)
        if on_eval is not None:
            on_eval(idx, theta, J_raw)
    J_last = J_raw + inter(theta)
    J_start = J_last.copy()
    J_dec = J_last.copy()

    new = theta + step
    box.enforce(new, None, boundary, rng)
    moved = np.any(new != theta, axis=1)
    active = idx[moved]
    while True:
        if active.size == 0:
            break
        Xa = new[active]
        Ja = run.evaluate(Xa, active)
        if on_eval is not None:
            on_eval(active, Xa, Ja)
        theta[active] = Xa
        J_raw[active] = Ja
        J_dec[active] = Ja + inter(Xa)
        if Ns == 0:
            break
        # swim test for the bacteria that just moved
        keep = J_dec[active] < J_last[active]
        active = active[keep]
        if active.size == 0:
            break
        J_last[active] = J_dec[active]
        Ns -= 1
        new = theta.copy()
        new[active] = theta[active] + step[active]
        box.enforce(new, None, boundary, rng)
        moved = np.any(new[active] != theta[active], axis=1)
        active = active[moved]
    return J_start, J_dec
