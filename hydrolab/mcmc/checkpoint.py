"""Checkpoints of whole sampler states: atomic ``.npz`` files, no pickle, two generations.

Layout of a checkpoint directory::

    run.npz              the run: fingerprint (JSON) and the initial proposal factor R0
    chain_000.npz        state of chain 0 at its last block boundary (arrays + JSON metadata)
    chain_000.prev.npz   the generation before it (kept so a damaged file can be replaced)
    chain_001.npz        ...

Every file is written to a temporary file in the same directory, flushed, fsync'ed and renamed
over the old one (``os.replace`` is atomic on POSIX), so a process killed at any moment leaves
either the previous or the new checkpoint, never a torn one. Before a chain's new generation
replaces ``chain_NNN.npz``, the old one becomes ``chain_NNN.prev.npz`` (by a hard link, or a
copy where links are not supported, renamed into place), so at every moment the directory holds
a complete latest generation and, after the second save, the one before it.

Arrays are stored with ``numpy.savez`` and read with ``allow_pickle=False``; the metadata
(counters, bit-generator state, fingerprint) is a JSON string stored as a 0-d unicode array.
Reading validates the file completely (zip CRCs, every array's presence, dtype and shape, the
counters, the bit-generator state) and turns any damage into a :class:`~hydrolab.errors.DataError`
naming the file. :func:`repair_chain` is what a resume calls first: a damaged latest
generation is moved aside to ``*.damaged`` and replaced by the previous one, or, when no good
generation is left, the chain restarts from its seed (which gives the same draws: a chain's
stream is a function of its seed and its state at a block boundary); either way it returns a
message saying which chain, which file and what was done, for the caller to report.
"""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import numpy as np

from hydrolab._atomic import atomic_path
from hydrolab._files import read_bytes
from hydrolab.errors import DataError, ParameterError
from hydrolab.mcmc.chain import ChainState

FORMAT_VERSION = 1
#: Bit generators a checkpoint may name (never an arbitrary attribute of ``numpy.random``).
_BIT_GENERATORS = ("PCG64", "PCG64DXSM", "Philox", "SFC64", "MT19937")
#: Per-row records of a chain checkpoint, with their dtype kinds.
_ROWS = {"chain": "f", "lp_chain": "f", "stage": "iu", "evals": "iu", "s2_chain": "f",
         "ss_chain": "f"}


def write_npz_atomic(path, arrays: dict, *, keep_previous: bool = False) -> None:
    """Write ``arrays`` to ``path`` (``.npz``) atomically and durably.

    With ``keep_previous``, an existing ``path`` first becomes :func:`previous_path` (also
    atomically; ``path`` itself is present throughout).
    """
    path = Path(path)
    with atomic_path(path, "", durable=True) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)
        if keep_previous and path.exists():
            _keep_previous(path)


def _keep_previous(path: Path) -> None:
    """Make the current ``path`` the previous generation, leaving ``path`` in place."""
    with atomic_path(previous_path(path), "", durable=True) as tmp:
        tmp.unlink()
        try:
            os.link(path, tmp)
        except OSError:  # no hard links here: copy
            shutil.copyfile(path, tmp)


def read_npz(path, what: str = "checkpoint") -> dict:
    """Read an ``.npz`` written by :func:`write_npz_atomic` (never unpickles).

    Raises
    ------
    DataError
        Naming the file, if it is missing, a directory, not a zip archive of ``.npy`` arrays,
        truncated, fails a CRC check or holds an object (pickled) array.
    """
    raw = read_bytes(path, what)
    if not raw.startswith(b"PK\x03\x04"):
        raise DataError(f"not an .npz archive; expected hydrolab's {what}", path=path)
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as data:
            return {k: data[k] for k in data.files}
    except Exception as exc:  # zipfile, zlib and numpy raise many types on a damaged file
        raise DataError(f"damaged {what} ({type(exc).__name__}: {exc})", path=path) from None


def _meta(arrays, path=None, what="checkpoint") -> dict:
    try:
        meta = json.loads(str(arrays["meta"][()]))
    except KeyError:
        raise DataError(f"not a hydrolab {what}: no 'meta' entry", path=path) from None
    except (ValueError, TypeError, IndexError) as exc:
        raise DataError(f"not a hydrolab {what}: unreadable metadata ({exc})",
                        path=path) from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT_VERSION:
        raise DataError(f"not a hydrolab {what} of format {FORMAT_VERSION}", path=path)
    return meta


def chain_path(directory, index: int) -> Path:
    """Path of chain ``index``'s checkpoint in ``directory``."""
    return Path(directory) / f"chain_{index:03d}.npz"


def previous_path(path) -> Path:
    """Path of the generation before ``path`` (``chain_000.npz`` -> ``chain_000.prev.npz``)."""
    path = Path(path)
    return path.with_name(f"{path.stem}.prev{path.suffix}")


def run_path(directory) -> Path:
    """Path of the run description in ``directory``."""
    return Path(directory) / "run.npz"


def save_run(directory, fingerprint: dict, r0, info: dict) -> None:
    """Write the run description (fingerprint, initial proposal factor, JSON-ready ``info``)."""
    meta = {"format": FORMAT_VERSION, "fingerprint": fingerprint, "info": info}
    write_npz_atomic(run_path(directory), {"meta": np.array(json.dumps(meta)), "R0": r0})


def stored_fingerprint(directory) -> dict:
    """The fingerprint of the run stored in ``directory``.

    Raises
    ------
    DataError
        If ``run.npz`` is damaged (named).
    """
    path = run_path(directory)
    fingerprint = _meta(read_npz(path, "run description"), path, "run description").get(
        "fingerprint")
    if not isinstance(fingerprint, dict):
        raise DataError("not a hydrolab run description: no fingerprint", path=path)
    return fingerprint


def load_run(directory, fingerprint: dict, required_info=()):
    """Return ``(R0, info)`` if ``directory`` holds a run with this fingerprint, else None.

    ``required_info`` names the keys ``info`` must hold (else the file counts as damaged).

    Raises
    ------
    ParameterError
        If the directory holds a checkpoint of a *different* run (other model settings, seed,
        parameters, or number of draws).
    DataError
        If ``run.npz`` is damaged (named).
    """
    path = run_path(directory)
    if not path.exists():
        return None
    what = "run description"
    arrays = read_npz(path, what)
    meta = _meta(arrays, path, what)
    stored = meta.get("fingerprint")
    info = meta.get("info")
    if not isinstance(stored, dict) or not isinstance(info, dict):
        raise DataError(f"not a hydrolab {what}: no fingerprint or info", path=path)
    missing = [k for k in required_info if k not in info]
    if missing:
        raise DataError(f"damaged {what}: info lacks {', '.join(missing)}", path=path)
    if stored != fingerprint:
        keys = set(stored) | set(fingerprint)
        diff = sorted(k for k in keys if stored.get(k) != fingerprint.get(k))
        raise ParameterError(
            f"checkpoint directory {str(directory)!r} belongs to a different run (differs in: "
            f"{', '.join(diff)}); use another directory or the same settings"
        )
    r0 = arrays.get("R0")
    d = len(fingerprint.get("space", {}).get("names", ())) or None
    if (r0 is None or r0.dtype.kind != "f" or r0.ndim != 2 or r0.shape[0] != r0.shape[1]
            or (d is not None and r0.shape[0] != d) or not np.all(np.isfinite(r0))):
        raise DataError(f"damaged {what}: R0 is not a finite square matrix", path=path)
    return r0, info


def load_or_set_aside_run(directory, fingerprint: dict, required_info=()):
    """:func:`load_run`, except that a damaged ``run.npz`` is moved aside, not fatal.

    Returns
    -------
    (stored, note)
        ``stored`` as :func:`load_run` returns it, or None when the file was damaged (the caller
        then recomputes the initial proposal, which is deterministic, and writes it again);
        ``note`` is None or one line naming the file and saying what was done.
    """
    try:
        return load_run(directory, fingerprint, required_info), None
    except DataError as exc:
        aside = _move_aside(run_path(directory))
        return None, (f"{exc} (moved aside to {aside}); recomputing the initial proposal "
                      "(deterministic) and writing a new run description")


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
    write_npz_atomic(path, arrays, keep_previous=True)


def load_chain(path, fingerprint: dict, n_try: int, n_channels: int) -> ChainState | None:
    """Restore a chain state written by :func:`save_chain`; None if there is no file.

    Raises
    ------
    ParameterError
        If the file is a checkpoint of another run.
    DataError
        If the file is damaged or is not a chain checkpoint (named; nothing is unpickled and no
        arbitrary ``numpy.random`` attribute is called).
    """
    path = Path(path)
    if not path.exists():
        return None
    what = "chain checkpoint"
    arrays = read_npz(path, what)
    meta = _meta(arrays, path, what)
    if meta.get("fingerprint") != fingerprint:
        if not isinstance(meta.get("fingerprint"), dict):
            raise DataError(f"not a hydrolab {what}: no fingerprint", path=path)
        raise ParameterError(f"checkpoint {str(path)!r} belongs to a different run")
    try:
        return _restore(arrays, meta, fingerprint, n_try, n_channels)
    except (KeyError, TypeError, ValueError, IndexError, OverflowError) as exc:
        problem = f"missing {exc}" if isinstance(exc, KeyError) else str(exc)
        raise DataError(f"damaged {what} ({problem})", path=path) from None


def _array(arrays, name, kinds, shape):
    a = arrays[name]
    if a.dtype.kind not in kinds or a.shape != tuple(shape):
        raise ValueError(f"{name} has dtype {a.dtype} and shape {a.shape}, expected shape "
                         f"{tuple(shape)}")
    return a


def _restore(arrays, meta, fingerprint, n_try, n_channels) -> ChainState:
    name = meta["rng"]["bit_generator"]
    if name not in _BIT_GENERATORS:
        raise ValueError(f"unknown bit generator {name!r}")
    bit_gen = getattr(np.random, name)()
    bit_gen.state = meta["rng"]
    if arrays["x"].ndim != 1:
        raise ValueError(f"x has shape {arrays['x'].shape}, expected a vector")
    d = arrays["x"].shape[0]
    names = fingerprint.get("space", {}).get("names")
    if names is not None and d != len(names):
        raise ValueError(f"x has shape {arrays['x'].shape}, expected ({len(names)},)")
    n_total = int(meta["n_total"])
    if "n_total" in fingerprint and n_total != fingerprint["n_total"]:
        raise ValueError(f"n_total {n_total} differs from the run's {fingerprint['n_total']}")
    st = ChainState.empty(d, n_total, n_try, n_channels, np.random.Generator(bit_gen))
    i = int(meta["i"])
    if not 0 <= i <= n_total:
        raise ValueError(f"row counter {i} outside 0..{n_total}")
    st.i = i
    st.x = _array(arrays, "x", "f", (d,)).copy()
    st.R = _array(arrays, "R", "f", (d, d)).copy()
    st.n_accept = _array(arrays, "n_accept", "iu", st.n_accept.shape).astype(np.int64)
    for key, kinds in _ROWS.items():
        target = getattr(st, key)
        target[:i] = _array(arrays, key, kinds, target[:i].shape)
    if not (np.all(np.isfinite(st.x)) and np.all(np.isfinite(st.R))):
        raise ValueError("non-finite state x or proposal factor R")
    st.lp = float(meta["lp"])
    st.rest = float(meta["rest"])
    st.weight = float(meta["weight"])
    st.last_adapt = int(meta["last_adapt"])
    st.rej_since = int(meta["rej_since"])
    st.n_since = int(meta["n_since"])
    st.n_evals = int(meta["n_evals"])
    st.n_outbound = int(meta["n_outbound"])
    if meta["has_cov"]:
        st.mean = _array(arrays, "mean", "f", (d,)).copy()
        st.cov = _array(arrays, "cov", "f", (d, d)).copy()
    if "ss" in arrays:
        ny = max(n_channels, 0)
        st.ss = _array(arrays, "ss", "f", (ny,)).copy()
        st.sigma2 = _array(arrays, "sigma2", "f", (ny,)).copy()
    return st


def _move_aside(path: Path) -> Path:
    aside = path.with_name(path.name + ".damaged")
    os.replace(path, aside)
    return aside


def repair_chain(directory, index: int, fingerprint: dict, n_try: int,
                 n_channels: int) -> str | None:
    """Check chain ``index``'s checkpoint before a resume; replace a damaged one.

    :func:`repair_generations` with :func:`load_chain` as the check; see there.

    Raises
    ------
    ParameterError
        If a checkpoint belongs to another run (that is the user's directory, not damage).
    """
    return repair_generations(
        chain_path(directory, index),
        lambda p: load_chain(p, fingerprint, n_try, n_channels),
        f"chain {index}", lambda st: f"row {st.i} of {st.n_total}")


def repair_generations(path, load, label: str, describe=None) -> str | None:
    """Make ``path`` a sound latest generation before a resume, or remove it.

    The latest generation is kept when ``load(path)`` succeeds (nothing to report). When it
    raises :class:`~hydrolab.errors.DataError`, the damaged file is moved aside to
    ``NAME.damaged`` and the previous generation (:func:`previous_path`), when ``load``
    accepts it, takes its place; when neither is sound both are moved aside, so the caller
    starts that unit (e.g. the chain) from its seed. Any other exception of ``load`` (e.g. a
    :class:`~hydrolab.errors.ParameterError` for a checkpoint of another run) propagates.

    Parameters
    ----------
    path : path
        The latest generation (``chain_000.npz``).
    load : callable
        ``load(path)`` -> state; raises DataError on a damaged file.
    label : str
        What the file belongs to, for the message (``"chain 0"``).
    describe : callable, optional
        ``describe(state)`` -> text (``"row 1200 of 4000"``) for the message.

    Returns
    -------
    str or None
        None when the latest generation was sound or there was no checkpoint yet; else one
        line saying what the file belongs to, which files were damaged and what was done.
    """
    cur = Path(path)
    prev = previous_path(cur)
    if not cur.exists() and not prev.exists():
        return None
    problems = []
    for p in (cur, prev):
        if not p.exists():
            problems.append(f"{p} is missing")
            continue
        try:
            state = load(p)
        except DataError as exc:
            problems.append(str(exc))
            continue
        if p == cur:
            return None
        aside = [str(_move_aside(cur))] if cur.exists() else []
        os.replace(prev, cur)
        where = f" ({describe(state)}, now {cur.name})" if describe else f" (now {cur.name})"
        return (f"{label}: {'; '.join(problems)}"
                + (f" (moved aside to {aside[0]})" if aside else "")
                + f"; resumed from the previous checkpoint generation {prev}{where}")
    aside = [str(_move_aside(p)) for p in (cur, prev) if p.exists()]
    return (f"{label}: {'; '.join(problems)}; no sound checkpoint generation left, "
            f"restarting {label} from its seed (same draws, computed again)"
            + (f"; damaged files moved aside to {', '.join(aside)}" if aside else ""))
