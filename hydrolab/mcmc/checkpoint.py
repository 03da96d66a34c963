"""Checkpoints of whole sampler states: atomic ``.npz`` files, no pickle.

Layout of a checkpoint directory::

    run.npz           the run: fingerprint (JSON) and the initial proposal factor R0
    chain_000.npz     state of chain 0 at its last block boundary (arrays + JSON metadata)
    chain_001.npz     ...

Every file is written to a temporary file in the same directory, flushed, fsync'ed and renamed
over the old one (``os.replace`` is atomic on POSIX), so a process killed at any moment leaves
either the previous or the new checkpoint, never a torn one. Arrays are stored with
``numpy.savez`` and read with ``allow_pickle=False``; the metadata (counters, bit-generator
state, fingerprint) is a JSON string stored as a 0-d unicode array.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path

import numpy as np

from hydrolab.errors import ParameterError
from hydrolab.mcmc.chain import ChainState

FORMAT_VERSION = 1


def write_npz_atomic(path, arrays: dict) -> None:
    """Write ``arrays`` to ``path`` (``.npz``) atomically and durably."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def read_npz(path) -> dict:
    """Read an ``.npz`` written by :func:`write_npz_atomic` (never unpickles)."""
    with np.load(path, allow_pickle=False) as data:
        return {k: data[k] for k in data.files}


def _meta(arrays) -> dict:
    return json.loads(str(arrays["meta"][()]))


def chain_path(directory, index: int) -> Path:
    """Path of chain ``index``'s checkpoint in ``directory``."""
    return Path(directory) / f"chain_{index:03d}.npz"


def run_path(directory) -> Path:
    """Path of the run description in ``directory``."""
    return Path(directory) / "run.npz"


def save_run(directory, fingerprint: dict, r0, info: dict) -> None:
    """Write the run description (fingerprint, initial proposal factor, JSON-ready ``info``)."""
    meta = {"format": FORMAT_VERSION, "fingerprint": fingerprint, "info": info}
    write_npz_atomic(run_path(directory), {"meta": np.array(json.dumps(meta)), "R0": r0})


def stored_fingerprint(directory) -> dict:
    """The fingerprint of the run stored in ``directory``."""
    return _meta(read_npz(run_path(directory)))["fingerprint"]


def load_run(directory, fingerprint: dict):
    """Return ``(R0, info)`` if ``directory`` holds a run with this fingerprint, else None.

    Raises
    ------
    ParameterError
        If the directory holds a checkpoint of a *different* run (other model settings, seed,
        parameters, or number of draws).
    """
    path = run_path(directory)
    if not path.exists():
        return None
    arrays = read_npz(path)
    stored = _meta(arrays)["fingerprint"]
    if stored != fingerprint:
        keys = set(stored) | set(fingerprint)
        diff = sorted(k for k in keys if stored.get(k) != fingerprint.get(k))
        raise ParameterError(
            f"checkpoint directory {str(directory)!r} belongs to a different run (differs in: "
            f"{', '.join(diff)}); use another directory or the same settings"
        )
    return arrays["R0"], _meta(arrays)["info"]


def has_checkpoint(directory) -> bool:
    """True if ``directory`` holds a run description."""
    return directory is not None and run_path(directory).exists()


def save_chain(path, st: ChainState, fingerprint: dict) -> None:
    """Write the complete state of a chain."""
    i = st.i
    meta = {
        "format": FORMAT_VERSION, "fingerprint": fingerprint, "i": i, "n_total": st.n_total,
        "lp": st.lp, "rest": st.rest, "weight": st.weight, "last_adapt": st.last_adapt,
        "rej_since": st.rej_since, "n_since": st.n_since, "n_evals": st.n_evals,
        "n_outbound": st.n_outbound, "rng": st.rng.bit_generator.state,
        "has_cov": st.cov is not None,
    }
    arrays = {
        "meta": np.array(json.dumps(meta)),
        "x": st.x, "R": st.R, "n_accept": st.n_accept,
        "chain": st.chain[:i], "lp_chain": st.lp_chain[:i], "stage": st.stage[:i],
        "evals": st.evals[:i], "s2_chain": st.s2_chain[:i], "ss_chain": st.ss_chain[:i],
    }
    if st.cov is not None:
        arrays["mean"] = st.mean
        arrays["cov"] = st.cov
    if st.ss is not None:
        arrays["ss"] = st.ss
        arrays["sigma2"] = st.sigma2
    write_npz_atomic(path, arrays)


def load_chain(path, fingerprint: dict, n_try: int, n_channels: int) -> ChainState | None:
    """Restore a chain state written by :func:`save_chain`; None if there is no file."""
    path = Path(path)
    if not path.exists():
        return None
    arrays = read_npz(path)
    meta = _meta(arrays)
    if meta.get("format") != FORMAT_VERSION or meta["fingerprint"] != fingerprint:
        raise ParameterError(f"checkpoint {str(path)!r} belongs to a different run")
    bit_gen = getattr(np.random, meta["rng"]["bit_generator"])()
    bit_gen.state = meta["rng"]
    d = arrays["x"].shape[0]
    st = ChainState(d, int(meta["n_total"]), n_try, n_channels, np.random.Generator(bit_gen))
    i = int(meta["i"])
    st.i = i
    st.x = arrays["x"].copy()
    st.R = arrays["R"].copy()
    st.n_accept = arrays["n_accept"].astype(np.int64)
    for name in ("chain", "lp_chain", "stage", "evals", "s2_chain", "ss_chain"):
        getattr(st, name)[:i] = arrays[name]
    st.lp = float(meta["lp"])
    st.rest = float(meta["rest"])
    st.weight = float(meta["weight"])
    st.last_adapt = int(meta["last_adapt"])
    st.rej_since = int(meta["rej_since"])
    st.n_since = int(meta["n_since"])
    st.n_evals = int(meta["n_evals"])
    st.n_outbound = int(meta["n_outbound"])
    if meta["has_cov"]:
        st.mean = arrays["mean"].copy()
        st.cov = arrays["cov"].copy()
    if "ss" in arrays:
        st.ss = arrays["ss"].copy()
        st.sigma2 = arrays["sigma2"].copy()
    return st
