"""Run the project's notebooks headless (tests, ``make reproduce``, the report)."""

from __future__ import annotations

import copy
import hashlib
import os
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


def memoize(on: bool = True) -> None:
    """Keep executed notebooks in this process, keyed by the notebook's bytes, the mode, the
    extra environment and the working directory, so that a test session that executes a
    notebook in several tests (its own test, the report build) runs it once. Off by default."""
    global _MEMO
    _MEMO = {} if on else None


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
    nb = read_notebook(path)
    key = None
    if _MEMO is not None:
        key = (str(path.resolve()), hashlib.sha256(path.read_bytes()).hexdigest(), bool(fast),
               tuple(sorted((env or {}).items())), str(cwd or path.parent))
        if key in _MEMO:
            return copy.deepcopy(_MEMO[key])
    env = {**(env or {}), "HYDROLAB_FAST": "1" if fast else "0"}
    before = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        client = NotebookClient(
            nb, timeout=timeout, kernel_name="python3",
            resources={"metadata": {"path": str(cwd or path.parent)}},
        )
        client.execute()
    finally:
        for k, v in before.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    if key is not None:
        _MEMO[key] = copy.deepcopy(nb)
    return nb
