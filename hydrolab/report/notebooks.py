"""Run the project's notebooks headless (tests, ``make reproduce``, the report)."""

from __future__ import annotations

import os
from pathlib import Path

import nbformat
from nbclient import NotebookClient


def execute_notebook(path, *, fast: bool = True, timeout: int = 600, cwd=None):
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

    Returns
    -------
    nbformat.NotebookNode
        The notebook with outputs. The file on disk is not modified.

    Raises
    ------
    nbclient.exceptions.CellExecutionError
        If a cell raises.
    """
    path = Path(path)
    nb = nbformat.read(path, as_version=4)
    env_before = os.environ.get("HYDROLAB_FAST")
    os.environ["HYDROLAB_FAST"] = "1" if fast else "0"
    os.environ.setdefault("MPLBACKEND", "Agg")
    try:
        client = NotebookClient(
            nb, timeout=timeout, kernel_name="python3",
            resources={"metadata": {"path": str(cwd or path.parent)}},
        )
        client.execute()
    finally:
        if env_before is None:
            os.environ.pop("HYDROLAB_FAST", None)
        else:
            os.environ["HYDROLAB_FAST"] = env_before
    return nb
