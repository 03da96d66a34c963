"""The scenario runner behind the benchmark and notebook 05, the candidate-load reader, and the
determinism of the predicted error."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hydrolab.calibration.designs import standard_loadings
from hydrolab.calibration.recalibrate import RecalibrationSettings, recalibrate
from hydrolab.calibration.scenarios import evaluate_sensor, real_sensors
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
