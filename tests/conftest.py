"""Session-wide test set-up.

A notebook executed by several tests (its own test, the report build) runs once per session
(:func:`hydrolab.report.notebooks.memoize`). The tests that need executed notebooks run last,
and the notebooks they need start executing in a background kernel as soon as the tests are
collected (:func:`hydrolab.report.notebooks.prefetch`): on CI's two cores the notebooks run on
one while the other tests run on the other. ``HYDROLAB_PREFETCH=0`` turns that off (each
notebook then runs when its first test asks for it, as before). Also the kill-and-resume
harness of the checkpoint tests.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hydrolab.report import notebooks as _nb

_nb.memoize(True)

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = ROOT / "notebooks"

#: test module -> the notebooks it executes (the report fixture ``fast_report`` needs all)
USES = {
    "tests/calibration/test_notebook.py": ("05_calibration",),
    "tests/control/test_notebooks.py": ("03_controller", "04_stability"),
    "tests/haptics/test_notebook.py": ("06_haptics",),
    "tests/ident/test_notebook.py": ("02_identification",),
    "tests/notebooks/test_plant_notebook.py": ("01_plant_model",),
}


def _needs(item) -> tuple[str, ...]:
    if "fast_report" in getattr(item, "fixturenames", ()):
        return tuple(p.stem for p in sorted(NOTEBOOKS.glob("*.ipynb")))
    rel = Path(str(item.fspath)).resolve().relative_to(ROOT).as_posix()
    return USES.get(rel, ())


def pytest_collection_modifyitems(session, config, items):
    needs = {id(i): _needs(i) for i in items}
    wanted = sorted({s for v in needs.values() for s in v})
    if not wanted or os.environ.get("HYDROLAB_PREFETCH", "1") == "0":
        return
    items[:] = ([i for i in items if not needs[id(i)]] + [i for i in items if needs[id(i)]])
    _nb.prefetch([NOTEBOOKS / f"{s}.ipynb" for s in wanted], fast=True)


def pytest_sessionfinish(session, exitstatus):
    _nb.stop_prefetch()


@pytest.fixture
def sigkill_midway():
    """``kill(cmd, ready, path=(), timeout=60, settle=0)``: run ``cmd`` in a subprocess (with
    ``path`` in front of ``PYTHONPATH``), wait until ``ready()`` is true (then ``settle``
    seconds more), SIGKILL it and check that the kill, not the end of the run, stopped it.

    The one copy of the kill-then-resume harness of the checkpoint tests (tests/mcmc,
    tests/ident)."""

    def kill(cmd, ready, *, path=(), timeout=60.0, settle=0.0):
        env = dict(os.environ, PYTHONPATH=os.pathsep.join([*map(str, path), *sys.path]))
        proc = subprocess.Popen([str(c) for c in cmd], env=env, stdout=subprocess.DEVNULL,
                                stderr=subprocess.PIPE)
        try:
            deadline = time.monotonic() + timeout
            while not ready():
                assert proc.poll() is None, (
                    f"the run ended before it could be killed: {proc.stderr.read().decode()}")
                assert time.monotonic() < deadline, "the run did not get far enough in time"
                time.sleep(0.02)
            time.sleep(settle)
            assert proc.poll() is None, "the run finished before it could be killed"
            proc.send_signal(signal.SIGKILL)
            proc.wait()
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
            proc.stderr.close()
        assert proc.returncode == -signal.SIGKILL

    return kill


@pytest.fixture
def checkpoint_meta():
    """``meta(path)``: the JSON metadata of a checkpoint ``.npz`` (``None`` while it is missing
    or being replaced)."""

    def meta(path):
        try:
            return json.loads(str(np.load(path, allow_pickle=False)["meta"][()]))
        except (OSError, ValueError, KeyError):
            return None

    return meta
