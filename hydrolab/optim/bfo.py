"""Bacterial foraging optimisation (Passino 2002; docs/model.md §6), batched over the population.

Loop nesting as in Passino's program: elimination-dispersal ``Ned`` > reproduction ``Nre`` >
chemotaxis ``Nc``; every chemotactic step tumbles all bacteria (random unit direction, step
``C``) and swims them (at most ``Ns`` steps while the cost decreases), see
:mod:`hydrolab.optim.chemotaxis`. Reproduction keeps the healthiest half (lowest sum of costs
over the chemotactic lifetime) and splits each into two; elimination-dispersal moves each
bacterium to a random point of the box with probability ``Ped``. The best point ever evaluated is
returned (Passino's program only plots).

Batching and the swarming term. Without the cell-to-cell term the bacteria are independent and
batching changes nothing but the order of random draws. With ``swarming=True`` the term
``Jcc(theta, P)`` couples them; here ``P`` is the snapshot of all positions at the *start* of the
chemotactic step, for the start-of-step cost, the tumble and every swim step alike (a synchronous
update). Passino's sequential code uses that snapshot for the start-of-step cost but, in the
swim, the array slot ``P(:, :, j+1)`` that holds the *new* positions of bacteria ``1..i-1`` and
not-yet-written (zero) entries for ``i+1..S``; that order dependence is not reproduced.

References
----------
.. [1] K. M. Passino, "Biomimicry of bacterial foraging for distributed optimization and
       control", IEEE Control Systems Magazine 22(3), 52-67, 2002.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from hydrolab._checks import check_bool, check_choice, check_int, check_real, check_step
from hydrolab.optim.box import BOUNDARY_RULES, Box
from hydrolab.optim.chemotaxis import chemotactic_step
from hydrolab.optim.run import Run

#: Fraction of the box width used as run length ``C`` when none is given [INFERRED].
DEFAULT_C_FRACTION = 0.01


@dataclass(frozen=True)
class BFOOptions:
    """Options of :func:`run_bfo` (``minimize(..., method="bfo", **options)``).

    Defaults are Passino's (docs/model.md §6) except ``C``.

    Parameters
    ----------
    S : int
        Number of bacteria (50).
    Nc, Ns, Nre : int
        Chemotactic steps per reproduction (100), swim length (4), reproduction steps (4).
    Ned : int, optional
        Elimination-dispersal events (2); ``None`` repeats them until ``max_evals`` is spent
        (2 without a budget).
    Ped : float
        Dispersal probability (0.25).
    C : float or sequence of float, optional
        Run length in box units (scalar, or one per dimension; the same for every bacterium, so
        the copy of ``C(i)`` at reproduction is implicit). ``None``: 1 % of each box width
        [INFERRED; Passino's 0.1 was for a 30-wide box].
    swarming : bool
        Add the cell-to-cell attraction/repulsion ``Jcc`` to the cost the bacteria decide on
        (off by default, as for controller tuning in Passino's ``flag = 2``).
    d_attract, w_attract, h_repellant, w_repellant : float
        Constants of ``Jcc`` (0.1, 0.2, 0.1, 10).
    reevaluate : bool
        Re-evaluate each bacterium at the start of each chemotactic step (Passino's program
        does; costs one batch per step, only useful for noisy costs). Default False.
    boundary : {"clip", "reflect", "random"}
        Bound handling (Passino's program has none). Default ``"clip"``.
    """

    S: int = 50
    Nc: int = 100
    Ns: int = 4
    Nre: int = 4
    Ned: int | None = 2
    Ped: float = 0.25
    C: float | tuple | None = None
    swarming: bool = False
    d_attract: float = 0.1
    w_attract: float = 0.2
    h_repellant: float = 0.1
    w_repellant: float = 10.0
    reevaluate: bool = False
    boundary: str = "clip"

    def __post_init__(self):
        check_foraging(self)
        check_bool("swarming", self.swarming)
        for name in ("d_attract", "w_attract", "h_repellant", "w_repellant"):
            check_real(name, getattr(self, name), low=0.0)
        check_bool("reevaluate", self.reevaluate)
        check_choice("boundary", self.boundary, BOUNDARY_RULES)


def check_foraging(opts) -> None:
    """Check the foraging schedule shared by BFO and BF-PSO options (``S``, ``Nc``, ``Ns``,
    ``Nre``, ``Ned``, ``Ped``, run length ``C``; a sequence ``C`` is stored as a tuple)."""
    check_int("S", opts.S, minimum=2)
    check_int("Nc", opts.Nc, minimum=1)
    check_int("Ns", opts.Ns, minimum=0)
    check_int("Nre", opts.Nre, minimum=1)
    check_int("Ned", opts.Ned, minimum=1, optional=True)
    check_real("Ped", opts.Ped, low=0.0, high=1.0)
    check_step("C", opts.C)
    if opts.C is not None and not np.isscalar(opts.C):
        object.__setattr__(opts, "C", tuple(float(c) for c in opts.C))


def run_length(C, box: Box, fraction: float) -> np.ndarray:
    """Run length per dimension, shape (d,), from the option ``C``."""
    if C is None:
        return fraction * box.width
    c = np.broadcast_to(np.asarray(C, dtype=float), (box.dim,))
    return np.array(c)


def swarming_term(X, P, opts: BFOOptions) -> np.ndarray:
    """Passino's cell-to-cell term ``Jcc(theta, P)`` for each row of ``X`` against ``P``.

    ``Jcc = sum_i [-d_attract exp(-w_attract |theta - theta_i|^2)
    + h_repellant exp(-w_repellant |theta - theta_i|^2)]`` (docs/model.md §6).
    """
    d2 = np.sum((X[:, None, :] - P[None, :, :]) ** 2, axis=2)
    return np.sum(
        -opts.d_attract * np.exp(-opts.w_attract * d2)
        + opts.h_repellant * np.exp(-opts.w_repellant * d2),
        axis=1,
    )


def elimination_count(Ned, max_evals):
    """Number of elimination-dispersal blocks: ``Ned``; for ``Ned=None`` endless (``None``)
    with a budget, else 2."""
    if Ned is None:
        return None if max_evals is not None else 2
    return Ned


def elimination_blocks(n_ed):
    """Block indices ``0, 1, ...`` (endless for ``n_ed=None``)."""
    return itertools.count() if n_ed is None else range(n_ed)


def reproduce(health, arrays):
    """Passino's reproduction: sort by health (ascending), the best ``S // 2`` replace the worst.

    Returns the index map ``new_i -> old_i``; ``arrays`` are permuted in place.
    """
    S = health.size
    Sr = S // 2
    order = np.argsort(health, kind="stable")
    new = order.copy()
    new[S - Sr:] = order[:Sr]
    for a in arrays:
        a[:] = a[new]
    return new


def run_bfo(run: Run, box: Box, opts: BFOOptions, rng: np.random.Generator, x0=None):
    """Passino's bacterial foraging optimisation on ``run``'s cost (see the module docstring);
    an :class:`~hydrolab.optim.run.Engine` (its parameters are documented there).

    References
    ----------
    Passino 2002 (module docstring).
    """
    S, d = opts.S, box.dim
    C = run_length(opts.C, box, DEFAULT_C_FRACTION)
    theta = box.population(rng, S, x0)
    J = np.full(S, np.inf)
    if not opts.reevaluate:
        J[:] = run.evaluate(theta)
    run.begin()
    n_ed = elimination_count(opts.Ned, run.max_evals)
    for ell in elimination_blocks(n_ed):
        for _k in range(opts.Nre):
            health = np.zeros(S)
            J_end = J
            for _j in range(opts.Nc):
                inter = None
                if opts.swarming:
                    snap = theta.copy()
                    def inter(X, P=snap):
                        return swarming_term(X, P, opts)

                delta = (2.0 * (rng.random((S, d)) < 0.5) - 1.0) * rng.random((S, d))
                norm = np.sqrt(np.sum(delta * delta, axis=1, keepdims=True))
                step = C * delta / np.where(norm > 0.0, norm, 1.0)
                J_start, J_end = chemotactic_step(
                    run, box, theta, J, step, opts.Ns, opts.boundary, rng,
                    reevaluate=opts.reevaluate, interaction=inter,
                )
                health += J_start
                run.end_iteration(theta, J)
            health += J_end
            reproduce(health, (theta, J))
        if (n_ed is None or ell < n_ed - 1) and opts.Ped > 0.0:
            disp = np.flatnonzero(rng.random(S) < opts.Ped)
            if disp.size:
                theta[disp] = box.uniform(rng, disp.size)
                J[disp] = np.inf
                if not opts.reevaluate:
                    J[disp] = run.evaluate(theta[disp], disp)
