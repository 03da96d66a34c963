"""Seeded plant runs give the bytes they gave before the plant's batch kernels took named packs
(issue 14): the digests below were recorded on main 99212be, before that change.

Each path of the compiled plant is pinned: the single trajectory (default options, and with
schedules, the four-edge leakage and a contact: the general branches), the vectorised batch
(padded blocks, stiff samples redone with sub-steps, end stops, a failing set), the
one-set-per-thread batch, the likelihood's replay and the virtual test bed's sample step.
A deliberate change of the numbers (a model change) re-pins them; the digests are of float64
bytes on x86-64 Linux with the pinned environment (another libm may differ in the last bit of
``exp``/``sin``, hence the platform guard).
"""

import hashlib
import platform

import numpy as np
import pytest

from hydrolab import simulate, simulate_batch
from hydrolab.ident import HydraulicLikelihood, make_priors
from hydrolab.ident.identify import prepare_experiments
from hydrolab.plant import lanes, model
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.params import ServoParams
from hydrolab.plant.testbed import VirtualTestBed
from tests.plant import profiles

pytestmark = pytest.mark.skipif(platform.machine() != "x86_64",
                                reason="digests pinned on x86-64")

P0 = ServoParams()


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, float)).tobytes())
    return h.hexdigest()[:16]


def _sim_digest(r):
    return digest(r.state, r.F, r.ps, r.pt, r.mass, [r.substeps, r.time_at_stop])


def _batch_digest(b):
    return digest(b.states, b.F, b.status, b.k_fail, b.substeps, b.stop_samples)


def _sets(n, seed):
    rng = np.random.default_rng(seed)
    names = ("cs", "Fc", "Fs", "kv", "zeta", "wn", "sigma0", "sigma1", "Li", "l1", "l2", "m")
    return [P0.replace(**{k: getattr(P0, k) * rng.uniform(0.7, 1.3) for k in names})
            for _ in range(n)]


def test_simulate_default_is_byte_identical_to_before():
    r = simulate(profiles.standard(), P0, x0=profiles.loaded_state(P0, xp=0.3))
    assert _sim_digest(r) == "4b431d4a9d942cdf"


def test_simulate_general_branches_are_byte_identical_to_before():
    n = 3000
    t = np.arange(n) * 1e-3
    u = np.concatenate([np.full(1200, 4.0), np.full(800, -3.0), 2.0 * np.sin(t[:1000] * 9)])
    r = simulate(u, P0, ps=np.where(t > 1.0, 10e6, 12e6), pt=np.where(t > 1.5, 2e5, 1e5),
                 mass=np.where(t > 0.7, P0.m + 25.0, P0.m), f_ext=300.0 * np.sin(t),
                 options=ModelOptions(leakage="four-edge"), contact=(0.9, 2e7, 1.5, 1e5),
                 substep_factor=0.2)
    assert r.time_at_stop > 0 or np.any(r.F != 0.0)  # the contact or a stop is reached
    assert _sim_digest(r) == "ac79afedc03a680b"


def test_vectorised_batch_is_byte_identical_to_before():
    n = 3000
    u = np.concatenate([np.full(1200, 4.0), np.full(800, -3.0), np.zeros(1000)])
    sets = _sets(2 * lanes.LANES + 3, seed=5)
    sets[2] = P0.replace(A1=2e-6, A2=1e-6, v01=1e-9, v02=1e-9)  # fails mid-block
    sets[5] = P0.replace(v01=2e-6, v02=2e-6)  # stiff near the ends: sub-steps
    t = np.arange(n) * 1e-3
    b = simulate_batch(u, sets, ps=np.where(t > 1.0, 10e6, 12e6), f_ext=-3e3,
                       substep_factor=0.1)
    assert b.status[2] != 0 and np.any(b.substeps > n - 1) and np.any(b.stop_samples > 0)
    assert _batch_digest(b) == "00963e79e4e83471"


def test_per_set_batch_is_byte_identical_to_before():
    u = 2 * np.sin(np.linspace(0, 8, 1200))
    b = simulate_batch(u, _sets(lanes.LANES + 1, seed=6), contact=(0.55, 1e7, 1.5, 0.0),
                       mass=np.linspace(230.0, 260.0, 1200))
    b_few = simulate_batch(u, _sets(3, seed=7))  # fewer sets than a block: one per thread
    assert _batch_digest(b) + _batch_digest(b_few) == "8383465eb222bab76bcf0b61a652fddd"


def test_likelihood_and_testbed_are_byte_identical_to_before():
    bed = VirtualTestBed(P0, seed=11)
    logs = [bed.run(profiles.steps(1500), x0=model.equilibrium_state(P0, 0.4), name="a"),
            bed.run(profiles.sine(1500), x0=model.equilibrium_state(P0, 0.6), name="b")]
    lik = HydraulicLikelihood(prepare_experiments(logs), make_priors("cs,zeta,wn", base=P0),
                              ("xp", "p1", "p2", "us"))
    ss = lik(P0.to_vector(["cs", "zeta", "wn"]) * np.array([1.05, 0.9, 1.1]))
    cols = [np.asarray(log.data[c]) for log in logs for c in ("xp", "p1", "p2", "us")]
    assert digest(ss, *cols) == "9d0b18ff782431f4"
