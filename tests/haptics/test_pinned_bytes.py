"""Seeded teleoperation runs give the bytes they gave before the kernels took named packs
(issue 14): the digests below were recorded on main 3562d91, before the redesign.

A deliberate change of the numbers (a model or a law changed) re-pins them; the digests are of
float64 bytes on x86-64 Linux with the pinned environment (another libm may differ in the last
bit of ``exp``/``tanh``, hence the platform guard).
"""

import hashlib
import platform

import numpy as np
import pytest

from hydrolab.haptics import device as dv
from hydrolab.haptics import teleop
from hydrolab.haptics.scenarios import get_scenario, teleoperate

pytestmark = pytest.mark.skipif(platform.machine() != "x86_64",
                                reason="digests pinned on x86-64")


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        items = sorted(a.items()) if isinstance(a, dict) else [("", a)]
        for key, value in items:
            h.update(key.encode())
            h.update(np.ascontiguousarray(np.asarray(value, float)).tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize(("scenario", "seed", "expected"), [
    ("ball-contact", 0, "2627fbdd306c2b34"),
    ("wall", 3, "ff664686ed756fc5"),
])
def test_lockstep_run_is_byte_identical_to_before(scenario, seed, expected):
    r = teleoperate(scenario, seed=seed, duration=1.5)
    assert digest(r.columns) == expected


def test_device_path_is_byte_identical_to_before():
    sc = get_scenario("ball-contact")
    st = sc.settings
    n = 800
    d = dv.SimulatedPhantom(None, sc.operator, scheduler_rate=1.0 / st.dt,
                            duration=n * st.dt + st.dt)
    loop = teleop.prepare(n, st, sc.environment, teleop.SensorSetup(), seed=5,
                          xm0=float(d.position()[0]))
    teleop.run_device(loop, d)
    assert digest(loop.rec, loop.x, loop.g) == "08310db6826bfbe1"
