"""A damaged checkpoint on resume: reported by name, replaced by the previous generation or its
chain restarted, and the result is still bit-identical to an uninterrupted run."""

from __future__ import annotations

import json
import warnings
from dataclasses import replace

import numpy as np
import pytest
from _resume import CrashAfter, same_run

from hydrolab.errors import CheckpointWarning, DataError, ParameterError
from hydrolab.mcmc import LogDensityModel, ParameterSpace, RunOptions, sample
from hydrolab.mcmc import checkpoint as ckpt
from hydrolab.mcmc.toy import correlated_gaussian

TARGET = correlated_gaussian(3, 0.6)
SPACE = ParameterSpace(names=("a", "b", "c"), x0=[0.1, -0.2, 0.3])
KW = dict(sampler="dram", n_draws=2000, n_tune=400, n_chains=2, seed=11)
RUN = RunOptions(workers=1, progress=False)


@pytest.fixture(scope="module")
def reference():
    return sample(LogDensityModel(TARGET), SPACE, run=RUN, **KW)


def _interrupted(directory, calls=3000):
    """A run killed inside chain 0 after several checkpoint generations."""
    with pytest.raises(KeyboardInterrupt):
        sample(LogDensityModel(CrashAfter(TARGET, calls)), SPACE,
               run=replace(RUN, checkpoint_dir=directory, checkpoint_interval=0.0), **KW)
    cur = ckpt.chain_path(directory, 0)
    assert cur.exists() and ckpt.previous_path(cur).exists()
    return cur


def _rows(path):
    return json.loads(str(np.load(path, allow_pickle=False)["meta"][()]))["i"]


def _resume(directory):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        res = sample(LogDensityModel(TARGET), SPACE,
                     run=replace(RUN, checkpoint_dir=directory, resume=True), **KW)
    notes = [str(w.message) for w in caught if issubclass(w.category, CheckpointWarning)]
    return res, notes


def test_two_generations_are_kept_and_the_previous_is_older(tmp_path):
    cur = _interrupted(tmp_path)
    assert 0 < _rows(ckpt.previous_path(cur)) < _rows(cur)


@pytest.mark.parametrize("damage", ["truncate", "bitflip", "empty", "garbage"])
def test_damaged_latest_generation_falls_back_to_the_previous(tmp_path, reference, damage):
    cur = _interrupted(tmp_path)
    prev_rows = _rows(ckpt.previous_path(cur))
    raw = bytearray(cur.read_bytes())
    if damage == "truncate":
        raw = raw[: len(raw) // 2]
    elif damage == "bitflip":
        raw[len(raw) // 3] ^= 0x10
    elif damage == "empty":
        raw = b""
    else:
        raw = np.random.default_rng(1).bytes(len(raw))
    cur.write_bytes(bytes(raw))
    res, notes = _resume(tmp_path)
    same_run(res, reference)  # bit for bit, as if never interrupted
    assert len(notes) == 1, notes
    note = notes[0]
    assert note.startswith("chain 0:") and str(cur) in note
    assert "previous checkpoint generation" in note and f"row {prev_rows} " in note
    assert (tmp_path / "chain_000.npz.damaged").exists()
    assert res.info["checkpoint_repairs"] == notes


def test_both_generations_damaged_restarts_that_chain(tmp_path, reference):
    cur = _interrupted(tmp_path)
    cur.write_bytes(cur.read_bytes()[:100])
    prev = ckpt.previous_path(cur)
    prev.write_bytes(b"PK\x03\x04" + b"\x00" * 50)
    res, notes = _resume(tmp_path)
    same_run(res, reference)
    assert len(notes) == 1 and notes[0].startswith("chain 0:")
    assert str(cur) in notes[0] and str(prev) in notes[0] and "restarting chain 0" in notes[0]


def test_sound_checkpoints_resume_without_a_note(tmp_path, reference):
    _interrupted(tmp_path)
    res, notes = _resume(tmp_path)
    same_run(res, reference)
    assert notes == [] and "checkpoint_repairs" not in res.info


def test_damaged_run_description_is_recomputed(tmp_path, reference):
    _interrupted(tmp_path)
    run = ckpt.run_path(tmp_path)
    run.write_bytes(run.read_bytes()[:-40])
    res, notes = _resume(tmp_path)
    same_run(res, reference)
    assert len(notes) == 1 and str(run) in notes[0] and "recomputing" in notes[0]


def test_damaged_run_description_without_a_seed_is_a_data_error(tmp_path):
    _interrupted(tmp_path)
    run = ckpt.run_path(tmp_path)
    run.write_bytes(b"\x00" * 10)
    kw = dict(KW, seed=None)
    with pytest.raises(DataError, match="pass the original seed") as info:
        sample(LogDensityModel(TARGET), SPACE,
               run=replace(RUN, checkpoint_dir=tmp_path, resume=True), **kw)
    assert str(run) in str(info.value)


def test_checkpoint_of_another_run_is_still_refused_not_repaired(tmp_path):
    cur = _interrupted(tmp_path)
    other = tmp_path / "other"
    sample(LogDensityModel(TARGET), SPACE,
           run=replace(RUN, checkpoint_dir=other, checkpoint_interval=0.0), **dict(KW, seed=12))
    cur.write_bytes(ckpt.chain_path(other, 0).read_bytes())
    with pytest.raises(ParameterError, match="different run"):
        sample(LogDensityModel(TARGET), SPACE,
               run=replace(RUN, checkpoint_dir=tmp_path, resume=True), **KW)


def test_restored_bit_generator_is_only_a_numpy_bit_generator(tmp_path):
    """A checkpoint naming another numpy.random attribute is damage, never a call."""
    cur = _interrupted(tmp_path)
    arrays = ckpt.read_npz(cur)
    meta = json.loads(str(arrays["meta"][()]))
    meta["rng"]["bit_generator"] = "seed"
    arrays["meta"] = np.array(json.dumps(meta))
    ckpt.write_npz_atomic(cur, arrays)
    fp = meta["fingerprint"]
    with pytest.raises(DataError, match="unknown bit generator") as info:
        ckpt.load_chain(cur, fp, 2, 0)
    assert str(cur) in str(info.value)
