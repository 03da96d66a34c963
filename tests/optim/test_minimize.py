"""Known answers, budgets, bounds, batching and determinism of hydrolab.optim.minimize."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.optim import BFPSOOptions, minimize
from tests.optim.problems import ROSEN_BOX, SHIFT, SPHERE_BOX, Counting, rosenbrock, shifted_sphere

METHODS = ("bfpso", "pso", "bfo")


def _median_fun(f, box, method, seeds, **kw):
    return float(np.median([minimize(f, box, method, seed=s, **kw).fun for s in seeds]))


# --- known answers -------------------------------------------------------------------------
# Tolerance bands: 10 fixed seeds, median compared with a bound about two decades looser than
# what the seeds give, so the test checks convergence, not the last digit of a stochastic run.


def test_bfpso_script_variant_sphere_matches_spec_check():
    # docs/model.md §7.4 CHECKED: S1 defaults, un-normalised Delta, median 2.5e-19 on the shifted
    # sphere.
    med = _median_fun(shifted_sphere, SPHERE_BOX, "bfpso", range(10), variant="script")
    assert med < 1e-16


def test_bfpso_script_variant_rosenbrock_matches_spec_check():
    # docs/model.md §7.4 CHECKED: median 1.5e-8 on Rosenbrock [-2, 2]^2.
    med = _median_fun(rosenbrock, ROSEN_BOX, "bfpso", range(10), variant="script")
    assert med < 1e-5


def test_bfpso_normalized_delta_is_worse_as_spec_reports():
    # docs/model.md §7.4 CHECKED: unit-length Delta gives 3.7e-4 (sphere) vs 2.5e-19 un-normalised.
    med = _median_fun(shifted_sphere, SPHERE_BOX, "bfpso", range(10), variant="script",
                      normalize_delta=True)
    assert 1e-6 < med < 1e-2


@pytest.mark.parametrize("method", METHODS)
def test_shifted_sphere_each_method(method):
    # 4800 evaluations (the S1 budget): PSO/BF-PSO reach ~1e-12 or better; BFO, a slow local
    # random search with 1 % run length, reaches ~1e-3 (band 1e-1).
    tol = {"bfpso": 1e-10, "pso": 1e-8, "bfo": 1e-1}[method]
    res = [minimize(shifted_sphere, SPHERE_BOX, method, max_evals=4800, seed=s) for s in range(5)]
    assert np.median([r.fun for r in res]) < tol
    best = min(res, key=lambda r: r.fun)
    assert np.allclose(best.x, SHIFT, atol=np.sqrt(tol) * 10)


@pytest.mark.parametrize("method", METHODS)
def test_rosenbrock_each_method(method):
    # 4800 evaluations; BFO's band is loose for the same reason as above.
    tol = {"bfpso": 1e-4, "pso": 1e-3, "bfo": 1.0}[method]
    med = _median_fun(rosenbrock, ROSEN_BOX, method, range(5), max_evals=4800)
    assert med < tol


def test_pso_constriction_converges():
    med = _median_fun(shifted_sphere, SPHERE_BOX, "pso", range(5), max_evals=3000,
                      constriction=True, c1=2.05, c2=2.05, vmax=None)
    assert med < 1e-6  # 74 iterations of 40 particles give ~4e-9; two decades of margin


@pytest.mark.parametrize("boundary", ["clip", "reflect", "random"])
def test_boundary_rules_converge_to_a_corner_optimum(boundary):
    # minimum at the corner (10, 10) of the box: the bound handling itself must reach it
    def f(X):
        return np.sum((X - 12.0) ** 2, axis=1)

    res = minimize(f, SPHERE_BOX, "pso", max_evals=2000, seed=3, boundary=boundary)
    # "random" re-inserts a violating coordinate 0-30 % inside, so it only approaches the wall
    # "reflect" bounces off the wall and gets within ~1e-4 of it in 2000 evaluations
    assert np.allclose(res.x, 10.0, atol={"clip": 1e-9, "reflect": 1e-3, "random": 0.5}[boundary])


def test_bfo_swarming_term_runs_and_converges():
    med = _median_fun(shifted_sphere, SPHERE_BOX, "bfo", range(3), max_evals=3000,
                      swarming=True, S=20)
    assert med < 1.0


# --- budgets ---------------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("budget", [1, 7, 55, 1001])
def test_budget_is_exact(method, budget):
    c = Counting()
    res = minimize(c, SPHERE_BOX, method, max_evals=budget, seed=0)
    assert c.n == res.nfev == budget
    assert res.reason == "max_evals"
    assert res.history.X.shape == (budget, 2)


def test_script_variant_evaluation_count_upper_bound():
    # S1 count S*Nc*Nre*Ned*(2+Ns) = 10*10*4*2*6 = 4800 is an upper bound (the swim stops early)
    c = Counting()
    res = minimize(c, SPHERE_BOX, "bfpso", variant="script", seed=0)
    o = BFPSOOptions.script()
    assert res.reason == "completed"
    assert res.nit == o.Nc * o.Nre * o.Ned
    assert c.n == res.nfev <= o.S * o.Nc * o.Nre * o.Ned * (2 + o.Ns)
    # every chemotactic step starts with the re-evaluation of all S bacteria, then the tumble
    assert c.n >= o.S * o.Nc * o.Nre * o.Ned * 2 - 2 * o.S  # minus tumbles cancelled at a wall


def test_script_variant_count_reached_when_every_swim_succeeds():
    # a cost that always decreases along each call makes every swim succeed: exactly the bound
    state = {"k": 0.0}

    def always_better(X):
        state["k"] -= 1.0
        return np.full(len(X), state["k"])

    res = minimize(always_better, [(-1e9, 1e9)] * 2, "bfpso", variant="script", seed=1)
    assert res.nfev == 10 * 10 * 4 * 2 * 6


def test_clean_bfpso_budget_formula_without_budget():
    c = Counting()
    res = minimize(c, SPHERE_BOX, "bfpso", seed=0)  # Ned=None -> 2 blocks without a budget
    o = BFPSOOptions()
    assert res.reason == "completed" and res.nit == o.Nc * o.Nre * 2
    # initial S + per step at most S (1 + Ns) + dispersed bacteria (at most S)
    assert res.nfev <= o.S + o.Nc * o.Nre * 2 * o.S * (1 + o.Ns) + o.S


# --- batching ---------------------------------------------------------------------------------


def test_pso_calls_cost_once_per_swarm():
    c = Counting()
    minimize(c, SPHERE_BOX, "pso", max_evals=400, seed=0, n_particles=40)
    assert [len(b) for b in c.batches] == [40] * 10


def test_bfo_and_bfpso_batch_whole_populations():
    for method, S in (("bfo", 50), ("bfpso", BFPSOOptions().S)):
        c = Counting()
        minimize(c, SPHERE_BOX, method, max_evals=3000, seed=0)
        sizes = [len(b) for b in c.batches]
        assert sizes[0] == S  # initial population in one call
        assert max(sizes) == S  # tumbles of all bacteria in one call
        assert len(c.batches) < 3000 / 2  # far fewer calls than evaluations


# --- bounds, non-finite, history ---------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_no_point_outside_the_box(method):
    lo, hi = np.array([0.0, 0.0]), np.array([50.0, 0.2])  # the S1 (Kp, Kd) box

    def f(X):  # optimum far outside: the swarm presses on the walls
        return np.sum(((X - [80.0, -1.0]) / [50.0, 0.2]) ** 2, axis=1)

    c = Counting(f)
    kw = {"variant": "script"} if method == "bfpso" else {"max_evals": 3000}
    res = minimize(c, list(zip(lo, hi, strict=True)), method, seed=2, **kw)
    X = np.concatenate(c.batches)
    assert np.all(X >= lo) and np.all(X <= hi)
    if method != "bfo":  # BFO's 1 %-of-width steps need far more than 3000 evaluations
        assert np.allclose(res.x, [50.0, 0.0], atol=1e-3 * np.array([50.0, 0.2]))


@pytest.mark.parametrize("method", METHODS)
def test_nonfinite_costs_are_inf_and_counted(method):
    def f(X):
        J = shifted_sphere(X)
        J[X[:, 0] < 0] = np.nan
        J[X[:, 1] > 5] = -np.inf  # a diverging simulation, not a great candidate
        return J

    res = minimize(f, SPHERE_BOX, method, max_evals=1000, seed=0)
    H = res.history
    bad = (H.X[:, 0] < 0) | (H.X[:, 1] > 5)
    assert res.n_nonfinite == int(bad.sum()) > 0
    assert np.all(np.isinf(H.J[bad]) & (H.J[bad] > 0))
    assert np.isfinite(res.fun) and res.x[0] >= 0 and res.success


def test_all_nonfinite_is_not_success():
    res = minimize(lambda X: np.full(len(X), np.nan), SPHERE_BOX, "pso", max_evals=100, seed=0)
    assert not res.success and res.fun == np.inf and "no finite" in res.message


@pytest.mark.parametrize("method", METHODS)
def test_history_shapes(method):
    res = minimize(shifted_sphere, SPHERE_BOX, method, max_evals=777, seed=4)
    H = res.history
    assert H.X.shape == (777, 2) and H.J.shape == H.iteration.shape == H.member.shape == (777,)
    assert H.best_fun.shape == (res.nit + 1,) and H.best_x.shape == (res.nit + 1, 2)
    assert H.nfev[-1] == res.nfev and np.all(np.diff(H.nfev) >= 0)
    assert np.all(np.diff(H.best_fun) <= 0)  # best-so-far never increases
    assert np.all(np.diff(H.iteration) >= 0) and H.iteration.max() == res.nit
    assert H.best_fun[-1] == res.fun == H.J.min()
    assert np.array_equal(H.X[np.argmin(H.J)], res.x)
    Xk, Jk, mk = H.positions(1)
    assert Xk.shape[0] == Jk.shape[0] == mk.shape[0] > 0


# --- determinism ---------------------------------------------------------------------------


@pytest.mark.parametrize("method", METHODS)
def test_same_seed_same_bytes(method):
    a = minimize(shifted_sphere, SPHERE_BOX, method, max_evals=600, seed=11)
    b = minimize(shifted_sphere, SPHERE_BOX, method, max_evals=600, seed=11)
    c = minimize(shifted_sphere, SPHERE_BOX, method, max_evals=600, seed=12)
    assert a.history.X.tobytes() == b.history.X.tobytes()
    assert a.history.J.tobytes() == b.history.J.tobytes()
    assert a.x.tobytes() == b.x.tobytes()
    assert a.history.X.tobytes() != c.history.X.tobytes()


def test_generator_seed_continues_stream():
    g = np.random.default_rng(5)
    a = minimize(shifted_sphere, SPHERE_BOX, "pso", max_evals=200, seed=g)
    b = minimize(shifted_sphere, SPHERE_BOX, "pso", max_evals=200, seed=g)
    assert a.history.X.tobytes() != b.history.X.tobytes()
    assert a.seed is None
