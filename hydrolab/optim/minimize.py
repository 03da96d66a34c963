"""The one entry point of the engines: :func:`minimize`."""

from __future__ import annotations

import dataclasses
import numbers

import numpy as np

from hydrolab._checks import check_int
from hydrolab._rng import as_generator
from hydrolab.errors import ParameterError
from hydrolab.optim.bfo import BFOOptions, run_bfo
from hydrolab.optim.bfpso import BFPSOOptions, run_bfpso
from hydrolab.optim.box import as_box
from hydrolab.optim.pso import PSOOptions, run_pso
from hydrolab.optim.result import History, OptimizeResult
from hydrolab.optim.run import REASONS, Run, Stop, StopOptions

#: method name -> (options class, engine, population-size field)
METHODS = {
    "bfpso": (BFPSOOptions, run_bfpso, "S"),
    "pso": (PSOOptions, run_pso, "n_particles"),
    "bfo": (BFOOptions, run_bfo, "S"),
}

#: Variants of BF-PSO selectable with ``variant=``.
BFPSO_VARIANTS = ("clean", "script")

_STOP_FIELDS = tuple(f.name for f in dataclasses.fields(StopOptions))


def _field_names(cls):
    return tuple(f.name for f in dataclasses.fields(cls))


def method_options(method: str, **options):
    """Build the frozen options object of ``method`` from keyword options.

    Parameters
    ----------
    method : {"bfpso", "pso", "bfo"}
        Method name.
    **options
        Fields of the method's options class; for ``"bfpso"`` also ``variant="clean"``
        (docs/model.md
        §7.4, default) or ``"script"`` (:meth:`BFPSOOptions.script`), other options applied on
        top.

    Returns
    -------
    PSOOptions, BFOOptions or BFPSOOptions

    Raises
    ------
    ParameterError
        For an unknown method, an unknown option (all of them listed) or an invalid value.
    """
    if method not in METHODS:
        raise ParameterError(
            f"method must be one of {', '.join(map(repr, METHODS))}; got {method!r}"
        )
    cls = METHODS[method][0]
    variant = options.pop("variant", None)
    unknown = sorted(set(options) - set(_field_names(cls)))
    if unknown:
        accepted = _field_names(cls) + _STOP_FIELDS + ("x0",)
        if cls is BFPSOOptions:
            accepted += ("variant",)
        raise ParameterError(
            f"unknown option(s) for method {method!r}: {', '.join(unknown)}; "
            f"accepted: {', '.join(accepted)}"
        )
    if variant is not None:
        if cls is not BFPSOOptions:
            raise ParameterError(f"option variant applies to method 'bfpso' only, not {method!r}")
        if variant not in BFPSO_VARIANTS:
            raise ParameterError(
                f"variant must be one of {', '.join(map(repr, BFPSO_VARIANTS))}; got {variant!r}"
            )
        if variant == "script":
            return BFPSOOptions.script(**options)
    return cls(**options)


def _check_x0(x0, box, n_pop):
    try:
        arr = np.array(x0, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"x0 must be an array of numbers, got {x0!r}") from exc
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != box.dim:
        raise ParameterError(
            f"x0 must have shape ({box.dim},) or (m, {box.dim}), got shape {np.shape(x0)}"
        )
    if arr.shape[0] > n_pop:
        raise ParameterError(
            f"x0 has {arr.shape[0]} points but the population holds only {n_pop}"
        )
    if not np.all(np.isfinite(arr)):
        raise ParameterError("x0 must be finite")
    out = ~box.contains(arr)
    if out.any():
        i = int(np.flatnonzero(out)[0])
        raise ParameterError(f"x0 point {i} = {arr[i].tolist()} lies outside the bounds")
    return arr


def minimize(cost, bounds, method="bfpso", *, max_evals=None, seed=None, callback=None,
             **options) -> OptimizeResult:
    """Minimise a batch cost over a box with PSO, BFO or BF-PSO.

    Parameters
    ----------
    cost : callable
        ``cost(X) -> J``: ``X`` of shape (m, d) (read-only), ``J`` of shape (m,). Called on whole
        populations (the swarm; every bacterium's tumble; every still-swimming bacterium's swim
        step), so a vectorised or compiled cost gets whole batches. Non-finite values count as
        ``+inf`` (a diverging candidate) and are counted in ``n_nonfinite``.
    bounds : sequence of (low, high)
        One finite pair per variable, ``low < high`` (as in scipy). No point outside the box is
        ever evaluated.
    method : {"bfpso", "pso", "bfo"}
        BF-PSO (Korani et al. 2008; docs/model.md §7.4), global-best PSO (docs/model.md §5) or
        Passino's BFO
        (docs/model.md §6).
    max_evals : int, optional
        Exact budget: at most this many cost evaluations (the last batch is truncated).
    seed : None, int, SeedSequence or Generator
        Random stream (:func:`hydrolab._rng.as_generator`); the same int gives the same bytes.
    callback : callable, optional
        ``callback(progress)`` after every iteration with a
        :class:`hydrolab.optim.run.Progress`; returning ``True`` stops the run.
    **options
        Method options (fields of :class:`~hydrolab.optim.pso.PSOOptions`,
        :class:`~hydrolab.optim.bfo.BFOOptions`, :class:`~hydrolab.optim.bfpso.BFPSOOptions`;
        for BF-PSO ``variant="clean"|"script"``), the stopping rules of
        :class:`~hydrolab.optim.run.StopOptions` (``stall_iter``, ``ftol``, ``fatol``,
        ``f_target``) and ``x0`` (one point or an (m, d) array placed in the initial
        population).

    Returns
    -------
    OptimizeResult
        ``x``, ``fun``, ``nfev``, ``nit``, ``success``, ``message``, ``reason`` and the full
        ``history``.

    Raises
    ------
    ParameterError
        Invalid bounds, method, budget, seed, callback, option name or value; a cost returning
        the wrong shape.

    References
    ----------
    Kennedy & Eberhart 1995 and Shi & Eberhart 1998 (PSO), Clerc & Kennedy 2002
    (constriction), Passino 2002 (BFO), Korani et al. 2008 (BF-PSO): full entries in
    :mod:`hydrolab.optim`.

    Examples
    --------
    >>> import numpy as np
    >>> from hydrolab.optim import minimize
    >>> res = minimize(lambda X: np.sum((X - 1.0) ** 2, axis=1), [(-5, 5)] * 2,
    ...                method="pso", max_evals=2000, seed=1)
    >>> res.nfev <= 2000 and res.fun < 1e-6
    True
    """
    if not callable(cost):
        raise ParameterError(f"cost must be callable cost(X) -> (n,), got {type(cost).__name__}")
    box = as_box(bounds)
    if not isinstance(method, str):
        raise ParameterError(f"method must be a string, got {method!r}")
    check_int("max_evals", max_evals, minimum=1, optional=True)
    if callback is not None and not callable(callback):
        raise ParameterError(f"callback must be callable or None, got {type(callback).__name__}")
    stop_kw = {k: options.pop(k) for k in _STOP_FIELDS if k in options}
    x0 = options.pop("x0", None)
    variant = options.get("variant")
    opts = method_options(method, **options)
    stop = StopOptions(**stop_kw)
    try:
        rng = as_generator(seed)
    except (TypeError, ValueError) as exc:
        raise ParameterError(str(exc)) from exc
    _, engine, pop_field = METHODS[method]
    if x0 is not None:
        x0 = _check_x0(x0, box, getattr(opts, pop_field))
    run = Run(cost, box, None if max_evals is None else int(max_evals), stop, callback)
    try:
        engine(run, box, opts, rng, x0)
        reason = "completed"
    except Stop as s:
        reason = s.reason
    run.finish()
    success = bool(np.isfinite(run.best_f))
    message = REASONS[reason] + ("" if success else "; no finite cost was found")
    used = dataclasses.asdict(opts)
    used.update(dataclasses.asdict(stop))
    if variant is not None:
        used["variant"] = variant
    if x0 is not None:
        used["x0"] = x0.tolist()
    used["max_evals"] = max_evals
    return OptimizeResult(
        x=run.best_x, fun=run.best_f, nfev=run.nfev, nit=run.nit, success=success,
        message=message, reason=reason, method=method, n_nonfinite=run.n_nonfinite,
        bounds=np.column_stack([box.low, box.high]), options=used,
        seed=int(seed) if isinstance(seed, numbers.Integral) and not isinstance(seed, bool)
        else None,
        history=History(**run.history_arrays()),
    )
