"""One experiment prepared for identification: input, conditions, observed channels, hash."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hydrolab.errors import DataError, ParameterError
from hydrolab.io.logs import ExperimentLog, read_log

#: Channels that can be observed (docs/model.md §3.2: y = [xp, p1, p2, us]).
CHANNELS = ("xp", "p1", "p2", "us")


def check_channels(channels) -> tuple:
    """Validate a sequence (or comma-separated string) of observed channel names."""
    if isinstance(channels, str):
        channels = [c.strip() for c in channels.split(",") if c.strip()]
    channels = tuple(channels)
    bad = [c for c in channels if c not in CHANNELS]
    if bad or not channels:
        raise ParameterError(f"channels must be a non-empty subset of {', '.join(CHANNELS)}, "
                             f"got {', '.join(channels) or 'none'}")
    if len(set(channels)) != len(channels):
        raise ParameterError(f"channels repeat: {list(channels)}")
    return channels


def file_sha256(path) -> str:
    """SHA-256 (hex) of a file's bytes."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def log_sha256(log: ExperimentLog) -> str:
    """SHA-256 (hex) of a log's content: metadata (JSON) and column arrays (float64 bytes)."""
    h = hashlib.sha256()
    h.update(json.dumps(dict(log.meta), sort_keys=True).encode())
    for name in log.columns:
        h.update(name.encode())
        h.update(np.ascontiguousarray(log[name], dtype="<f8").tobytes())
    return h.hexdigest()


@dataclass(frozen=True, eq=False)
class ObservedExperiment:
    """An experiment log reduced to what the likelihood needs.

    Attributes
    ----------
    label : str
        Short name (file stem or the log's ``experiment`` metadata).
    u : ndarray (n,)
        Valve command (V), writable float64 (the simulator's compiled signature).
    t : ndarray (n,)
        Time (s).
    dt : float
        Sample period (s).
    mass, ps, pt : float
        Moving mass (kg) and nominal supply/tank pressures (Pa) from the metadata.
    ps_t, pt_t : ndarray (n,)
        The logged supply and tank pressures (used with ``supply="measured"``).
    first_row : ndarray (4,)
        ``xp, p1, p2, us`` of the first row.
    observed : dict channel -> ndarray (n,)
        The observed channels.
    sha256 : str
        Hash of the file's bytes (logs read from files) or of the log's content.
    source : str
        File path or ``"<memory>"``.
    truth : dict or None
        The true parameters recorded by the virtual test bed (synthetic logs only).
    true_x0 : dict or None
        The true initial state recorded by the virtual test bed.
    """

    label: str
    u: np.ndarray
    t: np.ndarray
    dt: float
    mass: float
    ps: float
    pt: float
    ps_t: np.ndarray
    pt_t: np.ndarray
    first_row: np.ndarray
    observed: dict
    sha256: str
    source: str
    truth: dict | None = None
    true_x0: dict | None = None

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.u.size)

    @classmethod
    def from_log(cls, log, channels=CHANNELS, *, label=None) -> ObservedExperiment:
        """Prepare a log (an :class:`~hydrolab.io.logs.ExperimentLog` or a path).

        Raises
        ------
        DataError
            If the file cannot be read (the reader rejects NaN, gaps, wrong units, ...) or the
            log has fewer than 10 samples.
        """
        path = None
        if not isinstance(log, ExperimentLog):
            path = Path(log)
            digest = file_sha256(path) if path.is_file() else None
            log = read_log(path)
        else:
            digest = None
        channels = check_channels(channels)
        if log.n < 10:
            raise DataError(f"a log for identification needs at least 10 samples, got {log.n}",
                            path=log.path)
        if digest is None:
            digest = file_sha256(log.path) if log.path and Path(log.path).is_file() else \
                log_sha256(log)
        if label is None:
            label = log.meta.get("experiment") or (Path(log.path).stem if log.path else "log")

        def col(name):
            return np.array(log[name], dtype=np.float64, copy=True)

        truth = true_x0 = None
        if log.is_synthetic:
            try:
                truth = json.loads(log.meta["truth"]) if "truth" in log.meta else None
                true_x0 = json.loads(log.meta["true_x0"]) if "true_x0" in log.meta else None
            except json.JSONDecodeError:
                truth = true_x0 = None
        return cls(label=str(label), u=col("u"), t=col("t"), dt=float(log.dt),
                   mass=float(log.mass), ps=float(log.supply_pressure),
                   pt=float(log.tank_pressure), ps_t=col("ps"), pt_t=col("pt"),
                   first_row=np.array([log["xp"][0], log["p1"][0], log["p2"][0],
                                       log["us"][0]], dtype=np.float64),
                   observed={c: col(c) for c in channels}, sha256=digest,
                   source=str(log.path) if log.path else "<memory>", truth=truth,
                   true_x0=true_x0)

    def describe(self) -> dict:
        """JSON-ready provenance of the experiment."""
        return {"label": self.label, "source": self.source, "sha256": self.sha256,
                "n": self.n, "dt": self.dt, "mass_kg": self.mass, "supply_pressure_pa": self.ps,
                "tank_pressure_pa": self.pt, "channels": list(self.observed)}
