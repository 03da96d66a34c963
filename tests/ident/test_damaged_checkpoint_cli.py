"""``hydrolab identify --resume`` on a damaged checkpoint directory: one warning line per repaired
file naming the chain and the file, exit 0, and the same posterior as the undamaged run; no
traceback from a worker process."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from hydrolab.cli import main
from hydrolab.ident import load

# DRAM's per-chain checkpoints (the default imh sampler has one state file, tested in
# tests/mcmc/test_imh.py); a short run, so unconverged runs are accepted
ARGS = ["--free", "cs,zeta", "--chains", "2", "--draws", "500", "--tune", "200", "--seed", "5",
        "--no-progress", "--checkpoint-interval", "0", "--sampler", "dram",
        "--allow-unconverged"]


def _same_posterior(a, b):
    for group in ("posterior", "warmup_posterior", "sample_stats"):
        ga, gb = getattr(a, group), getattr(b, group)
        for v in ga.data_vars:
            assert np.array_equal(ga[v].values, gb[v].values), (group, v)


def test_resume_on_damaged_checkpoints_repairs_and_reports(tmp_path, log_files, capsys):
    ck, ref_out, out = tmp_path / "ck", tmp_path / "ref.nc", tmp_path / "post.nc"
    assert main(["identify", str(log_files[0]), "--out", str(ref_out), "--checkpoint", str(ck),
                 "--workers", "1", *ARGS]) == 0
    capsys.readouterr()
    c0, c1 = ck / "chain_000.npz", ck / "chain_001.npz"
    c1prev = ck / "chain_001.prev.npz"
    assert (ck / "chain_000.prev.npz").exists() and c1prev.exists()
    c0.write_bytes(c0.read_bytes()[:1000])  # a transfer cut short
    c1.write_bytes(b"")  # a disk that lost both generations of chain 1
    c1prev.write_bytes(np.random.default_rng(0).bytes(3000))
    cmd = [sys.executable, "-c", "import sys; from hydrolab.cli import main; sys.exit(main())",
           "identify", str(log_files[0]), "--out", str(out), "--checkpoint", str(ck),
           "--resume", "--workers", "2", *ARGS]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(Path(__file__).parents[2]),
                                                       *sys.path]))
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    warn = [ln for ln in proc.stderr.splitlines() if ln.startswith("hydrolab: warning:")
            and "does not explain the data" not in ln]  # (the predictive check of the run)
    assert len(warn) == 2, proc.stderr
    assert "chain 0:" in warn[0] and str(c0) in warn[0] and "previous checkpoint" in warn[0]
    assert "chain 1:" in warn[1] and str(c1) in warn[1] and str(c1prev) in warn[1]
    assert "restarting chain 1" in warn[1]
    _same_posterior(load(out), load(ref_out))
    assert load(out).posterior.attrs  # a readable posterior, not a partial file


def test_damaged_identification_init_is_recomputed(tmp_path, log_files, capsys):
    ck, ref_out, out = tmp_path / "ck", tmp_path / "ref.nc", tmp_path / "post.nc"
    assert main(["identify", str(log_files[0]), "--out", str(ref_out), "--checkpoint", str(ck),
                 "--workers", "1", *ARGS]) == 0
    init = ck / "ident_init.npz"
    init.write_bytes(init.read_bytes()[:-300])
    capsys.readouterr()
    assert main(["identify", str(log_files[0]), "--out", str(out), "--checkpoint", str(ck),
                 "--resume", "--workers", "1", *ARGS]) == 0
    # (the short run's convergence and predictive-check verdicts aside)
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()
           and "NOT CONVERGED" not in ln and "does not explain the data" not in ln]
    assert len(err) == 1 and err[0].startswith("hydrolab: warning:") and str(init) in err[0]
    _same_posterior(load(out), load(ref_out))


def test_damaged_init_without_a_seed_is_one_line_and_exit_2(tmp_path, log_files, capsys):
    ck, out = tmp_path / "ck", tmp_path / "post.nc"
    assert main(["identify", str(log_files[0]), "--out", str(tmp_path / "a.nc"),
                 "--checkpoint", str(ck), "--workers", "1", *ARGS]) == 0
    init = ck / "ident_init.npz"
    init.write_bytes(b"PK\x03\x04 not really")
    capsys.readouterr()
    args = [a for a in ARGS]
    del args[args.index("--seed"):args.index("--seed") + 2]
    assert main(["identify", str(log_files[0]), "--out", str(out), "--checkpoint", str(ck),
                 "--resume", "--workers", "1", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(init) in err[0] and "--seed" in err[0]
    assert not out.exists()
