"""Typeset SI unit strings for HTML: ``"m^3 s^-1 Pa^-1/2"`` -> m³·s⁻¹·Pa⁻¹ᐟ² (with ``<sup>``)."""

from __future__ import annotations

import html
import re

__all__ = ["typeset_unit"]

_TOKEN = re.compile(r"^([^\^]+)\^(-?[0-9./]+)$")


def typeset_unit(unit: str) -> str:
    """HTML for a unit written as space-separated ``base^exponent`` factors.

    Parameters
    ----------
    unit : str
        E.g. ``"m^3 s^-1 V^-1 Pa^-1/2"``, ``"N s m^-1"``, ``"Pa"``, ``"-"`` (dimensionless).

    Returns
    -------
    str
        Factors joined by a middle dot, exponents as ``<sup>`` with a true minus sign;
        ``"-"`` and ``""`` give ``"–"`` (dimensionless). Anything else is escaped verbatim.

    Examples
    --------
    >>> typeset_unit("N s m^-1")
    'N·s·m<sup>−1</sup>'
    """
    unit = str(unit).strip()
    if unit in ("", "-"):
        return "–"
    out = []
    for tok in unit.split():
        m = _TOKEN.match(tok)
        if m:
            exp = m.group(2).replace("-", "−")
            out.append(f"{html.escape(m.group(1))}<sup>{html.escape(exp)}</sup>")
        else:
            out.append(html.escape(tok))
    return "·".join(out)
