"""Identification on test-bed logs with non-thesis truths recovers them (fast version)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hydrolab.ident import (
    IdentConfig,
    RunOptions,
    identify,
    interval_contains,
    load,
    make_priors,
    summary,
    summary_rows,
)
from hydrolab.ident.experiment import file_sha256
from hydrolab.io.logs import read_log
from tests.ident.conftest import THESIS_START, TRUTH

FREE = ("cs", "k", "zeta", "wn", "kv")


@pytest.fixture(scope="module")
def run(log_files, tmp_path_factory):
    out = tmp_path_factory.mktemp("post") / "post.nc"
    pri = make_priors(FREE, base=TRUTH, start={n: THESIS_START[n] for n in FREE})
    # 4000 draws: over seeds 11-14 the largest R-hat of the five was 1.017-1.043 (2000 draws
    # left the R-hat < 1.1 gate below to chance: 1.13 for kv at seed 11)
    cfg = IdentConfig(channels="xp,p1,p2,us", initial_state="estimate", sampler="dram",
                      n_chains=2, n_draws=4000, n_tune=2000, n_predictive=10)
    idata = identify(log_files, cfg, priors=pri, seed=11,
                     run=RunOptions(workers=1, progress=False), out=out)
    return idata, out


def test_truth_inside_every_99_percent_interval(run):
    idata, _ = run
    rhat = {r["name"]: r["r_hat"] for r in summary_rows(idata)}
    for n in FREE:
        # chains that disagree make any interval meaningless: demand rough convergence first
        assert rhat[n] < 1.1, (n, rhat[n])
        assert interval_contains(idata, n, getattr(TRUTH, n), prob=0.99), n


def test_initial_states_recovered(run):
    # the test bed records the true initial state: the estimated x0 must cover it. Eight
    # more intervals: at the 99.9 % level (Bonferroni) the family-wise false-alarm rate of
    # the eight stays near 1 %, like one 99 % interval
    idata, _ = run
    prov = json.loads(idata.posterior.attrs["ident"])
    for e, true in enumerate(prov["true_x0"]):
        for s in ("xp", "p1", "p2", "us"):
            assert interval_contains(idata, f"x0_{s}[{e}]", true[s], prob=0.999), (e, s)


def test_inference_data_groups_and_provenance(run, log_files):
    idata, out = run
    for g in ("posterior", "sample_stats", "observed_data", "constant_data",
              "posterior_predictive", "warmup_posterior", "warmup_sample_stats"):
        assert hasattr(idata, g), g
    post = idata.posterior
    assert set(FREE) <= set(post.data_vars) and "sigma2" in post
    assert list(post["sigma2"].coords["channel"].values) == ["xp", "p1", "p2", "us"]
    assert post.sizes["chain"] == 2 and post.sizes["draw"] == 4000
    for k in ("lp", "accepted", "dr_stage", "n_evals"):
        assert k in idata.sample_stats
    np.testing.assert_array_equal(idata.observed_data["p1[1]"].values, read_log(log_files[1]).p1)
    np.testing.assert_array_equal(idata.constant_data["u[0]"].values, read_log(log_files[0]).u)
    prov = json.loads(post.attrs["ident"])
    assert [e["sha256"] for e in prov["experiments"]] == [file_sha256(p) for p in log_files]
    assert prov["seed"] == "11" and prov["versions"]["numpy"] == np.__version__
    assert prov["sampler_settings"]["method"] == "dram"
    assert prov["config"]["initial_state"] == "estimate"
    assert prov["n_diverged"] == 0
    assert int(post.attrs["total_evals"]) > int(idata.sample_stats["n_evals"].sum())
    # the saved file reads back with the same draws and the same table
    back = load(out)
    np.testing.assert_array_equal(back.posterior["cs"].values, post["cs"].values)
    assert summary(back) == summary(idata)
    assert "thesis" in summary(idata) and "3.021e-08" in summary(idata)
