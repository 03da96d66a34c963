"""Posterior studies on a dask.distributed LocalCluster: one file per task, idempotent, merged,
and the same draws as identify() run directly."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.ident import IdentConfig, RunOptions, identify
from hydrolab.ident.study import merge_study, run_study, separate_and_joint, study_table


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("dask.distributed")
    cluster = distributed.LocalCluster(processes=False, n_workers=1, threads_per_worker=2,
                                       dashboard_address=None)
    c = distributed.Client(cluster)
    yield c
    c.close()
    cluster.close()


def test_study_on_local_cluster(tmp_path, log_files, client):
    # the default sampler (imh) fills whole generations of 16 rows per chain: 320 = 20 of them
    cfg = IdentConfig(free=("cs", "zeta"), n_chains=2, n_draws=320, n_tune=100)
    tasks = separate_and_joint(log_files, config=cfg, seed=5)
    assert [t.name for t in tasks] == ["case1", "case2", "joint"]
    res = run_study(tasks, tmp_path, scheduler=client, progress=False)
    assert res.success and set(res.ran) == {"case1", "case2", "joint"}
    for p in res.paths.values():
        assert p.is_file()
    mtimes = {n: p.stat().st_mtime_ns for n, p in res.paths.items()}
    # idempotent: nothing is rerun, files untouched
    again = run_study(tasks, tmp_path, scheduler=client, progress=False)
    assert again.ran == () and set(again.skipped) == set(mtimes)
    assert {n: p.stat().st_mtime_ns for n, p in again.paths.items()} == mtimes
    merged = merge_study(res, out=tmp_path / "study.nc")
    assert list(merged.posterior.coords["task"].values) == ["case1", "case2", "joint"]
    assert merged.posterior["cs"].shape[:2] == (3, 2)
    assert "joint" in study_table(merged)
    # distributing the chains changes nothing: same seed, same draws as a direct run
    direct = identify(log_files, cfg, seed=5 + 2, run=RunOptions(workers=1, progress=False))
    assert direct.posterior.attrs["sampler"] == "imh"
    np.testing.assert_array_equal(merged.posterior["cs"].sel(task="joint").values,
                                  direct.posterior["cs"].values)
