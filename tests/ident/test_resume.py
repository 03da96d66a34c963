"""Kill-and-resume through the CLI gives the same draws, bit for bit, as an uninterrupted
identify() with the same seed."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hydrolab.cli import main
from hydrolab.errors import ParameterError
from hydrolab.ident import identify, load

HERE = Path(__file__).resolve().parent
ARGS = ["--free", "cs,zeta,wn", "--chains", "2", "--draws", "4000", "--tune", "2000",
        "--seed", "7", "--workers", "1", "--no-progress", "--sampler", "dram",
        "--allow-unconverged"]


def test_sigkill_then_resume_is_bit_identical(tmp_path, log_files):
    ck, out = tmp_path / "ck", tmp_path / "post.nc"
    cmd = [sys.executable, str(HERE / "_kill_cli.py"), "identify", str(log_files[0]),
           "--out", str(out), "--checkpoint", str(ck), "--checkpoint-interval", "0", *ARGS]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE.parents[1]), *sys.path]))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 120
        while not (ck / "chain_000.npz").exists():
            assert proc.poll() is None, proc.stderr.read().decode()
            assert time.monotonic() < deadline
            time.sleep(0.02)
        time.sleep(0.5)  # inside chain 0, between two checkpoints
        assert proc.poll() is None, "the run finished before it could be killed"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL and not out.exists()
    meta = json.loads(str(np.load(ck / "chain_000.npz")["meta"][()]))
    assert 0 < meta["i"] < meta["n_total"]  # killed mid-chain
    # resume through the CLI (without --seed: the stored one is used)
    args = [a for a in ARGS]
    i = args.index("--seed")
    del args[i:i + 2]
    assert main(["identify", str(log_files[0]), "--out", str(out), "--checkpoint", str(ck),
                 "--resume", *args]) == 0
    ref = identify([log_files[0]], free="cs,zeta,wn", n_chains=2, n_draws=4000, n_tune=2000,
                   seed=7, workers=1, progress=False, sampler="dram")
    got = load(out)
    for v in ("cs", "zeta", "wn", "sigma2"):
        assert np.array_equal(got.posterior[v].values, ref.posterior[v].values), v
        assert np.array_equal(got.warmup_posterior[v].values, ref.warmup_posterior[v].values)
    for v in ("lp", "dr_stage", "n_evals"):
        assert np.array_equal(got.sample_stats[v].values, ref.sample_stats[v].values), v


IMH_ARGS = ["--free", "cs,zeta,wn", "--chains", "4", "--draws", "3000", "--seed", "7",
            "--no-progress", "--allow-unconverged"]


def test_imh_sigkill_then_resume_is_bit_identical(tmp_path, log_files):
    """The default sampler: killed after some convergence checks, resumed through the CLI."""
    ck, out = tmp_path / "ck", tmp_path / "post.nc"
    cmd = [sys.executable, str(HERE / "_kill_cli.py"), "identify", str(log_files[0]),
           "--out", str(out), "--checkpoint", str(ck), "--checkpoint-interval", "0",
           *IMH_ARGS]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(HERE.parents[1]), *sys.path]))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        deadline = time.monotonic() + 300
        while True:
            assert proc.poll() is None, "the run ended before it could be killed"
            assert time.monotonic() < deadline
            try:
                meta = json.loads(str(np.load(ck / "run.npz")["meta"][()]))
                if meta["checks"]:
                    break
            except (OSError, ValueError, KeyError):
                pass
            time.sleep(0.02)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == -signal.SIGKILL and not out.exists()
    meta = json.loads(str(np.load(ck / "run.npz")["meta"][()]))
    assert not meta["done"]
    args = [a for a in IMH_ARGS]
    i = args.index("--seed")
    del args[i:i + 2]
    assert main(["identify", str(log_files[0]), "--out", str(out), "--checkpoint", str(ck),
                 "--resume", *args]) == 0
    ref = identify([log_files[0]], free="cs,zeta,wn", n_chains=4, n_draws=3000, seed=7,
                   progress=False)
    got = load(out)
    assert got.posterior.attrs["sampler"] == "imh"
    for v in ("cs", "zeta", "wn", "sigma2"):
        assert np.array_equal(got.posterior[v].values, ref.posterior[v].values), v
    for v in ("lp", "dr_stage", "n_evals"):
        assert np.array_equal(got.sample_stats[v].values, ref.sample_stats[v].values), v


def test_checkpoint_of_other_data_is_refused(tmp_path, log_files):
    ck = tmp_path / "ck"
    kw = dict(free="cs", n_chains=1, n_draws=50, n_tune=0, seed=1, workers=1, progress=False,
              checkpoint_dir=ck)
    identify([log_files[0]], **kw)
    with pytest.raises(ParameterError, match="already holds a run"):
        identify([log_files[0]], **kw)
    with pytest.raises(ParameterError, match="other data or settings"):
        identify([log_files[1]], resume=True, **kw)
