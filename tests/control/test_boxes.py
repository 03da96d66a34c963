"""Gain boxes from the linearised plant: the linear verdict checked against the nonlinear
plant and a closed form, the edges, widening in tune."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hydrolab.control import ControllerSpec, Reference, TuningProblem, closed_loop, tune
from hydrolab.control.boxes import gain_box, operating_point, sampled_plant, widen_edges
from hydrolab.errors import ParameterError
from hydrolab.plant import model
from hydrolab.plant.params import ServoParams


@pytest.fixture(scope="module")
def box():
    return gain_box()


def _persistence(kp):
    """Max oscillating |e| over 0.5-1 s against 0-0.5 s of the nonlinear plant under P
    control on the 0.1 m, 0.5 Hz sine (the linearisation's operating point: sliding at the
    sine's mean speed); the start-up transient excites the loop."""
    lr = closed_loop(ControllerSpec("p"), [kp], Reference(), duration=1.2)
    e = lr.e - np.convolve(lr.e, np.ones(51) / 51, mode="same")  # the oscillating part
    return np.abs(e[500:1000]).max() / np.abs(e[:500]).max()


def test_ultimate_gain_separates_decaying_from_sustained_oscillation_on_the_nonlinear_plant(
        box):
    # the verdict of the sampled linear loop is checked on the nonlinear plant (kernel RK4 on
    # Eqs. 1-11): 40 % below Ku the start-up ringing dies out within 0.5 s (measured ratio
    # 0.05), 40 % above it persists (measured 0.96; the nonlinearity bounds its growth)
    assert 50.0 < box.Ku < 500.0
    assert _persistence(0.6 * box.Ku) < 0.2
    assert _persistence(1.4 * box.Ku) > 0.5


def test_linearised_plant_has_the_hydraulic_natural_frequency():
    # closed form (Merritt 1967): omega_h = sqrt(beta (A1^2/V1 + A2^2/V2) / m) with the
    # chamber pressures' bulk moduli at the operating point; the sampled plant's lightly damped
    # pair must sit within 15 % of it (friction and valve flow-pressure terms shift it a little)
    p = ServoParams()
    x0, u0 = operating_point(p, Reference())
    Ad, _ = sampled_plant(p, 1e-3, x0, u0)
    lam = np.log(np.linalg.eigvals(Ad).astype(complex)) / 1e-3
    osc = lam[np.abs(lam.imag) > 1.0]
    v1, v2 = model.volumes(x0[0], p)
    b1, b2 = model.bulk_modulus(x0[2], p), model.bulk_modulus(x0[3], p)
    wh = math.sqrt((b1 * p.A1**2 / v1 + b2 * p.A2**2 / v2) / p.m)
    assert np.min(np.abs(np.abs(osc) - wh)) / wh < 0.15


def test_box_edges_and_saturation(box):
    names = ControllerSpec().gain_names
    assert len(box.bounds) == 3
    for (lo, hi), n in zip(box.bounds, names, strict=True):
        assert lo == 0.0 and hi > 0.0, n
    assert box.bounds[0][1] <= box.Ku
    assert box.Kp_sat == pytest.approx(10.0 / 0.05)
    assert "Ku" in box.summary()
    with pytest.raises(ParameterError, match="lead"):
        gain_box(spec=ControllerSpec("leadlag"))


def test_widen_edges():
    b, hit = widen_edges(((0.0, 10.0), (0.0, 4.0)), [9.95, 2.0])
    assert hit == [0] and b == ((0.0, 20.0), (0.0, 4.0))
    assert widen_edges(((0.0, 10.0),), [5.0])[1] == []


def test_tune_reports_a_widened_edge_and_ends_inside():
    # the integral edge from the linear stability limit (along Ki at Kp = Ku/4) is binding on
    # the sine: the optimum sits on it (measured with this seed and budget), so tune widens it,
    # says so, and the final optimum lies inside the widened box
    res = tune(TuningProblem(), "bfpso", max_evals=240, seed=3)
    assert res.feasible
    assert "Ki" in res.widened
    assert "widened     = Ki" in res.summary()
    base = gain_box().bounds
    i = 1
    assert res.problem.bounds[i][1] >= 2 * base[i][1] - 1e-9
    lo, hi = res.problem.bounds[i]
    assert res.gains.values[i] < hi - 0.01 * (hi - lo)


def test_batched_spectral_radii_match_one_eigenvalue_problem_per_gain_set():
    # the batched form uses the loop's affinity in the gains; checked against building and
    # solving each closed-loop matrix on its own, for every law and with the gain margin
    from hydrolab.control.boxes import spectral_radii, spectral_radius

    p = ServoParams()
    Ad, Bd = sampled_plant(p, 1e-3, *operating_point(p))
    G = np.random.default_rng(3).uniform([0, 0, 0], [150, 8000, 1.5], (20, 3))
    for kind, cols in (("pid", [0, 1, 2]), ("pi", [0, 1]), ("pd", [0, 2]), ("p", [0])):
        spec = ControllerSpec(kind)
        one = np.array([spectral_radius(Ad, Bd, spec, g, 1.5) for g in G[:, cols]])
        assert np.allclose(spectral_radii(Ad, Bd, spec, G[:, cols], 1.5), one, rtol=0,
                           atol=1e-12)
        # both verdicts are exercised (stable: up to the plant's marginal pressure mode)
        assert np.any(one > 1.0 + 1e-6) and np.any(one <= 1.0 + 1e-6)
