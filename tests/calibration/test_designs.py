"""Designs (docs/model.md §9.4–9.5): CCD run counts, alpha, stable run IDs, seeded order,
envelope."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.calibration import designs
from hydrolab.calibration.designs import (
    CCDSettings,
    axes_design,
    ccd,
    random_design,
    scale_into_envelope,
    standard_loadings,
)
from hydrolab.calibration.envelope import check_compound_load
from hydrolab.calibration.sensor import OMEGA160_RANGES
from hydrolab.errors import ParameterError

RANGES = OMEGA160_RANGES["SI-1500-240"]


@pytest.mark.parametrize("center, n_c", [((2, 2), 4), ((1, 1), 2), ((4, 4), 8), ((0, 1), 1)])
def test_ccd_k6_full_counts(center, n_c):
    d = ccd(6, center=center)
    assert (d.n_factorial, d.n_axial, d.n_center) == (64, 12, n_c)
    assert d.n_runs == 64 + 12 + n_c
    assert d.alpha == pytest.approx(64 ** 0.25)          # rotatable: n_F^(1/4) ≈ 2.83


def test_ccd_half_fraction_and_face():
    d = ccd(6, fraction="half", center=(1, 1))
    assert (d.n_factorial, d.n_axial, d.n_center) == (32, 12, 2)
    assert d.alpha == pytest.approx(32 ** 0.25)          # ≈ 2.38
    f = ccd(3, alpha="face", center=(1, 1))
    assert f.alpha == 1.0 and f.n_runs == 8 + 6 + 2
    assert set(np.unique(f.coded)) == {-1.0, 0.0, 1.0}


def test_run_ids_stable_under_pydoe_row_order(monkeypatch):
    ref = ccd(4, center=(1, 1), seed=3)
    original = designs.ccdesign

    def shuffled(*a, **k):
        X = original(*a, **k)
        return X[np.random.default_rng(99).permutation(len(X))]

    monkeypatch.setattr(designs, "ccdesign", shuffled)
    other = ccd(4, center=(1, 1), seed=3)
    assert other.run_ids == ref.run_ids
    np.testing.assert_array_equal(other.coded, ref.coded)
    assert ref.run_ids[0] == "F----" and ref.run_ids[16] == "A0-" and ref.run_ids[-1] == "C2"


def test_run_order_seeded():
    a, b, c = ccd(6, seed=1), ccd(6, seed=1), ccd(6, seed=2)
    np.testing.assert_array_equal(a.run_order, b.run_order)
    assert not np.array_equal(a.run_order, c.run_order)
    assert sorted(a.run_order) == list(range(a.n_runs))


def test_scale_into_envelope_fills_exactly():
    d = scale_into_envelope(ccd(6, seed=0), RANGES, fill=0.9)
    chk = check_compound_load(d.physical, RANGES)
    assert chk.all_ok
    assert chk.max_utilisation == pytest.approx(0.9 * 1.05)
    # coded ↔ physical is one common scale per factor
    np.testing.assert_allclose(d.physical, d.coded * d.scale)
    for des in (axes_design(), random_design(30, seed=1)):
        assert check_compound_load(scale_into_envelope(des, RANGES).physical, RANGES).all_ok


def test_standard_loadings_prefix_ranks_and_envelope():
    U = standard_loadings(12, RANGES, seed=0)
    assert check_compound_load(U, RANGES).all_ok
    for n in range(1, 7):
        assert np.linalg.matrix_rank(U[:n]) == n
    for n in range(2, 8):   # centred (no tare): one direction is spent on the bias
        assert np.linalg.matrix_rank(U[:n] - U[:n].mean(0)) == n - 1


def test_settings_validated():
    with pytest.raises(ParameterError):
        CCDSettings(1)
    with pytest.raises(ParameterError):
        CCDSettings(6, alpha="spherical")
    with pytest.raises(ParameterError):
        CCDSettings(4, fraction="half")
