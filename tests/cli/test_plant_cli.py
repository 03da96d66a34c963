"""hydrolab simulate / testbed / validate: behaviour and bad input (one line, exit 2, no file)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from hydrolab.cli import main
from hydrolab.io.logs import read_log


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def case1(tmp_path_factory):
    path = tmp_path_factory.mktemp("logs") / "case1.csv"
    assert main(["testbed", "--experiment", "fig2-case1", "--seed", "3", "--out", str(path)]) == 0
    return path


def test_testbed_list_and_record(capsys, case1):
    code, out, _ = run(capsys, "testbed", "--list")
    assert code == 0 and "fig2-case1" in out and "fig2-case3" in out
    log = read_log(case1)
    assert log.is_synthetic and log.mass == 210.0 and log.supply_pressure == 11e6


def test_validate_reports_errors_at_sensor_noise_level(capsys, case1):
    code, out, _ = run(capsys, "validate", str(case1))
    assert code == 0
    rows = {line.split()[0]: line.split()[1:3] for line in out.splitlines()[2:6]}
    # truth = model: RMS errors are the sensor noise (xp 5 µm, p 10 kPa, us 2 mV) plus the
    # transient from the noisy first-row state; generous 3x bands
    assert float(rows["xp"][0]) < 0.05  # mm
    assert float(rows["p1"][0]) < 0.03 and float(rows["p2"][0]) < 0.03  # MPa
    assert float(rows["us"][0]) < 0.006  # V


def test_simulate_replays_and_writes_a_log(capsys, case1, tmp_path):
    out = tmp_path / "sim.csv"
    code, text, _ = run(capsys, "simulate", "--input", str(case1), "--out", str(out))
    assert code == 0 and "wrote" in text
    sim = read_log(out)
    src = read_log(case1)
    np.testing.assert_array_equal(sim.u, src.u)
    assert sim.mass == 210.0 and not sim.is_synthetic
    assert abs(sim.xp - src.xp).max() < 1e-4


def test_simulate_input_only_file_with_overrides(capsys, tmp_path):
    inp = tmp_path / "u.csv"
    t = np.arange(500) * 1e-3
    inp.write_text("t,u\n" + "\n".join(f"{a:.3f},{b:.6f}" for a, b in zip(t, np.sin(t * 9),
                                                                              strict=True)))
    out = tmp_path / "o.csv"
    code, _, _ = run(capsys, "simulate", "--input", str(inp), "--mass", "238", "--ps", "12e6",
                     "--out", str(out))
    assert code == 0
    log = read_log(out)
    assert log.mass == 238.0 and log.supply_pressure == 12e6 and log.n == 500


@pytest.mark.parametrize("content, needle", [
    ("t,x\n0,1\n0.001,2\n", "missing column 'u'"),
    ("t,u\n0,1\n0.001,abc\n", "line 3"),
    ("t,u\n0,1\n0.001,20\n", "column u"),
    ("t,u\n0,1\n0.0005,1\n0.002,1\n", "uneven sampling"),
])
def test_bad_input_file_one_line_exit_2_no_output(capsys, tmp_path, content, needle):
    inp = tmp_path / "bad.csv"
    inp.write_text(content)
    out = tmp_path / "o.csv"
    code, text, err = run(capsys, "simulate", "--input", str(inp), "--out", str(out))
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not out.exists() and not list(tmp_path.glob(".o.csv*"))


def test_bad_arguments(capsys, tmp_path, case1):
    assert run(capsys, "simulate", "--input", str(case1))[0] == 2
    code, _, err = run(capsys, "simulate", "--input", str(case1), "--mass", "-3",
                       "--out", str(tmp_path / "x.csv"))
    assert code == 2 and "positive" in err
    code, _, err = run(capsys, "testbed", "--experiment", "nope", "--out", str(tmp_path / "y"))
    assert code == 2 and "unknown experiment" in err
    bad = tmp_path / "p.toml"
    bad.write_text("[params]\nbogus = 3\n")
    code, _, err = run(capsys, "validate", str(case1), "--params", str(bad))
    assert code == 2 and "unknown parameter 'bogus'" in err and "line 2" in err
    code, _, err = run(capsys, "simulate", "--input", str(case1), "--out",
                       str(tmp_path / "nodir" / "x.csv"))
    assert code == 2 and "does not exist" in err


def test_console_script_no_traceback(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "hydrolab.cli", "validate",
                           str(tmp_path / "missing.csv")], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.count("\n") == 1
