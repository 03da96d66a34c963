"""A simulator that learns the real plant as it runs: streaming estimates of the parameters
that drift — supply pressure, moving mass, Coulomb friction Fc, viscous friction kv and the
valve flow coefficient cs — from the logged real signals [INFERRED: the thesis runs the
simulator in parallel with the real system (Figs. 3-4) but does not say how it is kept true].

* ``ps`` is measured (the supply transducer): a first-order filter of the reading, with the
  standard error of its noise.
* ``m, kv`` by recursive least squares with exponential forgetting on the equation of
  motion (Eq. 2 with the LuGre friction of Eqs. 3-5):
  ``p1 A1 − p2 A2 − (σ0 z − σ1 r(v) z) − σ1 v = m a + kv v``, where ``z`` is a bristle
  observer (Eq. 4 driven by the encoder's velocity, the simulator's Fc, Fs, vs, σ0) and
  ``r(v) = |v| σ0 / g(v)`` its relaxation rate. Every signal is passed through the same
  third-order state-variable filter ``ω³/(s + ω)³`` (Young's SVF): ``a`` and ``v`` are
  states of the filtered encoder signal, never numerical differences of a noisy encoder,
  and the σ1 v term uses the filter's velocity too (the dirty derivative of the observer
  would lag it). With the model equal to the truth the estimates are unbiased (measured:
  m within 0.5 %, kv within 6 %; ``tests/control/test_learning.py``). When the real σ1
  differs from the simulator's, ``kv`` absorbs the difference (an effective viscous
  coefficient: what the simulator needs). ``Fc`` is *not identifiable* from these signals
  with Table 2's LuGre values: the bristle stiffness σ0 = 1521 N/m is so low that the
  bristle never reaches its steady deflection ``g/σ0 ≈ 2 m`` and Fc enters only through the
  slow relaxation rate; it keeps the simulator's value (a friction increase shows up in
  ``kv`` and ``m`` instead).
* ``cs`` and the effective bulk modulus (``Emax`` of Eq. 10) by one RLS on the two chamber
  flow balances (Eq. 6 and Eq. 9 rearranged):
  ``cs φ1 − κ V1 dG1/dt = A1 v + Li (p1 − p2) + l1 (p1 − pt)`` and
  ``cs φ2 + κ V2 dG2/dt = A2 v + Li (p1 − p2) − l2 (p2 − pt)``, with ``φ = us sign(Δp)
  sqrt|Δp|`` across the open metering edge (Eq. 6), ``G(p) = ∫ dp/β(p)`` the compressibility
  potential of the simulator's Eq. 10 (so ``V dG/dt = (V/β) ṗ``; summed sample by sample
  with β at the midpoint of the *measured* pressures) and ``κ = Emax_sim / Emax_real``
  (Eq. 10 is proportional to Emax), all filtered alike. Taking β at the filtered pressures
  instead biased the estimate by up to +7 % at the ramp's reversals (measured, seed 1), the
  log law being curved where the pressures swing. The oil's stiffness sets the hydraulic
  natural frequency: measured on the mass scenario (seed 2, from 7 s), the offline-tuned PID
  rings at 8 Hz on the real plant after the mass step (1.9e-6 m² s over 2.5 s); the
  simulator with the learned mass, kv and cs but its own Emax (8 % stiffer than the real
  oil) predicts 0.26e-6 m² s there, with the real Emax 2.1e-6. So the gate saw no gain to be
  had [INFERRED: the thesis identifies Emax offline only].

Samples near a velocity reversal (|v| below ``v_min``) are skipped in the friction regression:
there the bristle's pre-sliding dynamics (Eq. 4), which the steady friction law ignores,
dominate. The covariance of each RLS, scaled by its running residual variance, gives the
standard errors; :meth:`PlantLearner.draws` turns them into parameter sets for the gate.

References
----------
.. [1] L. Ljung, *System Identification: Theory for the User*, 2nd ed., Prentice Hall, 1999
       (§11.2: recursive least squares with a forgetting factor).
.. [2] P. C. Young, "Parameter estimation for continuous-time models — a survey",
       Automatica 17(1), 23-39, 1981 (state-variable filters).
.. [3] C. Canudas de Wit, H. Olsson, K. J. Åström, P. Lischinsky, IEEE TAC 40(3), 1995 (LuGre).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hydrolab.errors import ParameterError
from hydrolab.plant.model import bulk_modulus
from hydrolab.plant.params import ServoParams

#: the parameters the learner tracks, in the order of :attr:`PlantLearner.names`
LEARNED = ("ps", "m", "Fc", "kv", "cs", "Emax")
#: smallest filtered orifice regressor |us sqrt(Δp)| used in the flow regression (V Pa^½):
#: a closed spool carries no information on cs
PHI_MIN = 20.0
#: time constant of the bristle observer's velocity (dirty derivative of the encoder, s)
TAU_V = 0.003


@dataclass(frozen=True)
class LearnerSettings:
    """Settings of :class:`PlantLearner` [INFERRED; chosen for the 1 kHz rig and its sensors].

    Parameters
    ----------
    omega : float
        Corner of the state-variable filter (rad/s); default 60.
    memory : float
        Forgetting time constant of the RLS (s): ``λ = 1 − dt/memory``; default 1.
    flow_memory : float
        Forgetting time constant (s) of the flow-balance RLS (``cs`` and ``Emax``: the
        valve's and the oil's properties, which drift slowly if at all); default 5 [INFERRED:
        measured with 1 s, the Emax estimate swung ±7 % with the excitation of the chamber
        pressures' rates (the quiet stretches of a ramp excite them little)].
    v_min : float
        Friction regression skips samples with |v| below this (m/s); default 0.02.
    v_eps : float
        Width of the smooth sign (m/s); default 0.005.
    tau_ps : float
        Time constant of the supply-pressure filter (s); default 0.02.
    warmup : float
        Time (s) before the estimates are used (the filters settle); default 0.5.
    change_rel : float
        A relative move of any estimate by more than this since the last model version makes
        a new version (the switch forgets penalties of the old model); default 0.03.
    enabled : bool
        ``False``: the simulator keeps its initial parameters (the ablation).
    used : tuple of str
        The estimates the learned simulator takes over: default ``ps, m, kv, cs, Emax``
        (all but the unidentifiable ``Fc``).
    """

    omega: float = 30.0
    memory: float = 1.0
    flow_memory: float = 5.0
    v_min: float = 0.02
    v_eps: float = 0.005
    tau_ps: float = 0.02
    warmup: float = 0.5
    change_rel: float = 0.03
    enabled: bool = True
    used: tuple = ("ps", "m", "kv", "cs", "Emax")

    def __post_init__(self):
        if not set(self.used) <= set(LEARNED):
            raise ParameterError(f"LearnerSettings.used must be among {LEARNED}, got {self.used}")
        for name in ("omega", "memory", "flow_memory", "v_min", "v_eps", "tau_ps", "warmup",
                     "change_rel"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) \
                    or v <= 0:
                raise ParameterError(f"LearnerSettings.{name} must be a number > 0, got {v!r}")
        if not isinstance(self.enabled, bool):
            raise ParameterError("LearnerSettings.enabled must be True or False")


class _SVF:
    """Third-order state-variable filter ``ω³/(s + ω)³`` of several signals (exact ZOH
    discretisation of its companion form): ``y``, ``dy``, ``d2y`` per signal are all states
    of the one filter, so the filtered equation of motion holds between them exactly.

    A second-order filter ``ω²/(s + ω)²`` cannot give a consistent second derivative: its
    ``d²y = ω²(u − y) − 2ω dy`` takes the raw, unfiltered input (noise enters unattenuated)
    and, after the ZOH update, is one sample out of step with ``y`` and ``dy``. Measured on
    noise-free test-bed signals with the model equal to the truth (seed 1, 0.5 Hz sine):
    ``m`` +6 % and ``kv`` ×5.5 from the second-order filter, +0.02 % and +0.5 % from this
    one at ω = 30 rad/s (the remaining bias grows with ω: ZOH of the signals' fast content).
    """

    def __init__(self, n, omega, dt):
        from scipy.linalg import expm

        w = float(omega)
        A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-w**3, -3.0 * w**2, -3.0 * w]])
        M = np.zeros((4, 4))
        M[:3, :3] = A * dt
        M[2, 3] = w**3 * dt
        E = expm(M)
        self.AdT, self.bd, self.w = E[:3, :3].T.copy(), E[:3, 3].copy(), w
        self.x = np.zeros((n, 3))
        self.started = False

    def reset(self, values):
        self.x[:, 0] = values
        self.x[:, 1:] = 0.0
        self.started = True

    def update(self, values):
        if not self.started:
            self.reset(values)
        self.x = self.x @ self.AdT + np.outer(values, self.bd)

    @property
    def y(self):
        return self.x[:, 0]

    @property
    def dy(self):
        return self.x[:, 1]

    @property
    def d2y(self):
        return self.x[:, 2]


class _RLS:
    """Recursive least squares with forgetting ``lam`` and a running residual variance, in
    units of the initial values ``theta0`` (so the prior covariance ``p0`` is relative)."""

    def __init__(self, theta0, p0, lam):
        self.scale = np.array(theta0, dtype=float)
        self.t = np.ones_like(self.scale)
        self.P = np.eye(self.scale.size) * float(p0)
        self.lam = lam
        self.s2 = None
        self.n = 0

    @property
    def theta(self):
        return self.t * self.scale

    def update(self, phi, y):
        phi = np.asarray(phi, dtype=float) * self.scale
        nrm = float(np.sqrt(phi @ phi))  # each row normalised: prior and data on one scale
        if nrm <= 0.0:
            return
        phi = phi / nrm
        y = y / nrm
        Pphi = self.P @ phi
        den = self.lam + phi @ Pphi
        k = Pphi / den
        r = y - phi @ self.t
        self.t = self.t + k * r
        self.P = (self.P - np.outer(k, Pphi)) / self.lam
        self.P = 0.5 * (self.P + self.P.T)
        self.s2 = r * r if self.s2 is None else self.lam * self.s2 + (1 - self.lam) * r * r
        self.n += 1

    def std(self):
        s2 = 0.0 if self.s2 is None else self.s2
        return np.sqrt(np.maximum(np.diag(self.P) * s2, 0.0)) * np.abs(self.scale)


class PlantLearner:
    """Streaming estimates of ``ps, m, Fc, kv, cs, Emax`` from the measured real signals.

    Parameters
    ----------
    params : ServoParams
        The simulator's parameters: the initial estimates and the fixed ones (areas, volumes,
        bulk modulus, Fs, vs, leakages).
    dt : float
        Sample period (s).
    settings : LearnerSettings, optional

    Attributes
    ----------
    version : int
        Increments when an estimate has moved by more than ``change_rel`` since the last
        version.
    """

    names = LEARNED

    def __init__(self, params: ServoParams, dt: float, settings: LearnerSettings | None = None):
        self.s = LearnerSettings() if settings is None else settings
        self.p0, self.dt = params, float(dt)
        lam = 1.0 - self.dt / self.s.memory
        p = params
        self._mot = _RLS([p.m, max(p.kv, 10.0)], 1.0, lam)
        # (cs, κ = Emax_sim / Emax_real), forgetting over ``flow_memory``
        self._flow = _RLS([p.cs, 1.0], 1.0, 1.0 - self.dt / self.s.flow_memory)
        self._z = 0.0
        self._v = 0.0
        self._xp = 0.0
        # filtered signals: xp, force, bristle, G1, p1, p2, flow regressors (2), G2
        self._f = _SVF(9, self.s.omega, self.dt)
        self._G = [0.0, 0.0]
        self._pp = None
        self.ps = p.ps
        self._ps_var = 0.0
        self.k = 0
        self.version = 0
        self._at_version = self.values()
        self.history: list[tuple] = []

    def values(self) -> np.ndarray:
        """Current estimates in the order of :attr:`names`."""
        if not self.s.enabled or self.k * self.dt < self.s.warmup:
            p = self.p0
            return np.array([self.ps if self.s.enabled else p.ps, p.m, p.Fc, p.kv, p.cs,
                             p.Emax])
        m, kv = self._mot.theta
        cs, kappa = self._flow.theta
        return np.array([self.ps, m, self.p0.Fc, kv, cs, self.p0.Emax / max(kappa, 0.2)])

    def std(self) -> np.ndarray:
        """Standard errors of the estimates (0 before the warm-up)."""
        if not self.s.enabled or self.k * self.dt < self.s.warmup:
            return np.zeros(len(LEARNED))
        sm, sf = self._mot.std(), self._flow.std()
        kappa = max(float(self._flow.theta[1]), 0.2)
        # Emax = Emax_sim / κ: first-order propagation of κ's standard error
        return np.array([math.sqrt(self._ps_var), sm[0], 0.0, sm[1], sf[0],
                         self.p0.Emax * sf[1] / kappa**2])

    def params(self) -> ServoParams:
        """The simulator's parameters with the estimates in :attr:`used` (clipped to
        physical values); the others keep the simulator's values."""
        v = dict(zip(LEARNED, self.values(), strict=True))
        p = self.p0
        lim = {"ps": (p.pt * 1.5, 5e7), "m": (0.2 * p.m, 5 * p.m), "Fc": (1e-3, 1e5),
               "kv": (0.0, 1e5), "cs": (0.2 * p.cs, 5 * p.cs),
               "Emax": (0.5 * p.Emax, 2.0 * p.Emax)}
        return p.replace(**{k: float(np.clip(v[k], *lim[k])) for k in self.s.used})

    def draws(self, n_sigma: float = 2.0) -> list[ServoParams]:
        """Two parameter sets ``n_sigma`` standard errors either side of the estimates, in the
        direction that weakens the loop (less valve gain, pressure and oil stiffness, more
        mass and friction) and the opposite one: the model uncertainty the gate checks
        under."""
        v, s = self.values(), self.std()
        s = s * np.array([n in self.s.used for n in LEARNED])
        if not np.any(s > 0):
            return []
        p = self.p0
        out = []
        for sgn in (-1.0, 1.0):
            w = v + sgn * n_sigma * s * np.array([1.0, -1.0, -1.0, -1.0, 1.0, 1.0])
            new = {"ps": float(max(w[0], p.pt * 1.5)),
                   "m": float(np.clip(w[1], 0.5 * v[1], 2.0 * v[1])),
                   "Fc": float(np.clip(w[2], 0.25 * max(v[2], 1e-3), 4.0 * max(v[2], 1e-3))),
                   "kv": float(max(w[3], 0.0)),
                   "cs": float(np.clip(w[4], 0.5 * v[4], 2.0 * v[4])),
                   "Emax": float(np.clip(w[5], 0.5 * v[5], 2.0 * v[5]))}
            out.append(self.params().replace(**{k: new[k] for k in self.s.used}))
        return out

    def update(self, meas, *, vp: float | None = None) -> None:
        """Take one sample's measurement (``xp, p1, p2, ps, pt, us``)."""
        self.k += 1
        if not self.s.enabled:
            return
        p = self.p0
        h = self.dt
        a = h / (self.s.tau_ps + h)
        if self.k == 1:
            self.ps = float(meas.ps)
        d = float(meas.ps) - self.ps
        self.ps += a * d
        self._ps_var = (1 - a) * self._ps_var + a * a * d * d
        xp, p1, p2, us, pt, ps = meas.xp, meas.p1, meas.p2, meas.us, meas.pt, float(meas.ps)
        # velocity for the bristle observer: a dirty derivative (3 ms) of the encoder
        v = (TAU_V * self._v + (meas.xp - self._xp)) / (TAU_V + h) if self.k > 1 else 0.0
        self._v, self._xp = v, meas.xp
        # LuGre bristle observer (Eq. 4) driven by it, with the simulator's Fc, Fs, vs
        g = p.Fc + (p.Fs - p.Fc) * math.exp(-(v / p.vs) ** 2)
        rate = abs(v) * p.sigma0 / g
        if rate > 0:
            zs = v / rate
            self._z = zs + (self._z - zs) * math.exp(-rate * h)
        else:
            self._z += v * h
        # the bristle force σ0 z + σ1 dz/dt, dz/dt = v − rate z (Eqs. 3-4), without its
        # σ1 v part: that one is linear in v and is taken from the filter's own velocity below
        # (the 3 ms dirty derivative would lag it and bias m by σ1·TAU_V ≈ 2.5 kg)
        bristle = p.sigma0 * self._z - p.sigma1 * rate * self._z
        dp1 = ps - p1 if us >= 0 else p1 - pt
        dp2 = p2 - pt if us >= 0 else ps - p2
        phi1 = us * math.copysign(math.sqrt(abs(dp1)), dp1)
        phi2 = us * math.copysign(math.sqrt(abs(dp2)), dp2)
        # compressibility potentials G(p) = ∫ dp / β(p) (Eq. 10), by the midpoint rule over each
        # sample: (V/β) ṗ = V dG/dt, so β is taken at the real pressures, not the filtered ones
        if self._pp is not None:
            for i, (pn, po) in enumerate(((p1, self._pp[0]), (p2, self._pp[1]))):
                self._G[i] += (pn - po) / float(bulk_modulus(0.5 * (pn + po), p))
        self._pp = (p1, p2)
        sig = np.array([xp, p1 * p.A1 - p2 * p.A2, bristle, self._G[0], p1, p2, phi1, phi2,
                        self._G[1]])
        self._f.update(sig)
        if self.k * h < 0.5 * self.s.warmup:
            return
        f = self._f
        y, dy = f.y, f.dy
        acc = float(f.d2y[0])
        vel = float(dy[0])
        if abs(vel) > self.s.v_min:
            self._mot.update([acc, vel], float(y[1] - y[2] - p.sigma1 * vel))
        v1 = p.A1 * y[0] + p.v01
        v2 = p.A2 * (p.L - y[0]) + p.v02
        if abs(y[6]) > PHI_MIN:
            leaks1 = p.Li * (y[4] - y[5]) + p.l1 * (y[4] - pt)
            self._flow.update([y[6], -v1 * dy[3]], p.A1 * vel + leaks1)
        if abs(y[7]) > PHI_MIN:
            leaks2 = p.Li * (y[4] - y[5]) - p.l2 * (y[5] - pt)
            self._flow.update([y[7], v2 * dy[8]], p.A2 * vel + leaks2)
        now = self.values()
        use = np.array([n in self.s.used for n in LEARNED])
        if np.any((np.abs(now - self._at_version) > self.s.change_rel
                   * np.abs(self._at_version)) & use):
            self.version += 1
            self._at_version = now

    def record(self, t: float) -> None:
        """Append ``(t, *values, *std)`` to :attr:`history`."""
        self.history.append((t, *self.values(), *self.std()))


__all__ = ["LEARNED", "LearnerSettings", "PlantLearner"]
