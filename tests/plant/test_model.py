"""Known answers of the plant model and the numba kernel against the numpy reference."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hydrolab.errors import ParameterError, SimulationError
from hydrolab.plant import kernels, model
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import ServoParams
from hydrolab.plant.simulate import simulate, simulate_batch

P0 = ServoParams()


def _kernel_rhs(x, u, p, opts, contact=None, fext=0.0):
    """Kernel derivatives at state x with the spool at x[4] (valve part from Eq. 1)."""
    P = p.to_vector()
    O = kernels.pack_options(opts, contact)
    d = kernels.derivs(x[0], x[1], x[2], x[3], x[4], x[6], p.ps, p.pt, 1.0 / p.m, fext, P, O)
    ddus = p.k * p.wn**2 * np.clip(u, -10, 10) - 2 * p.zeta * p.wn * x[5] - p.wn**2 * x[4]
    return np.array([d[0], d[1], d[2], d[3], x[5], ddus, d[4]])


@pytest.mark.parametrize("leakage", ["printed", "four-edge"])
@pytest.mark.parametrize("p2_sign", ["physical", "printed"])
def test_kernel_equals_numpy_reference_on_random_states(leakage, p2_sign):
    rng = np.random.default_rng(1)
    opts = ModelOptions(leakage=leakage, p2_sign=p2_sign)
    for _ in range(300):
        x = np.array([rng.uniform(0.001, 0.999), rng.normal(0, 0.5), rng.uniform(0, 16e6),
                      rng.uniform(0, 16e6), rng.uniform(-11, 11), rng.normal(0, 2e3),
                      rng.normal(0, 1.0)])
        u = rng.uniform(-12, 12)
        ref = model.rhs(x, u, P0, opts)
        got = _kernel_rhs(x, u, P0, opts)
        # merged divisions in the kernel change the last bits only
        np.testing.assert_allclose(got, ref, rtol=1e-11, atol=1e-9)


def test_kernel_contact_force_matches_numpy():
    contact = (0.6, 2.0e6, 1.5, 3.0e4)
    for xp, vp in [(0.59, 0.1), (0.61, 0.1), (0.62, -0.05), (0.65, -5.0)]:
        delta = xp - 0.6
        f = 0.0 if delta <= 0 else -max(0.0, 2e6 * delta**1.5 * (1 + 3e4 / 2e6 * vp))
        x = np.array([xp, vp, 5e6, 9e6, 1.0, 0.0, 0.01])
        ref = model.rhs(x, 1.0, P0, f_ext=f)
        np.testing.assert_allclose(_kernel_rhs(x, 1.0, P0, ModelOptions(), contact), ref,
                                   rtol=1e-11, atol=1e-9)


def test_valve_step_response_is_exact_second_order():
    """Eq. 1 from rest under a held 1 V step:
    us(t) = k(1 − e^{−ζωt}(cos ωd t + ζ/√(1−ζ²) sin ωd t))."""
    dt = 1e-5
    n = 3000
    res = simulate(np.ones(n), P0, dt=dt)
    z, w, k = P0.zeta, P0.wn, P0.k
    wd = w * math.sqrt(1 - z * z)
    t = res.t
    exact = k * (1 - np.exp(-z * w * t) * (np.cos(wd * t) + z / math.sqrt(1 - z * z)
                                           * np.sin(wd * t)))
    np.testing.assert_allclose(res.us, exact, rtol=0, atol=1e-12)
    overshoot = res.us.max() / k - 1
    # sampled at 10 µs near a peak of curvature ω² ≈ 2.3e5 /s²: the sampled maximum is
    # within ½·ω²·(dt/2)² ≈ 3e-6 of the true peak
    assert overshoot == pytest.approx(math.exp(-math.pi * z / math.sqrt(1 - z * z)), abs=1e-5)
    assert overshoot == pytest.approx(0.1204, abs=5e-4)  # docs/model.md §14: ≈ 12 %


def test_lugre_steady_state_friction_curve():
    """Integrate the bristle state (kernel equations) at constant velocity; the friction
    settles on Fc + (Fs − Fc) exp(−(v/vs)²) + kv v (docs/model.md §14)."""
    P = P0.to_vector()
    O = kernels.pack_options(ModelOptions())
    for v in [1e-3, 0.01, 0.05, 0.1624, 0.3, 1.0, -0.2]:
        def dz(_t, z, v=v):
            return [kernels.derivs(0.5, v, 0.0, 0.0, 0.0, z[0], P0.ps, P0.pt, 1.0, 0.0, P, O)[4]]

        # time constant g(v)/|v| can be long at low speed; integrate 40 of them
        g = model.stribeck_g(v, P0)
        sol = solve_ivp(dz, (0, 40 * g / abs(v)), [0.0], method="LSODA", rtol=1e-12,
                        atol=1e-14)
        z = sol.y[0, -1]
        ff = model.friction_force(v, z, P0)
        expected = math.copysign(P0.Fc + (P0.Fs - P0.Fc) * math.exp(-(v / P0.vs) ** 2), v)
        assert ff == pytest.approx(expected + P0.kv * v, rel=1e-8)
        assert model.steady_friction(v, P0) == pytest.approx(expected + P0.kv * v, rel=1e-12)


def test_no_motion_at_equilibrium():
    x0 = model.equilibrium_state(P0, 0.37)
    np.testing.assert_allclose(model.rhs(x0, 0.0, P0), 0.0, atol=1e-12)
    res = simulate(np.zeros(5000), P0, x0=x0)
    np.testing.assert_allclose(res.state, np.tile(x0, (5000, 1)), rtol=0, atol=1e-12)


def test_end_stop_is_physical():
    """Full opening drives the piston into the stop at L: it stays there at vp = 0, chamber 1
    rises to supply and chamber 2 falls to tank; reversing the valve brings it back."""
    n = 6000
    u = np.full(n, 6.0)
    u[4000:] = -6.0
    res = simulate(u, P0, x0=model.equilibrium_state(P0, 0.5))
    at = (res.xp == P0.L)
    assert at.any() and res.time_at_stop > 0.5
    assert np.all(res.xp <= P0.L) and np.all(res.xp >= 0)
    k = np.flatnonzero(at)[0] + 800
    assert res.vp[k] == 0.0
    # at rest on the stop the pressures settle where orifice flows balance the leakages
    us = P0.k * 6.0

    def balance(pp):
        x = np.array([P0.L, 0.0, pp[0], pp[1], us, 0.0, res.z[3990]])
        return model.rhs(x, 6.0, P0)[2:4] / 1e9

    from scipy.optimize import fsolve

    p_ss = fsolve(balance, [P0.ps, P0.pt], xtol=1e-13)
    assert P0.pt < p_ss[1] < P0.pt + 0.1e6 and P0.ps - 0.1e6 < p_ss[0] < P0.ps
    assert res.p1[3990] == pytest.approx(p_ss[0], abs=1.0)
    assert res.p2[3990] == pytest.approx(p_ss[1], abs=1.0)
    assert res.xp[-1] < P0.L - 0.05  # left the stop after reversal
    assert res.cavitation_time == 0.0


def test_divergence_is_an_error_not_nan():
    """A force no pressure can balance drives p1 past 100 MPa: numerical failure is reported."""
    u = np.zeros(500)
    with pytest.raises(SimulationError, match="diverged at sample"):
        simulate(u, P0, x0=model.equilibrium_state(P0, 0.5), f_ext=-2e5)
    res = simulate(u, P0, x0=model.equilibrium_state(P0, 0.5), f_ext=-2e5,
                   raise_on_failure=False)
    assert np.isnan(res.xp[-1])


def test_batch_equals_single_and_flags_failures_per_set():
    rng = np.random.default_rng(3)
    u = 2 * np.sin(np.linspace(0, 6, 1500))
    sets = [P0.replace(cs=P0.cs * rng.uniform(0.8, 1.2), Fc=P0.Fc * rng.uniform(0.5, 2))
            for _ in range(5)]
    # tiny piston and dead volumes: the force compresses chamber 1 past 100 MPa
    sets.append(P0.replace(A1=2e-6, A2=1e-6, v01=1e-9, v02=1e-9))
    x0 = model.equilibrium_state(P0, 0.5)
    batch = simulate_batch(u, sets, x0=x0, f_ext=-3e3)
    assert batch.ok.tolist() == [True] * 5 + [False]
    assert batch.k_fail[-1] > 0 and np.isnan(batch.xp[-1, -1])
    for j in range(5):
        single = simulate(u, sets[j], x0=x0, f_ext=-3e3)
        np.testing.assert_array_equal(batch.states[j], single.state)


def test_bad_arguments_are_clear():
    with pytest.raises(ParameterError, match="u must be a 1-D array"):
        simulate(np.zeros((3, 3)))
    with pytest.raises(ParameterError, match="NaN or inf"):
        simulate(np.array([0.0, np.nan, 0.0]))
    with pytest.raises(ParameterError, match="dt must be a positive"):
        simulate(np.zeros(10), dt=-1)
    with pytest.raises(ParameterError, match="x0 must have shape"):
        simulate(np.zeros(10), x0=[0.1, 0])
    with pytest.raises(ParameterError, match="xp must lie"):
        simulate(np.zeros(10), x0=[2.0, 0, 1e6, 1e6, 0, 0, 0])
    with pytest.raises(ParameterError, match="ps"):
        simulate(np.zeros(10), ps=np.ones(9))


def test_supply_pressure_schedule_changes_the_response():
    u = np.full(3000, 1.0)
    ps = np.full(3000, 14e6)
    ps[1500:] = 11e6
    a = simulate(u, P0, ps=ps, x0=model.equilibrium_state(P0, 0.2))
    b = simulate(u, P0, x0=model.equilibrium_state(P0, 0.2))
    np.testing.assert_array_equal(a.xp[:1501], b.xp[:1501])
    assert a.vp[-1] < b.vp[-1]  # lower supply, slower piston
    assert a.ps[-1] == 11e6
