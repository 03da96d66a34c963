"""The simulator against an independent integrator (scipy LSODA/Radau at rtol 1e-10 on the
pure-numpy model, restarted at every held sample): issue 2's accuracy target, max error
≤ 1 µm in xp and ≤ 1 kPa in p1, p2 over 5 s at the default settings (1 ms samples)."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import ServoParams
from hydrolab.plant.simulate import simulate
from tests.plant import profiles
from tests.plant.reference import reference_trajectory

XP_TOL = 1e-6   # m   (issue 2 target)
P_TOL = 1e3     # Pa  (issue 2 target)


def _errors(u, params, x0, opts=None, method="LSODA"):
    res = simulate(u, params, x0=x0, options=opts)
    ref = reference_trajectory(u, params, x0, opts=opts, method=method)
    return res, np.abs(res.state - ref).max(axis=0)


@pytest.mark.parametrize("profile", ["steps", "sine", "multisine"])
def test_matches_reference_integrator(profile):
    u = getattr(profiles, profile)()
    params = ServoParams()
    res, err = _errors(u, params, profiles.loaded_state(params))
    assert res.time_at_stop == 0.0  # the profiles stay inside the stroke
    if profile == "multisine":  # some samples need several RK4 sub-steps: that path is covered
        assert res.substeps > u.size - 1
    assert err[0] <= XP_TOL, f"xp error {err[0]:.3g} m"
    assert err[2] <= P_TOL and err[3] <= P_TOL, f"pressure errors {err[2]:.3g}, {err[3]:.3g} Pa"
    assert err[4] <= 1e-6  # the valve is propagated exactly: only the reference's own error


def test_matches_reference_four_edge_and_other_masses():
    """The options and an off-nominal plant keep the same accuracy."""
    u = profiles.multisine(n=2000, seed=3)
    params = ServoParams(m=238.0, ps=11e6)
    opts = ModelOptions(leakage="four-edge")
    _, err = _errors(u, params, profiles.loaded_state(params, p1=4e6), opts)
    assert err[0] <= XP_TOL and max(err[2], err[3]) <= P_TOL


@pytest.mark.slow
@pytest.mark.parametrize("profile", ["steps", "sine", "multisine", "standard"])
def test_matches_radau(profile):
    u = getattr(profiles, profile)()
    params = ServoParams()
    _, err = _errors(u, params, profiles.loaded_state(params), method="Radau")
    assert err[0] <= XP_TOL and max(err[2], err[3]) <= P_TOL
