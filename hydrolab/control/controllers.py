"""Linear controllers with one interface and a parameter vector (docs/model.md §4.2).

:class:`ControllerSpec` fixes the structure (P, PI, PD, PID, lead–lag), the sample period, the
valve saturation (±10 V, docs/model.md §4.3), the derivative filter and the anti-windup;
:class:`Gains`
is a validated parameter vector θ for it; :class:`Controller` is the running controller
(``u = ctrl.step(ref, y)``) built on the compiled laws of :mod:`hydrolab.control.law`, the very
code the closed-loop kernels run on the simulator.

The structure is a configuration item because the thesis does not say which one it tuned
(docs/model.md §4.2, open question Q5) [INFERRED]: the BF-PSO script it builds on tunes (Kp, Kd);
the
notation list has K, T, τ1, τ2. Default search boxes are INFERRED from this plant: docs/model.md
§4.3
finds Kp up to 400 V/m useful for steps; on a 0.1 m, 0.5 Hz sine the chambers cavitate
(pressure below 0) beyond Kp ≈ 150-200 V/m or Kd ≈ 3 V s/m, and the loop becomes a saturated
limit cycle beyond Kp ≈ 800 V/m; integral action up to 5000 V/(m s) pays on the sine.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from hydrolab._checks import check_positive
from hydrolab.control import law
from hydrolab.errors import ParameterError

#: kind -> (law code, gain names, units, default search box)
KINDS: dict[str, tuple[int, tuple[str, ...], tuple[str, ...], tuple[tuple[float, float], ...]]] = {
    "p": (law.P, ("Kp",), ("V/m",), ((0.0, 400.0),)),
    "pi": (law.PI, ("Kp", "Ki"), ("V/m", "V/(m s)"), ((0.0, 400.0), (0.0, 5000.0))),
    "pd": (law.PD, ("Kp", "Kd"), ("V/m", "V s/m"), ((0.0, 400.0), (0.0, 5.0))),
    "pid": (law.PID, ("Kp", "Ki", "Kd"), ("V/m", "V/(m s)", "V s/m"),
            ((0.0, 400.0), (0.0, 5000.0), (0.0, 5.0))),
    "leadlag": (law.LEADLAG, ("K", "tau1", "tau2"), ("V/m", "s", "s"),
                ((0.0, 400.0), (0.0, 0.1), (0.0005, 0.05))),
}
ANTIWINDUP = {"none": law.AW_NONE, "clamp": law.AW_CLAMP, "backcalc": law.AW_BACKCALC}
DERIVATIVE_ON = ("error", "measurement")


@dataclass(frozen=True)
class ControllerSpec:
    """Structure and fixed settings of a linear controller.

    Parameters
    ----------
    kind : {"p", "pi", "pd", "pid", "leadlag"}
        ``p``: ``u = Kp e``; ``pi``/``pd``/``pid``: parallel form ``u = Kp e + Ki ∫e dt +
        Kd de/dt`` (filtered derivative); ``leadlag``: ``C(s) = K (τ1 s + 1)/(τ2 s + 1)``.
        Gain vectors θ in the order of :attr:`gain_names`.
    dt : float
        Sample period (s); default 1 ms (the 1 kHz loop of the thesis).
    u_max : float
        Valve command saturation (V); default 10 V (docs/model.md §4.3).
    derivative_filter : float
        Time constant ``Tf`` (s) of the derivative filter ``Kd s/(Tf s + 1)``; default 5 ms.
    antiwindup : {"clamp", "backcalc", "none"}
        Anti-windup of the integral term (conditional integration, back-calculation); for
        lead–lag any value but ``"none"`` feeds the saturated output back.
    tracking_time : float
        Back-calculation time constant ``Tt`` (s); default 50 ms.
    derivative_on : {"error", "measurement"}
        Differentiate ``e`` (default; gives a reference-rate feed-forward in tracking) or
        ``−y`` (no derivative kick on reference steps).

    Raises
    ------
    ParameterError
        On an unknown kind or option, or a non-positive time.
    """

    kind: str = "pid"
    dt: float = 1e-3
    u_max: float = 10.0
    derivative_filter: float = 0.005
    antiwindup: str = "clamp"
    tracking_time: float = 0.05
    derivative_on: str = "error"

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ParameterError(f"controller kind must be one of {', '.join(KINDS)}, "
                                 f"got {self.kind!r}")
        if self.antiwindup not in ANTIWINDUP:
            raise ParameterError(f"antiwindup must be one of {', '.join(ANTIWINDUP)}, "
                                 f"got {self.antiwindup!r}")
        if self.derivative_on not in DERIVATIVE_ON:
            raise ParameterError(f"derivative_on must be 'error' or 'measurement', "
                                 f"got {self.derivative_on!r}")
        for name in ("dt", "u_max", "derivative_filter", "tracking_time"):
            object.__setattr__(self, name, check_positive(name, getattr(self, name)))
        if self.dt > 0.1:
            raise ParameterError(f"dt = {self.dt} s is too coarse (expected <= 0.1 s)")

    @property
    def code(self) -> int:
        """Integer law code used by the kernels."""
        return KINDS[self.kind][0]

    @property
    def gain_names(self) -> tuple[str, ...]:
        """Names of the entries of θ."""
        return KINDS[self.kind][1]

    @property
    def gain_units(self) -> tuple[str, ...]:
        """Units of the entries of θ."""
        return KINDS[self.kind][2]

    @property
    def n_gains(self) -> int:
        """Length of θ."""
        return len(self.gain_names)

    @property
    def default_bounds(self) -> tuple[tuple[float, float], ...]:
        """The default search box of θ [INFERRED, see the module docstring]."""
        return KINDS[self.kind][3]

    def pack(self) -> np.ndarray:
        """Settings array of the compiled laws (layout :data:`hydrolab.control.law.CS`)."""
        return law.CS.pack(u_max=self.u_max, derivative_filter=self.derivative_filter,
                           antiwindup=ANTIWINDUP[self.antiwindup],
                           tracking_time=self.tracking_time,
                           derivative_on=0.0 if self.derivative_on == "error" else 1.0)

    def gains(self, *values, **named) -> Gains:
        """Build validated :class:`Gains` for this structure, by position or by name."""
        if values and named:
            raise ParameterError("give the gains by position or by name, not both")
        if named:
            unknown = sorted(set(named) - set(self.gain_names))
            missing = [n for n in self.gain_names if n not in named]
            if unknown or missing:
                raise ParameterError(f"{self.kind} gains are {', '.join(self.gain_names)}; "
                                     f"unknown {unknown}, missing {missing}")
            values = tuple(named[n] for n in self.gain_names)
        if len(values) == 1 and np.ndim(values[0]) == 1:
            values = tuple(values[0])
        return Gains(self.kind, tuple(values))

    def to_dict(self) -> dict:
        """Plain-JSON form."""
        return {"kind": self.kind, "dt": self.dt, "u_max": self.u_max,
                "derivative_filter": self.derivative_filter, "antiwindup": self.antiwindup,
                "tracking_time": self.tracking_time, "derivative_on": self.derivative_on}

    @classmethod
    def from_dict(cls, d: dict) -> ControllerSpec:
        """Inverse of :meth:`to_dict`."""
        return cls(**d)


@dataclass(frozen=True)
class Gains:
    """A parameter vector θ of a controller structure.

    Parameters
    ----------
    kind : str
        Controller kind (see :class:`ControllerSpec`).
    values : tuple of float
        θ in the order of the kind's gain names; finite numbers. Signs are not restricted
        (a negative gain is a legal — if unwise — candidate; the switch's gate judges it).

    Raises
    ------
    ParameterError
        Unknown kind, wrong length, non-finite value.
    """

    kind: str
    values: tuple = field(default_factory=tuple)

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ParameterError(f"gains kind must be one of {', '.join(KINDS)}, "
                                 f"got {self.kind!r}")
        names = KINDS[self.kind][1]
        try:
            vals = tuple(float(v) for v in self.values)
        except (TypeError, ValueError):
            raise ParameterError(f"gains must be numbers, got {self.values!r}") from None
        if len(vals) != len(names):
            raise ParameterError(f"{self.kind} needs {len(names)} gains ({', '.join(names)}), "
                                 f"got {len(vals)}")
        if not all(math.isfinite(v) for v in vals):
            raise ParameterError(f"gains must be finite, got {vals}")
        object.__setattr__(self, "values", vals)

    @property
    def names(self) -> tuple[str, ...]:
        """Gain names."""
        return KINDS[self.kind][1]

    def as_array(self) -> np.ndarray:
        """θ as a float array."""
        return np.array(self.values, dtype=np.float64)

    def as_dict(self) -> dict[str, float]:
        """``{name: value}``."""
        return dict(zip(self.names, self.values, strict=True))

    def __str__(self) -> str:
        return ", ".join(f"{n}={v:.6g}" for n, v in self.as_dict().items())


class Controller:
    """A running controller: ``u = ctrl.step(ref, y)`` at the spec's sample period.

    Parameters
    ----------
    spec : ControllerSpec
    gains : Gains or array_like
        Initial θ.

    Notes
    -----
    :meth:`step` calls the compiled law (:func:`hydrolab.control.law.law_step`), so a
    controller here and a candidate in :func:`hydrolab.control.loop.eval_batch` compute the
    same numbers. :meth:`set_gains` changes θ without resetting the state: the integral and
    derivative states hold the *terms* (gains inside), so the change is bumpless apart from
    ``ΔKp·e`` (the switch blends θ to remove that, docs/model.md §8.2 step 5).
    """

    def __init__(self, spec: ControllerSpec, gains):
        if not isinstance(spec, ControllerSpec):
            raise ParameterError("spec must be a ControllerSpec")
        self.spec = spec
        self._cs = spec.pack()
        self._code = spec.code
        self._out = np.zeros(2)
        self.state = law.new_state()
        self.set_gains(gains)
        self.raw = 0.0

    def set_gains(self, gains) -> None:
        """Replace θ (no state reset)."""
        if isinstance(gains, Gains):
            if gains.kind != self.spec.kind:
                raise ParameterError(f"gains of kind {gains.kind!r} for a {self.spec.kind!r} "
                                     "controller")
            g = gains.as_array()
        else:
            g = Gains(self.spec.kind, tuple(np.asarray(gains, dtype=float).ravel())).as_array()
        self.theta = g

    def reset(self) -> None:
        """Clear the controller state."""
        self.state = law.new_state()
        self.raw = 0.0

    def step(self, ref: float, y: float) -> float:
        """One sample: the saturated valve command (V); :attr:`raw` holds the unsaturated one."""
        law.law_step(self._code, self.theta, self.state, float(ref) - float(y), float(y),
                     self.spec.dt, self._cs, self._out)
        self.raw = float(self._out[0])
        return float(self._out[1])
