"""Environments of the slave: the test ball, a stiff wall, free space (docs/model.md §12.4).

Each environment gives the contact force on the slider along its axis (N, ``F ≤ 0``: the
object pushes the slider back, never pulls) as a Hunt–Crossley law

    ``F = −(k δⁿ + λ δⁿ δ̇)``,   ``δ = xp − x_c > 0``  (0 out of contact),

which is exactly the plant's contact model (:func:`hydrolab.plant.kernels.contact_force`), so the
plant integrates it inside its RK4 sub-steps as an external load: :meth:`contact_tuple` hands the
plant its ``(x_c, k, n, λ)``. The F/T sensor sits between the slider and the object: the wrench
it feels is ``Fz = F`` along its z axis (the slider axis; ATI sign convention, compression
negative) plus the moments of the contact point's small offset, as in the dynamic test of
:mod:`hydrolab.calibration.dynamic` (whose offset is reused).

The parameters of the thesis's ball (Table 10 "The ball specifications") were not found
(docs/model.md §15 Q11). :class:`TestBall` is their stand-in, in one place: a solid rubber ball ∅ 65
mm
(docs/model.md §12.4) pressed against a rigid plate — Hertz gives ``n = 3/2`` and
``k = (4/3) E* √R``, ``E* = E/(1 − ν²)`` — with the Hunt–Crossley damping tied to a coefficient
of restitution ``e`` at an impact speed ``v_i`` by ``λ = α k``, ``α = 3(1 − e)/(2 v_i)``. Every
number is INFERRED. It is softer than the ball of the calibration dynamic test
(:class:`hydrolab.calibration.dynamic.BallContact`, ``k = 2·10⁷ N/m^1.5``): through a 2.5×
position scaling a 0.03 mm PHANTOM step moves the slider 75 µm, which on that ball is a ≈100 N
force step at 2 mm — coarser than the operator can feel; :meth:`TestBall.from_ball_contact`
builds that ball for comparison.

References
----------
.. [1] K. H. Hunt, F. R. E. Crossley, "Coefficient of restitution interpreted as damping in
       vibroimpact", *J. Appl. Mech.* 42(2), 440–445, 1975.
.. [2] D. W. Marhefka, D. E. Orin, "A compliant contact model with nonlinear damping for
       simulation of robotic systems", *IEEE Trans. SMC-A* 29(6), 566–572, 1999 (α = 3(1−e)/2v).
.. [3] K. L. Johnson, *Contact Mechanics*, Cambridge University Press, 1985 (Hertz, §4.2).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from hydrolab._checks import check_real, lookup
from hydrolab.calibration.dynamic import BallContact
from hydrolab.errors import ParameterError

__all__ = ["TestBall", "StiffWall", "FreeSpace", "ENVIRONMENTS", "get_environment",
           "hunt_crossley_force", "sensor_wrench", "SENSOR_OFFSET"]

#: Contact point in the sensor frame (m), the dynamic test's choice (x, y ≠ 0 give Tx, Ty).
SENSOR_OFFSET = tuple(BallContact().offset)


def hunt_crossley_force(xp, vp, x_c: float, k: float, n: float, lam: float) -> np.ndarray:
    """Hunt–Crossley force on the slider (N, ≤ 0), vectorised; equals the plant's
    :func:`~hydrolab.plant.kernels.contact_force` for the tuple ``(x_c, k, n, lam)``."""
    xp = np.asarray(xp, float)
    vp = np.asarray(vp, float)
    d = np.clip(xp - x_c, 0.0, None)
    dn = d ** n
    f = k * dn + lam * dn * vp
    return np.where((d > 0) & (f > 0), -f, 0.0)


def sensor_wrench(F, offset=SENSOR_OFFSET) -> np.ndarray:
    """The wrench (n, 6) the F/T sensor feels for axial contact forces ``F`` (n,) (N).

    Force ``(0, 0, F)`` applied at ``offset`` (m) in the sensor frame: moments ``r × F``.
    """
    F = np.atleast_1d(np.asarray(F, float))
    r = np.asarray(offset, float)
    out = np.zeros((F.size, 6))
    out[:, 2] = F
    out[:, 3] = r[1] * F
    out[:, 4] = -r[0] * F
    return out


class _Contact:
    """Shared behaviour of the Hunt–Crossley environments."""

    gap: float
    n: float

    @property
    def k(self) -> float:  # pragma: no cover - overridden
        raise NotImplementedError

    @property
    def lam(self) -> float:  # pragma: no cover - overridden
        raise NotImplementedError

    def surface(self, x_start: float) -> float:
        """Absolute position (m) of the object's surface for a slider starting at ``x_start``."""
        return float(x_start) + self.gap

    def contact_tuple(self, x_start: float):
        """The plant's contact model ``(x_c, k, n, λ)`` (:func:`hydrolab.plant.simulate`)."""
        return (self.surface(x_start), self.k, self.n, self.lam)

    def force(self, xp, vp, x_start: float) -> np.ndarray:
        """Contact force on the slider (N, ≤ 0) at positions ``xp`` and velocities ``vp``."""
        return hunt_crossley_force(xp, vp, *self.contact_tuple(x_start))

    def static_force(self, penetration) -> np.ndarray:
        """Magnitude of the static force (N, ≥ 0) at a penetration ``δ`` (m): ``k δⁿ``."""
        d = np.clip(np.asarray(penetration, float), 0.0, None)
        return self.k * d ** self.n

    def static_penetration(self, force) -> np.ndarray:
        """Penetration (m) that holds a static force magnitude ``force`` (N): ``(F/k)^(1/n)``."""
        f = np.clip(np.asarray(force, float), 0.0, None)
        return (f / self.k) ** (1.0 / self.n)

    def static_stiffness(self, penetration) -> np.ndarray:
        """Tangent stiffness ``n k δ^(n−1)`` (N/m) at a penetration ``δ``."""
        d = np.clip(np.asarray(penetration, float), 0.0, None)
        return self.n * self.k * d ** (self.n - 1.0)


@dataclasses.dataclass(frozen=True)
class TestBall(_Contact):
    """The test ball of the haptic test (§7.7, Fig. 31; Table 10 stand-in) [INFERRED].

    Parameters
    ----------
    diameter : float
        m; ∅ 65 mm (docs/model.md §12.4).
    youngs_modulus : float
        Pa; 6 MPa (a soft solid rubber, Shore A ≈ 50).
    poisson : float
        0.49 (rubber is nearly incompressible).
    restitution : float
        Coefficient of restitution ``e`` at ``impact_speed`` (0.8).
    impact_speed : float
        m/s at which ``e`` holds (0.05, the speed of a slow teleoperated approach).
    gap : float
        Distance (m) from the slider's start position to the ball surface (0.02).
    n : float
        Exponent (3/2, Hertz).
    """

    __test__ = False   # not a pytest class despite its name

    diameter: float = 0.065
    youngs_modulus: float = 6e6
    poisson: float = 0.49
    restitution: float = 0.8
    impact_speed: float = 0.05
    gap: float = 0.02
    n: float = 1.5
    name: str = "test ball"
    _k: float | None = None
    _lam: float | None = None

    def __post_init__(self):
        check_real("TestBall.diameter", self.diameter, low=0, low_open=True)
        check_real("TestBall.youngs_modulus", self.youngs_modulus, low=0, low_open=True)
        check_real("TestBall.impact_speed", self.impact_speed, low=0, low_open=True)
        check_real("TestBall.gap", self.gap, low=0)
        check_real("TestBall.n", self.n, low=1)
        if not (isinstance(self.poisson, (int, float)) and 0 <= self.poisson < 0.5):
            raise ParameterError(f"TestBall.poisson must lie in [0, 0.5), got {self.poisson!r}")
        if not (isinstance(self.restitution, (int, float)) and 0 < self.restitution <= 1):
            raise ParameterError(f"TestBall.restitution must lie in (0, 1], got "
                                 f"{self.restitution!r}")

    @property
    def radius(self) -> float:
        return 0.5 * self.diameter

    @property
    def k(self) -> float:
        """Hertz stiffness ``(4/3) E/(1 − ν²) √R`` (N/m^1.5), unless given explicitly."""
        if self._k is not None:
            return float(self._k)
        return 4.0 / 3.0 * self.youngs_modulus / (1 - self.poisson ** 2) * math.sqrt(self.radius)

    @property
    def alpha(self) -> float:
        """Hunt–Crossley damping factor ``α = 3(1 − e)/(2 v_i)`` (s/m)."""
        return 3.0 * (1.0 - self.restitution) / (2.0 * self.impact_speed)

    @property
    def lam(self) -> float:
        """Plant damping coefficient ``λ = α k`` (N·s/m^(n+1)), unless given explicitly."""
        return float(self._lam) if self._lam is not None else self.alpha * self.k

    @classmethod
    def from_ball_contact(cls, ball: BallContact | None = None) -> TestBall:
        """The ball of the calibration dynamic test (its ``k``, ``n``, ``lam``, ``gap``)."""
        b = BallContact() if ball is None else ball
        # BallContact.lam is the Hunt–Crossley α (s/m); the plant coefficient is α·k
        return cls(gap=b.gap, n=b.n, _k=b.k, _lam=b.k * b.lam, name="dynamic-test ball")

    def table(self) -> list[tuple[str, str]]:
        """The ball table (Table 10 stand-in): quantity, value."""
        return [
            ("Diameter", f"{self.diameter * 1e3:.0f} mm"),
            ("Material", "solid rubber (INFERRED)"),
            ("Young's modulus E", f"{self.youngs_modulus / 1e6:g} MPa"),
            ("Poisson's ratio ν", f"{self.poisson:g}"),
            ("Contact law", "Hunt–Crossley F = k δⁿ + λ δⁿ δ̇"),
            ("Exponent n", f"{self.n:g} (Hertz)"),
            ("Stiffness k", f"{self.k:.4g} N/m^{self.n:g}"),
            ("Restitution e (at v_i)", f"{self.restitution:g} (at {self.impact_speed:g} m/s)"),
            ("Damping λ = α k", f"{self.lam:.4g} N·s/m^{self.n + 1:g} (α = {self.alpha:.3g} s/m)"),
            ("Gap to slider start", f"{self.gap * 1e3:g} mm"),
            ("Force at 10 mm", f"{float(self.static_force(0.01)):.0f} N"),
        ]


@dataclasses.dataclass(frozen=True)
class StiffWall(_Contact):
    """A stiff wall: Hunt–Crossley with ``n = 1`` (a linear spring whose damping grows with the
    penetration, so the force is continuous at impact) [INFERRED].

    Parameters
    ----------
    stiffness : float
        N/m; 2·10⁷ (a steel plate on a stiff mount). Stiffer walls need the plant's RK4 to
        resolve ``√(k/m)``: at 210 kg and 1 ms, 2·10⁷ N/m gives ω·h ≈ 0.3.
    alpha : float
        Hunt–Crossley damping factor (s/m); ``λ = α k``.
    gap : float
        m from the slider's start position.
    """

    stiffness: float = 2e7
    alpha: float = 2.0
    gap: float = 0.02
    n: float = 1.0
    name: str = "stiff wall"

    def __post_init__(self):
        check_real("StiffWall.stiffness", self.stiffness, low=0, low_open=True)
        check_real("StiffWall.alpha", self.alpha, low=0)
        check_real("StiffWall.gap", self.gap, low=0)
        if self.n != 1.0:
            raise ParameterError("StiffWall.n must be 1")

    @property
    def k(self) -> float:
        return float(self.stiffness)

    @property
    def lam(self) -> float:
        return self.alpha * self.stiffness


@dataclasses.dataclass(frozen=True)
class FreeSpace:
    """No object: the slider moves freely (zero contact force)."""

    name: str = "free space"
    gap: float = math.inf

    def contact_tuple(self, x_start: float):
        return None

    def surface(self, x_start: float) -> float:
        return math.inf

    def force(self, xp, vp, x_start: float) -> np.ndarray:
        return np.zeros(np.broadcast(np.asarray(xp), np.asarray(vp)).shape)


#: The environments by name (scenarios pick from these).
ENVIRONMENTS = {"ball": TestBall(), "wall": StiffWall(), "free": FreeSpace()}


def get_environment(name: str):
    """An environment of :data:`ENVIRONMENTS` by name."""
    return lookup("environment", name, ENVIRONMENTS)
