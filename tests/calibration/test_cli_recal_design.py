"""CLI of issue 11: ``recalibrate --method auto`` on a real ATI file writes the chosen model, the
predicted 95 % error and the session hash (into the .cal and a JSON beside it); ``design
next-loading`` proposes a load from fixtures or gravity orientations; bad input exits 2."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np

from hydrolab.cli import main
from hydrolab.io.atical import read_cal

ATI = Path(__file__).resolve().parents[1] / "data" / "ati"
MINI40 = str(ATI / "FT17161.cal")


def _sessions(d):
    common = ["--matrix", MINI40, "--drift", "3", "--drift-mode", "gauge", "--sensor-seed", "4",
              "--load-error-pct", "0.5"]
    assert main(["sensor", "simulate", *common, "--design", "standard", "--loads", "4",
                 "--seed", "2", "--out", str(d / "s4.csv")]) == 0
    assert main(["sensor", "simulate", *common, "--design", "random", "--loads", "60",
                 "--load-error-pct", "0", "--seed", "3", "--out", str(d / "val.csv")]) == 0


def test_recalibrate_auto_writes_model_uncertainty_and_hash(tmp_path, capsys):
    _sessions(tmp_path)
    out = tmp_path / "new.cal"
    assert main(["recalibrate", "--prior", MINI40, str(tmp_path / "s4.csv"), "--load-std-pct",
                 "0.5", "--validate", str(tmp_path / "val.csv"), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "drift model chosen: gauge-gain" in text and "Bayesian evidence" in text
    assert "predicted 95 % error over the envelope" in text
    doc = json.loads((tmp_path / "new.json").read_text())
    digest = hashlib.sha256((tmp_path / "s4.csv").read_bytes()).hexdigest()
    assert doc["session_sha256"] == digest and doc["model"] == "gauge-gain"
    assert len(doc["predicted_95"]["per_axis_pct_fs"]) == 6
    assert np.shape(doc["matrix_cov"]) == (36, 36)
    cal = read_cal(out)
    attrs = cal.attributes["Calibration"]
    assert attrs["HydrolabDriftModel"] == "gauge-gain"
    assert attrs["HydrolabSessionSHA256"] == digest
    assert len(attrs["HydrolabPredicted95PctFS"].split()) == 6
    # validation of the new matrix within the predicted worst-axis error
    last_max = [ln for ln in text.splitlines() if ln.startswith("  max %FS")][-1]
    assert max(float(x) for x in last_max.split()[2:]) <= doc["predicted_95"][
        "worst_axis_pct_fs"]


def test_recalibrate_refuses_underdetermined_model(tmp_path, capsys):
    _sessions(tmp_path)
    out = tmp_path / "x.cal"
    rc = main(["recalibrate", "--prior", MINI40, str(tmp_path / "s4.csv"), "--model", "full",
               "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "needs at least 6" in err[0]
    assert not out.exists() and not out.with_suffix(".json").exists()


def test_design_next_loading_fixtures_and_payload(tmp_path, capsys):
    from hydrolab.calibration.envelope import SensorRanges
    from hydrolab.calibration.nextload import standard_fixtures
    cal = read_cal(MINI40)
    fx = standard_fixtures(SensorRanges.from_vector(cal.full_scale_si))
    csv = tmp_path / "fx.csv"
    csv.write_text("# fixtures\nFx,Fy,Fz,Tx,Ty,Tz\n"
                   + "\n".join(",".join(repr(float(v)) for v in row) for row in fx) + "\n")
    out = tmp_path / "next.json"
    assert main(["design", "next-loading", "--prior", MINI40, "--candidates", str(csv),
                 "--model", "gauge-gain", "--out", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert 0 <= doc["index"] < len(fx) and doc["stop"] is False
    assert "next loading: candidate" in capsys.readouterr().out
    _sessions(tmp_path)
    assert main(["design", "next-loading", "--prior", MINI40, "--session",
                 str(tmp_path / "s4.csv"), "--payload", "1.0,0,0,0.05", "--payload",
                 "0.5,0.03,-0.02,0.04", "--orientations", "6"]) == 0
    assert "candidates: 2 payload(s) x 6 orientations (12 loads)" in capsys.readouterr().out
    # a candidate outside the envelope: one line, status 2
    csv.write_text("Fx,Fy,Fz,Tx,Ty,Tz\n1000,0,0,0,0,0\n")
    rc = main(["design", "next-loading", "--prior", MINI40, "--candidates", str(csv)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "outside the compound envelope" in err[0]
    csv.write_text("Fx,Fy,Fz,Tx,Ty\n1,0,0,0,0\n")
    rc = main(["design", "next-loading", "--prior", MINI40, "--candidates", str(csv)])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and "missing column(s) Tz" in err[0]
