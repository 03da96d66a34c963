"""``hydrolab teleop``: scenarios, outputs, one-line errors with exit status 2."""

from __future__ import annotations

import json

import pytest

from hydrolab.cli import main
from hydrolab.io.logs import read_log

CAL = __import__("pathlib").Path(__file__).resolve().parents[2] / "data" / "calibration" \
    / "omega160_synthetic.cal"


def test_list(capsys):
    assert main(["teleop", "--list"]) == 0
    out = capsys.readouterr().out
    for name in ("ball-contact", "wall", "free", "sweep"):
        assert name in out


def test_run_writes_a_valid_log_and_prints_metrics(tmp_path, capsys):
    out, js = tmp_path / "run.csv", tmp_path / "m.json"
    rc = main(["teleop", "--scenario", "ball-contact", "--duration", "1.5", "--seed", "3",
               "--sensor", str(CAL), "--drift", "3", "--out", str(out), "--json", str(js)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "position tracking" in text and "passivity observer" in text
    log = read_log(out)                     # the data contract's reader accepts it
    for col in ("t", "xm", "xref", "xp", "F", "Fsensor", "Fm"):
        assert log.has(col)
    assert log.n == 1500 and log.is_synthetic
    assert json.loads(log.meta["scenario"]) == "ball-contact"
    m = json.loads(js.read_text())
    assert m["meta"]["seed"] == 3 and "force_error_rms_n" in m["metrics"]


@pytest.mark.parametrize("argv, needle", [
    (["teleop", "--scenario", "nope", "--out", "X"], "unknown scenario"),
    (["teleop", "--scenario", "free"], "--out"),
    (["teleop", "--scenario", "free", "--duration", "0", "--out", "X"], "positive"),
    (["teleop", "--scenario", "free", "--drift", "80", "--out", "X"], "--drift"),
    (["teleop", "--scenario", "free", "--sensor", "missing.cal", "--out", "X"], "missing.cal"),
    (["teleop", "--scenario", "free", "--seed", "-1", "--out", "X"], "non-negative"),
    (["teleop", "--scenario", "free", "--out", "nodir/run.csv"], "does not exist"),
])
def test_bad_arguments_one_line_exit_2_no_output(tmp_path, monkeypatch, capsys, argv, needle):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert needle in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "X").exists()


def test_bad_cal_file(tmp_path, capsys):
    bad = tmp_path / "bad.cal"
    bad.write_text("<FTSensor></FTSensor>")
    assert main(["teleop", "--scenario", "free", "--sensor", str(bad), "--out",
                 str(tmp_path / "r.csv")]) == 2
    assert not (tmp_path / "r.csv").exists()
