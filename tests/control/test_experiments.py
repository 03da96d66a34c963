"""The experiment helpers behind the notebooks' claims: convergence_race (BF-PSO vs PSO) and
the hand-over audit against the hidden truth (notebook 04)."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from hydrolab.control.cosim import cosimulate, counterfactual
from hydrolab.control.experiments import convergence_race, handover_audit, unsafe_handovers
from hydrolab.errors import ParameterError


def _run(J):
    return SimpleNamespace(optimize=SimpleNamespace(history=SimpleNamespace(J=np.array(J))))


def test_convergence_race_counts_evaluations_to_the_common_target():
    # hand-made histories: best final cost 1.0 (seed 1, "b"), target 1.1 × 1.0
    known = {0: {"a": _run([5, 3, 1.05, 1.05]), "b": _run([4, 4, 4, 2])},
             1: {"a": _run([2, 1.2, 1.2, 1.2]), "b": _run([1.09, 1.0, 1.0, 1.0])}}
    r = convergence_race(methods=("a", "b"), seeds=(0, 1), known=known, target_factor=1.1)
    assert r["target"] == pytest.approx(1.1)
    assert r["evals"]["a"] == [3.0, math.inf]      # 1.05 ≤ 1.1 at the 3rd; 1.2 never
    assert r["evals"]["b"] == [math.inf, 1.0]      # 1.09 ≤ 1.1 at the 1st
    assert r["median_evals"]["a"] == math.inf and r["reached"] == {"a": 1, "b": 1}
    assert r["median_cost"]["a"] == pytest.approx((1.05 + 1.2) / 2)
    with pytest.raises(ParameterError):
        convergence_race(methods=("a",), seeds=(0,), known=known, target_factor=0.9)


@pytest.fixture(scope="module")
def nominal():
    return cosimulate("nominal", duration=4.0)


def test_handover_audit_against_the_truth(nominal):
    r = nominal
    assert r.count("switch") >= 1
    a = handover_audit({"n": r}, {"n": r})
    assert a["handovers"] == r.count("switch") and a["reverts"] == r.count("revert")
    assert a["ise_ratio"] == {"n": pytest.approx(1.0)}          # itself as the baseline
    worse = sum(int(jn > jo) for jn, jo in (counterfactual(r, ho) for ho in r.handovers))
    assert a["worse"] == worse
    assert a["unsafe"] == 0 and a["unstable_runs"] == 0
    # the same hand-overs with a gain set 10× past the stability limit (Ku ≈ 143 V/m) are
    # unsafe on the truth, every one of them: the check can fail
    bad = dataclasses.replace(r, handovers=tuple(
        dataclasses.replace(ho, theta_new=np.array([1500.0, 0.0, 0.0])) for ho in r.handovers))
    assert unsafe_handovers(bad) == len(r.handovers)
