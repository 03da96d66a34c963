"""Physical parameters of the servo system: Tables 1-2 of the thesis (docs/model.md §2.4).

:class:`ServoParams` is a frozen, validated dataclass in SI units whose field names are the
project's canonical parameter names (used in files, on the command line and in posteriors).
Parameter files are TOML: a ``[params]`` table of ``name = value`` pairs; names not given keep
the thesis values.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from hydrolab._files import parse_toml, read_text
from hydrolab.errors import DataError, ParameterError
from hydrolab.io.atomic import write_text_atomic

#: name -> (unit, description, source). Order is the canonical order.
PARAM_INFO: dict[str, tuple[str, str, str]] = {
    "A1": ("m^2", "piston-side area", "Table 1"),
    "A2": ("m^2", "rod-side area", "Table 1"),
    "L": ("m", "stroke", "Table 1"),
    "m": ("kg", "moving mass (slider + piston)", "Table 1"),
    "ps": ("Pa", "supply pressure", "Table 1"),
    "pt": ("Pa", "tank pressure", "Table 1"),
    "v01": ("m^3", "dead volume, chamber 1", "Table 1"),
    "v02": ("m^3", "dead volume, chamber 2", "Table 1"),
    "a1": ("-", "bulk-modulus coefficient a1 (Eq. 10)", "Table 2"),
    "a2": ("-", "bulk-modulus coefficient a2 (Eq. 10)", "Table 2"),
    "a3": ("-", "bulk-modulus coefficient a3 (Eq. 10)", "Table 2"),
    "Emax": ("Pa", "maximum bulk modulus (Eq. 10)", "Table 2"),
    "pmax": ("Pa", "pressure of maximum bulk modulus (Eq. 10)", "Table 2"),
    "cs": ("m^3 s^-1 V^-1 Pa^-1/2", "valve flow coefficient (Eq. 6)", "Table 2"),
    "Fc": ("N", "Coulomb friction (Eq. 5)", "Table 2"),
    "Fs": ("N", "static friction (Eq. 5)", "Table 2"),
    "k": ("-", "valve static gain (Eq. 1)", "Table 2"),
    "kv": ("N s m^-1", "viscous friction coefficient (Eq. 3)", "Table 2"),
    "l1": ("m^3 s^-1 Pa^-1", "external leakage, chamber 1 (Eq. 8)", "Table 2"),
    "l2": ("m^3 s^-1 Pa^-1", "external leakage, chamber 2 (Eq. 8)", "Table 2"),
    "l3": ("m^3 s^-1 Pa^-1", "edge leakage P->B (four-edge option, docs/model.md §2.3)", "Table 2"),
    "l4": ("m^3 s^-1 Pa^-1", "edge leakage B->T (four-edge option, docs/model.md §2.3)", "Table 2"),
    "Li": ("m^3 s^-1 Pa^-1", "internal cross-piston leakage (Eq. 7)", "Table 2"),
    "us1": ("V", "max-leakage opening, edge P->A (four-edge option)", "Table 2"),
    "us2": ("V", "max-leakage opening, edge A->T (four-edge option)", "Table 2"),
    "us3": ("V", "max-leakage opening, edge P->B (four-edge option)", "Table 2"),
    "us4": ("V", "max-leakage opening, edge B->T (four-edge option)", "Table 2"),
    "vs": ("m s^-1", "Stribeck velocity (Eq. 5)", "Table 2"),
    "zeta": ("-", "valve damping ratio (Eq. 1)", "Table 2"),
    "sigma0": ("N m^-1", "LuGre bristle stiffness (Eq. 3)", "Table 2"),
    "sigma1": ("N s m^-1", "LuGre bristle damping (Eq. 3)", "Table 2"),
    "wn": ("rad s^-1", "valve natural frequency (Eq. 1)", "Table 2"),
}

PARAM_NAMES: tuple[str, ...] = tuple(PARAM_INFO)
_GET_ALL = operator.attrgetter(*PARAM_NAMES)  # every value in canonical order (to_vector)

#: The thesis values (Tables 1-2); Emax and pmax from the text of Eq. 10.
THESIS_VALUES: dict[str, float] = {
    "A1": 8.04e-4, "A2": 4.24e-4, "L": 1.0, "m": 210.0, "ps": 14e6, "pt": 0.3e6,
    "v01": 1.07e-4, "v02": 1.07e-4,
    "a1": 0.3102, "a2": 49.18, "a3": 1.843, "Emax": 1.8e9, "pmax": 2.8e7,
    "cs": 3.021e-8, "Fc": 74.81, "Fs": 2921.0, "k": 0.9907, "kv": 87.74,
    "l1": 1.038e-13, "l2": 8.485e-13, "l3": 5.422e-13, "l4": 1.623e-13, "Li": 1.19e-12,
    "us1": 1.964e-5, "us2": -0.6993, "us3": -0.1123, "us4": 9.967,
    "vs": 0.1624, "zeta": 0.5588, "sigma0": 1521.0, "sigma1": 848.3, "wn": 481.3,
}

_NONNEGATIVE = {"pt", "kv", "l1", "l2", "l3", "l4", "Li", "sigma1"}
_SIGNED = {"us1", "us2", "us3", "us4"}


@dataclass(frozen=True)
class ServoParams:
    """Physical parameters of the servo-valve + cylinder test bed, SI units (docs/model.md §2.4).

    Defaults are the thesis values: Table 1 (system specifications) and Table 2 (MCMC-identified
    parameters after Liu et al.). Each field's unit and meaning is in :data:`PARAM_INFO`;
    variants are made with :func:`dataclasses.replace` or :meth:`replace`.

    Raises
    ------
    ParameterError
        If a value is not a finite number or violates its physical constraint: areas, stroke,
        mass, volumes, valve and friction constants must be positive; leakages, ``pt``, ``kv``
        and ``sigma1`` non-negative; ``ps > pt``; ``a3 > 1`` and ``a2 > 0`` so that the bulk
        modulus of Eq. 10 is positive and increasing for every non-negative pressure.
    """

    A1: float = THESIS_VALUES["A1"]
    A2: float = THESIS_VALUES["A2"]
    L: float = THESIS_VALUES["L"]
    m: float = THESIS_VALUES["m"]
    ps: float = THESIS_VALUES["ps"]
    pt: float = THESIS_VALUES["pt"]
    v01: float = THESIS_VALUES["v01"]
    v02: float = THESIS_VALUES["v02"]
    a1: float = THESIS_VALUES["a1"]
    a2: float = THESIS_VALUES["a2"]
    a3: float = THESIS_VALUES["a3"]
    Emax: float = THESIS_VALUES["Emax"]
    pmax: float = THESIS_VALUES["pmax"]
    cs: float = THESIS_VALUES["cs"]
    Fc: float = THESIS_VALUES["Fc"]
    Fs: float = THESIS_VALUES["Fs"]
    k: float = THESIS_VALUES["k"]
    kv: float = THESIS_VALUES["kv"]
    l1: float = THESIS_VALUES["l1"]
    l2: float = THESIS_VALUES["l2"]
    l3: float = THESIS_VALUES["l3"]
    l4: float = THESIS_VALUES["l4"]
    Li: float = THESIS_VALUES["Li"]
    us1: float = THESIS_VALUES["us1"]
    us2: float = THESIS_VALUES["us2"]
    us3: float = THESIS_VALUES["us3"]
    us4: float = THESIS_VALUES["us4"]
    vs: float = THESIS_VALUES["vs"]
    zeta: float = THESIS_VALUES["zeta"]
    sigma0: float = THESIS_VALUES["sigma0"]
    sigma1: float = THESIS_VALUES["sigma1"]
    wn: float = THESIS_VALUES["wn"]

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            numeric = isinstance(value, (int, float, np.floating, np.integer))
            if isinstance(value, bool) or not numeric:
                raise ParameterError(f"parameter {f.name} must be a number, got {value!r}")
            value = float(value)
            object.__setattr__(self, f.name, value)
            if not math.isfinite(value):
                raise ParameterError(f"parameter {f.name} must be finite, got {value}")
            if f.name in _SIGNED:
                continue
            if f.name in _NONNEGATIVE:
                if value < 0:
                    raise ParameterError(f"parameter {f.name} must be >= 0, got {value}")
            elif value <= 0:
                raise ParameterError(
                    f"parameter {f.name} must be > 0 ({PARAM_INFO[f.name][1]}), got {value}"
                )
        if self.ps <= self.pt:
            raise ParameterError(
                f"supply pressure ps ({self.ps} Pa) must exceed tank pressure pt ({self.pt} Pa)"
            )
        if self.a3 <= 1.0:
            raise ParameterError(
                f"parameter a3 must be > 1 so that the bulk modulus a1*Emax*log10(a2*p/pmax + a3)"
                f" is positive at p = 0 (Eq. 10), got {self.a3}"
            )

    # -- conversions ---------------------------------------------------------------------
    def replace(self, **changes) -> ServoParams:
        """Return a copy with some fields changed (validated). Unknown names raise."""
        unknown = sorted(set(changes) - set(PARAM_NAMES))
        if unknown:
            raise ParameterError(f"unknown parameter name(s) {unknown}; known: {list(PARAM_NAMES)}")
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, float]:
        """Canonical-order ``{name: value}``."""
        return {n: getattr(self, n) for n in PARAM_NAMES}

    def to_vector(self, names=None) -> np.ndarray:
        """Values of ``names`` (default: all, canonical order) as a float64 array."""
        if names is None:  # the hot path of every simulate() call: one C-level getter
            return np.array(_GET_ALL(self), dtype=np.float64)
        return np.array([getattr(self, n) for n in check_names(names)], dtype=np.float64)

    @classmethod
    def from_vector(cls, vector, names=None, base: ServoParams | None = None) -> ServoParams:
        """Parameters from ``vector`` of ``names``; the others from ``base`` (default: thesis)."""
        names = PARAM_NAMES if names is None else check_names(names)
        vector = np.asarray(vector, dtype=np.float64).ravel()
        if vector.size != len(names):
            raise ParameterError(f"vector has {vector.size} values for {len(names)} names {names}")
        base = cls() if base is None else base
        values = {n: float(v) for n, v in zip(names, vector, strict=True)}
        return dataclasses.replace(base, **values)

    @classmethod
    def from_dict(cls, mapping, base: ServoParams | None = None) -> ServoParams:
        """Build parameters from a ``{name: value}`` mapping (unknown names raise)."""
        base = cls() if base is None else base
        return base.replace(**dict(mapping))

    # -- files ---------------------------------------------------------------------------
    @classmethod
    def load(cls, path, base: ServoParams | None = None) -> ServoParams:
        """Read a TOML parameter file (``[params]`` table, SI units).

        Raises
        ------
        DataError
            If the file is missing, not valid TOML, has no ``[params]`` table, names an unknown
            parameter or gives a value that is not a number or fails validation.
        """
        path = Path(path)
        text = read_text(path, "TOML parameter file")
        doc = parse_toml(text, path, "a TOML parameter file with a [params] table")
        table = doc.get("params")
        if not isinstance(table, dict):
            raise DataError("expected a [params] table of name = value pairs", path=path)
        lines = {}
        for i, line in enumerate(text.splitlines(), start=1):
            key = line.split("=")[0].strip()
            lines.setdefault(key, i)
        for name, value in table.items():
            if name not in PARAM_INFO:
                raise DataError(
                    f"unknown parameter {name!r}; expected one of {', '.join(PARAM_NAMES)}",
                    path=path, line=lines.get(name),
                )
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise DataError(
                    f"parameter {name} must be a number in SI units ({PARAM_INFO[name][0]}),"
                    f" got {value!r}", path=path, line=lines.get(name),
                )
        try:
            return (cls() if base is None else base).replace(**table)
        except ParameterError as exc:
            raise DataError(str(exc), path=path) from None

    def save(self, path, *, header: str | None = None) -> None:
        """Write a TOML parameter file (atomically), one commented line per parameter."""
        out = ["# hydrolab servo parameters, SI units (docs/model.md §2.4)"]
        if header:
            out += [f"# {h}" for h in header.splitlines()]
        out.append("[params]")
        for n in PARAM_NAMES:
            unit, desc, _ = PARAM_INFO[n]
            out.append(f"{n} = {getattr(self, n)!r}  # {unit}: {desc}")
        write_text_atomic(path, "\n".join(out) + "\n")

    # -- derived quantities --------------------------------------------------------------
    def bulk_modulus(self, p):
        """Effective bulk modulus βe(p) of Eq. 10 (base-10 log, pressure clamped at 0), Pa."""
        p = np.maximum(np.asarray(p, dtype=np.float64), 0.0)
        return self.a1 * self.Emax * np.log10(self.a2 * p / self.pmax + self.a3)


def check_names(names) -> tuple[str, ...]:
    """Validate a sequence (or comma-separated string) of canonical parameter names."""
    if isinstance(names, str):
        names = [n.strip() for n in names.split(",") if n.strip()]
    names = tuple(names)
    unknown = [n for n in names if n not in PARAM_INFO]
    if unknown:
        raise ParameterError(
            f"unknown parameter name(s) {unknown}; canonical names are: {' '.join(PARAM_NAMES)}"
        )
    if len(set(names)) != len(names):
        raise ParameterError(f"parameter names repeat: {list(names)}")
    return names


def default_bounds(names=None, base: ServoParams | None = None) -> dict[str, tuple[float, float]]:
    """Broad physical bounds per parameter (for priors and searches). [INFERRED]

    Positive parameters: 1/5 to 5 times the base value; ``us1..us4``: the LVDT range ±10 V;
    ``zeta``: (0.05, 2); ``k``: (0.5, 1.5).
    """
    base = ServoParams() if base is None else base
    names = PARAM_NAMES if names is None else check_names(names)
    out = {}
    for n in names:
        v = getattr(base, n)
        if n in _SIGNED:
            out[n] = (-10.0, 10.0)
        elif n == "zeta":
            out[n] = (0.05, 2.0)
        elif n == "k":
            out[n] = (0.5, 1.5)
        elif n == "a3":
            out[n] = (1.0 + 1e-6, 5.0 * v)
        elif v == 0.0:
            out[n] = (0.0, 1.0)
        else:
            out[n] = (v / 5.0, v * 5.0)
    return out
