"""Seeded closed-loop windows give the bytes they gave before the window kernel took named
packs (issue 14): the digests below were recorded on main 3562d91, before the redesign (see
tests/haptics/test_pinned_bytes.py for what re-pins them)."""

import hashlib
import platform

import numpy as np
import pytest

from hydrolab.control import ControllerSpec, SwarmEvaluator, closed_loop
from hydrolab.plant.params import ServoParams

pytestmark = pytest.mark.skipif(platform.machine() != "x86_64",
                                reason="digests pinned on x86-64")


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, float)).tobytes())
    return h.hexdigest()[:16]


REF = 0.5 + 0.05 * np.sin(2 * np.pi * 0.5 * 1e-3 * np.arange(1500))


@pytest.mark.parametrize(("kind", "gains", "expected"), [
    ("pi", (200.0, 2000.0), "c964869f20678ad0"),
    ("leadlag", (250.0, 0.02, 0.005), "e0747706439ab402"),
])
def test_closed_loop_is_byte_identical_to_before(kind, gains, expected):
    lr = closed_loop(ControllerSpec(kind=kind), gains, REF, n=1500,
                     gains_from=np.array(gains) * 0.5, blend=0.1)
    m = np.array([lr.metrics[k] for k in sorted(lr.metrics)])
    assert digest(lr.xp, lr.vp, lr.p1, lr.p2, lr.us, lr.v, lr.final_state, m) == expected


def test_swarm_window_with_recovery_is_byte_identical_to_before():
    p0 = ServoParams()
    ev = SwarmEvaluator(ControllerSpec(kind="pi"), REF[:900], n=600,
                        params=[p0, p0.replace(cs=p0.cs * 1.1), p0.replace(m=p0.m * 1.3)],
                        theta_from=(200.0, 2000.0), n_blend=100,
                        theta_recovery=(150.0, 1000.0), n_recovery=300)
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(50, 800, 12), rng.uniform(0, 5000, 12)])
    assert digest(ev.metrics(X)) == "4c61e91b511d9450"
