"""Model options on the command line (issue 10 item 2): flags and the parameter file's
[options] table are used by simulate / testbed / validate / identify / tune / cosim, recorded in
every artefact, and a log made under other options is warned about; a declared log lacking a
contract column is refused (one line naming the file and the column, exit 2, no file)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydrolab.cli import main
from hydrolab.io.logs import read_log
from hydrolab.plant.options import ModelOptions

WIDE = ["--dp-lam", "50000"]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    """fig2-case1 recorded under the default options and under the wide orifice band."""
    d = tmp_path_factory.mktemp("opts")
    paths = {}
    for name, extra in (("default", []), ("wide", WIDE)):
        paths[name] = d / f"{name}.csv"
        assert main(["testbed", "--experiment", "fig2-case1", "--seed", "3", "--out",
                     str(paths[name]), *extra]) == 0
    return paths


def _opts(path):
    return ModelOptions.from_meta(read_log(path).meta)


def test_testbed_records_the_options_it_used(logs):
    assert _opts(logs["default"]) == ModelOptions()
    assert _opts(logs["wide"]) == ModelOptions(dp_lam=50000.0)
    # the option changed the plant, not only the label
    assert np.abs(read_log(logs["wide"]).xp - read_log(logs["default"]).xp).max() > 1e-6


def test_simulate_flags_and_options_table(tmp_path, logs):
    a, b, c, d = (tmp_path / f"{k}.csv" for k in "abcd")
    assert main(["simulate", "--input", str(logs["default"]), "--out", str(a)]) == 0
    assert main(["simulate", "--input", str(logs["default"]), "--out", str(b), *WIDE]) == 0
    toml = tmp_path / "p.toml"
    toml.write_text("[params]\nkv = 87.74\n\n[options]\ndp_lam = 50000.0\n")
    assert main(["simulate", "--input", str(logs["default"]), "--out", str(c),
                 "--params", str(toml)]) == 0
    # a flag overrides the table
    assert main(["simulate", "--input", str(logs["default"]), "--out", str(d),
                 "--params", str(toml), "--dp-lam", "1000"]) == 0
    assert _opts(a) == ModelOptions() and _opts(b) == _opts(c) == ModelOptions(dp_lam=5e4)
    assert _opts(d) == ModelOptions()
    la, lb, lc, ld = map(read_log, (a, b, c, d))
    assert np.array_equal(lb.xp, lc.xp) and np.array_equal(la.xp, ld.xp)
    assert not np.array_equal(la.xp, lb.xp)


def test_validate_warns_about_a_log_of_other_options(capsys, logs):
    code, _, err = run(capsys, "validate", logs["wide"])
    assert code == 0
    lines = [ln for ln in err.splitlines() if ln.startswith("warning:")]
    assert len(lines) == 1 and str(logs["wide"]) in lines[0]
    assert "dp_lam = 50000.0 vs 1000.0" in lines[0]
    code, _, err = run(capsys, "validate", logs["wide"], *WIDE)
    assert code == 0 and "warning" not in err
    code, _, err = run(capsys, "validate", logs["default"])
    assert code == 0 and "warning" not in err


def test_validate_other_leakage_flags(capsys, logs):
    code, _, err = run(capsys, "validate", logs["default"], "--leakage", "four-edge",
                       "--leak-width", "5")
    assert code == 0
    assert "leakage = 'printed' vs 'four-edge'" in err and "leak_width = 10.0 vs 5.0" in err


def test_printed_p2_sign_flag_reaches_the_model(capsys, logs):
    """The printed -A2·vp form is unstable on this log (the reason it is not the default):
    the flag reaches the model and the failure is one line, exit 2."""
    code, _, err = run(capsys, "validate", logs["default"], "--p2-sign", "printed")
    assert code == 2 and "p2_sign = 'physical' vs 'printed'" in err
    assert err.strip().splitlines()[-1].startswith("hydrolab: error: simulation diverged")


def test_identify_warns_and_records_options_in_the_posterior(tmp_path, capsys, logs):
    from hydrolab.ident.identify import load

    out = tmp_path / "post.nc"
    code, _, err = run(capsys, "identify", logs["wide"], "--out", out, "--free", "cs",
                       "--chains", "1", "--draws", "20", "--tune", "20", "--seed", "1",
                       "--workers", "1", "--no-progress", "--leak-width", "8",
                       "--allow-unconverged")
    assert code == 0
    assert f"warning: {logs['wide']}:" in err and "dp_lam = 50000.0 vs 1000.0" in err
    post = load(out).posterior
    assert json.loads(post.attrs["model_options"]) == ModelOptions(leak_width=8.0).to_dict()
    assert json.loads(post.attrs["ident"])["config"]["options"]["leak_width"] == 8.0


def test_tune_records_options(tmp_path):
    out = tmp_path / "t.json"
    assert main(["tune", "--controller", "p", "--method", "pso", "--reference", "step:0.05",
                 "--max-evals", "10", "--seed", "2", "--out", str(out), *WIDE]) in (0, 1)
    assert json.loads(out.read_text())["problem"]["options"]["dp_lam"] == 50000.0


def test_cosim_records_options(tmp_path):
    out = tmp_path / "c.csv"
    assert main(["cosim", "--scenario", "nominal", "--duration", "0.2", "--seed", "1",
                 "--out", str(out), *WIDE]) == 0
    assert _opts(out) == ModelOptions(dp_lam=50000.0)


def test_bad_options_are_one_line(tmp_path, capsys, logs):
    toml = tmp_path / "bad.toml"
    toml.write_text("[params]\nkv = 87.74\n\n[options]\norifice = 'exact'\n")
    out = tmp_path / "o.csv"
    code, _, err = run(capsys, "simulate", "--input", logs["default"], "--out", out,
                       "--params", toml)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert str(toml) in err and "unknown model option 'orifice'" in err and not out.exists()
    code, _, err = run(capsys, "validate", logs["default"], "--dp-lam", "-3")
    assert code == 2 and "--dp-lam" in err


@pytest.mark.parametrize("drop", ["p1", "us", "pt"])
def test_declared_log_without_a_contract_column_is_refused(tmp_path, capsys, logs, drop):
    lines = logs["default"].read_text().splitlines()
    head = next(i for i, ln in enumerate(lines) if not ln.startswith("#"))
    cols = lines[head].split(",")
    k = cols.index(drop)
    body = [",".join(c for j, c in enumerate(ln.split(",")) if j != k)
            for ln in lines[head:]]
    bad = tmp_path / f"no_{drop}.csv"
    bad.write_text("\n".join(lines[:head] + body) + "\n")
    out = tmp_path / "o.csv"
    code, _, err = run(capsys, "simulate", "--input", bad, "--out", out)
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert str(bad) in err and f"lacks the contract column(s) {drop}" in err
    assert not out.exists()


def test_undeclared_input_program_still_reads(tmp_path):
    prog = tmp_path / "prog.csv"
    prog.write_text("# mass_kg: 238\nt,u\n0,0\n0.001,0.5\n0.002,0.5\n")
    out = tmp_path / "o.csv"
    assert main(["simulate", "--input", str(prog), "--out", str(out)]) == 0
    assert _opts(out) == ModelOptions()


def test_manifest_entries_carry_the_recorded_options():
    """The report manifest's data entries: the bundled logs record the default options; a
    calibration session (not an experiment log) gets no entry."""
    from pathlib import Path

    from hydrolab.report.build import _recorded_options

    data = Path(__file__).resolve().parents[2] / "data"
    assert _recorded_options(data / "fig2_case1.csv") == {
        "model_options": ModelOptions().to_dict()}
    assert _recorded_options(data / "calibration" / "session_ccd.csv") == {}
    assert _recorded_options(data / "README.md") == {}
