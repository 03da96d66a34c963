"""The experiment log: :class:`ExperimentLog`, equally long, evenly sampled columns in SI units
and string metadata, validated on construction (format and checks in :mod:`hydrolab.io.logs`)."""

from __future__ import annotations

import operator
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from types import MappingProxyType

import numpy as np

from hydrolab.errors import DataError
from hydrolab.io.log_checks import normalise, parse_float, validate
from hydrolab.io.log_contract import LOG_FORMAT_VERSION
from hydrolab.io.log_where import Where


def number_text(value) -> str:
    """Metadata text of a value: ints plainly, floats with repr (exact round trip)."""
    if isinstance(value, str):
        return value
    if isinstance(value, (bool, np.bool_)):
        return "true" if value else "false"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        return repr(float(value))
    return str(value)


@dataclass(frozen=True, eq=False)
class ExperimentLog:
    """One experiment: equally long, evenly sampled columns in SI units and string metadata.

    Construction validates everything in :mod:`hydrolab.io.logs`; use :meth:`from_arrays` to build
    one from arrays and numbers, :func:`read_log` to read one.

    Parameters
    ----------
    data : Mapping[str, array_like]
        Column name -> 1-D numeric array; stored as read-only float64 copies, in the given order.
        Required: ``t`` (s), ``u`` (V), ``us`` (V), ``xp`` (m), ``p1``, ``p2``, ``ps``, ``pt``
        (Pa, absolute); optional ``xref`` (m), ``F`` (N), ``vp`` (m/s) and any other numeric
        column.
    meta : Mapping[str, str]
        Metadata; values are single-line strings (stored stripped), insertion order is kept.
    path : str, optional
        The file the log was read from (not part of equality).

    Raises
    ------
    DataError
        If a column or metadata entry is missing, malformed or out of range.

    Notes
    -----
    Two logs are equal when they have the same columns in the same order with equal arrays and
    equal metadata. Logs are not hashable.
    """

    data: Mapping[str, np.ndarray]
    meta: Mapping[str, str]
    path: str | None = None

    def __post_init__(self):
        columns, meta = normalise(self.data, self.meta)
        validate(columns, meta, Where())
        object.__setattr__(self, "data", MappingProxyType(columns))
        object.__setattr__(self, "meta", MappingProxyType(meta))
        if self.path is not None:
            object.__setattr__(self, "path", str(self.path))

    # -- construction -------------------------------------------------------------------------

    @classmethod
    def from_arrays(cls, *, meta: Mapping, path=None, **columns) -> ExperimentLog:
        """Build a log from keyword arrays and a metadata dict of numbers or strings.

        Parameters
        ----------
        meta : Mapping
            Metadata; values are converted to str (floats with ``repr`` so they read back
            exactly, ints plainly, booleans as ``true``/``false``). ``hydrolab-log`` defaults to
            :data:`LOG_FORMAT_VERSION` and is then put first.
        path : str, optional
            Recorded as :attr:`path`.
        **columns : array_like
            The columns, e.g. ``t=..., u=..., ...`` (use ``**{"name": ...}`` for other names).

        Returns
        -------
        ExperimentLog

        Raises
        ------
        DataError
            As for the constructor.
        """
        if not isinstance(meta, Mapping):
            raise DataError(f"meta must be a mapping, got {type(meta).__name__}")
        text = {} if "hydrolab-log" in meta else {"hydrolab-log": str(LOG_FORMAT_VERSION)}
        text.update((key, number_text(value)) for key, value in meta.items())
        return cls(data=columns, meta=text, path=path)

    def with_meta(self, **updates) -> ExperimentLog:
        """Return a copy with metadata changed.

        Parameters
        ----------
        **updates
            ``key=value`` pairs (``**{"hydrolab-log": 1}`` for keys that are not identifiers),
            converted as in :meth:`from_arrays`. An existing key keeps its place, a new one is
            appended; a value of ``None`` removes the key.

        Returns
        -------
        ExperimentLog

        Raises
        ------
        DataError
            If the result is not a valid log (e.g. a required key removed).
        """
        meta = dict(self.meta)
        for key, value in updates.items():
            if value is None:
                meta.pop(key, None)
            else:
                meta[key] = number_text(value)
        return ExperimentLog(data=self.data, meta=meta, path=self.path)

    def slice(self, start: int, stop: int) -> ExperimentLog:
        """Return samples ``start:stop`` (Python slice semantics, negative indices allowed).

        Parameters
        ----------
        start, stop : int
            Sample indices.

        Returns
        -------
        ExperimentLog
            Same metadata and path; time is not shifted.

        Raises
        ------
        DataError
            If fewer than 2 samples remain.
        """
        start, stop = operator.index(start), operator.index(stop)
        rows = range(self.n)[start:stop]
        if len(rows) < 2:
            raise DataError(
                f"slice({start}, {stop}) of a {self.n}-sample log leaves {len(rows)} samples; "
                "a log needs at least 2"
            )
        part = {name: array[rows.start:rows.stop] for name, array in self.data.items()}
        return ExperimentLog(data=part, meta=self.meta, path=self.path)

    # -- access -------------------------------------------------------------------------------

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.data[name]
        except KeyError:
            raise KeyError(
                f"no column {name!r} in the log; columns: {', '.join(self.data)}"
            ) from None

    def get(self, name: str, default=None):
        """Column ``name``, or ``default`` if the log has no such column.

        Parameters
        ----------
        name : str
            Column name.
        default : optional
            Returned when the column is absent.

        Returns
        -------
        numpy.ndarray or the default
        """
        return self.data.get(name, default)

    def has(self, name: str) -> bool:
        """Whether the log has column ``name``.

        Parameters
        ----------
        name : str
            Column name.

        Returns
        -------
        bool
        """
        return name in self.data

    def __contains__(self, name) -> bool:
        return name in self.data

    def meta_float(self, key: str, default=None):
        """Metadata ``key`` as a float.

        Parameters
        ----------
        key : str
            Metadata key.
        default : optional
            Returned when the key is absent.

        Returns
        -------
        float or the default

        Raises
        ------
        DataError
            If the value is not a finite number; the message names the key.
        """
        if key not in self.meta:
            return default
        value = parse_float(self.meta[key])
        if value is None:
            raise DataError(
                f"metadata {key} = {self.meta[key]!r} is not a finite number", path=self.path
            )
        return value

    @property
    def columns(self) -> tuple:
        """Column names, in order."""
        return tuple(self.data)

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.data["t"].shape[0])

    @cached_property
    def dt(self) -> float:
        """Median time step of ``t`` (s): the sample period of the data."""
        return float(np.median(np.diff(self.data["t"])))

    @property
    def sample_rate(self) -> float:
        """Declared sample rate ``sample_rate_hz`` (Hz); within 1 % of ``1 / dt``."""
        return self.meta_float("sample_rate_hz")

    @property
    def mass(self) -> float:
        """Moving mass ``mass_kg`` (kg)."""
        return self.meta_float("mass_kg")

    @property
    def supply_pressure(self) -> float:
        """Nominal supply pressure ``supply_pressure_pa`` (Pa, absolute)."""
        return self.meta_float("supply_pressure_pa")

    @property
    def tank_pressure(self) -> float:
        """Nominal tank pressure ``tank_pressure_pa`` (Pa, absolute)."""
        return self.meta_float("tank_pressure_pa")

    @property
    def source(self) -> str:
        """Where the log came from (free text)."""
        return self.meta["source"]

    @property
    def is_synthetic(self) -> bool:
        """Whether ``source`` starts with "synthetic" (any case): a simulated log."""
        return self.source.lower().startswith("synthetic")

    t = property(lambda self: self.data["t"], doc="Time (s).")
    u = property(lambda self: self.data["u"], doc="Valve command (V).")
    us = property(lambda self: self.data["us"], doc="Spool position, LVDT (V).")
    xp = property(lambda self: self.data["xp"], doc="Piston position (m).")
    p1 = property(lambda self: self.data["p1"], doc="Chamber 1 pressure (Pa, absolute).")
    p2 = property(lambda self: self.data["p2"], doc="Chamber 2 pressure (Pa, absolute).")
    ps = property(lambda self: self.data["ps"], doc="Supply pressure (Pa, absolute).")
    pt = property(lambda self: self.data["pt"], doc="Tank pressure (Pa, absolute).")

    def __eq__(self, other):
        if not isinstance(other, ExperimentLog):
            return NotImplemented
        return (
            self.columns == other.columns
            and dict(self.meta) == dict(other.meta)
            and all(np.array_equal(self.data[c], other.data[c]) for c in self.columns)
        )

    __hash__ = None

    def __repr__(self):
        return (f"ExperimentLog(n={self.n}, columns={self.columns!r}, source={self.source!r}, "
                f"path={self.path!r})")
