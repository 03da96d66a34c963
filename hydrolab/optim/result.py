"""Result objects of :func:`hydrolab.optim.minimize`: the run history and the result itself.

Both are frozen, carry read-only arrays, and round-trip through JSON (``to_dict``/``from_dict``,
``save``/``load``); non-finite costs are written as ``null`` and read back as ``+inf``. No pickle.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydrolab._atomic import write_text_atomic
from hydrolab._files import read_json
from hydrolab._json import jsonable
from hydrolab.errors import DataError

FORMAT = "hydrolab-optimize-result"
VERSION = 1


def _ro(a, dtype):
    a = np.array(a, dtype=dtype)
    a.flags.writeable = False
    return a


def _floats_out(a):
    return np.asarray(a, dtype=float).tolist()


def _nan_to_null(x):
    if isinstance(x, list):
        return [_nan_to_null(v) for v in x]
    return None if isinstance(x, float) and not np.isfinite(x) else x


def _floats_in(x, shape_tail=()):
    a = np.array(x, dtype=object)
    if a.size == 0:
        return np.empty((0, *shape_tail), dtype=float)
    return np.where(a == None, np.inf, a).astype(float)  # noqa: E711 - element-wise test


@dataclass(frozen=True, eq=False)
class History:
    """Every evaluation of a run and the best-so-far after every iteration.

    Iteration 0 is the initialisation (the first population); iteration ``k >= 1`` is the
    ``k``-th main-loop step: one velocity update of PSO, one chemotactic step (tumble and swim
    of every bacterium) of BFO and BF-PSO. Figs. 9-10 of the thesis ("random search behaviour",
    "space of answers") are drawn from ``X``/``iteration``/``member``, Fig. 11 ("optimization
    convergence") from ``best_fun`` against ``nfev`` or the iteration index.

    Attributes
    ----------
    X : ndarray, shape (nfev, d)
        Every evaluated point, in evaluation order.
    J : ndarray, shape (nfev,)
        Its cost (``+inf`` where the cost was not finite).
    iteration : ndarray of int, shape (nfev,)
        Iteration in which each point was evaluated.
    member : ndarray of int, shape (nfev,)
        Population slot (particle or bacterium) that proposed it.
    best_fun : ndarray, shape (nit + 1,)
        Best cost after each iteration (``+inf`` before any finite evaluation).
    best_x : ndarray, shape (nit + 1, d)
        Best point after each iteration.
    nfev : ndarray of int, shape (nit + 1,)
        Cumulative evaluations after each iteration.
    """

    X: np.ndarray
    J: np.ndarray
    iteration: np.ndarray
    member: np.ndarray
    best_fun: np.ndarray
    best_x: np.ndarray
    nfev: np.ndarray

    def __post_init__(self):
        for name, dt in (("X", float), ("J", float), ("iteration", np.int64),
                         ("member", np.int64), ("best_fun", float), ("best_x", float),
                         ("nfev", np.int64)):
            object.__setattr__(self, name, _ro(getattr(self, name), dt))

    @property
    def nit(self) -> int:
        """Number of main-loop iterations recorded."""
        return self.best_fun.size - 1

    def positions(self, k: int):
        """Points and costs evaluated in iteration ``k``: ``(X_k, J_k, member_k)``."""
        m = self.iteration == k
        return self.X[m], self.J[m], self.member[m]

    def to_dict(self) -> dict:
        """Plain-JSON dictionary (lists; non-finite costs as ``None``)."""
        return {
            "X": _nan_to_null(_floats_out(self.X)),
            "J": _nan_to_null(_floats_out(self.J)),
            "iteration": self.iteration.tolist(),
            "member": self.member.tolist(),
            "best_fun": _nan_to_null(_floats_out(self.best_fun)),
            "best_x": _nan_to_null(_floats_out(self.best_x)),
            "nfev": self.nfev.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> History:
        """Inverse of :meth:`to_dict`."""
        dim = len(d["best_x"][0]) if d["best_x"] else 0
        best_x = np.array(
            [[np.nan if v is None else v for v in row] for row in d["best_x"]], dtype=float
        ).reshape(-1, dim)
        return cls(
            X=_floats_in(d["X"], (dim,)).reshape(-1, dim),
            J=_floats_in(d["J"]),
            iteration=np.array(d["iteration"], dtype=np.int64),
            member=np.array(d["member"], dtype=np.int64),
            best_fun=_floats_in(d["best_fun"]),
            best_x=best_x,
            nfev=np.array(d["nfev"], dtype=np.int64),
        )


@dataclass(frozen=True, eq=False)
class OptimizeResult:
    """Outcome of :func:`hydrolab.optim.minimize` (in the manner of scipy's ``OptimizeResult``).

    Attributes
    ----------
    x : ndarray, shape (d,)
        Best point found.
    fun : float
        Its cost.
    nfev : int
        Cost evaluations used (never more than ``max_evals``).
    nit : int
        Main-loop iterations (see :class:`History`).
    success : bool
        ``True`` if a finite cost was found.
    message : str
        Why the run ended, in words.
    reason : str
        The same as a key: ``completed``, ``max_evals``, ``f_target``, ``ftol``, ``stall``,
        ``callback``.
    method : str
        ``"pso"``, ``"bfo"`` or ``"bfpso"``.
    n_nonfinite : int
        Evaluations whose cost was not finite (counted as ``+inf``).
    bounds : ndarray, shape (d, 2)
        The search box.
    options : dict
        Every option of the method and the stopping rules, as used.
    seed : int or None
        The integer seed given, if any (a Generator is recorded as ``None``).
    history : History
        Every evaluation and the best-so-far per iteration.
    """

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    success: bool
    message: str
    reason: str
    method: str
    n_nonfinite: int
    bounds: np.ndarray
    options: dict = field(default_factory=dict)
    seed: int | None = None
    history: History | None = None

    def __post_init__(self):
        object.__setattr__(self, "x", _ro(self.x, float))
        object.__setattr__(self, "bounds", _ro(self.bounds, float))

    def summary(self) -> str:
        """A short text report (in the spirit of lmfit's ``fit_report``)."""
        lines = [
            f"[[hydrolab.optim {self.method}]]",
            f"    success     = {self.success}",
            f"    message     = {self.message}",
            f"    fun         = {self.fun:.6g}",
            f"    nfev        = {self.nfev}  (non-finite: {self.n_nonfinite})",
            f"    nit         = {self.nit}",
            f"    seed        = {self.seed}",
            "[[best point]]",
        ]
        for i, (xi, (lo, hi)) in enumerate(zip(self.x, self.bounds, strict=True)):
            lines.append(f"    x[{i}] = {xi: .8g}   in [{lo:.6g}, {hi:.6g}]")
        lines.append("[[options]]")
        for k, v in self.options.items():
            lines.append(f"    {k} = {v!r}")
        return "\n".join(lines)

    def to_dict(self) -> dict:
        """Plain-JSON dictionary of the whole result, history included."""
        return {
            "format": FORMAT,
            "version": VERSION,
            "x": _nan_to_null(_floats_out(self.x)),
            "fun": None if not np.isfinite(self.fun) else float(self.fun),
            "nfev": int(self.nfev),
            "nit": int(self.nit),
            "success": bool(self.success),
            "message": self.message,
            "reason": self.reason,
            "method": self.method,
            "n_nonfinite": int(self.n_nonfinite),
            "bounds": self.bounds.tolist(),
            "options": jsonable(self.options),
            "seed": self.seed,
            "history": None if self.history is None else self.history.to_dict(),
        }

    @classmethod
    def from_dict(cls, d: dict) -> OptimizeResult:
        """Inverse of :meth:`to_dict`.

        Raises
        ------
        DataError
            If ``d`` is not a hydrolab optimisation result.
        """
        if not isinstance(d, dict) or d.get("format") != FORMAT:
            raise DataError(f"not a {FORMAT} document (format key missing or different)")
        if d.get("version") != VERSION:
            raise DataError(
                f"unsupported {FORMAT} version {d.get('version')!r}, expected {VERSION}"
            )
        try:
            return cls(
                x=np.array([np.nan if v is None else v for v in d["x"]], dtype=float),
                fun=np.inf if d["fun"] is None else float(d["fun"]),
                nfev=int(d["nfev"]),
                nit=int(d["nit"]),
                success=bool(d["success"]),
                message=str(d["message"]),
                reason=str(d["reason"]),
                method=str(d["method"]),
                n_nonfinite=int(d["n_nonfinite"]),
                bounds=np.array(d["bounds"], dtype=float),
                options=dict(d["options"]),
                seed=d["seed"],
                history=None if d["history"] is None else History.from_dict(d["history"]),
            )
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise DataError(f"malformed {FORMAT} document: {exc}") from exc

    def save(self, path) -> Path:
        """Write the result as JSON to ``path`` and return the path."""
        path = Path(path)
        write_text_atomic(path, json.dumps(self.to_dict(), allow_nan=False))
        return path

    @classmethod
    def load(cls, path) -> OptimizeResult:
        """Read a result written by :meth:`save`.

        Raises
        ------
        DataError
            If the file is not valid JSON or not a result document.
        """
        return read_json(Path(path), "optimisation result JSON", cls.from_dict)
