"""Bacterial foraging oriented by particle swarm optimisation (BF-PSO; Korani et al. 2008).

The clean specification of docs/model.md §7.4 is the default; :meth:`BFPSOOptions.script` gives the
script-faithful variant of Korani/Mansour's MATLAB program (docs/model.md §7.1-7.2) without its
defects
(§7.3: dispersal into the init box, global best over the whole run, bound clipping, velocity and
direction permuted with their bacteria at reproduction).

Each chemotactic step: every bacterium tumbles by ``C Delta_i`` (``Delta_i`` the PSO velocity;
unit length if ``normalize_delta``) and swims along it while the cost decreases (batched as in
:mod:`hydrolab.optim.chemotaxis`); personal bests ``pbest_i`` and the global best are updated on
every evaluation; then, for all bacteria at once,
``v_i <- w v_i + c1 r1 o (pbest_i - theta_i) + c2 r2 o (gbest - theta_i)``, ``Delta_i <- v_i``.
After ``Nc`` steps: reproduction on health (sum of costs over the block; the best half split,
carrying position, velocity, direction and personal best). After ``Nre`` reproductions:
elimination-dispersal with probability ``Ped`` to a uniform point of the box (fresh velocity,
direction and personal best; the global best is kept).

References
----------
.. [1] W. M. Korani, H. T. Dorrah, H. M. Emara, "Bacterial foraging oriented by particle swarm
       optimization strategy for PID tuning", Proc. GECCO 2008 (and the MATLAB script of W.
       Mansour/Korani, docs/model.md §0.2, source S1).
.. [2] K. M. Passino, "Biomimicry of bacterial foraging for distributed optimization and
       control", IEEE Control Systems Magazine 22(3), 52-67, 2002.
.. [3] J. Kennedy, R. Eberhart, "Particle swarm optimization", Proc. IEEE ICNN, 1995.
.. [4] Y. Shi, R. Eberhart, "A modified particle swarm optimizer", Proc. IEEE CEC, 1998.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from hydrolab._checks import check_bool, check_choice, check_real
from hydrolab.errors import ParameterError
from hydrolab.optim.bfo import (
    check_foraging,
    elimination_blocks,
    elimination_count,
    reproduce,
    run_length,
)
from hydrolab.optim.box import BOUNDARY_RULES, Box
from hydrolab.optim.chemotaxis import chemotactic_step
from hydrolab.optim.run import Run

#: Scale of the initial velocity and direction in box widths when ``scale_to_box``
#: (docs/model.md §7.4: ``0.3 N(0, I) (ub - lb) / 50``).
BOX_SCALE = 1.0 / 50.0


@dataclass(frozen=True)
class BFPSOOptions:
    """Options of :func:`run_bfpso` (``minimize(..., method="bfpso", **options)``).

    The defaults are INFERRED (docs/model.md §7.4 leaves them open): S1's values (``S=10, Nc=10,
    Ns=4,
    Ped=0.25, w=0.9, c1=1.2, c2=0.5``) suit its 2-D PID problem but, in 10-D, converge
    prematurely (median 4.4 on Ackley, 20 on Rastrigin at 20 000 evaluations). The defaults
    below come from a random search over ``S, Nc, Ns, Ped, C, w, c1, c2`` scored jointly on
    10-D Sphere, Rosenbrock, Rastrigin and Ackley (one setting for all functions, checked on
    seeds not used in the search; ``benchmarks/bench_optim.py``): a larger population, a longer
    chemotactic block, a shorter swim, rarer dispersal and a stronger social term. With the
    swim the effective step is up to ``(1 + Ns) C v``, so ``C (1 + Ns)`` near 2 with
    ``w ~ 0.77`` keeps the PSO recursion stable; ``C = 0.5`` is S1's run length.
    :meth:`script` gives S1's settings.

    Parameters
    ----------
    S : int
        Number of bacteria (one cost batch per tumble). Default 24; S1: 10.
    Nc, Ns, Nre : int
        Chemotactic steps per reproduction, swim length, reproductions per dispersal.
        Default 50, 3, 4; S1: 10, 4, 4.
    Ned : int, optional
        Elimination-dispersal blocks. ``None`` (default): repeat blocks until ``max_evals`` is
        spent (2 without a budget). S1: 2.
    Ped : float
        Dispersal probability. Default 0.1; S1: 0.25.
    C : float or sequence of float
        Run length: multiplies ``Delta`` (dimensionless, ``Delta`` is a velocity in box units)
        or, with ``normalize_delta``, is the step length in box units (one per dimension
        allowed). Default and S1: 0.5.
    w, c1, c2 : float
        Inertia and accelerations of the velocity update. Default 0.77, 1.22, 1.18;
        S1: 0.9, 1.2, 0.5.
    normalize_delta : bool
        Use ``Delta / |Delta|`` (Passino) instead of the raw velocity (Korani script,
        default False; docs/model.md §15 Q12 and the CHECKED comparison in §7.4).
    redraw_R : bool
        Redraw ``r1, r2 ~ U(0, 1)`` at every velocity update (default True) or draw them once at
        the start (S1, ``False``).
    reevaluate : bool
        Evaluate every bacterium at the start of each chemotactic step, as S1 does (its
        ``J(i, j)``; one more batch per step, the origin of the ``S Nc Nre Ned (2 + Ns)``
        count). Default False: the cost at the current position is already known.
    scale_to_box : bool
        Initial velocity ``v0 N(0, I) (ub - lb)/50`` and direction ``+-U(0, 1) (ub - lb)/50``
        (default True); False uses S1's absolute ``v0 N(0, I)`` and ``+-U(0, 1)``.
    v0 : float
        Initial velocity scale. S1: 0.3.
    vmax : float, optional
        Velocity clamp as a fraction of the box width (``None``: no clamp, as S1).
    boundary : {"clip", "reflect", "random"}
        Bound handling (S1 has none; docs/model.md §7.3 asks for clipping). Default ``"clip"``.
    """

    S: int = 24
    Nc: int = 50
    Ns: int = 3
    Nre: int = 4
    Ned: int | None = None
    Ped: float = 0.1
    C: float | tuple = 0.5
    w: float = 0.77
    c1: float = 1.22
    c2: float = 1.18
    normalize_delta: bool = False
    redraw_R: bool = True
    reevaluate: bool = False
    scale_to_box: bool = True
    v0: float = 0.3
    vmax: float | None = None
    boundary: str = "clip"

    def __post_init__(self):
        if self.C is None:
            raise ParameterError("C must be a positive number or 1-D sequence, got None")
        check_foraging(self)
        check_real("w", self.w, low=0.0)
        check_real("c1", self.c1, low=0.0)
        check_real("c2", self.c2, low=0.0)
        for name in ("normalize_delta", "redraw_R", "reevaluate", "scale_to_box"):
            check_bool(name, getattr(self, name))
        check_real("v0", self.v0, low=0.0)
        check_real("vmax", self.vmax, low=0.0, low_open=True, optional=True)
        check_choice("boundary", self.boundary, BOUNDARY_RULES)

    @classmethod
    def script(cls, **changes) -> BFPSOOptions:
        """The script-faithful variant (docs/model.md §7.1-7.2, S1 defaults), with ``changes``
        applied.

        S = 10, Nc = 10, Ns = 4, Nre = 4, Ned = 2, Ped = 0.25, C = 0.5, w = 0.9, c1 = 1.2,
        c2 = 0.5, un-normalised Delta, R1/R2 drawn once, start-of-step re-evaluation, absolute
        initial velocity and direction. At most ``S Nc Nre Ned (2 + Ns)`` evaluations.
        """
        base = cls(S=10, Nc=10, Ns=4, Nre=4, Ned=2, Ped=0.25, C=0.5, w=0.9, c1=1.2, c2=0.5,
                   normalize_delta=False, redraw_R=False, reevaluate=True, scale_to_box=False,
                   v0=0.3, vmax=None, boundary="clip")
        return dataclasses.replace(base, **changes)


def run_bfpso(run: Run, box: Box, opts: BFPSOOptions, rng: np.random.Generator, x0=None):
    """BF-PSO on ``run``'s cost (see the module docstring); an
    :class:`~hydrolab.optim.run.Engine` (its parameters are documented there).

    References
    ----------
    Korani et al. 2008; Passino 2002; Kennedy & Eberhart 1995; Shi & Eberhart 1998.
    """
    S, d = opts.S, box.dim
    scale = box.width * BOX_SCALE if opts.scale_to_box else np.ones(d)
    C = run_length(opts.C, box, 0.0)
    vmax = None if opts.vmax is None else opts.vmax * box.width

    def fresh_velocity(n):
        return opts.v0 * rng.standard_normal((n, d)) * scale

    def fresh_direction(n):
        return (2.0 * (rng.random((n, d)) < 0.5) - 1.0) * rng.random((n, d)) * scale

    theta = box.population(rng, S, x0)
    v = fresh_velocity(S)
    delta = fresh_direction(S)
    R1 = R2 = None
    if not opts.redraw_R:
        R1, R2 = rng.random((S, d)), rng.random((S, d))
    J = np.full(S, np.inf)
    pbest, pbest_J = theta.copy(), np.full(S, np.inf)
    g = {"x": theta[0].copy(), "f": np.inf}

    def on_eval(idx, X, Jb):
        better = Jb < pbest_J[idx]
        pbest[idx[better]] = X[better]
        pbest_J[idx[better]] = Jb[better]
        i = int(np.argmin(Jb))
        if Jb[i] < g["f"]:
            g["f"] = float(Jb[i])
            g["x"] = X[i].copy()

    if not opts.reevaluate:
        J[:] = run.evaluate(theta)
        on_eval(np.arange(S), theta, J)
    run.begin()
    n_ed = elimination_count(opts.Ned, run.max_evals)
    for ell in elimination_blocks(n_ed):
        for _k in range(opts.Nre):
            health = np.zeros(S)
            J_end = J
            for _j in range(opts.Nc):
                if opts.normalize_delta:
                    norm = np.sqrt(np.sum(delta * delta, axis=1, keepdims=True))
                    step = C * delta / np.where(norm > 0.0, norm, 1.0)
                else:
                    step = C * delta
                J_start, J_end = chemotactic_step(
                    run, box, theta, J, step, opts.Ns, opts.boundary, rng,
                    reevaluate=opts.reevaluate, on_eval=on_eval,
                )
                health += J_start
                r1, r2 = (rng.random((S, d)), rng.random((S, d))) if opts.redraw_R else (R1, R2)
                v = opts.w * v + opts.c1 * r1 * (pbest - theta) + opts.c2 * r2 * (g["x"] - theta)
                if vmax is not None:
                    np.clip(v, -vmax, vmax, out=v)
                delta = v.copy()
                run.end_iteration(theta, J)
            health += J_end
            reproduce(health, (theta, J, v, delta, pbest, pbest_J))
        if (n_ed is None or ell < n_ed - 1) and opts.Ped > 0.0:
            disp = np.flatnonzero(rng.random(S) < opts.Ped)
            if disp.size:
                theta[disp] = box.uniform(rng, disp.size)
                v[disp] = fresh_velocity(disp.size)
                delta[disp] = fresh_direction(disp.size)
                pbest[disp] = theta[disp]
                pbest_J[disp] = np.inf
                J[disp] = np.inf
                if not opts.reevaluate:
                    J[disp] = run.evaluate(theta[disp], disp)
                    on_eval(disp, theta[disp], J[disp])
