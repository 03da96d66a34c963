"""Checkpoint/resume: a run killed at any moment resumes to the same draws, bit for bit."""

from __future__ import annotations

import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hydrolab.errors import ParameterError
from hydrolab.mcmc import LogDensityModel, ParameterSpace, RunOptions, sample
from hydrolab.mcmc.toy import correlated_gaussian

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import _kill_run  # noqa: E402
from _resume import CrashAfter, same_run  # noqa: E402


@pytest.fixture(scope="module")
def reference():
    return _kill_run.run(None, slow=False, resume=False)


def test_sigkill_and_resume_is_bit_identical(tmp_path, reference, sigkill_midway,
                                             checkpoint_meta):
    ckdir = tmp_path / "ck"
    # killed somewhere in the middle of chain 0, between two checkpoints
    sigkill_midway([sys.executable, HERE / "_kill_run.py", ckdir],
                   (ckdir / "chain_000.npz").exists, path=[HERE], settle=0.3)
    # the kill really happened mid-run: chain 0's checkpoint is partial
    meta = checkpoint_meta(ckdir / "chain_000.npz")
    assert 0 < meta["i"] < meta["n_total"]
    resumed = _kill_run.run(ckdir, slow=False, resume=True)
    same_run(resumed, reference)


def test_in_process_interruption_and_resume(tmp_path):
    t = correlated_gaussian(4, 0.5)
    space = ParameterSpace(names=("a", "b", "c", "d"), x0=[0.1, -0.2, 0.3, 0.0])
    kw = dict(sampler="dram", n_draws=2500, n_tune=500, n_chains=2, seed=5)
    run = RunOptions(workers=1, progress=False)
    ck = RunOptions(workers=1, progress=False, checkpoint_dir=tmp_path)
    ref = sample(LogDensityModel(t), space, run=run, **kw)
    with pytest.raises(KeyboardInterrupt):
        sample(LogDensityModel(CrashAfter(t, 3777)), space,
               run=replace(ck, checkpoint_interval=0.0), **kw)
    with pytest.raises(ParameterError, match="resume=True"):
        sample(LogDensityModel(t), space, run=ck, **kw)
    res = sample(LogDensityModel(t), space, run=replace(ck, resume=True), **kw)
    same_run(res, ref)
    # resuming a finished run returns it again without new model calls
    again = sample(LogDensityModel(CrashAfter(t, 0)), space, run=replace(ck, resume=True), **kw)
    same_run(again, ref)


def test_checkpoint_of_another_run_is_refused(tmp_path):
    t = correlated_gaussian(2, 0.5)
    space = ParameterSpace(names=("a", "b"), x0=[0.1, 0.2])
    sample(LogDensityModel(t), space, n_draws=100, n_tune=0, n_chains=1, seed=1,
           run=RunOptions(checkpoint_dir=tmp_path, progress=False))
    with pytest.raises(ParameterError, match="different run"):
        sample(LogDensityModel(t), space, n_draws=100, n_tune=0, n_chains=1, seed=2,
               run=RunOptions(checkpoint_dir=tmp_path, resume=True, progress=False))


def test_parallel_equals_sequential():
    t = correlated_gaussian(3, 0.7)
    space = ParameterSpace(names=("a", "b", "c"), x0=[0.1, 0.2, 0.3])
    kw = dict(n_draws=1500, n_tune=500, n_chains=2, seed=77)
    seq = sample(LogDensityModel(t), space, run=RunOptions(workers=1, progress=False), **kw)
    par = sample(LogDensityModel(t), space, run=RunOptions(workers=2, progress=False), **kw)
    same_run(seq, par)
    assert not np.array_equal(seq.draws[0], seq.draws[1])  # chains are independent streams


def test_custom_executor():
    from concurrent.futures import ThreadPoolExecutor

    t = correlated_gaussian(2, 0.7)
    space = ParameterSpace(names=("a", "b"), x0=[0.1, 0.2])
    kw = dict(n_draws=500, n_tune=100, n_chains=2, seed=3)
    with ThreadPoolExecutor(2) as ex:
        a = sample(LogDensityModel(t), space, run=RunOptions(executor=ex, progress=False), **kw)
    same_run(a, sample(LogDensityModel(t), space, run=RunOptions(workers=1, progress=False),
                       **kw))
