"""Environment models: Hunt–Crossley ball and wall, free space, the sensor wrench."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrolab.calibration.dynamic import BallContact
from hydrolab.errors import ParameterError
from hydrolab.haptics.contact import (
    SENSOR_OFFSET,
    FreeSpace,
    StiffWall,
    TestBall,
    get_environment,
    hunt_crossley_force,
    sensor_wrench,
)
from hydrolab.plant import kernels as pk
from hydrolab.plant.options import ModelOptions


@pytest.mark.parametrize("env", [TestBall(), StiffWall()])
def test_force_equals_the_plant_contact_model(env):
    O = pk.pack_options(ModelOptions(), env.contact_tuple(0.5))
    rng = np.random.default_rng(1)
    xp = 0.5 + env.gap + rng.uniform(-0.005, 0.01, 200)
    vp = rng.uniform(-0.2, 0.2, 200)
    ours = env.force(xp, vp, 0.5)
    plant = np.array([pk.contact_force(a, b, O) for a, b in zip(xp, vp, strict=True)])
    assert np.allclose(ours, plant, rtol=1e-13, atol=0)   # numba and numpy pow: last bits
    assert np.all(ours <= 0)


def test_hertz_stiffness_and_static_inverse():
    b = TestBall()
    Es = b.youngs_modulus / (1 - b.poisson ** 2)
    assert b.k == pytest.approx(4 / 3 * Es * math.sqrt(0.0325))
    assert b.alpha == pytest.approx(3 * (1 - 0.8) / (2 * 0.05))
    assert b.lam == pytest.approx(b.alpha * b.k)
    d = np.array([1e-3, 5e-3, 1e-2])
    assert np.allclose(b.static_penetration(b.static_force(d)), d)
    # tangent stiffness is the derivative of k δⁿ
    eps = 1e-7
    num = (b.static_force(d + eps) - b.static_force(d - eps)) / (2 * eps)
    assert np.allclose(b.static_stiffness(d), num, rtol=1e-6)
    assert dict(b.table())["Diameter"] == "65 mm"


def test_wall_free_and_lookup():
    w = StiffWall(stiffness=1e6, alpha=0.0, gap=0.01)
    assert w.force(0.512, 0.0, 0.5) == pytest.approx(-1e6 * 0.002)
    assert w.force(0.509, 1.0, 0.5) == 0.0
    assert FreeSpace().contact_tuple(0.5) is None
    assert np.all(FreeSpace().force(np.ones(3), 0.0, 0.5) == 0)
    assert isinstance(get_environment("ball"), TestBall)
    with pytest.raises(ParameterError):
        get_environment("sponge")
    with pytest.raises(ParameterError):
        TestBall(restitution=0.0)


def test_never_pulls():
    # retracting fast out of a shallow penetration: k δⁿ + λ δⁿ δ̇ < 0 is clipped to 0
    b = TestBall()
    assert hunt_crossley_force(0.5201, -10.0, *b.contact_tuple(0.5)) == 0.0


def test_reuses_the_dynamic_test_ball_and_offset():
    bc = BallContact()
    b = TestBall.from_ball_contact()
    # BallContact.lam is the Hunt–Crossley α (s/m); the plant's coefficient is α·k
    assert (b.k, b.n, b.lam, b.gap) == (bc.k, bc.n, bc.k * bc.lam, bc.gap)
    assert SENSOR_OFFSET == tuple(bc.offset)
    w = sensor_wrench([-100.0])[0]
    F = np.array([0, 0, -100.0])
    assert np.allclose(w[:3], F) and np.allclose(w[3:], np.cross(bc.offset, F))
