"""Particle swarm optimisation: inertia weight (constant or linearly decreasing) or Clerc
constriction, velocity clamp scaled to the box, bound handling (docs/model.md §5).

References
----------
.. [1] J. Kennedy, R. Eberhart, "Particle swarm optimization", Proc. IEEE ICNN, 1995.
.. [2] Y. Shi, R. Eberhart, "A modified particle swarm optimizer", Proc. IEEE CEC, 1998.
.. [3] M. Clerc, J. Kennedy, "The particle swarm - explosion, stability, and convergence in a
       multidimensional complex space", IEEE Trans. Evol. Comput. 6(1), 58-73, 2002.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydrolab._checks import check_bool, check_choice, check_int, check_real
from hydrolab.errors import ParameterError
from hydrolab.optim.box import BOUNDARY_RULES, Box
from hydrolab.optim.run import Run

#: Iterations when neither ``n_iter`` nor ``max_evals`` is given.
DEFAULT_N_ITER = 100


@dataclass(frozen=True)
class PSOOptions:
    """Options of :func:`run_pso` (``minimize(..., method="pso", **options)``).

    Parameters
    ----------
    n_particles : int
        Swarm size ``n`` (one cost batch per iteration). Default 40 [INFERRED].
    n_iter : int, optional
        Velocity updates after the initial swarm. ``None``: as many as ``max_evals`` allows
        (``ceil(max_evals / n) - 1``), or 100 without a budget.
    w : float
        Inertia weight, or its starting value when ``w_end`` is set. Default 0.9 [2]_.
    w_end : float, optional
        Final inertia of the linear decrease from ``w`` over ``n_iter`` iterations; ``None``
        keeps ``w`` constant. Default 0.4 (Shi-Eberhart 0.9 -> 0.4, docs/model.md §5 [INFERRED]).
    c1, c2 : float
        Cognitive and social acceleration. Default 2.0 each (docs/model.md §5 [INFERRED]).
    constriction : bool
        Clerc-Kennedy constriction [3]_: ``v <- chi (v + c1 r1 (p - x) + c2 r2 (g - x))`` with
        ``chi = 2 / |2 - phi - sqrt(phi^2 - 4 phi)|``, ``phi = c1 + c2 > 4`` (e.g. 2.05 each);
        ``w``/``w_end`` are then not used.
    vmax : float, optional
        Velocity clamp as a fraction of the box width per dimension (``|v_d| <= vmax (ub_d -
        lb_d)``); ``None`` for no clamp. Default 0.2 [INFERRED].
    v0 : float
        Initial velocities ``U(-v0, v0) (ub - lb)``. Default 0.1 ("small random", docs/model.md §5).
    boundary : {"clip", "reflect", "random"}
        Bound handling (see :meth:`hydrolab.optim.box.Box.enforce`). Default ``"clip"``.
    """

    n_particles: int = 40
    n_iter: int | None = None
    w: float = 0.9
    w_end: float | None = 0.4
    c1: float = 2.0
    c2: float = 2.0
    constriction: bool = False
    vmax: float | None = 0.2
    v0: float = 0.1
    boundary: str = "clip"

    def __post_init__(self):
        check_int("n_particles", self.n_particles, minimum=1)
        check_int("n_iter", self.n_iter, minimum=0, optional=True)
        check_real("w", self.w, low=0.0)
        check_real("w_end", self.w_end, low=0.0, optional=True)
        check_real("c1", self.c1, low=0.0)
        check_real("c2", self.c2, low=0.0)
        check_bool("constriction", self.constriction)
        if self.constriction and self.c1 + self.c2 <= 4.0:
            raise ParameterError(
                f"constriction needs c1 + c2 > 4, got c1 + c2 = {self.c1 + self.c2} "
                "(Clerc-Kennedy use 2.05 each)"
            )
        check_real("vmax", self.vmax, low=0.0, low_open=True, optional=True)
        check_real("v0", self.v0, low=0.0)
        check_choice("boundary", self.boundary, BOUNDARY_RULES)

    @property
    def chi(self) -> float:
        """Constriction coefficient (1 when ``constriction`` is off)."""
        if not self.constriction:
            return 1.0
        phi = self.c1 + self.c2
        return 2.0 / abs(2.0 - phi - math.sqrt(phi * phi - 4.0 * phi))


def pso_iterations(opts: PSOOptions, max_evals) -> int:
    """Number of velocity updates the run is planned for (the inertia schedule's horizon)."""
    if opts.n_iter is not None:
        return opts.n_iter
    if max_evals is None:
        return DEFAULT_N_ITER
    return max(0, math.ceil(max_evals / opts.n_particles) - 1)


def run_pso(run: Run, box: Box, opts: PSOOptions, rng: np.random.Generator, x0=None):
    """Global-best PSO on ``run``'s cost (docs/model.md §5); one cost batch per iteration.

    ``V <- w V + c1 R1 o (P_local - X) + c2 R2 o (P_global - X)``, ``X <- X + V``, with ``R1``,
    ``R2`` ~ U(0, 1) redrawn element-wise every iteration; personal and global bests are
    updated after each batch. An :class:`~hydrolab.optim.run.Engine` (its parameters are
    documented there).

    References
    ----------
    Kennedy & Eberhart 1995; Shi & Eberhart 1998; Clerc & Kennedy 2002 (module docstring).
    """
    n, d = opts.n_particles, box.dim
    T = pso_iterations(opts, run.max_evals)
    X = box.population(rng, n, x0)
    V = (2.0 * rng.random((n, d)) - 1.0) * opts.v0 * box.width
    vmax = None if opts.vmax is None else opts.vmax * box.width
    J = run.evaluate(X)
    P, PJ = X.copy(), J.copy()
    run.begin()
    chi = opts.chi
    for t in range(T):
        if opts.constriction:
            w = 1.0
        elif opts.w_end is None or T <= 1:
            w = opts.w
        else:
            w = opts.w + (opts.w_end - opts.w) * t / (T - 1)
        g = P[np.argmin(PJ)]
        r1 = rng.random((n, d))
        r2 = rng.random((n, d))
        V = chi * (w * V + opts.c1 * r1 * (P - X) + opts.c2 * r2 * (g - X))
        if vmax is not None:
            np.clip(V, -vmax, vmax, out=V)
        X = X + V
        box.enforce(X, V, opts.boundary, rng)
        J = run.evaluate(X)
        better = J < PJ
        P[better] = X[better]
        PJ[better] = J[better]
        run.end_iteration(X, J)
