"""Shared fixtures of the identification tests: short test-bed logs with non-thesis truths."""

from __future__ import annotations

import os

import pytest

from hydrolab.io.logs import write_log
from hydrolab.plant.params import ServoParams
from hydrolab.plant.testbed import SensorModel, get_experiment

FAST = os.environ.get("HYDROLAB_FAST", "0") == "1"

#: True parameters of the synthetic logs: deliberately not the thesis values (Table 2).
TRUTH = ServoParams().replace(cs=3.3e-8, k=0.95, zeta=0.62, wn=450.0, kv=110.0, Li=1.5e-12,
                              Fs=2500.0)
#: Start of the fits: the thesis values (so a fit has to move to the truth).
THESIS_START = {n: getattr(ServoParams(), n) for n in ("cs", "k", "zeta", "wn", "kv", "Li")}
NOISE_FREE = SensorModel(pressure_noise=0.0, position_noise=0.0, position_resolution=0.0,
                         lvdt_noise=0.0, bits=32)


def short_logs(n=1000, seed=20, sensors=None, truth=TRUTH,
               cases=("fig2-case1", "fig2-case2")):
    """The first ``n`` samples of Fig. 2 experiments recorded on the test bed."""
    return [get_experiment(c).run(truth, seed=seed + i, sensors=sensors).slice(0, n)
            for i, c in enumerate(cases)]


@pytest.fixture(scope="session")
def logs():
    return short_logs()


@pytest.fixture(scope="session")
def clean_logs():
    return short_logs(sensors=NOISE_FREE)


@pytest.fixture(scope="session")
def log_files(tmp_path_factory, logs):
    d = tmp_path_factory.mktemp("identlogs")
    paths = []
    for lg, name in zip(logs, ("case1", "case2"), strict=True):
        p = d / f"{name}.csv"
        write_log(lg, p)
        paths.append(p)
    return paths
