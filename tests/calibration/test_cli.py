"""CLI end to end (issue 5 item 8): sensor simulate, calibrate, recalibrate, design; bad input
exits 2 with one line and writes nothing."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.cli import main
from hydrolab.io.atical import read_cal
from hydrolab.io.calsession import read_session


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    d = tmp_path_factory.mktemp("calcli")
    assert main(["sensor", "omega160", "--out", str(d / "o.cal")]) == 0
    common = ["--matrix", str(d / "o.cal"), "--drift", "3", "--sensor-seed", "7"]
    assert main(["sensor", "simulate", *common, "--design", "ccd", "--seed", "1",
                 "--out", str(d / "ccd.csv")]) == 0
    assert main(["sensor", "simulate", *common, "--design", "standard", "--loads", "5",
                 "--seed", "2", "--out", str(d / "s5.csv")]) == 0
    assert main(["sensor", "simulate", *common, "--design", "random", "--loads", "30",
                 "--seed", "3", "--out", str(d / "val.csv")]) == 0
    return d


def test_simulated_sessions(workdir):
    ccd = read_session(workdir / "ccd.csv")
    assert ccd.n_rows == 81 and ccd.n_loadings == 76          # 1 tare + 64 + 12 + 4 centre
    assert ccd.run_ids[0] == "tare-0" and "hydrolab sensor simulate" in ccd.metadata["source"]
    assert read_session(workdir / "s5.csv").n_loadings == 5


def test_calibrate_and_recalibrate(workdir, capsys):
    assert main(["calibrate", str(workdir / "ccd.csv"), "--out", str(workdir / "t.cal"),
                 "--validate", str(workdir / "val.csv"), "--template",
                 str(workdir / "o.cal")]) == 0
    out = capsys.readouterr().out
    assert "validation on" in out and "max %FS" in out
    for method in ("ccd", "ridge"):
        dest = workdir / f"new_{method}.cal"
        assert main(["recalibrate", "--prior", str(workdir / "o.cal"), str(workdir / "s5.csv"),
                     "--method", method, "--validate", str(workdir / "val.csv"),
                     "--out", str(dest)]) == 0
        out = capsys.readouterr().out
        # last printed block is the validation of the new matrix: every axis under 1 % FS
        last_max = [line for line in out.splitlines() if line.startswith("  max %FS")][-1]
        assert max(float(x) for x in last_max.split()[2:]) < 1.0
        cal = read_cal(dest)
        assert cal.torque_units == read_cal(workdir / "o.cal").torque_units
        np.testing.assert_allclose(cal.user_axis_from_axis(), cal.user_axis, rtol=1e-9,
                                   atol=1e-9)


def test_design_ccd(tmp_path, capsys):
    out = tmp_path / "d.csv"
    assert main(["design", "ccd", "--factors", "6", "--omega160", "SI-1500-240",
                 "--out", str(out)]) == 0
    lines = [x for x in out.read_text().splitlines() if not x.startswith("#")]
    assert len(lines) == 1 + 80
    assert "64 factorial + 12 axial + 4 centre" in capsys.readouterr().out


EVIL = """<?xml version="1.0"?>
<!DOCTYPE lolz [<!ENTITY lol "lol"><!ENTITY lol2 "&lol;&lol;&lol;&lol;&lol;&lol;">]>
<FTSensor Serial="&lol2;" NumGages="6"><Calibration/></FTSensor>"""


def test_malicious_cal_exit_2_nothing_written(tmp_path, capsys, workdir):
    evil = tmp_path / "evil.cal"
    evil.write_text(EVIL)
    out = tmp_path / "new.cal"
    rc = main(["recalibrate", "--prior", str(evil), str(workdir / "s5.csv"), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and "refused unsafe XML" in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and list(tmp_path.iterdir()) == [evil]
    rc = main(["sensor", "simulate", "--matrix", str(evil), "--out", str(tmp_path / "s.csv")])
    assert rc == 2 and not (tmp_path / "s.csv").exists()


def test_malformed_session_exit_2_names_line_and_column(tmp_path, capsys, workdir):
    bad = tmp_path / "bad.csv"
    text = (workdir / "s5.csv").read_text().splitlines()
    hdr = next(i for i, line in enumerate(text) if not line.startswith("#"))
    cells = text[hdr + 2].split(",")
    cells[4] = "oops"
    text[hdr + 2] = ",".join(cells)
    bad.write_text("\n".join(text) + "\n")
    out = tmp_path / "t.cal"
    rc = main(["recalibrate", "--prior", str(workdir / "o.cal"), str(bad), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and f"line {hdr + 3}" in err and "column" in err and "oops" in err
    assert not out.exists()


def test_bad_arguments_exit_2(tmp_path, workdir):
    assert main(["sensor", "simulate", "--matrix", str(workdir / "o.cal"), "--design", "ccd",
                 "--loads", "5", "--out", str(tmp_path / "x.csv")]) == 2
    assert main(["calibrate", str(workdir / "s5.csv"), "--out", str(tmp_path / "x.cal")]) == 2
    assert not list(tmp_path.iterdir())


def test_real_style_cal_in_n_mm_round_trips_through_recalibrate(tmp_path, capsys):
    """A .cal in N and N·mm with a tool transform (FT24092-like rows) works like the synthetic
    one; the re-calibrated file keeps the prior's units and BasicTransform."""
    from tests.io.test_atical import _ft24092

    prior_path, prior = _ft24092(tmp_path)
    common = ["--matrix", str(prior_path), "--drift", "2", "--sensor-seed", "3"]
    assert main(["sensor", "simulate", *common, "--design", "standard", "--loads", "6",
                 "--seed", "1", "--out", str(tmp_path / "s.csv")]) == 0
    assert main(["sensor", "simulate", *common, "--design", "random", "--loads", "30",
                 "--seed", "2", "--out", str(tmp_path / "v.csv")]) == 0
    out = tmp_path / "new.cal"
    assert main(["recalibrate", "--prior", str(prior_path), str(tmp_path / "s.csv"),
                 "--method", "ridge", "--validate", str(tmp_path / "v.csv"),
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    last_max = [line for line in text.splitlines() if line.startswith("  max %FS")][-1]
    assert max(float(x) for x in last_max.split()[2:]) < 1.0
    new = read_cal(out)
    assert (new.force_units, new.torque_units) == ("N", "N-mm")
    assert new.transform == prior.transform
    np.testing.assert_allclose(new.user_axis_from_axis(), new.user_axis, rtol=1e-9, atol=1e-9)
