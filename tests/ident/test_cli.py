"""hydrolab identify / posterior: output, and bad input as one line with exit status 2."""

from __future__ import annotations

import pytest

from hydrolab.cli import main


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def post(tmp_path_factory, log_files):
    out = tmp_path_factory.mktemp("cli") / "post.nc"
    # a short run of a model that cannot fit these logs (the other parameters are not the
    # truth): it does not converge, and --allow-unconverged lets the command succeed
    assert main(["identify", str(log_files[0]), str(log_files[1]), "--out", str(out),
                 "--free", "cs,zeta", "--chains", "2", "--draws", "300", "--tune", "200",
                 "--seed", "3", "--workers", "1", "--no-progress",
                 "--allow-unconverged"]) == 0
    return out


def test_unconverged_run_exits_3_with_one_loud_line(capsys, tmp_path, log_files):
    out = tmp_path / "p.nc"
    code, stdout, err = run(capsys, "identify", log_files[0], "--out", out, "--free", "cs",
                            "--chains", "2", "--draws", "64", "--tune", "17", "--seed", "1",
                            "--no-progress")
    assert code == 3
    loud = [ln for ln in err.splitlines() if ln.startswith("hydrolab: NOT CONVERGED")]
    assert len(loud) == 1 and "--allow-unconverged" in loud[0]
    assert "WARNING: NOT CONVERGED" in stdout and out.exists()


def test_posterior_prints_table_with_thesis_values(capsys, post):
    code, out, _ = run(capsys, "posterior", post)
    assert code == 0
    lines = out.splitlines()
    head = next(line for line in lines if line.split()[:2] == ["name", "thesis"])
    for col in ("mean", "sd", "hdi_3%", "hdi_97%", "r_hat", "ess_bulk", "ess/1k_ev", "truth"):
        assert col in head
    cs = next(line for line in lines if line.split()[0] == "cs")
    assert cs.split()[1] == "3.021e-08"  # thesis value beside the parameter
    assert any(line.split()[0] == "sigma2[p1]" for line in lines)


@pytest.mark.parametrize("extra, match", [
    (["--free", "cs,foo"], "unknown parameter name(s) ['foo']"),
    (["--free", "m"], "m cannot be free"),
    (["--channels", "xp,flow"], "channels must be a non-empty subset"),
    (["--chains", "0"], "argument --chains: expected a positive integer"),
    (["--resume"], "--resume needs --checkpoint"),
])
def test_bad_arguments_one_line_exit_2(capsys, tmp_path, log_files, extra, match):
    out = tmp_path / "p.nc"
    code, _, err = run(capsys, "identify", log_files[0], "--out", out, *extra)
    assert code == 2 and match in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.parametrize("toml, match", [
    ("[bounds]\ncs = [1e-7, 1e-8]\n", "bounds of 'cs': lower (1e-07) must be < upper"),
    ("[gaussian]\ncs = [1.0, 1e-9]\n", "mean 1 lies outside its bounds"),
])
def test_bad_prior_file_one_line_exit_2(capsys, tmp_path, log_files, toml, match):
    f = tmp_path / "pri.toml"
    f.write_text(toml)
    code, _, err = run(capsys, "identify", log_files[0], "--out", tmp_path / "p.nc",
                       "--priors", f, "--free", "cs")
    assert code == 2 and match in err and "pri.toml, line 2" in err
    assert len(err.strip().splitlines()) == 1


def test_missing_and_bad_files(capsys, tmp_path, log_files):
    code, _, err = run(capsys, "identify", tmp_path / "nope.csv", "--out", tmp_path / "p.nc")
    assert code == 2 and "log file not found" in err
    bad = tmp_path / "bad.nc"
    bad.write_text("not netcdf")
    code, _, err = run(capsys, "posterior", bad)
    assert code == 2 and "bad.nc" in err and len(err.strip().splitlines()) == 1


def test_stored_posterior_reused_only_for_the_same_logs_and_settings(post, log_files, tmp_path):
    """make reproduce's identify step writes the posterior notebook 02 reuses: it is reused
    for the same logs (sha256) and settings, and refused for any other data or setting."""
    from hydrolab.ident import posterior_mismatch, reusable_posterior

    same = {"free": "cs,zeta", "channels": ("xp", "p1", "p2"), "sampler": "imh",
            "n_chains": 2, "n_draws": 300, "n_tune": 200, "seed": 3}
    assert reusable_posterior(post, log_files, same) is not None
    edited = tmp_path / "case2.csv"
    edited.write_bytes(log_files[1].read_bytes().replace(b"\n", b"\n ", 1))
    idata = reusable_posterior(post, log_files, same)
    assert "other data" in posterior_mismatch(idata, [log_files[0], edited], same)
    assert "other data" in posterior_mismatch(idata, log_files[::-1], same)
    for key, value in (("free", ("cs",)), ("seed", 4), ("n_draws", 301), ("sampler", "dram"),
                       ("channels", "xp"), ("n_predictive", 10)):
        assert key in (posterior_mismatch(idata, log_files, {**same, key: value}) or ""), key
    assert reusable_posterior(tmp_path / "none.nc", log_files, same) is None
    bad = tmp_path / "bad.nc"
    bad.write_text("not netCDF")
    assert reusable_posterior(bad, log_files, same) is None
