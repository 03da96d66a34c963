"""Kill-and-resume through the CLI gives the same draws, bit for bit, as an uninterrupted
identify() with the same seed."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from hydrolab.cli import main
from hydrolab.errors import ParameterError
from hydrolab.ident import IdentConfig, RunOptions, identify, load

HERE = Path(__file__).resolve().parent
ARGS = ["--free", "cs,zeta,wn", "--chains", "2", "--draws", "4000", "--tune", "2000",
        "--seed", "7", "--workers", "1", "--no-progress", "--sampler", "dram",
        "--allow-unconverged"]


def test_sigkill_then_resume_is_bit_identical(tmp_path, log_files, sigkill_midway,
                                              checkpoint_meta):
    ck, out = tmp_path / "ck", tmp_path / "post.nc"
    cmd = [sys.executable, HERE / "_kill_cli.py", "identify", log_files[0], "--out", out,
           "--checkpoint", ck, "--checkpoint-interval", "0", *ARGS]
    # killed inside chain 0, between two checkpoints
    sigkill_midway(cmd, (ck / "chain_000.npz").exists, path=[HERE.parents[1]], timeout=120,
                   settle=0.5)
    assert not out.exists()
    meta = checkpoint_meta(ck / "chain_000.npz")
    assert 0 < meta["i"] < meta["n_total"]  # killed mid-chain
    # resume through the CLI (without --seed: the stored one is used)
    args = [a for a in ARGS]
    i = args.index("--seed")
    del args[i:i + 2]
    assert main(["identify", str(log_files[0]), "--out", str(out), "--checkpoint", str(ck),
                 "--resume", *args]) == 0
    ref = identify([log_files[0]], IdentConfig(free="cs,zeta,wn", n_chains=2, n_draws=4000,
                                               n_tune=2000, sampler="dram"),
                   seed=7, run=RunOptions(workers=1, progress=False))
    got = load(out)
    for v in ("cs", "zeta", "wn", "sigma2"):
        assert np.array_equal(got.posterior[v].values, ref.posterior[v].values), v
        assert np.array_equal(got.warmup_posterior[v].values, ref.warmup_posterior[v].values)
    for v in ("lp", "dr_stage", "n_evals"):
        assert np.array_equal(got.sample_stats[v].values, ref.sample_stats[v].values), v


# 1200 draws (capped: the model is misspecified, it never converges): ~18 convergence checks,
# the kill comes after the first; 3000 cost this CI ~40 s more for the same check
IMH_ARGS = ["--free", "cs,zeta,wn", "--chains", "4", "--draws", "1200", "--seed", "7",
            "--no-progress", "--allow-unconverged"]


def test_imh_sigkill_then_resume_is_bit_identical(tmp_path, log_files, sigkill_midway,
                                                  checkpoint_meta):
    """The default sampler: killed after some convergence checks, resumed through the CLI."""
    ck, out = tmp_path / "ck", tmp_path / "post.nc"
    cmd = [sys.executable, HERE / "_kill_cli.py", "identify", log_files[0], "--out", out,
           "--checkpoint", ck, "--checkpoint-interval", "0", *IMH_ARGS]

    def ready():
        meta = checkpoint_meta(ck / "run.npz")
        return meta is not None and bool(meta["checks"])

    sigkill_midway(cmd, ready, path=[HERE.parents[1]], timeout=300)
    assert not out.exists()
    assert not checkpoint_meta(ck / "run.npz")["done"]
    args = [a for a in IMH_ARGS]
    i = args.index("--seed")
    del args[i:i + 2]
    assert main(["identify", str(log_files[0]), "--out", str(out), "--checkpoint", str(ck),
                 "--resume", *args]) == 0
    ref = identify([log_files[0]], IdentConfig(free="cs,zeta,wn", n_chains=4, n_draws=1200),
                   seed=7, run=RunOptions(progress=False))
    got = load(out)
    assert got.posterior.attrs["sampler"] == "imh"
    for v in ("cs", "zeta", "wn", "sigma2"):
        assert np.array_equal(got.posterior[v].values, ref.posterior[v].values), v
    for v in ("lp", "dr_stage", "n_evals"):
        assert np.array_equal(got.sample_stats[v].values, ref.sample_stats[v].values), v


def test_checkpoint_of_other_data_is_refused(tmp_path, log_files):
    ck = tmp_path / "ck"
    cfg = IdentConfig(free="cs", n_chains=1, n_draws=50, n_tune=0)
    run = RunOptions(workers=1, progress=False, checkpoint_dir=ck)
    identify([log_files[0]], cfg, seed=1, run=run)
    with pytest.raises(ParameterError, match="already holds a run"):
        identify([log_files[0]], cfg, seed=1, run=run)
    with pytest.raises(ParameterError, match="other data or settings"):
        identify([log_files[1]], cfg, seed=1, run=dataclasses.replace(run, resume=True))
