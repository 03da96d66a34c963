"""Executors for the chains: in-process, local processes, Dask, a counting wrapper, and
:class:`RunOptions` (where and how :func:`~hydrolab.ident.identify.identify` runs).

:func:`hydrolab.mcmc.sample` runs its chains on any :class:`concurrent.futures.Executor`.
:class:`CountingExecutor` wraps one so that each chain also reports how many likelihood
evaluations of its own diverged (the likelihood counts them in the worker; the count rides back
with the chain's result).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import multiprocessing
import os
import threading
from dataclasses import dataclass

from hydrolab.errors import ParameterError
from hydrolab.mcmc.settings import RunOptions as SamplerRunOptions


class InlineExecutor(cf.Executor):
    """Run each submitted call immediately in the calling thread (one chain after another)."""

    def __init__(self):
        self._lock = threading.Lock()
        self._shutdown = False

    def submit(self, fn, /, *args, **kwargs):
        with self._lock:
            if self._shutdown:
                raise RuntimeError("cannot submit after shutdown")
        fut = cf.Future()
        try:
            fut.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # handed to the caller through the future
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            fut.set_exception(exc)
        return fut

    def shutdown(self, wait=True, *, cancel_futures=False):
        self._shutdown = True


def _counted_call(fn, *args, **kwargs):
    """Run ``fn(task)`` and attach the likelihood counters of this chain to its result."""
    task = args[0] if args else None
    lik = getattr(getattr(task, "model", None), "ss", None)
    stats = getattr(lik, "stats", None)
    before = stats() if callable(stats) else None
    out = fn(*args, **kwargs)
    if before is not None and isinstance(out, dict):
        after = stats()
        out["ident_stats"] = {k: after[k] - before[k] for k in after}
    return out


class CountingExecutor(cf.Executor):
    """Wrap an executor; keep the futures so that per-chain likelihood counters can be read.

    Parameters
    ----------
    inner : concurrent.futures.Executor
        Where the chains run. It is not shut down by this wrapper.
    """

    def __init__(self, inner: cf.Executor):
        if not isinstance(inner, cf.Executor) and not hasattr(inner, "submit"):
            raise ParameterError(f"executor must be a concurrent.futures.Executor, got "
                                 f"{type(inner).__name__}")
        self.inner = inner
        self.futures = []

    def submit(self, fn, /, *args, **kwargs):
        fut = self.inner.submit(_counted_call, fn, *args, **kwargs)
        self.futures.append(fut)
        return fut

    def chain_stats(self) -> list:
        """``{"n_calls", "n_diverged"}`` of each finished chain (None where unknown)."""
        out = []
        for f in self.futures:
            try:
                res = f.result()
            except BaseException:  # a failed chain has no counters
                out.append(None)
                continue
            out.append(res.get("ident_stats") if isinstance(res, dict) else None)
        return out

    def shutdown(self, wait=True, *, cancel_futures=False):
        """Does nothing: the inner executor belongs to the caller."""


def dask_executor(scheduler):
    """A :class:`concurrent.futures.Executor` on a Dask cluster.

    Parameters
    ----------
    scheduler : str or dask.distributed.Client
        ``"tcp://HOST:PORT"`` of a running scheduler, or a client.

    Returns
    -------
    executor, client
        The client's executor and the client (``None`` when a client was given; close a
        returned client when done).
    """
    from dask.distributed import Client

    if isinstance(scheduler, Client):
        return scheduler.get_executor(), None
    if not isinstance(scheduler, str) or not scheduler:
        raise ParameterError(f"scheduler must be an address like tcp://HOST:PORT or a Client, "
                             f"got {scheduler!r}")
    try:
        client = Client(scheduler, timeout=10)
    except OSError as exc:
        raise ParameterError(f"cannot connect to the Dask scheduler at {scheduler}: "
                             f"{exc}") from None
    return client.get_executor(), client


def process_executor(workers: int) -> cf.Executor:
    """A local process pool (spawn start method: safe with numba and threads)."""
    return cf.ProcessPoolExecutor(max_workers=workers,
                                  mp_context=multiprocessing.get_context("spawn"))


def default_workers(n_chains: int) -> int:
    """``min(n_chains, os.cpu_count())``."""
    return max(1, min(n_chains, os.cpu_count() or 1))


@dataclass(frozen=True)
class RunOptions(SamplerRunOptions):
    """Where and how an identification runs: :class:`hydrolab.mcmc.RunOptions` (workers,
    executor, checkpoint_dir, checkpoint_interval, resume, progress) and a Dask scheduler.
    Nothing here changes the draws.

    ``checkpoint_dir`` also keeps the initialisation (LS fit, chain starts); ``workers`` are
    local processes for the AM/DRAM chains (default ``min(n_chains, cpu_count)``; ``imh``
    runs every chain in this process, on the batch simulator's threads, or as one task on
    ``executor``/``scheduler``).

    Parameters
    ----------
    scheduler : str or dask.distributed.Client, optional
        Shorthand for a Dask executor (``tcp://HOST:PORT``).
    """

    scheduler: object = None

    def for_sampler(self, executor) -> SamplerRunOptions:
        """The :class:`hydrolab.mcmc.RunOptions` of the chains, on ``executor``."""
        return SamplerRunOptions(workers=self.workers, executor=executor,
                                 checkpoint_dir=self.checkpoint_dir,
                                 checkpoint_interval=self.checkpoint_interval,
                                 resume=self.resume, progress=self.progress)


@contextlib.contextmanager
def chain_executor(run: RunOptions, n_chains: int, *, local_pool: bool):
    """The :class:`CountingExecutor` the chains of one run are submitted to.

    ``run.executor``, else a Dask executor on ``run.scheduler`` (closed on exit), else, with
    ``local_pool`` (AM/DRAM), a process pool of ``run.workers`` (default
    :func:`default_workers`; shut down on exit) or, for one worker or without ``local_pool``
    (``imh``: one task), this process.
    """
    executor, client, own_pool = run.executor, None, None
    try:
        if executor is None and run.scheduler is not None:
            executor, client = dask_executor(run.scheduler)
        if executor is None:
            nw = default_workers(n_chains) if run.workers is None else run.workers
            if local_pool and nw > 1:
                executor = own_pool = process_executor(nw)
            else:
                executor = InlineExecutor()
        yield CountingExecutor(executor)
    finally:
        if own_pool is not None:
            own_pool.shutdown()
        if client is not None:
            client.close()
