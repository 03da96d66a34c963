"""The tune and cosim sub-commands: outputs, one-line errors with exit 2, no partial files."""

from __future__ import annotations

import json

import pytest

from hydrolab.cli import main
from hydrolab.io.logs import read_log


def test_tune_writes_json(tmp_path, capsys):
    out = tmp_path / "tune.json"
    rc = main(["tune", "--controller", "pd", "--method", "pso", "--reference", "step:0.05",
               "--max-evals", "60", "--seed", "2", "--out", str(out)])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["format"] == "hydrolab-tuning-result"
    assert set(d["gains"]) == {"Kp", "Kd"}
    assert d["optimize"]["nfev"] == 60
    assert "wrote" in capsys.readouterr().out


def test_tune_reference_file(tmp_path):
    ref = tmp_path / "ref.csv"
    ref.write_text("t,xref\n0,0.5\n0.5,0.55\n1.0,0.55\n")
    rc = main(["tune", "--controller", "p", "--reference", str(ref), "--max-evals", "20",
               "--out", str(tmp_path / "t.json")])
    assert rc == 0


@pytest.mark.parametrize("argv, msg", [
    (["tune", "--max-evals", "0"], "max-evals"),
    (["tune", "--reference", "sine:0.1"], "sine:AMP,FREQ"),
    (["tune", "--reference", "sine:0.7,1"], "end stops"),
    (["tune", "--controller", "pidd"], "invalid choice"),
    (["tune", "--reference", "nofile.csv"], "nofile.csv"),
    (["tune", "--seed", "x"], "expected a non-negative integer"),
    (["cosim", "--scenario", "nope"], "unknown scenario"),
    (["cosim", "--scenario", "nominal", "--duration", "0"], "duration"),
    (["cosim"], "--scenario"),
])
def test_bad_arguments_one_line_exit_2(argv, msg, tmp_path, capsys):
    out = tmp_path / "x.out"
    rc = main([*argv, "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert msg in err
    assert err.count("\n") == 1
    assert not out.exists()


def test_bad_reference_file_names_line(tmp_path, capsys):
    ref = tmp_path / "ref.csv"
    ref.write_text("t,xref\n0,0.5\n0.5,abc\n")
    rc = main(["tune", "--reference", str(ref), "--out", str(tmp_path / "t.json")])
    assert rc == 2
    assert "line 3" in capsys.readouterr().err


def test_cosim_list_and_run(tmp_path, capsys):
    assert main(["cosim", "--list"]) == 0
    listing = capsys.readouterr().out
    for name in ("nominal", "pressure-disturbance", "mass-disturbance", "adversarial",
                 "wrong-model"):
        assert name in listing
    out = tmp_path / "run.csv"
    assert main(["cosim", "--scenario", "adversarial", "--duration", "1", "--seed", "3",
                 "--out", str(out)]) == 0
    log = read_log(out)
    assert log.meta["scenario"] == "adversarial"
    events = json.loads(log.meta["events"])
    assert events
    assert not [e for e in events if e["kind"] == "switch"
                and e["source"] in ("adversary:destabilising", "adversary:saturating")]
    for col in ("xref", "xp", "xs", "u", "g_Kp", "event"):
        assert log.has(col)
