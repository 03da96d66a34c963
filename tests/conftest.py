"""Session-wide test set-up: a notebook executed by several tests (its own test, the report
build) runs once per session (:func:`hydrolab.report.notebooks.memoize`); the kill-and-resume
harness of the checkpoint tests."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from hydrolab.report.notebooks import memoize

memoize(True)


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
