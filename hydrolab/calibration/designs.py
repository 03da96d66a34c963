"""Loading designs: central composite designs (pydoe), axis and random loadings (docs/model.md
§9.4–9.5).

Central composite design for k factors [FOUND: S13]: ``2^(k−p)`` factorial points at ±1,
``2k`` axial points at ±α and ``n_c`` centre points; rotatable ``α = n_F^(1/4)`` (k = 6 full:
64^(1/4) ≈ 2.83), face-centred ``α = 1``. Points come from :func:`pydoe.ccdesign`. pydoe's row order
changed between versions, so every run gets a *stable ID* computed from its coordinates
(``F+-+--+`` factorial, ``A3-`` axial on factor 3, ``C1`` centre) and designs are kept in a
canonical standard order; the run order is a seeded permutation.

The coded ↔ physical mapping scales the design into the sensor's compound-load envelope: the
utilisation is homogeneous of degree one in the load, so the largest scale that keeps every run
inside is computed exactly (docs/model.md §9.4: every DOE run must satisfy the rule).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydoe import ccdesign

from hydrolab._rng import as_generator
from hydrolab.calibration.envelope import (
    ATI_COMPOUND_LIMIT,
    SensorRanges,
    check_compound_load,
    compound_utilisation,
)
from hydrolab.errors import ParameterError
from hydrolab.io.atical import AXES

__all__ = ["Design", "CCDSettings", "ccd", "axes_design", "random_design", "standard_loadings",
           "HALF_FRACTION_GENERATORS", "scale_into_envelope", "write_design_csv_text"]

#: Resolution ≥ V half fractions (the full quadratic stays estimable) [standard DOE tables].
HALF_FRACTION_GENERATORS = {
    5: "a b c d abcd",
    6: "a b c d e abcde",
    7: "a b c d e f abcdef",
}


@dataclasses.dataclass(frozen=True)
class CCDSettings:
    """Settings of a central composite design (docs/model.md §9.5).

    Attributes
    ----------
    factors : int
        Number of factors k (2–10).
    alpha : {"rotatable", "orthogonal", "face"}
        Axial distance: rotatable ``n_F^(1/4)``; orthogonal (pydoe's default); face-centred 1.
    center : tuple of 2 int
        Centre points in the factorial and axial blocks (pydoe convention); ``n_c`` is the sum.
    fraction : str or None
        None for the full factorial core; ``"half"`` for the resolution-V half fraction of
        :data:`HALF_FRACTION_GENERATORS`; or a pydoe generator string (``"a b c d e abcde"``).
    inscribed : bool
        Use pydoe's inscribed form (axial points at ±1, cube shrunk by α) instead of
        circumscribed (ignored for ``alpha="face"``).
    """

    factors: int
    alpha: str = "rotatable"
    center: tuple = (2, 2)
    fraction: str | None = None
    inscribed: bool = False

    def __post_init__(self):
        if not (isinstance(self.factors, int) and 2 <= self.factors <= 10):
            raise ParameterError(f"factors must be an int in [2, 10], got {self.factors!r}")
        if self.alpha not in ("rotatable", "orthogonal", "face"):
            raise ParameterError(f"alpha must be 'rotatable', 'orthogonal' or 'face', got "
                                 f"{self.alpha!r}")
        c = tuple(self.center)
        if len(c) != 2 or not all(isinstance(x, int | np.integer) and x >= 0 for x in c):
            raise ParameterError(f"center must be two non-negative ints, got {self.center!r}")
        object.__setattr__(self, "center", (int(c[0]), int(c[1])))
        if self.fraction == "half" and self.factors not in HALF_FRACTION_GENERATORS:
            raise ParameterError(f"no half fraction tabulated for {self.factors} factors; pass "
                                 "a generator string")

    @property
    def generators(self) -> str | None:
        """The pydoe generator string of the factorial core, or None (full factorial)."""
        if self.fraction is None:
            return None
        if self.fraction == "half":
            return HALF_FRACTION_GENERATORS[self.factors]
        return self.fraction


@dataclasses.dataclass(frozen=True)
class Design:
    """A loading or computer-experiment design with stable run IDs.

    Attributes
    ----------
    coded : numpy.ndarray, shape (n, k)
        Coded levels in standard order.
    run_ids : tuple of str
        Stable IDs, one per row (independent of pydoe's row order).
    run_order : numpy.ndarray of int, shape (n,)
        Randomised order of execution: ``coded[run_order]`` is the sequence to apply.
    kind : str
        ``"ccd"``, ``"axes"``, ``"random"``, ``"standard"``.
    alpha : float
        Axial distance (coded units), NaN for non-CCD designs.
    n_factorial, n_axial, n_center : int
        Run counts by type.
    factor_names : tuple of str
    physical : numpy.ndarray, shape (n, k) or None
        Physical levels (loads, SI) after :func:`scale_into_envelope`, same order as ``coded``.
    scale : numpy.ndarray, shape (k,) or None
        Physical value of coded 1 per factor.
    """

    coded: np.ndarray
    run_ids: tuple
    run_order: np.ndarray
    kind: str
    alpha: float = float("nan")
    n_factorial: int = 0
    n_axial: int = 0
    n_center: int = 0
    factor_names: tuple = ()
    physical: np.ndarray | None = None
    scale: np.ndarray | None = None

    def __post_init__(self):
        c = np.array(self.coded, dtype=float)
        c.setflags(write=False)
        object.__setattr__(self, "coded", c)
        ro = np.array(self.run_order, dtype=int)
        ro.setflags(write=False)
        object.__setattr__(self, "run_order", ro)
        if len(self.run_ids) != c.shape[0] or sorted(ro.tolist()) != list(range(c.shape[0])):
            raise ParameterError("run_ids and run_order must match the number of runs")
        if len(set(self.run_ids)) != len(self.run_ids):
            raise ParameterError("run IDs must be unique")
        if not self.factor_names:
            object.__setattr__(self, "factor_names",
                               tuple(f"x{i}" for i in range(c.shape[1])))

    @property
    def n_runs(self) -> int:
        return self.coded.shape[0]

    @property
    def k(self) -> int:
        return self.coded.shape[1]

    def in_run_order(self, physical: bool = True):
        """(run_ids, levels) in execution order; physical levels if available and requested."""
        lv = self.physical if (physical and self.physical is not None) else self.coded
        return tuple(self.run_ids[i] for i in self.run_order), lv[self.run_order]

    def summary(self) -> str:
        s = (f"{self.kind} design: {self.n_runs} runs, k={self.k}")
        if self.kind == "ccd":
            s += (f" ({self.n_factorial} factorial + {self.n_axial} axial + {self.n_center} "
                  f"centre, alpha={self.alpha:.4g})")
        if self.scale is not None:
            s += "; coded 1 = " + ", ".join(f"{n} {v:.4g}" for n, v in
                                             zip(self.factor_names, self.scale, strict=True))
        return s


def ccd(settings: CCDSettings | int, *, seed=None, factor_names=None, **kw) -> Design:
    """A central composite design from :func:`pydoe.ccdesign` with stable run IDs.

    Parameters
    ----------
    settings : CCDSettings or int
        Settings, or the number of factors (other settings from ``kw``).
    seed : int, Generator or None
        Seed of the randomised run order.
    factor_names : sequence of str, optional
        Names of the factors (default ``x0..``; for loads use :data:`~hydrolab.io.atical.AXES`).
    **kw
        Fields of :class:`CCDSettings` when ``settings`` is an int.

    Returns
    -------
    Design
        Standard order: factorial runs (in binary order of their signs), then axial
        (factor 0 −, factor 0 +, ...), then centre points ``C1..C{n_c}``.

    References
    ----------
    Box & Wilson (1951); pydoe ``ccdesign`` (S13).
    """
    if not isinstance(settings, CCDSettings):
        settings = CCDSettings(int(settings), **kw)
    k = settings.factors
    face = {"face": "ccf"}.get(settings.alpha, "cci" if settings.inscribed else "ccc")
    alpha = {"face": "r", "rotatable": "r", "orthogonal": "o"}[settings.alpha]
    X = np.asarray(ccdesign(k, center=settings.center, alpha=alpha, face=face,
                            generators=settings.generators), dtype=float)
    X[np.abs(X) < 1e-12] = 0.0
    nz = np.count_nonzero(X, axis=1)
    centre = nz == 0
    if settings.alpha == "face":
        axial = nz == 1
    else:
        axial = (nz == 1) & (k > 1)
    fact = ~centre & ~axial
    F = X[fact]
    if F.size:
        bits = (F > 0).astype(int)
        key = bits @ (1 << np.arange(k - 1, -1, -1))
        F = F[np.argsort(key, kind="stable")]
    A = X[axial]
    if A.size:
        idx = np.argmax(np.abs(A), axis=1)
        sgn = np.sign(A[np.arange(len(A)), idx])
        A = A[np.lexsort((sgn, idx))]
        a_val = float(np.max(np.abs(A)))
    else:
        a_val = float("nan")
    n_c = int(np.count_nonzero(centre))
    coded = np.vstack([F, A, np.zeros((n_c, k))])
    ids = ["F" + "".join("+" if x > 0 else "-" for x in r) for r in F]
    ids += [f"A{int(np.argmax(np.abs(r)))}{'+' if r[np.argmax(np.abs(r))] > 0 else '-'}"
            for r in A]
    ids += [f"C{i + 1}" for i in range(n_c)]
    order = as_generator(seed).permutation(coded.shape[0])
    names = tuple(factor_names) if factor_names is not None else ()
    if names and len(names) != k:
        raise ParameterError(f"factor_names needs {k} names, got {len(names)}")
    return Design(coded=coded, run_ids=tuple(ids), run_order=order, kind="ccd", alpha=a_val,
                  n_factorial=F.shape[0], n_axial=A.shape[0], n_center=n_c, factor_names=names)


def scale_into_envelope(design: Design, ranges: SensorRanges, *, fill: float = 0.9,
                        limit: float = ATI_COMPOUND_LIMIT) -> Design:
    """Map a 6-factor coded load design into the compound envelope (docs/model.md §9.4).

    Coded level ``x_j`` becomes ``s·x_j·FS_j`` with one common ``s`` chosen so that the largest
    compound utilisation over all runs equals ``fill·limit`` (exact, by homogeneity).

    Parameters
    ----------
    design : Design
        With k = 6 factors in the order Fx, Fy, Fz, Tx, Ty, Tz.
    ranges : SensorRanges
    fill : float
        Fraction of the envelope the most extreme run uses (0 < fill ≤ 1).

    Returns
    -------
    Design
        With ``physical`` and ``scale`` set; every run satisfies :func:`check_compound_load`.
    """
    if design.k != 6:
        raise ParameterError(f"a load design needs 6 factors (Fx..Tz), got {design.k}")
    if not 0 < fill <= 1:
        raise ParameterError(f"fill must be in (0, 1], got {fill}")
    unit = design.coded * ranges.vector
    u = compound_utilisation(unit, ranges).max()
    if u == 0:
        raise ParameterError("design has no non-zero run")
    s = fill * limit / u
    phys = unit * s
    if not check_compound_load(phys, ranges, limit=limit).all_ok:  # pragma: no cover - algebra
        raise ParameterError("internal error: scaled design leaves the envelope")
    phys.setflags(write=False)
    return dataclasses.replace(design, physical=phys, scale=s * ranges.vector,
                               factor_names=AXES)


def axes_design(levels=(1.0,), *, seed=None) -> Design:
    """One-axis-at-a-time loadings: ±level on each axis (12 runs per level), coded units."""
    levels = [float(x) for x in np.atleast_1d(levels)]
    if not levels or any(not (0 < x) for x in levels):
        raise ParameterError(f"levels must be positive, got {levels}")
    rows, ids = [], []
    for lv in levels:
        for j in range(6):
            for sg in (-1, 1):
                r = np.zeros(6)
                r[j] = sg * lv
                rows.append(r)
                ids.append(f"{AXES[j]}{'+' if sg > 0 else '-'}{lv:g}")
    coded = np.array(rows)
    return Design(coded=coded, run_ids=tuple(ids),
                  run_order=as_generator(seed).permutation(len(rows)), kind="axes",
                  factor_names=AXES)


def random_design(n: int, *, seed=None, k: int = 6) -> Design:
    """``n`` loads uniform in the coded cube [−1, 1]^k (envelope scaling follows)."""
    if not (isinstance(n, int | np.integer) and n >= 1):
        raise ParameterError(f"n must be a positive int, got {n!r}")
    coded = as_generator(seed).uniform(-1, 1, (int(n), k))
    return Design(coded=coded, run_ids=tuple(f"R{i + 1}" for i in range(n)),
                  run_order=np.arange(n), kind="random",
                  factor_names=AXES if k == 6 else ())


def _hadamard8() -> np.ndarray:
    H = np.array([[1]])
    for _ in range(3):
        H = np.block([[H, H], [H, -H]])
    return H


def standard_loadings(n: int, ranges: SensorRanges, *, fill: float = 0.8, seed=0) -> np.ndarray:
    """A sequence of ``n`` standard combined loadings for in-place re-calibration (docs/model.md
    §9.5).

    The first eight are rows of a Hadamard matrix (columns 1–6 of H8): every axis is loaded in
    every run with balanced signs, ordered so that the first n ≤ 6 are linearly independent
    (the first six have condition number 2); further loadings are random combined loads. All
    are scaled to use ``fill`` of the compound envelope [INFERRED: the thesis's standard
    loadings are not known].

    Parameters
    ----------
    n : int
        Number of loadings.
    ranges : SensorRanges
    fill : float
        Fraction of the envelope (per run).
    seed : int or Generator
        For the loadings beyond eight.

    Returns
    -------
    numpy.ndarray, shape (n, 6)
    """
    if not (isinstance(n, int | np.integer) and n >= 1):
        raise ParameterError(f"n must be a positive int, got {n!r}")
    H = _hadamard8()[:, 1:7].astype(float)
    # row order found by search: the first n ≤ 6 rows have rank n, and centred (no tare) the
    # first n ≤ 7 have rank n − 1, so every prefix adds information
    H = H[[0, 6, 3, 7, 1, 4, 2, 5]]
    rows = list(H[:min(n, 8)])
    if n > 8:
        rows += list(as_generator(seed).uniform(-1, 1, (n - 8, 6)))
    U = np.array(rows) * ranges.vector
    util = compound_utilisation(U, ranges).max(axis=1)
    return U * (fill * ATI_COMPOUND_LIMIT / util)[:, None]


def write_design_csv_text(design: Design) -> str:
    """CSV text of a design in run order: ``order,run_id,<coded...>[,<physical...>]``."""
    names = list(design.factor_names)
    head = ["order", "run_id"] + [f"{n}_coded" for n in names]
    if design.physical is not None:
        head += names
    lines = [f"# design: {design.kind}", f"# alpha: {design.alpha!r}",
             f"# runs: {design.n_runs} ({design.n_factorial} factorial, {design.n_axial} axial, "
             f"{design.n_center} centre)", ",".join(head)]
    for pos, i in enumerate(design.run_order, start=1):
        cells = [str(pos), design.run_ids[i]] + [repr(float(x)) for x in design.coded[i]]
        if design.physical is not None:
            cells += [repr(float(x)) for x in design.physical[i]]
        lines.append(",".join(cells))
    return "\n".join(lines) + "\n"
