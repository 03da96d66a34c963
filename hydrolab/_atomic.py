"""Atomic file writes: a reader never sees a half-written file, a failed write leaves none.

The one home of the temporary-file-and-rename pattern: the readers and writers in
:mod:`hydrolab.io`, the netCDF results and the checkpoints of :mod:`hydrolab.mcmc` all write
through :func:`atomic_path` (the base layer, so that the engines may use it too).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def fsync_dir(directory) -> None:
    """Flush ``directory``'s entries to disk (where the platform can open a directory)."""
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _fsync_file(path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None, *, durable: bool = False):
    """Yield a temporary path beside ``path``; on success rename it over ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        The final destination.
    suffix : str, optional
        Suffix of the temporary file (some writers choose the format from it); defaults to the
        destination's suffix.
    durable : bool
        Also ``fsync`` the temporary file before the rename and the directory after it, so that
        the new file survives a power cut (the checkpoints ask for this).

    Notes
    -----
    On any exception the temporary file is removed and ``path`` is untouched, so a failed
    command leaves no partial output. ``os.replace`` is atomic on POSIX.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    directory.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=(path.suffix if suffix is None else suffix) + ".tmp",
        dir=directory,
    )
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        if tmp.exists():
            os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
            if durable:
                _fsync_file(tmp)
        os.replace(tmp, path)
        if durable:
            fsync_dir(directory)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_text_atomic(path, text: str, encoding: str = "utf-8") -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding=encoding)


def write_bytes_atomic(path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
