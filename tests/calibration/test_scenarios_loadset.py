"""The scenario runner behind the benchmark and notebook 05, the candidate-load reader, and the
determinism of the predicted error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hydrolab.calibration.designs import standard_loadings
from hydrolab.calibration.recalibrate import RecalibrationSettings, recalibrate
from hydrolab.calibration.scenarios import (
    ScenarioResult,
    evaluate_sensor,
    monotone_flags,
    real_sensors,
)
from hydrolab.errors import DataError
from hydrolab.io.loadset import parse_loads

ATI = Path(__file__).resolve().parents[1] / "data" / "ati"


def test_real_sensors_lists_corpus_and_omega160():
    s = real_sensors(ATI)
    assert len(s) == len(list(ATI.glob("*.cal"))) + 1 and s[-1][0] == "Omega160 synthetic"


def test_scenarios_on_a_real_nano17():
    """Two drifted copies of the Nano17: the CCD converges, at the estimate of auto (the same
    estimator, so the validation ratio is 1 to round-off; the target is ≤ 1.10), and under
    gauge-gain drift the chosen model beats the relative ridge
    (measured 0.3–0.6 vs 0.8–1.3 % FS over the benchmark)."""
    label, base = [x for x in real_sensors(ATI, omega160=False) if "FT8884" in x[0]][0]
    r = evaluate_sensor(label, base, 2, seed=3, n_validation=100, sequential=False,
                        sweep=False)
    assert np.max(np.abs(r.ccd_ratio - 1)) < 1e-6 and r.ccd_converged.all()
    assert r.ccd_converged.size == r.ccd_ratio.size == 8 and "converged in 8 of 8" in r.summary()
    assert np.median(r.errors["gauge-gain"]["auto"]) < np.median(r.errors["gauge-gain"]["ridge"])
    assert set(r.targets()) >= {"gauge-3<=1", "element-6<=1", "ccd<=1.1ls", "coverage>=90"}
    # the user's own alternatives: plain least squares cannot be fitted from 3 loadings (36
    # unknowns, 18 equations); one gain per gauge misses an element drift (2-4 % FS measured
    # against 0.5-0.9 % for auto)
    assert np.all(np.isnan(r.errors["gauge-gain"]["plain-ls"]))
    assert np.median(r.errors["element"]["auto"]) < np.median(r.errors["element"]["gauge-ls"])
    assert "plain-ls" in r.summary() and "n/a (underdetermined)" in r.summary()
    assert "Nano17 FT8884" in r.summary()


def test_parse_loads_reads_design_csv_and_rejects_bad_cells():
    text = ("# design: ccd\norder,run_id,Fx_coded,Fx,Fy,Fz,Tx,Ty,Tz\n"
            "1,F1,1.0,10,0,0,0,0,0.5\n2,F2,-1.0,-10,0,1,0,0,0\n")
    U = parse_loads(text)
    np.testing.assert_array_equal(U, [[10, 0, 0, 0, 0, 0.5], [-10, 0, 1, 0, 0, 0]])
    with pytest.raises(DataError, match="x.csv:2: column Fy: expected a number"):
        parse_loads("Fx,Fy,Fz,Tx,Ty,Tz\n1,a,0,0,0,0\n", path="x.csv")
    with pytest.raises(DataError, match=":2: an all-zero load is a tare"):
        parse_loads("Fx,Fy,Fz,Tx,Ty,Tz\n0,0,0,0,0,0\n")
    with pytest.raises(DataError, match="finite"):
        parse_loads("Fx,Fy,Fz,Tx,Ty,Tz\n1,nan,0,0,0,0\n")


def test_predicted_error_is_deterministic_and_shrinks_with_loadings():
    base = real_sensors(ATI)[-1][1]
    st = RecalibrationSettings(load_std_pct_fs=0.5)
    ses = base.session(standard_loadings(10, base.ranges), seed=1, load_error_pct_fs=0.5)
    a = recalibrate(base.matrix, ses.first_loadings(6), "ls", model="element",
                    ranges=base.ranges, settings=st).predicted
    b = recalibrate(base.matrix, ses.first_loadings(6), "ls", model="element",
                    ranges=base.ranges, settings=st).predicted
    np.testing.assert_array_equal(a.per_axis, b.per_axis)
    c = recalibrate(base.matrix, ses, "ls", model="element", ranges=base.ranges,
                    settings=st).predicted
    assert c.worst_axis < a.worst_axis


def _result(E):
    """A ScenarioResult whose only failing candidate target is the sweep's (every other figure
    trivially inside its target)."""
    ok = {s: {"auto": np.full(4, 0.5)} for s in ("gauge-gain", "element", "gauge-offset",
                                                 "mixed")}
    return ScenarioResult(label="synthetic", errors=ok,
                          predicted={s: np.full(4, 1.0) for s in ok}, chosen={},
                          ccd_ratio=np.ones(4), ccd_steps=np.ones(4),
                          ccd_converged=np.ones(4, bool),
                          sweep={"element": (list(range(3, 3 + E.shape[1])), E)},
                          need_fixed=np.zeros(0), need_sequential=np.zeros(0))


def test_monotone_check_is_a_paired_test():
    """The accuracy-against-loadings target tests the per-copy increases (paired), not the
    means alone. Synthetic sweeps of 20 copies, seed 7: each copy's level (sd 0.3 % FS, shared
    by its loading counts, as a drifted sensor's difficulty is) plus independent noise."""
    rng = np.random.default_rng(7)
    n, ks = 20, 8
    level = 0.3 * rng.standard_normal((n, 1))
    # truly monotone, flat from 6 loadings on as the measured sweeps are
    curve = np.array([1.0, 0.8, 0.7, 0.66, 0.64, 0.63, 0.625, 0.62])
    # 1. monotone in expectation, noisy copies (independent noise sd 0.15): the 20-copy means
    # rise at some step by more than the old slack (it happens on this seed; asserted), the
    # paired test sees no increase above the slack (the per-step s.e. is 0.15·√2/√20 ≈ 0.05,
    # the true change −0.057 is 1.7 s.e. below the ~0.03 slack even before the z = 2 margin)
    E = curve + level + 0.15 * rng.standard_normal((n, ks))
    w = E.mean(axis=0)
    assert np.any(np.diff(w) > 0.02 * w[:-1] + 0.01)       # the old means-only check fails
    assert not monotone_flags(E).any() and _result(E).targets()["mono-element"]
    # 2. truly non-monotone: +0.2 % FS from 4 to 5 loadings on every copy (noise sd 0.05: s.e.
    # ≈ 0.016, the increase is ~10 s.e. above the slack): flagged there only
    bump = curve + np.where(np.arange(ks) >= 2, 0.3, 0.0)   # 0.8 -> 0.7 + 0.3
    E2 = bump + level + 0.05 * rng.standard_normal((n, ks))
    f = monotone_flags(E2)
    assert f[1] and not np.delete(f, 1).any(), f
    assert not _result(E2).targets()["mono-element"]
    # 3. one copy: the means alone (s.e. 0); a bad shape is refused
    assert monotone_flags(E2[:1])[1]
    with pytest.raises(ValueError, match="n_steps >= 2"):
        monotone_flags(E2[:, :1])
