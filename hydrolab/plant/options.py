"""Model options: choices the thesis leaves open, each documented with its source
(docs/model-options.md)."""

from __future__ import annotations

import dataclasses
import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

from hydrolab._checks import check_positive
from hydrolab._files import parse_toml, read_text
from hydrolab.errors import DataError, ParameterError

#: The kernels' code of each leakage model (``O[OPT.leakage]``, :mod:`hydrolab.plant.packs`).
LEAKAGE_CODES = {"printed": 0.0, "four-edge": 1.0}
#: The kernels' code of each Eq. 9 sign: the factor of the ``A2·vp`` term.
P2_SIGN_CODES = {"physical": 1.0, "printed": -1.0}
LEAKAGE_MODELS = tuple(LEAKAGE_CODES)
P2_SIGNS = tuple(P2_SIGN_CODES)
#: Default laminar band of the orifice law (Pa): Eq. 6 as printed outside ±1 kPa.
DP_LAM_PRINTED = 1.0e3
#: The wide laminar band of hydrolab before issue 10 (Pa), kept to reproduce old results.
DP_LAM_WIDE = 5.0e4
#: Metadata key of a log (and attribute of a posterior) holding the options as JSON.
META_KEY = "model_options"


@dataclass(frozen=True)
class ModelOptions:
    """Options of the plant model that are not physical parameters.

    Parameters
    ----------
    leakage : {"printed", "four-edge"}
        ``"printed"`` (default) is Eqs. 7-8 as printed: internal leakage ``Li`` and external
        leakages ``l1``, ``l2``. ``"four-edge"`` adds the reconstructed laminar edge leakages
        ``li * f(us, usi) * Δpi`` of docs/model.md §2.3 on the four valve edges (P→A, A→T, P→B, B→T)
        with ``l1..l4`` and ``us1..us4`` and replaces Eq. 8. [INFERRED]
    leak_width : float
        Width ``Uw`` (V) of the clipped linear ramp ``f = max(0, 1 - |us - usi|/Uw)`` of the
        four-edge model. Default 10 V. [INFERRED]
    dp_lam : float
        Width (Pa) of the laminar band of the orifice law. Eq. 6's ``sign(Δp)·sqrt|Δp|`` is
        evaluated as ``Δp / (Δp² + dp_lam²)^(1/4)``: smooth (C∞) at Δp = 0, laminar (linear in
        Δp, slope ``1/sqrt(dp_lam)``) for |Δp| << dp_lam, and within ``(dp_lam/Δp)²/4``
        relative of the printed law above it. The default, :data:`DP_LAM_PRINTED` = 1 kPa,
        follows the printed law to 4e-5 relative at 80 kPa (a chamber near tank pressure)
        and to 1e-6 at 0.5 MPa; the band only keeps the right-hand side smooth at a balanced
        edge, where the printed law's slope is infinite. :data:`DP_LAM_WIDE` = 50 kPa, the
        default before issue 10, is 8 % below the printed flow at 80 kPa: measured against an
        independent implementation of the printed equations it moved a 6 s replay by ~10 µm
        and biased identified friction (Fc, kv) by 3-6 %; keep it only to reproduce old
        results. A narrower band makes a nearly balanced edge stiffer (slope bound
        ``1/sqrt(4|Δp| + dp_lam)``); the integrator's sub-step rule accounts for it. The
        smoothing itself is [INFERRED]; the law it approximates is Eq. 6 as printed.
    p2_sign : {"physical", "printed"}
        Sign of the ``A2·vp`` term in Eq. 9 for chamber 2. ``"physical"`` (+A2·vp, default:
        with V2 = A2(L - xp) + v02 a positive velocity compresses chamber 2); ``"printed"``
        (-A2·vp) only for regression against old results (docs/model.md §2.2 item 7, Q4).
    """

    leakage: str = field(default="printed", metadata={"codes": LEAKAGE_CODES})
    leak_width: float = 10.0
    dp_lam: float = DP_LAM_PRINTED
    p2_sign: str = field(default="physical", metadata={"codes": P2_SIGN_CODES})

    def __post_init__(self):
        if self.leakage not in LEAKAGE_MODELS:
            raise ParameterError(f"leakage must be one of {LEAKAGE_MODELS}, got {self.leakage!r}")
        if self.p2_sign not in P2_SIGNS:
            raise ParameterError(f"p2_sign must be one of {P2_SIGNS}, got {self.p2_sign!r}")
        for name in ("leak_width", "dp_lam"):
            check_positive(name, getattr(self, name))

    def to_array(self) -> np.ndarray:
        """Pack for the numba kernels: one value per field in field order, a choice as its
        code (the field's ``codes`` metadata, e.g. :data:`LEAKAGE_CODES`), a number as a
        float; the first slots of :data:`hydrolab.plant.packs.OPT`."""
        return np.array(self.codes())

    def codes(self) -> list[float]:
        """:meth:`to_array` as a list of floats."""
        return [float(getattr(self, name)) if codes is None else codes[getattr(self, name)]
                for name, codes in _FIELD_CODES]

    def to_dict(self) -> dict:
        """The options as a JSON-ready dict, in field order."""
        return asdict(self)

    def to_json(self) -> str:
        """The one recorded form: a JSON object of the four fields, e.g.
        ``{"leakage": "printed", "leak_width": 10.0, "dp_lam": 1000.0, "p2_sign":
        "physical"}`` (what logs carry as ``model_options`` metadata)."""
        return json.dumps(self.to_dict())

    @classmethod
    def from_dict(cls, d) -> ModelOptions:
        """Options from a mapping of field names (missing fields keep their defaults).

        Raises
        ------
        ParameterError
            On an unknown name or an invalid value.
        """
        if not isinstance(d, dict):
            raise ParameterError(f"model options must be a table of name = value pairs, "
                                 f"got {type(d).__name__}")
        names = [f.name for f in fields(cls)]
        for k in d:
            if k not in names:
                raise ParameterError(f"unknown model option {k!r}; expected one of "
                                     f"{', '.join(names)}")
        return cls(**d)

    @classmethod
    def from_meta(cls, meta, path=None) -> ModelOptions | None:
        """The options a log records under ``model_options``, or None when it records none.

        Raises
        ------
        DataError
            When the entry is not a JSON object of valid options.
        """
        text = meta.get(META_KEY) if meta is not None else None
        if text is None:
            return None
        try:
            return cls.from_dict(json.loads(text))
        except (json.JSONDecodeError, ParameterError) as exc:
            raise DataError(f"metadata {META_KEY} is not a valid set of model options: "
                            f"{exc}", path=path) from None

    def differences(self, other: ModelOptions) -> list[str]:
        """``name: <self's> vs <other's>`` for every field that differs."""
        return [f"{f.name} = {getattr(self, f.name)!r} vs {getattr(other, f.name)!r}"
                for f in fields(self) if getattr(self, f.name) != getattr(other, f.name)]

    def replace(self, **changes) -> ModelOptions:
        """A copy with fields changed (``None`` values are ignored)."""
        return dataclasses.replace(self, **{k: v for k, v in changes.items() if v is not None})


#: (name, codes or None) of each field of :class:`ModelOptions`, in order (for ``codes()``).
_FIELD_CODES = tuple((f.name, f.metadata.get("codes")) for f in fields(ModelOptions))


def load_options(path) -> ModelOptions:
    """The ``[options]`` table of a TOML parameter file (defaults when the file has none).

    A parameter file holds ``[params]`` (:meth:`hydrolab.plant.params.ServoParams.load`) and
    optionally ``[options]``, e.g. ``dp_lam = 1000.0``, ``leakage = "four-edge"``.

    Raises
    ------
    DataError
        Naming the file (and line): unreadable, not UTF-8 TOML, or an invalid option.
    """
    path = Path(path)
    text = read_text(path, "TOML parameter file")
    doc = parse_toml(text, path, "a TOML parameter file with [params] and [options] tables")
    table = doc.get("options", {})
    line = next((i for i, ln in enumerate(text.splitlines(), 1)
                 if ln.strip().startswith("[options]")), None)
    try:
        return ModelOptions.from_dict(table)
    except ParameterError as exc:
        raise DataError(f"[options]: {exc}", path=path, line=line) from None


def recorded_mismatch(meta, in_use: ModelOptions, path=None) -> str | None:
    """A one-line warning when a log records other model options than ``in_use``.

    Returns None when the log records none or the same ones.
    """
    recorded = ModelOptions.from_meta(meta, path)
    if recorded is None or recorded == in_use:
        return None
    return (f"warning: {path or 'log'}: recorded under other model options than the ones in "
            f"use (recorded vs in use): {'; '.join(recorded.differences(in_use))}")
