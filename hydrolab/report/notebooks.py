"""Run the project's notebooks headless (tests, ``make reproduce``, the report)."""

from __future__ import annotations

import copy
import hashlib
import os
import threading
from concurrent.futures import Future, ThreadPoolExecutor
from pathlib import Path

import nbformat
from nbclient import NotebookClient

from hydrolab._files import read_text
from hydrolab.errors import DataError


def read_notebook(path):
    """Read a ``.ipynb`` file as an nbformat v4 notebook.

    Raises
    ------
    DataError
        If the file is missing, not UTF-8 text or not a notebook (named).
    """
    path = Path(path)
    text = read_text(path, "Jupyter notebook (.ipynb)")
    try:
        return nbformat.reads(text, as_version=4)
    except Exception as exc:  # nbformat raises JSON, validation and version errors
        msg = str(exc).replace("\n", " ")[:200]
        raise DataError(f"not a readable Jupyter notebook ({type(exc).__name__}: {msg})",
                        path=path) from None


_MEMO: dict | None = None
_LOCK = threading.Lock()
_POOL: ThreadPoolExecutor | None = None


def memoize(on: bool = True) -> None:
    """Keep executed notebooks in this process, keyed by the notebook's bytes, the mode, the
    extra environment and the working directory, so that a test session that executes a
    notebook in several tests (its own test, the report build) runs it once. Off by default."""
    global _MEMO
    _MEMO = {} if on else None


def _memo_key(path: Path, fast, env, cwd):
    return (str(path.resolve()), hashlib.sha256(path.read_bytes()).hexdigest(), bool(fast),
            tuple(sorted((env or {}).items())), str(cwd or path.parent))


def prefetch(paths, *, fast: bool = True, timeout: int = 600, workers: int = 1) -> None:
    """Start executing ``paths`` in the background (``workers`` kernels at a time), so that a
    later :func:`execute_notebook` of the same notebook, mode and environment waits for that
    run instead of starting its own. Needs :func:`memoize` on; the test session uses it to run
    the notebooks on the second core while the other tests run."""
    global _POOL
    if _MEMO is None:
        raise RuntimeError("prefetch needs memoize(True)")
    if _POOL is None:
        _POOL = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="notebook")
    for p in map(Path, paths):
        key = _memo_key(p, fast, None, None)
        with _LOCK:
            if key not in _MEMO:
                _MEMO[key] = _POOL.submit(_run, p, fast, timeout, None, None)


def stop_prefetch() -> None:
    """Cancel the prefetched notebooks that have not started (a running one finishes)."""
    global _POOL
    if _POOL is not None:
        _POOL.shutdown(wait=False, cancel_futures=True)
        _POOL = None


def execute_notebook(path, *, fast: bool = True, timeout: int = 600, cwd=None, env=None):
    """Execute a notebook and return the executed :class:`nbformat.NotebookNode`.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.ipynb`` file (stored without outputs).
    fast : bool
        Set ``HYDROLAB_FAST=1`` for the kernel, so the notebook shrinks its work (tests);
        ``False`` runs the full version (the report).
    timeout : int
        Seconds allowed per cell.
    cwd : path, optional
        Working directory of the kernel; defaults to the notebook's folder.
    env : dict, optional
        Further environment variables for the kernel (``{"HYDROLAB_FULL": "1"}``).

    Returns
    -------
    nbformat.NotebookNode
        The notebook with outputs. The file on disk is not modified.

    Raises
    ------
    DataError
        If the file is missing, not UTF-8 text or not a notebook (named).
    nbclient.exceptions.CellExecutionError
        If a cell raises.
    """
    path = Path(path)
    read_notebook(path)
    if _MEMO is None:
        return _run(path, fast, timeout, cwd, env)
    key = _memo_key(path, fast, env, cwd)
    with _LOCK:
        entry = _MEMO.get(key)
        if entry is None:
            entry = _MEMO[key] = Future()
            mine = True
        else:
            mine = False
    if mine:   # run it here; others asking meanwhile wait for this run
        try:
            entry.set_result(_run(path, fast, timeout, cwd, env))
        except BaseException as exc:
            entry.set_exception(exc)
    return copy.deepcopy(entry.result())


def _run(path: Path, fast, timeout, cwd, env):
    nb = read_notebook(path)
    # the run mode (hydrolab.report.mode) is set explicitly, never inherited from the caller;
    # the kernel gets its own environment (os.environ is not touched: thread-safe)
    kernel_env = {"MPLBACKEND": "Agg", **os.environ, "HYDROLAB_FULL": "0", **(env or {}),
                  "HYDROLAB_FAST": "1" if fast else "0"}
    client = NotebookClient(
        nb, timeout=timeout, kernel_name="python3",
        resources={"metadata": {"path": str(cwd or path.parent)}},
    )
    client.execute(env=kernel_env)
    return nb
