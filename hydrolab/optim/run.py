"""Bookkeeping of one optimisation run, shared by every engine.

:class:`Run` is the only object that calls the user's cost. It counts evaluations, truncates the
last batch so that the budget ``max_evals`` is never exceeded, maps non-finite costs to ``+inf``,
keeps the best point, records the history and applies the stopping rules. Engines call
:meth:`Run.evaluate` on whole batches and :meth:`Run.end_iteration` after each main-loop iteration;
a stop is signalled by raising :class:`Stop`, which :func:`hydrolab.optim.minimize` catches.

Every engine (:func:`~hydrolab.optim.pso.run_pso`, :func:`~hydrolab.optim.bfo.run_bfo`,
:func:`~hydrolab.optim.bfpso.run_bfpso`) is an :class:`Engine`: it takes the run, the box,
its options, the random stream and optional start points, and returns nothing (the result is
in the run).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hydrolab._checks import check_int, check_real
from hydrolab.errors import ParameterError
from hydrolab.optim.box import Box


class Engine(Protocol):
    """The call signature of an optimisation engine (what :data:`~hydrolab.optim.minimize.
    METHODS` holds)."""

    def __call__(self, run: Run, box: Box, opts, rng: np.random.Generator, x0=None) -> None:
        """Minimise ``run``'s cost over ``box``.

        Parameters
        ----------
        run : Run
            Evaluation bookkeeping (budget, history, stopping rules): the engine's only way
            to the cost, and where the result is kept.
        box : Box
            Search box.
        opts : PSOOptions, BFOOptions or BFPSOOptions
            The engine's options.
        rng : numpy.random.Generator
            Random stream.
        x0 : ndarray, shape (m, d), optional
            Points placed in the first ``m`` slots of the initial population
            (:meth:`Box.population`).
        """


class Stop(Exception):  # a control-flow signal, not an error
    """Raised inside an engine to end the run; ``reason`` is a key of :data:`REASONS`."""

    def __init__(self, reason: str):
        super().__init__(reason)
        self.reason = reason


#: Why a run ended -> the message of the result.
REASONS = {
    "completed": "the method's iteration schedule completed",
    "max_evals": "evaluation budget max_evals exhausted",
    "f_target": "best cost reached f_target",
    "ftol": "best cost improved by less than ftol/fatol over stall_iter iterations",
    "stall": "best cost did not improve over stall_iter iterations",
    "callback": "stopped by the callback",
}


@dataclass(frozen=True)
class StopOptions:
    """Stopping rules shared by every method (besides the budget ``max_evals``).

    Parameters
    ----------
    stall_iter : int, optional
        Window ``W`` in iterations for the tolerance and stall tests; ``None`` disables both.
    ftol : float
        Relative tolerance: stop when, over the last ``W`` iterations, the best cost improved by
        no more than ``ftol * |f_best(k - W)| + fatol``. With ``ftol = fatol = 0`` this is a pure
        stall test (no strict improvement in ``W`` iterations).
    fatol : float
        Absolute tolerance of the same test (cost units).
    f_target : float, optional
        Stop as soon as a batch brings the best cost to ``<= f_target``.
    """

    stall_iter: int | None = None
    ftol: float = 0.0
    fatol: float = 0.0
    f_target: float | None = None

    def __post_init__(self):
        check_int("stall_iter", self.stall_iter, minimum=1, optional=True)
        for name in ("ftol", "fatol"):
            check_real(name, getattr(self, name), low=0)
        if self.f_target is not None and not (
            isinstance(self.f_target, (int, float, np.floating)) and not np.isnan(self.f_target)
        ):
            raise ParameterError(f"f_target must be a number or None, got {self.f_target!r}")


@dataclass(frozen=True)
class Progress:
    """What a callback sees after each iteration.

    Attributes
    ----------
    nit : int
        Iterations completed.
    nfev : int
        Cost evaluations used so far.
    x : ndarray, shape (d,)
        Best point so far.
    fun : float
        Its cost.
    positions : ndarray, shape (n, d)
        The engine's current population (particles or bacteria).
    costs : ndarray, shape (n,)
        Their last evaluated costs.
    """

    nit: int
    nfev: int
    x: np.ndarray
    fun: float
    positions: np.ndarray
    costs: np.ndarray


class Run:
    """Evaluation counter, budget, best tracker, history recorder and stopping rules.

    Parameters
    ----------
    cost : callable
        ``cost(X) -> (m,)`` for a batch ``X`` of shape (m, d).
    box : Box
        The search box; every evaluated point is checked against it.
    max_evals : int or None
        Exact evaluation budget.
    stop : StopOptions
        Tolerance, stall and target rules.
    callback : callable or None
        ``callback(Progress) -> bool``; ``True`` stops the run.
    """

    def __init__(self, cost, box: Box, max_evals, stop: StopOptions, callback=None):
        self.cost = cost
        self.box = box
        self.max_evals = max_evals
        self.stop = stop
        self.callback = callback
        self.nfev = 0
        self.nit = 0
        self.n_nonfinite = 0
        self._started = False
        self.best_x = np.full(box.dim, np.nan)
        self.best_f = np.inf
        self._X: list[np.ndarray] = []
        self._J: list[np.ndarray] = []
        self._it: list[np.ndarray] = []
        self._member: list[np.ndarray] = []
        self.it_best_f = [np.inf]
        self.it_best_x = [self.best_x.copy()]
        self.it_nfev = [0]

    @property
    def remaining(self):
        """Evaluations left in the budget (``None`` for no budget)."""
        return None if self.max_evals is None else self.max_evals - self.nfev

    def evaluate(self, X, members=None) -> np.ndarray:
        """Evaluate a batch with one call of the cost.

        Parameters
        ----------
        X : ndarray, shape (m, d)
            Points inside the box.
        members : ndarray of int, shape (m,), optional
            Population index of each row (recorded in the history); default ``0..m-1``.

        Returns
        -------
        ndarray, shape (m,)
            Costs, non-finite values replaced by ``+inf``.

        Raises
        ------
        Stop
            After evaluating a batch truncated by the budget (``"max_evals"``), before
            evaluating anything when the budget is already spent, or when the batch reached
            ``f_target``.
        ParameterError
            If the cost returns the wrong shape.
        """
        X = np.asarray(X, dtype=float)
        m = X.shape[0]
        if members is None:
            members = np.arange(m)
        truncated = False
        if self.max_evals is not None and m > self.remaining:
            if self.remaining <= 0:
                raise Stop("max_evals")
            m = self.remaining
            X, members = X[:m], members[:m]
            truncated = True
        if m == 0:
            return np.empty(0)
        if not np.all(self.box.contains(X)):  # an engine bug, never the user's
            raise RuntimeError("hydrolab.optim internal error: a point outside the box")
        Xc = X.copy()
        Xc.flags.writeable = False
        J = np.asarray(self.cost(Xc), dtype=float)
        if J.shape != (m,):
            J = J.reshape(-1) if J.size == m else J
            if J.shape != (m,):
                raise ParameterError(
                    f"cost must return an array of shape ({m},) for a batch of {m} points, "
                    f"got shape {np.shape(J)}"
                )
        bad = ~np.isfinite(J)
        if bad.any():
            J = np.where(bad, np.inf, J)
            self.n_nonfinite += int(bad.sum())
        self.nfev += m
        self._X.append(Xc)
        self._J.append(J)
        self._it.append(np.full(m, self.nit + 1 if self._started else 0, dtype=np.int64))
        self._member.append(np.asarray(members, dtype=np.int64))
        i = int(np.argmin(J))
        if J[i] < self.best_f:
            self.best_f = float(J[i])
            self.best_x = Xc[i].copy()
        if truncated:
            raise Stop("max_evals")
        if self.stop.f_target is not None and self.best_f <= self.stop.f_target:
            raise Stop("f_target")
        return J

    def begin(self):
        """Mark the end of the initialisation: later evaluations belong to iteration 1, 2, ..."""
        self._close_record()
        self._started = True

    def _close_record(self):
        if self._started:
            self.nit += 1
            self.it_best_f.append(self.best_f)
            self.it_best_x.append(self.best_x.copy())
            self.it_nfev.append(self.nfev)
        else:
            self.it_best_f[0] = self.best_f
            self.it_best_x[0] = self.best_x.copy()
            self.it_nfev[0] = self.nfev

    def end_iteration(self, positions, costs):
        """Close a main-loop iteration: record it, call the callback, apply stopping rules.

        Raises
        ------
        Stop
            ``"callback"``, ``"stall"`` or ``"ftol"``.
        """
        if not self._started:
            self.begin()
        self._close_record()
        if self.callback is not None:
            prog = Progress(
                self.nit, self.nfev, self.best_x.copy(), self.best_f,
                np.array(positions, dtype=float), np.array(costs, dtype=float),
            )
            if self.callback(prog) is True:
                raise Stop("callback")
        W = self.stop.stall_iter
        if W is not None and self.nit >= W:
            old, new = self.it_best_f[-1 - W], self.it_best_f[-1]
            if np.isfinite(new):
                gain = old - new  # +inf if old is inf
                if gain <= 0.0:
                    raise Stop("stall")
                if np.isfinite(old) and gain <= self.stop.ftol * abs(old) + self.stop.fatol:
                    raise Stop("ftol")
            elif not np.isfinite(old):
                raise Stop("stall")

    def finish(self):
        """Close a partial iteration (evaluations since the last record), if any."""
        if not self._started:
            self._close_record()
        elif self.nfev > self.it_nfev[-1]:
            self._close_record()

    def history_arrays(self):
        """Concatenated per-evaluation and per-iteration arrays."""
        d = self.box.dim

        def cat(parts, shape, dt):
            return np.concatenate(parts) if parts else np.empty(shape, dt)

        return dict(
            X=cat(self._X, (0, d), float),
            J=cat(self._J, (0,), float),
            iteration=cat(self._it, (0,), np.int64),
            member=cat(self._member, (0,), np.int64),
            best_fun=np.array(self.it_best_f, dtype=float),
            best_x=np.array(self.it_best_x, dtype=float).reshape(-1, d),
            nfev=np.array(self.it_nfev, dtype=np.int64),
        )
