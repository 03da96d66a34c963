"""Priors of the identification: free parameters, uniform bounds, optional Gaussian terms.

docs/model.md §3.2: uniform within bounds (hard limits) by default, optionally a Gaussian ``N(mu,
s^2)``
adding ``((theta - mu)/s)^2`` to ``-2 log posterior``. Parameters not sampled are *fixed* at the
values of a base :class:`~hydrolab.plant.params.ServoParams` (default Table 2). ``m``, ``ps`` and
``pt`` are never free: each experiment log carries its own.

Prior files are TOML, SI units, every table optional::

    free = ["cs", "k", "zeta", "wn"]      # default: the CLI's --free or identify(free=...)
    [fixed]                               # values of parameters that are not sampled
    Fc = 80.0
    [bounds]                              # uniform prior; default 1/5..5x the base value
    cs = [1.0e-8, 1.0e-7]
    [gaussian]                            # optional Gaussian term: [mean, sd]
    k = [1.0, 0.05]
    [start]                               # optional start of the least-squares fit
    cs = 3.0e-8
    [transform]                           # "auto" (default), "log", "scale" or "none"
    cs = "log"
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from hydrolab._checks import check_real
from hydrolab._files import parse_toml, read_text
from hydrolab.errors import DataError, ParameterError
from hydrolab.plant.params import PARAM_NAMES, ServoParams, check_names, default_bounds

#: Set per experiment from each log's metadata; never sampled.
PER_LOG = ("m", "ps", "pt")

#: Table 2 parameters of the printed (default) leakage model: what the thesis identified.
TABLE2_PRINTED = ("a1", "a2", "a3", "cs", "Fc", "Fs", "k", "kv", "l1", "l2", "Li", "vs",
                  "zeta", "sigma0", "sigma1", "wn")

TRANSFORMS = ("auto", "log", "scale", "none")


@dataclass(frozen=True)
class PriorSet:
    """Free parameters with their start, bounds, Gaussian terms and sampling transform.

    Build it with :func:`make_priors` (validates and fills defaults) or :func:`load_priors`.

    Attributes
    ----------
    names : tuple of str
        Free parameters (canonical names, :data:`~hydrolab.plant.params.PARAM_NAMES`).
    start : tuple of float
        Start of the least-squares fit (natural scale, SI units).
    lower, upper : tuple of float
        Uniform prior bounds (SI units), ``lower < start < upper``.
    mean, sd : tuple of float
        Gaussian prior terms; ``sd = inf`` means none.
    transform : tuple of str
        Sampling transform per parameter: ``"auto"`` (``log`` for positive bounds spanning
        three decades or more, else ``scale``), ``"log"``, ``"scale"``, ``"none"``.
    base : ServoParams
        Values of every parameter that is not free.
    """

    names: tuple
    start: tuple
    lower: tuple
    upper: tuple
    mean: tuple
    sd: tuple
    transform: tuple
    base: ServoParams

    def __post_init__(self):
        d = len(self.names)
        for f in ("start", "lower", "upper", "mean", "sd", "transform"):
            if len(getattr(self, f)) != d:
                raise ParameterError(f"PriorSet.{f} must have {d} entries")
        for i, n in enumerate(self.names):
            lo, hi, x0 = self.lower[i], self.upper[i], self.start[i]
            if not lo < hi:
                raise ParameterError(f"bounds of {n!r}: lower ({lo:g}) must be < upper ({hi:g})")
            if not lo < x0 < hi:
                raise ParameterError(f"start of {n!r} = {x0:g} is outside its bounds "
                                     f"({lo:g}, {hi:g}); give a start or wider bounds")
            if math.isfinite(self.sd[i]):
                if not self.sd[i] > 0:
                    raise ParameterError(f"Gaussian prior of {n!r}: sd must be > 0, "
                                         f"got {self.sd[i]:g}")
                if not lo <= self.mean[i] <= hi:
                    raise ParameterError(
                        f"Gaussian prior of {n!r}: mean {self.mean[i]:g} lies outside its "
                        f"bounds ({lo:g}, {hi:g})")
            if self.transform[i] not in TRANSFORMS:
                raise ParameterError(f"transform of {n!r} must be one of {TRANSFORMS}, "
                                     f"got {self.transform[i]!r}")
            if self.transform[i] == "log" and lo < 0:
                raise ParameterError(f"transform 'log' of {n!r} needs lower >= 0, got {lo:g}")

    @property
    def dim(self) -> int:
        """Number of free parameters."""
        return len(self.names)

    def to_dict(self) -> dict:
        """JSON-ready description (for provenance)."""
        def f(v):
            return float(v) if math.isfinite(v) else str(float(v))

        return {"names": list(self.names), "start": [f(v) for v in self.start],
                "lower": [f(v) for v in self.lower], "upper": [f(v) for v in self.upper],
                "mean": [f(v) for v in self.mean], "sd": [f(v) for v in self.sd],
                "transform": list(self.transform), "base": self.base.to_dict()}

    def summary(self) -> str:
        """Text table of the priors."""
        lines = [f"{'name':>8} {'start':>12} {'lower':>12} {'upper':>12} {'gaussian':>22} "
                 f"{'transform':>9}"]
        for i, n in enumerate(self.names):
            g = (f"N({self.mean[i]:.4g}, {self.sd[i]:.3g}^2)" if math.isfinite(self.sd[i])
                 else "-")
            lines.append(f"{n:>8} {self.start[i]:12.5g} {self.lower[i]:12.5g} "
                         f"{self.upper[i]:12.5g} {g:>22} {self.transform[i]:>9}")
        return "\n".join(lines)


def make_priors(free=TABLE2_PRINTED, *, base: ServoParams | None = None, bounds=None,
                gaussian=None, start=None, transform=None) -> PriorSet:
    """Validated priors for the free parameters ``free``.

    Parameters
    ----------
    free : sequence of str or comma-separated str
        Canonical names of the sampled parameters; default the Table 2 parameters of the
        printed leakage model (:data:`TABLE2_PRINTED`).
    base : ServoParams, optional
        Values of the fixed parameters and default start; default the thesis values.
    bounds : dict name -> (lower, upper), optional
        Uniform prior; default :func:`~hydrolab.plant.params.default_bounds` around ``base``
        (1/5 to 5 times the value; ``k`` in (0.5, 1.5), ``zeta`` in (0.05, 2)). [INFERRED]
    gaussian : dict name -> (mean, sd), optional
        Gaussian prior terms (docs/model.md §3.2, optional).
    start : dict name -> value, optional
        Start of the fit; default the ``base`` value.
    transform : dict name -> str, optional
        Sampling transform; default ``"auto"``: log for positive parameters whose bounds span
        three decades or more, otherwise linear in units of the start value (``"scale"``), so
        that a 1e-13 leakage and a 1e3 N friction are both moved in relative steps; see
        :class:`~hydrolab.mcmc.space.ParameterSpace` for why the default bounds (1/5..5x)
        get the linear scale.

    Returns
    -------
    PriorSet

    Raises
    ------
    ParameterError
        For an unknown or repeated name, ``m``/``ps``/``pt`` (they come from each log),
        bounds/Gaussian/start/transform given for a parameter that is not free, bounds with
        lower >= upper, a start outside the bounds, a Gaussian mean outside the bounds or
        sd <= 0.
    """
    base = ServoParams() if base is None else base
    if not isinstance(base, ServoParams):
        raise ParameterError(f"base must be a ServoParams, got {type(base).__name__}")
    names = check_names(free)
    if not names:
        raise ParameterError("at least one free parameter is needed")
    per_log = [n for n in names if n in PER_LOG]
    if per_log:
        raise ParameterError(f"{', '.join(per_log)} cannot be free: mass, supply and tank "
                             "pressure are taken from each experiment log")
    extra = {"bounds": bounds or {}, "gaussian": gaussian or {}, "start": start or {},
             "transform": transform or {}}
    for what, table in extra.items():
        if not isinstance(table, dict):
            raise ParameterError(f"{what} must be a dict name -> value, got {table!r}")
        check_names(list(table))
        stray = [n for n in table if n not in names]
        if stray:
            raise ParameterError(f"{what} given for {', '.join(stray)}, which "
                                 f"{'is' if len(stray) == 1 else 'are'} not free "
                                 f"(free: {', '.join(names)})")
    dflt = default_bounds(names, base=base)
    lo, hi, x0, mu, sd, tr = [], [], [], [], [], []
    for n in names:
        b = extra["bounds"].get(n, dflt[n])
        if not (isinstance(b, (list, tuple)) and len(b) == 2):
            raise ParameterError(f"bounds of {n!r} must be (lower, upper), got {b!r}")
        lo.append(check_real(f"lower bound of {n!r}", b[0]))
        hi.append(check_real(f"upper bound of {n!r}", b[1]))
        x0.append(check_real(f"start of {n!r}", extra["start"].get(n, getattr(base, n))))
        g = extra["gaussian"].get(n)
        if g is None:
            mu.append(0.0)
            sd.append(math.inf)
        else:
            if not (isinstance(g, (list, tuple)) and len(g) == 2):
                raise ParameterError(f"Gaussian prior of {n!r} must be (mean, sd), got {g!r}")
            mu.append(check_real(f"Gaussian mean of {n!r}", g[0]))
            sd.append(check_real(f"Gaussian sd of {n!r}", g[1]))
        tr.append(str(extra["transform"].get(n, "auto")))
    return PriorSet(names=names, start=tuple(x0), lower=tuple(lo), upper=tuple(hi),
                    mean=tuple(mu), sd=tuple(sd), transform=tuple(tr), base=base)


def load_priors(path, *, free=None, default_free=TABLE2_PRINTED,
                base: ServoParams | None = None) -> PriorSet:
    """Read a TOML prior file (format in the module docstring).

    Parameters
    ----------
    path : path
    free : sequence of str, optional
        Overrides the file's ``free`` list (the CLI's ``--free``).
    default_free : sequence of str
        Used when neither ``free`` nor the file give a list (default :data:`TABLE2_PRINTED`).
    base : ServoParams, optional
        Base values, updated by the file's ``[fixed]`` table; default the thesis values.

    Returns
    -------
    PriorSet
        Entries of the file for parameters that are not free are not used.

    Raises
    ------
    DataError
        Naming the file (and the line where it can be found) for a missing file, invalid
        TOML, an unknown table or name, or any check of :func:`make_priors`.
    """
    path = Path(path)
    text = read_text(path, "TOML prior file")
    doc = parse_toml(text, path, "a TOML prior file")
    lines = {}
    for i, line in enumerate(text.splitlines(), start=1):
        key = line.split("=")[0].strip()
        if key:
            lines.setdefault(key, i)
    known = {"free", "fixed", "bounds", "gaussian", "start", "transform"}
    for key in doc:
        if key not in known:
            raise DataError(f"unknown entry {key!r}; expected {', '.join(sorted(known))}",
                            path=path, line=lines.get(key) or lines.get(f"[{key}]"))
    tables = {}
    for key in known - {"free"}:
        tab = doc.get(key, {})
        if not isinstance(tab, dict):
            raise DataError(f"{key} must be a table of name = value pairs", path=path,
                            line=lines.get(key))
        for name in tab:
            if name not in PARAM_NAMES:
                raise DataError(f"[{key}]: unknown parameter {name!r}; canonical names are: "
                                f"{' '.join(PARAM_NAMES)}", path=path, line=lines.get(name))
        tables[key] = tab
    try:
        base = (ServoParams() if base is None else base)
        if tables["fixed"]:
            base = base.replace(**tables["fixed"])
        if free is None:
            free = doc.get("free", default_free)
            if not isinstance(free, (list, str)):
                raise ParameterError(f"free must be a list of names, got {free!r}")
        names = check_names(free)
        # the file may hold priors of more parameters than are free now: use those of the
        # free ones (names were checked above)

        def pick(key, as_tuple=False):
            return {k: (tuple(v) if as_tuple and isinstance(v, list) else v)
                    for k, v in tables[key].items() if k in names}

        return make_priors(names, base=base, bounds=pick("bounds", True),
                           gaussian=pick("gaussian", True), start=pick("start"),
                           transform=pick("transform"))
    except ParameterError as exc:
        name = next((n for n in PARAM_NAMES if f"'{n}'" in str(exc)), None)
        raise DataError(str(exc), path=path, line=lines.get(name)) from None
