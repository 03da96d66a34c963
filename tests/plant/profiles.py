"""Input profiles of the validation tests and the benchmark (5 s at 1 kHz)."""

from __future__ import annotations

import numpy as np

from hydrolab.plant.params import ServoParams


def steps(n=5000, dt=1e-3):
    """Valve steps: 0 → 1 V at 0.2 s, → −1.5 V at 1.6 s, → 0.5 V at 3.0 s, → 0 at 4.2 s."""
    t = np.arange(n) * dt
    u = np.zeros(n)
    u[t >= 0.2] = 1.0
    u[t >= 1.6] = -1.5
    u[t >= 3.0] = 0.5
    u[t >= 4.2] = 0.0
    return u


def sine(n=5000, dt=1e-3):
    """2 V, 1 Hz sine."""
    t = np.arange(n) * dt
    return 2.0 * np.sin(2 * np.pi * t)


def multisine(n=5000, dt=1e-3, seed=7):
    """Random multi-sine: 6 components, 0.3-12 Hz, random phases, 2.5 V peak-scaled."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * dt
    f = rng.uniform(0.3, 12.0, 6)
    ph = rng.uniform(0, 2 * np.pi, 6)
    a = rng.uniform(0.3, 1.0, 6) / f ** 0.5
    u = (a[:, None] * np.sin(2 * np.pi * f[:, None] * t + ph[:, None])).sum(0)
    return 2.5 * u / np.abs(u).max()


def standard(n=5000, dt=1e-3):
    """The benchmark's standard profile: 1 V step for 1 s, then a 2 V 1 Hz sine."""
    t = np.arange(n) * dt
    return np.where(t < 1.0, 1.0, 2.0 * np.sin(2 * np.pi * (t - 1.0)))


def loaded_state(params: ServoParams | None = None, xp=0.4, p1=6.0e6):
    """A pressurised rest state: force balance p1 A1 = p2 A2 at ``xp``."""
    p = ServoParams() if params is None else params
    return np.array([xp, 0.0, p1, p1 * p.A1 / p.A2, 0.0, 0.0, 0.0])
