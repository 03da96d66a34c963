"""hydrolab's default replay against an independent implementation of the printed equations
(``tests/plant/printed_equations.py``: own code for Eqs. 1-11, Eq. 6 exactly as printed, RK4 at
1 µs, itself checked against scipy's Radau at rtol 1e-10), on a rig off the thesis defaults
(238 kg, 12 MPa) with a 6 s multi-sine with steps through zero. Issue 10 targets: max error
≤ 1 µm in xp and ≤ 1 kPa in p1, p2."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.plant import model
from hydrolab.plant.options import DP_LAM_WIDE, ModelOptions
from hydrolab.plant.params import ServoParams
from hydrolab.plant.simulate import DEFAULT_SUBSTEP_FACTOR, simulate
from tests.plant import printed_equations as pe

XP_TOL = 1e-6   # m   (issue 10 target)
P_TOL = 1e3     # Pa  (issue 10 target)
RIG = ServoParams(m=238.0, ps=12.0e6)


def _x0(p=RIG, xp=0.5):
    p1 = 0.4 * p.ps
    return np.array([xp, 0.0, p1, p1 * p.A1 / p.A2, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def reference():
    u = pe.rig_profile()
    return u, pe.rk4_trajectory(u, RIG, _x0())


def test_reference_rk4_agrees_with_radau_on_the_first_samples(reference):
    """The RK4 reference against scipy Radau (rtol 1e-10) over the first 0.25 s (the first
    step, to +1.5 V, is inside): 1 µs RK4 is far inside the targets (measured 2e-12 m,
    2e-3 Pa over 0.5 s); the bands leave room for Radau's own tolerance."""
    u, ref = reference
    n = 250
    rad = pe.radau_trajectory(u[:n], RIG, _x0())
    err = np.abs(rad - ref[:n]).max(axis=0)
    assert err[0] <= 1e-9 and max(err[2], err[3]) <= 1.0


def test_default_replay_follows_the_printed_law(reference):
    u, ref = reference
    res = simulate(u, RIG, x0=_x0())
    assert res.time_at_stop == 0.0
    err = np.abs(res.state - ref).max(axis=0)
    assert err[0] <= XP_TOL, f"xp error {err[0]:.3g} m"
    assert max(err[2], err[3]) <= P_TOL, f"pressure errors {err[2]:.3g}, {err[3]:.3g} Pa"


def test_the_wide_band_misses_the_target(reference):
    """The check can fail: the 50 kPa band of before issue 10 is measured ~15 µm off."""
    u, ref = reference
    res = simulate(u, RIG, x0=_x0(), options=ModelOptions(dp_lam=DP_LAM_WIDE))
    assert np.abs(res.xp - ref[:, 0]).max() > 5 * XP_TOL


def test_right_hand_sides_agree_outside_the_laminar_band():
    """hydrolab's numpy model and the independent code on random states whose orifice drops
    are all at least 200 kPa: the flows differ by the band's (dp_lam/Δp)²/4 ≤ 6.3e-6 relative,
    so a pressure rate by at most that times βe/V·cs·|us|·sqrt|Δp| (bounded here with
    βe ≤ 1e9 Pa, V ≥ 1e-4 m³, sqrt|Δp| ≤ sqrt(ps)); the other rates agree to rounding."""
    rng = np.random.default_rng(0)
    q = pe.pack(RIG)
    for _ in range(200):
        p1, p2 = rng.uniform(0.5e6, 11.5e6, 2)
        x = np.array([rng.uniform(0.1, 0.9), rng.uniform(-0.3, 0.3), p1, p2,
                      rng.uniform(-8, 8), rng.uniform(-500, 500), rng.uniform(-0.05, 0.05)])
        u = rng.uniform(-10, 10)
        mine = model.rhs(x, u, RIG)
        theirs = np.array(pe._f(x, u, tuple(q)))
        flow_rate = 1e9 / 1e-4 * RIG.cs * abs(x[4]) * np.sqrt(RIG.ps)
        tol = 1e-12 * np.abs(theirs) + 1e-12
        tol[2:4] += 6.3e-6 * flow_rate
        assert np.all(np.abs(mine - theirs) <= tol), x
        assert np.any(np.abs(mine[2:4] - theirs[2:4]) > 0.0)  # two codes, not one


@pytest.mark.slow
def test_reference_rk4_agrees_with_radau_over_the_whole_profile(reference):
    u, ref = reference
    rad = pe.radau_trajectory(u, RIG, _x0())
    err = np.abs(rad - ref).max(axis=0)
    assert err[0] <= 1e-8 and max(err[2], err[3]) <= 5.0


@pytest.mark.parametrize("dp_lam", [1.0e3, DP_LAM_WIDE])
def test_substep_rule_bounds_the_orifice_slope(dp_lam):
    """The sub-step rule's slope estimate ``1/sqrt(4|Δp| + dp_lam)``
    (kernels.substeps_needed) is exact at Δp = 0 and for |Δp| >> dp_lam and within a factor
    1.4815 of the smoothed law's slope everywhere (largest at |Δp| ≈ 0.59 dp_lam, the same
    for every band: the law scales with dp_lam). With the default sub-step factor 0.5 the
    true eigenvalue times the sub-step stays ≤ 0.5·1.4815 = 0.74, inside RK4's real-axis
    stability limit 2.785. Numerical derivative on a dense grid."""
    dp = np.concatenate([-np.geomspace(1e-3, 2e7, 4000)[::-1], [0.0],
                         np.geomspace(1e-3, 2e7, 4000)])
    h = 1e-4 * (np.abs(dp) + dp_lam)
    slope = (model.orifice(dp + h, dp_lam) - model.orifice(dp - h, dp_lam)) / (2 * h)
    estimate = 1.0 / np.sqrt(4.0 * np.abs(dp) + dp_lam)
    ratio = slope / estimate
    assert ratio.max() <= 1.4816 and ratio.max() * DEFAULT_SUBSTEP_FACTOR < 2.785
    assert ratio[np.abs(dp) > 300 * dp_lam].max() == pytest.approx(1.0, abs=2e-3)
    assert slope.max() == pytest.approx(1 / np.sqrt(dp_lam), rel=1e-6)  # exact at Δp = 0
