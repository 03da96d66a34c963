"""The vectorised batch kernel (hydrolab.plant.lanes) and its branch-free math (vmath).

Known answers: libm/numpy for exp, log and sqrt (ulp bounds); the single-trajectory kernel
``run_open_loop`` for every batch row, bit for bit, on cases that exercise each path of the
block loop (padded blocks, per-sample schedules, stiff samples redone with sub-steps, end
stops, numerical failure of one set among healthy ones, the fallback for the four-edge
leakage option).
"""

from __future__ import annotations

import numba as nb
import numpy as np
import pytest

from hydrolab import simulate, simulate_batch
from hydrolab.plant import kernels, lanes, model
from hydrolab.plant import vmath as vm
from hydrolab.plant.options import ModelOptions
from hydrolab.plant.packs import RUN, signals
from hydrolab.plant.params import ServoParams

P0 = ServoParams()


@nb.njit(error_model="numpy")
def _apply(kind, x, out):
    for i in range(x.size):
        if kind == 0:
            out[i] = vm.exp(x[i])
        elif kind == 1:
            out[i] = vm.log(x[i])
        else:
            out[i] = vm.sqrt(x[i])


def _ulp_error(got, ref):
    return np.max(np.abs(got - ref) / np.spacing(np.abs(ref)))


def test_exp_is_within_two_ulp_of_numpy():
    rng = np.random.default_rng(0)
    x = np.concatenate([np.linspace(-708, 709, 200_001), rng.uniform(-40, 0, 200_000),
                        [0.0, -0.0, 1e-300, -1e-300, 0.5 * np.log(2), -0.5 * np.log(2)]])
    out = np.empty_like(x)
    _apply(0, x, out)
    # 2 ulp: the Taylor truncation is < 5e-18 relative; the rest is rounding in Estrin's
    # scheme and in the two-part reduction (measured 2.0 at most)
    assert _ulp_error(out, np.exp(x)) <= 2.0


def test_exp_clamps_instead_of_underflowing():
    x = np.array([-800.0, -1e6, 800.0])
    out = np.empty(3)
    _apply(0, x, out)
    np.testing.assert_allclose(out, np.exp([-708.0, -708.0, 709.0]), rtol=4e-16)


def test_log_is_within_two_ulp_on_the_kernels_domain_and_four_elsewhere():
    rng = np.random.default_rng(1)
    # the kernels take log(a2 p / pmax + a3): arguments from a3 (1.843 in Table 2) to ~200;
    # 2 ulp measured there (3 ulp just above 1, covered by the wide check below)
    dom = np.concatenate([np.linspace(1.8, 200.0, 200_001), rng.uniform(1.8, 200, 10**5)])
    out = np.empty_like(dom)
    _apply(1, dom, out)
    assert _ulp_error(out, np.log(dom)) <= 2.0
    # whole normal range; near x = 1 the result is small and 4 ulp of it (measured) is still
    # below 1e-16 absolute
    wide = np.concatenate([10.0 ** rng.uniform(-300, 300, 10**5), rng.uniform(0.5, 2.0, 10**5)])
    out = np.empty_like(wide)
    _apply(1, wide, out)
    ref = np.log(wide)
    assert _ulp_error(out, ref) <= 4.0
    assert np.max(np.abs(out - ref)) <= 2e-13  # |log x| <= 691 here: 1 ulp is 1.1e-13


def test_sqrt_is_bitwise_ieee():
    x = np.random.default_rng(2).uniform(0, 1e12, 10**5)
    out = np.empty_like(x)
    _apply(2, x, out)
    np.testing.assert_array_equal(out, np.sqrt(x))


def _signals(u, dps=None, dpt=None, dm=None, fext=None):
    z = np.zeros(u.size)
    return signals(u, *(z if a is None else a for a in (dps, dpt, dm, fext)))


def _single(u, P, x0, O, h=1e-3, **sched):
    n = u.size
    out = np.empty((n, 7))
    forces = np.empty(n)
    res = kernels.run_open_loop(x0.copy(), _signals(u, **sched), kernels.plant_pack(P, O, h),
                                out, forces)
    return out, forces, res


def _lanes(u, PP, X0, O, h=1e-3, **sched):
    nsets, n = PP.shape[0], u.size
    out = np.empty((nsets, n, 7))
    forces = np.empty((nsets, n))
    res = np.zeros((nsets, RUN.size), dtype=np.int64)
    lanes.run_batch_lanes(X0, _signals(u, **sched), kernels.plant_packs(PP, O, h), out, forces,
                          res)
    return out, forces, *res.T


def _assert_rows_equal_single(u, PP, X0, O, **sched):
    out, forces, status, kfail, sub, stops = _lanes(u, PP, X0, O, **sched)
    for j in range(PP.shape[0]):
        o1, f1, (s1, k1, t1, st1) = _single(u, PP[j], X0[j], O, **sched)
        np.testing.assert_array_equal(out[j], o1, err_msg=f"set {j}")
        np.testing.assert_array_equal(forces[j], f1, err_msg=f"set {j}")
        assert (status[j], kfail[j], sub[j], stops[j]) == (s1, k1, t1, st1), f"set {j}"
    return status, sub, stops


def _random_sets(n, seed):
    rng = np.random.default_rng(seed)
    names = ("cs", "Fc", "Fs", "kv", "zeta", "wn", "sigma0", "sigma1", "Li", "l1", "l2", "m")
    return np.array([P0.replace(**{k: getattr(P0, k) * rng.uniform(0.7, 1.3) for k in names})
                     .to_vector() for _ in range(n)])


def test_batch_rows_equal_single_runs_with_schedules_and_a_padded_block():
    n = 2500
    t = np.arange(n) * 1e-3
    u = 1.5 * np.sin(2 * np.pi * 1.3 * t) + 0.5 * np.sin(2 * np.pi * 4.1 * t + 1)
    PP = _random_sets(2 * lanes.LANES + 5, seed=4)  # two full blocks and one of 5
    X0 = np.array([model.equilibrium_state(ServoParams.from_vector(r), 0.3 + 0.01 * i)
                   for i, r in enumerate(PP)])
    dps = np.where(t > 1.0, -2e6, 0.0)
    dpt = np.where(t > 1.5, 1e5, 0.0)
    dm = np.where(t > 0.7, 25.0, 0.0)
    fext = 500.0 * np.sin(2 * np.pi * 0.5 * t)
    O = kernels.pack_options(ModelOptions(), None, 0.5)
    assert lanes.supports(O)
    status, _, _ = _assert_rows_equal_single(u, PP, X0, O, dps=dps, dpt=dpt, dm=dm, fext=fext)
    assert np.all(status == kernels.STATUS_OK)


def test_stiff_samples_end_stops_and_a_failing_set():
    n = 3000
    u = np.concatenate([np.full(1200, 4.0), np.full(800, -3.0), np.zeros(1000)])
    PP = _random_sets(lanes.LANES + 3, seed=5)
    # a set the force drives past 100 MPa (tiny piston and dead volumes): fails mid-block
    PP[2] = P0.replace(A1=2e-6, A2=1e-6, v01=1e-9, v02=1e-9).to_vector()
    # small dead volumes make the chambers stiff near the ends: samples need sub-steps
    PP[5] = P0.replace(v01=2e-6, v02=2e-6).to_vector()
    X0 = np.array([model.equilibrium_state(ServoParams.from_vector(r), 0.5) for r in PP])
    fext = np.full(n, -3e3)
    # a small substep factor makes the stiffness bound ask for sub-steps often
    O = kernels.pack_options(ModelOptions(), None, 0.1)
    status, sub, stops = _assert_rows_equal_single(u, PP, X0, O, fext=fext)
    assert status[2] != kernels.STATUS_OK and np.all(np.delete(status, 2) == kernels.STATUS_OK)
    assert np.any(sub[status == 0] > n - 1)  # the redo path ran
    assert np.any(stops > 0)  # pistons reached an end stop


def test_simulate_batch_rows_equal_simulate_on_both_paths():
    u = 2 * np.sin(np.linspace(0, 8, 1200))
    sets = [ServoParams.from_vector(r) for r in _random_sets(lanes.LANES + 1, seed=6)]
    O = kernels.pack_options(ModelOptions())
    assert lanes.worthwhile(O, len(sets)) and not lanes.worthwhile(O, lanes.LANES - 1)
    for opts in (ModelOptions(), ModelOptions(leakage="four-edge")):
        batch = simulate_batch(u, sets, options=opts)
        for j in (0, 7, len(sets) - 1):
            np.testing.assert_array_equal(batch.states[j],
                                          simulate(u, sets[j], options=opts).state)
    assert not lanes.supports(kernels.pack_options(ModelOptions(leakage="four-edge")))
    assert not lanes.supports(kernels.pack_options(ModelOptions(), (0.9, 1e6, 1.5, 0.0)))


@pytest.mark.parametrize("nsets", [1, lanes.LANES])
def test_block_sizes_at_the_edges(nsets):
    u = np.full(400, 0.8)
    PP = _random_sets(nsets, seed=7)
    X0 = np.array([model.equilibrium_state(ServoParams.from_vector(r), 0.5) for r in PP])
    _assert_rows_equal_single(u, PP, X0, kernels.pack_options(ModelOptions(), None, 0.5))
