"""Tuning on the simulator: improves on a hand-tuned baseline, deterministic, JSON round trip."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.control import ControllerSpec, Reference, TuningProblem, TuningResult, tune
from hydrolab.errors import DataError, ParameterError


@pytest.fixture(scope="module")
def pid_result():
    return tune(TuningProblem(), "bfpso", max_evals=240, seed=3)


def test_tuned_pid_beats_the_hand_tuned_baseline(pid_result):
    base = TuningProblem().simulate([60.0, 0.0, 0.0])
    # the sine at 0.5 Hz needs integral action: the optimum is 1-2 orders below P-only
    # Kp = 60 (2.4e-3 m^2 s); the band leaves a factor 10 for the small budget
    assert pid_result.feasible
    assert pid_result.cost < base.ise / 10
    assert pid_result.optimize.nfev == 240
    assert pid_result.metrics["sat_share"] <= 0.2


def test_same_seed_same_result_and_json_round_trip(pid_result, tmp_path):
    again = tune(TuningProblem(), "bfpso", max_evals=240, seed=3)
    assert again.gains == pid_result.gains
    path = pid_result.save(tmp_path / "t.json")
    back = TuningResult.load(path)
    assert back.gains == pid_result.gains
    assert back.cost == pid_result.cost
    assert np.array_equal(back.optimize.history.J, pid_result.optimize.history.J)
    (tmp_path / "bad.json").write_text("{\"format\": \"other\"}")
    with pytest.raises(DataError):
        TuningResult.load(tmp_path / "bad.json")


def test_step_p_controller_optimum_is_interior():
    # docs/model.md §4.3 CHECKED: for a 0.1 m step the ISE is flat at high Kp because the valve
    # saturates; with the saturation share limited to 20 % the optimum stays well inside the box
    prob = TuningProblem(spec=ControllerSpec("p"), reference=Reference("step", size=0.05),
                         duration=1.0)
    res = tune(prob, "pso", max_evals=120, seed=0)
    assert 30.0 < res.gains.values[0] < 800.0
    assert res.feasible


def test_bad_problem():
    with pytest.raises(ParameterError, match="bounds"):
        TuningProblem(bounds=((0, 1),))
    with pytest.raises(ParameterError, match="duration"):
        TuningProblem(duration=0.0)
