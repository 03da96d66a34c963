"""Stopping rules, callback, x0 and the result object (summary, JSON round trip)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydrolab.errors import DataError
from hydrolab.optim import OptimizeResult, minimize
from tests.optim.problems import SPHERE_BOX, Counting, shifted_sphere


def test_callback_stops_the_run():
    seen = []

    def cb(p):
        seen.append((p.nit, p.nfev, p.fun, p.positions.shape))
        return p.nit == 3

    res = minimize(shifted_sphere, SPHERE_BOX, "pso", seed=0, callback=cb, n_particles=10)
    assert res.reason == "callback" and res.nit == 3 and res.nfev == 40
    assert [s[0] for s in seen] == [1, 2, 3] and seen[-1][3] == (10, 2)


@pytest.mark.parametrize("method", ["pso", "bfpso", "bfo"])
def test_stall_stops(method):
    # a flat cost never improves after the first evaluation: stall after stall_iter iterations
    res = minimize(lambda X: np.ones(len(X)), SPHERE_BOX, method, seed=0, stall_iter=5,
                   max_evals=100_000)
    assert res.reason == "stall" and res.nit == 5


def test_ftol_stops_before_the_budget():
    res = minimize(shifted_sphere, SPHERE_BOX, "pso", seed=0, max_evals=100_000,
                   stall_iter=10, ftol=0.5)
    assert res.reason == "ftol" and res.nfev < 100_000


def test_f_target_stops_after_the_batch_that_reached_it():
    c = Counting()
    res = minimize(c, SPHERE_BOX, "bfpso", seed=0, max_evals=100_000, f_target=1e-3)
    assert res.reason == "f_target" and res.fun <= 1e-3
    # the evaluation that reached the target is in the last batch, and no batch follows it
    last = len(c.batches[-1])
    assert res.history.J[-last:].min() <= 1e-3 < res.history.J[:-last].min()


@pytest.mark.parametrize("method", ["pso", "bfpso", "bfo"])
def test_x0_is_evaluated_first(method):
    c = Counting()
    res = minimize(c, SPHERE_BOX, method, seed=0, max_evals=50, x0=[3.0, -2.0])
    assert np.array_equal(c.batches[0][0], [3.0, -2.0]) and res.fun == 0.0


def test_summary_and_json_round_trip(tmp_path):
    def f(X):
        J = shifted_sphere(X)
        J[X[:, 0] > 8] = np.inf
        return J

    res = minimize(f, SPHERE_BOX, "bfpso", seed=3, max_evals=500)
    text = res.summary()
    assert "bfpso" in text and "nfev" in text and "x[1]" in text
    path = res.save(tmp_path / "r.json")
    json.loads(path.read_text())  # strict JSON (no NaN/Infinity tokens)
    back = OptimizeResult.load(path)
    assert back.x.tobytes() == res.x.tobytes() and back.fun == res.fun
    for name in ("X", "J", "iteration", "member", "best_fun", "nfev"):
        assert getattr(back.history, name).tobytes() == getattr(res.history, name).tobytes()
    assert np.array_equal(back.history.best_x, res.history.best_x, equal_nan=True)
    assert back.options == json.loads(json.dumps(res.to_dict()))["options"]
    assert (back.nfev, back.nit, back.reason, back.seed) == (res.nfev, res.nit, res.reason, 3)


def test_load_rejects_other_documents(tmp_path):
    p = tmp_path / "x.json"
    p.write_text('{"format": "something-else"}')
    with pytest.raises(DataError, match="x.json"):
        OptimizeResult.load(p)
    p.write_text("{not json")
    with pytest.raises(DataError, match="invalid JSON"):
        OptimizeResult.load(p)


def test_result_is_frozen():
    res = minimize(shifted_sphere, SPHERE_BOX, "pso", seed=0, max_evals=40)
    with pytest.raises(AttributeError):
        res.fun = 0.0
    with pytest.raises(ValueError):
        res.x[0] = 1.0
    with pytest.raises(ValueError):
        res.history.X[0, 0] = 1.0
