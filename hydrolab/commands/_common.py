"""Argument types and helpers shared by the sub-commands."""

from __future__ import annotations

import argparse
import math
from pathlib import Path


def _argument_type(name: str, convert, accept, expected: str):
    """An argparse type: ``convert(text)``, accepted when ``accept(value)``; otherwise an
    :class:`argparse.ArgumentTypeError` saying what was expected and what was given."""

    def parse(text: str):
        try:
            value = convert(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}") from None
        if not accept(value):
            raise argparse.ArgumentTypeError(f"expected {expected}, got {text!r}")
        return value

    parse.__name__ = parse.__qualname__ = name
    parse.__doc__ = f"argparse type: {expected}."
    return parse


positive_float = _argument_type("positive_float", float,
                                lambda v: math.isfinite(v) and v > 0, "a positive number")
nonneg_int = _argument_type("nonneg_int", int, lambda v: v >= 0, "a non-negative integer")
positive_int = _argument_type("positive_int", int, lambda v: v >= 1, "a positive integer")


def out_path(text: str) -> Path:
    """argparse type: an output file path whose folder exists."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory; expected a file name")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise argparse.ArgumentTypeError(f"folder {str(parent)!r} of {text!r} does not exist")
    return path


def add_model_options(parser) -> None:
    """The model-option flags (docs/model-options.md); each overrides the parameter file's
    ``[options]`` table, which overrides the defaults (Eq. 6 as printed, dp_lam 1 kPa)."""
    from hydrolab.plant.options import LEAKAGE_MODELS, P2_SIGNS

    g = parser.add_argument_group("model options (default: the parameter file's [options] "
                                  "table, else the printed model)")
    g.add_argument("--dp-lam", type=positive_float, metavar="PA",
                   help="laminar band of the orifice law Eq. 6, Pa (default 1000; 50000 is "
                        "the wide band used before issue 10)")
    g.add_argument("--leakage", choices=LEAKAGE_MODELS, help="leakage model (default printed)")
    g.add_argument("--leak-width", type=positive_float, metavar="V",
                   help="four-edge leakage ramp width, V (default 10)")
    g.add_argument("--p2-sign", choices=P2_SIGNS,
                   help="sign of A2*vp in Eq. 9 for chamber 2 (default physical)")


def model_options(args, path=None):
    """ModelOptions from the ``[options]`` table of ``path`` (when given) and the flags."""
    from hydrolab.plant.options import ModelOptions, load_options

    base = ModelOptions() if path is None else load_options(path)
    return base.replace(dp_lam=args.dp_lam, leakage=args.leakage, leak_width=args.leak_width,
                        p2_sign=args.p2_sign)


def warn_recorded_options(logs, options) -> None:
    """Print a warning line (stderr) for every log recorded under other model options."""
    import sys

    from hydrolab.plant.options import recorded_mismatch

    for log in logs:
        msg = recorded_mismatch(log.meta, options, log.path)
        if msg:
            print(msg, file=sys.stderr)


def load_params(path):
    """ServoParams from ``--params`` (thesis values when None)."""
    from hydrolab.plant.params import ServoParams

    return ServoParams() if path is None else ServoParams.load(path)
