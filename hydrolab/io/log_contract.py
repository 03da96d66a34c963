"""The numbers of the experiment-log data contract (DESIGN.md "Data contract"): required
columns and metadata, physical limits, the format version. The format itself is described in
:mod:`hydrolab.io.logs`."""

from __future__ import annotations

import re

#: Version of the format written by :func:`write_log` (metadata key ``hydrolab-log``).
LOG_FORMAT_VERSION = 1
#: Versions the readers accept.
SUPPORTED_VERSIONS = (1,)
#: Columns every log has: t (s), u (V), us (V), xp (m), p1, p2, ps, pt (Pa, absolute).
REQUIRED_COLUMNS = ("t", "u", "us", "xp", "p1", "p2", "ps", "pt")
#: Known optional columns: xref (m), F (N), vp (m/s). Other numeric columns are allowed too.
OPTIONAL_COLUMNS = ("xref", "F", "vp")
#: Metadata keys every log has.
REQUIRED_META = (
    "hydrolab-log", "mass_kg", "supply_pressure_pa", "tank_pressure_pa", "sample_rate_hz", "source",
)
#: Metadata keys that must be positive finite numbers, with their units.
NUMERIC_META = {"mass_kg": "kg", "supply_pressure_pa": "Pa", "tank_pressure_pa": "Pa",
                "sample_rate_hz": "Hz"}
#: Absolute-pressure columns.
PRESSURE_COLUMNS = ("p1", "p2", "ps", "pt")
#: Highest pressure accepted anywhere (Pa).
MAX_PRESSURE_PA = 50e6
#: Lowest supply pressure accepted, in ``ps`` and in ``supply_pressure_pa`` (Pa).
MIN_SUPPLY_PRESSURE_PA = 0.5e6
#: Largest valve command magnitude accepted (V).
MAX_COMMAND_V = 10.5
#: Largest relative deviation of a time step from the median step.
MAX_SAMPLING_JITTER = 0.01

META_KEY_MAT = {key: key.replace("-", "_") for key in REQUIRED_META}
NUMBER = re.compile(
    r"[+-]?(?:(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?|nan|inf|infinity)",
    re.IGNORECASE,
)
