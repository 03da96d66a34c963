"""Reference signals for the slider position: step, sine, ramp (triangle) or samples.

Text forms (the CLI's ``--reference``): ``step:SIZE`` (m), ``sine:AMP,FREQ`` (m, Hz),
``ramp:RATE`` (m/s) or a file: an experiment log with an ``xref`` column, or a CSV with a
header ``t,xref`` (s, m). References are absolute positions around ``offset`` (default
mid-stroke, 0.5 m) [INFERRED: the thesis shows the responses, not the signal definitions].
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from hydrolab._checks import check_real
from hydrolab.errors import DataError, ParameterError

KINDS = ("step", "sine", "ramp", "samples")


@dataclass(frozen=True)
class Reference:
    """A position reference ``xref(t)`` (m).

    Parameters
    ----------
    kind : {"step", "sine", "ramp", "samples"}
        ``step``: ``offset + size`` from ``t_step`` on; ``sine``: ``offset + amplitude
        sin(2π frequency t)``; ``ramp``: a triangle wave from ``offset`` at slope ``±rate``
        between ``offset ± span`` (a ramp that turns before the end stops); ``samples``:
        piecewise-linear through ``(t_samples, x_samples)``, held after the last sample.
    size, amplitude, frequency, rate, span, t_step, offset : float
        As above (m, m, Hz, m/s, m, s, m).
    t_samples, x_samples : tuple of float
        For ``samples``.

    Raises
    ------
    ParameterError
        Unknown kind, non-finite value, or a reference leaving the stroke (0.02, 0.98) m.
    """

    kind: str = "sine"
    size: float = 0.05
    amplitude: float = 0.1
    frequency: float = 0.5
    rate: float = 0.1
    span: float = 0.2
    t_step: float = 0.05
    offset: float = 0.5
    t_samples: tuple = field(default_factory=tuple)
    x_samples: tuple = field(default_factory=tuple)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ParameterError(f"reference kind must be one of {', '.join(KINDS)}, "
                                 f"got {self.kind!r}")
        for name in ("size", "amplitude", "frequency", "rate", "span", "t_step", "offset"):
            object.__setattr__(self, name, check_real(f"reference {name}", getattr(self, name)))
        if self.frequency < 0 or self.rate <= 0 or self.span <= 0 or self.t_step < 0:
            raise ParameterError("reference frequency and t_step must be >= 0, rate and span > 0")
        if self.kind == "samples":
            t = np.asarray(self.t_samples, dtype=float)
            x = np.asarray(self.x_samples, dtype=float)
            if t.ndim != 1 or t.size < 2 or t.shape != x.shape:
                raise ParameterError("a sampled reference needs >= 2 (t, xref) pairs")
            if not (np.all(np.isfinite(t)) and np.all(np.isfinite(x))):
                raise ParameterError("a sampled reference contains NaN or inf")
            if np.any(np.diff(t) <= 0):
                raise ParameterError("reference times must be strictly increasing")
            object.__setattr__(self, "t_samples", tuple(map(float, t)))
            object.__setattr__(self, "x_samples", tuple(map(float, x)))
            lo, hi = float(x.min()), float(x.max())
        elif self.kind == "step":
            lo, hi = sorted((self.offset, self.offset + self.size))
        elif self.kind == "sine":
            lo, hi = self.offset - abs(self.amplitude), self.offset + abs(self.amplitude)
        else:
            lo, hi = self.offset - self.span, self.offset + self.span
        if lo < 0.02 or hi > 0.98:
            raise ParameterError(f"reference spans [{lo:.4g}, {hi:.4g}] m; it must stay inside "
                                 "(0.02, 0.98) m, clear of the end stops")

    # -- construction ----------------------------------------------------------------------
    @classmethod
    def parse(cls, text: str) -> Reference:
        """Parse ``step:SIZE``, ``sine:AMP,FREQ``, ``ramp:RATE`` or a file path."""
        if not isinstance(text, str) or not text:
            raise ParameterError(f"reference must be a non-empty string, got {text!r}")
        head, sep, rest = text.partition(":")
        if sep and head in ("step", "sine", "ramp"):
            try:
                vals = [float(v) for v in rest.split(",")] if rest else []
            except ValueError:
                raise ParameterError(f"reference {text!r}: the values must be numbers") from None
            need = {"step": 1, "sine": 2, "ramp": 1}[head]
            if len(vals) != need:
                form = {"step": "step:SIZE", "sine": "sine:AMP,FREQ", "ramp": "ramp:RATE"}[head]
                raise ParameterError(f"reference {text!r}: expected {form}")
            if head == "step":
                return cls("step", size=vals[0])
            if head == "sine":
                return cls("sine", amplitude=vals[0], frequency=vals[1])
            return cls("ramp", rate=vals[0])
        path = Path(text)
        if path.suffix.lower() in (".csv", ".mat") or path.exists():
            return cls.from_file(path)
        raise ParameterError(f"reference {text!r}: expected step:SIZE, sine:AMP,FREQ, "
                             "ramp:RATE or a .csv file")

    @classmethod
    def from_file(cls, path) -> Reference:
        """Read a sampled reference: an experiment log with ``xref``, or a ``t,xref`` CSV.

        Raises
        ------
        DataError
            Malformed, missing or unreadable file (named, with the line).
        """
        from hydrolab.io.references import read_reference

        path = Path(path)
        t, x = read_reference(path)
        try:
            return cls("samples", t_samples=tuple(t), x_samples=tuple(x))
        except ParameterError as exc:
            raise DataError(str(exc), path=path) from None

    # -- evaluation ------------------------------------------------------------------------
    def sample(self, t) -> np.ndarray:
        """``xref`` at times ``t`` (s)."""
        t = np.asarray(t, dtype=float)
        if self.kind == "step":
            return np.where(t >= self.t_step - 1e-12, self.offset + self.size, self.offset)
        if self.kind == "sine":
            return self.offset + self.amplitude * np.sin(2.0 * np.pi * self.frequency * t)
        if self.kind == "ramp":
            period = 4.0 * self.span / self.rate
            ph = np.mod(t + 0.25 * period, period) / period  # 0.25: start at offset, going up
            tri = 4.0 * np.abs(ph - 0.5) - 1.0               # -1 .. 1 triangle
            return self.offset - self.span * tri
        return np.interp(t, self.t_samples, self.x_samples)

    @property
    def duration(self) -> float | None:
        """Length of a sampled reference (s); ``None`` for the generated ones."""
        return self.t_samples[-1] - self.t_samples[0] if self.kind == "samples" else None

    def describe(self) -> str:
        """Short text (the CLI form where there is one)."""
        if self.kind == "step":
            return f"step:{self.size:g}"
        if self.kind == "sine":
            return f"sine:{self.amplitude:g},{self.frequency:g}"
        if self.kind == "ramp":
            return f"ramp:{self.rate:g}"
        return f"samples ({len(self.t_samples)} points)"

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in ("kind", "size", "amplitude", "frequency", "rate",
                                            "span", "t_step", "offset")}
        if self.kind == "samples":
            d["t_samples"] = list(self.t_samples)
            d["x_samples"] = list(self.x_samples)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> Reference:
        d = dict(d)
        d["t_samples"] = tuple(d.get("t_samples", ()))
        d["x_samples"] = tuple(d.get("x_samples", ()))
        return cls(**d)
