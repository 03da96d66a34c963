"""Where the search rounds run: inline (deterministic lock-step) or in a worker process fed
through queues (wall-clock real time), and the 1 kHz pacing clock of the real-time mode.

Both runners expose ``submit(request)`` and ``poll(k) -> Proposal | None | "late"``: a
proposal is released at its hand-over sample ``k_handover``; in real time a result that has
not arrived by then is *late* (the round missed its deadline) and is dropped.
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import time

import numpy as np

from hydrolab.control.search import search_round
from hydrolab.errors import SimulationError


class LockStepRunner:
    """Runs each round at once, in this process (deterministic: same seed, same bytes)."""

    realtime = False

    def __init__(self):
        self.pending = None

    def busy(self) -> bool:
        return self.pending is not None

    def submit(self, req) -> None:
        self.pending = search_round(req)

    def poll(self, k: int):
        p = self.pending
        if p is not None and k >= p.k_handover:
            self.pending = None
            return p
        return None

    def close(self) -> None:
        pass


def _worker(requests, results):  # pragma: no cover - runs in the child process
    import numba

    numba.set_num_threads(1)
    results.put(("ready", None))
    while True:
        req = requests.get()
        if req is None:
            break
        try:
            results.put(("ok", search_round(req)))
        except Exception as exc:  # report, never kill the loop
            results.put(("error", f"{type(exc).__name__}: {exc}"))


class ProcessRunner:
    """Runs rounds in a worker process (``spawn``), results through a queue.

    Parameters
    ----------
    start_timeout : float
        Seconds to wait for the worker to import hydrolab and load the compiled kernels.
    """

    realtime = True

    def __init__(self, start_timeout: float = 120.0):
        ctx = mp.get_context("spawn")
        self._req = ctx.Queue()
        self._res = ctx.Queue()
        self._proc = ctx.Process(target=_worker, args=(self._req, self._res), daemon=True)
        self._proc.start()
        t_end = time.monotonic() + start_timeout
        while True:
            try:
                self._res.get(timeout=0.25)
                break
            except queue.Empty:
                if not self._proc.is_alive() or time.monotonic() > t_end:
                    self.close()
                    raise SimulationError(
                        "the search worker process did not start (a script that runs the "
                        "real-time mode needs an `if __name__ == '__main__':` guard, as "
                        "multiprocessing's spawn start method requires)") from None
        self._k_due = None
        self._round = -1
        self._got = None
        self.errors: list[str] = []

    def busy(self) -> bool:
        return self._k_due is not None

    def submit(self, req) -> None:
        self._k_due = req.k_snapshot + req.n_lead
        self._round = req.round
        self._got = None
        self._req.put(req)

    def poll(self, k: int):
        if self._k_due is None:
            return None
        while self._got is None:
            try:
                tag, val = self._res.get_nowait()
            except queue.Empty:
                break
            if tag != "ok":
                self.errors.append(str(val))
            elif val.round == self._round:  # a late result of an earlier round is dropped
                self._got = val
        if k >= self._k_due:
            got = self._got
            self._k_due = None
            self._got = None
            if got is None:
                return "late"
            return got
        return None

    def close(self) -> None:
        try:
            self._req.put(None)
            self._proc.join(timeout=5)
        finally:
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(timeout=5)


class TickClock:
    """Pace a loop at period ``dt`` on the wall clock; record jitter and deadline misses.

    ``wait(k)`` sleeps (then spins the last 0.2 ms) until tick ``k``'s scheduled start and
    records its lateness; ``done(k)`` records whether tick ``k`` finished before tick
    ``k + 1`` was due.
    """

    def __init__(self, dt: float, n: int):
        self.dt = dt
        self.lateness = np.zeros(n)
        self.busy = np.zeros(n)
        self.misses = 0
        self._t0 = None

    def wait(self, k: int) -> None:
        now = time.perf_counter()
        if self._t0 is None:
            self._t0 = now
        due = self._t0 + k * self.dt
        rest = due - now
        if rest > 3e-4:
            time.sleep(rest - 2e-4)
        while time.perf_counter() < due:
            pass
        self._start = time.perf_counter()
        self.lateness[k] = self._start - due

    def done(self, k: int) -> None:
        end = time.perf_counter()
        self.busy[k] = end - self._start
        if end > self._t0 + (k + 1) * self.dt:
            self.misses += 1

    def stats(self) -> dict:
        """Tick jitter (lateness of the tick start) p50/p99/max and deadline misses."""
        lat = self.lateness
        return {"ticks": int(lat.size), "deadline_misses": int(self.misses),
                "jitter_p50_us": float(np.percentile(lat, 50) * 1e6),
                "jitter_p99_us": float(np.percentile(lat, 99) * 1e6),
                "jitter_max_us": float(lat.max() * 1e6),
                "tick_busy_p99_us": float(np.percentile(self.busy, 99) * 1e6)}
