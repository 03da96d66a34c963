"""The likelihood: exact zero at the truth on noise-free logs, batch = single path, divergence
is inf and counted, bad logs rejected by the reader."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.errors import DataError, ParameterError
from hydrolab.ident import (
    HydraulicLikelihood,
    IdentConfig,
    RunOptions,
    identify,
    make_priors,
)
from hydrolab.ident.identify import prepare_experiments
from hydrolab.mcmc import DRAMSettings
from tests.ident.conftest import TRUTH


def _lik(logs, free="cs,zeta,wn", channels=("xp", "p1", "p2", "us"), **kw):
    return HydraulicLikelihood(prepare_experiments(logs), make_priors(free, base=TRUTH),
                               channels, **kw)


def test_zero_at_truth_on_noise_free_logs(clean_logs):
    # noise-free logs and the true parameters: the replay reproduces the logged trajectory
    # (same kernel, first row = true initial state), so what remains is the 32-bit ADC
    # quantum q of the pressure and LVDT channels, SS ~ N q^2 / 12; bands at 2x that
    # (xp has no quantiser here: rounding only)
    lik = _lik(clean_logs)
    ss = lik(TRUTH.to_vector(["cs", "zeta", "wn"]))
    assert ss.shape == (4,)
    n = 2 * 999
    qp, qu = 25e6 / (2**32 - 1), 20.0 / (2**32 - 1)
    assert np.all(ss < 2 * n / 12 * np.array([1e-12, qp**2, qp**2, qu**2]))
    assert lik.n_obs == (2 * 999,) * 4  # first rows are the initial condition, not data


def test_batch_equals_single_path_bit_for_bit(logs):
    lik = _lik(logs, initial_state="estimate")
    rng = np.random.default_rng(0)
    th = lik.start()
    thetas = th * (1 + 0.01 * rng.standard_normal((3, th.size)) * (np.arange(th.size) < 3))
    single = np.array([lik(t) for t in thetas])
    # same kernel, same trajectories; only the order of the final summation differs
    np.testing.assert_allclose(lik.ss_batch(thetas), single, rtol=1e-12)
    states, ok = lik.simulate_batch(thetas)
    assert ok.all()
    for e, sim in enumerate(lik.simulate(thetas[1])):
        assert np.array_equal(states[e][1], sim)
    assert lik.n_obs == (2 * 1000,) * 4  # estimated initial state: the first row is data
    assert lik.names[3:7] == ("x0_xp[0]", "x0_p1[0]", "x0_p2[0]", "x0_us[0]")


def test_divergence_is_inf_and_counted(logs):
    # a negative bulk modulus (a1 < 0) makes the pressures blow up: a numerical failure
    lik = HydraulicLikelihood(prepare_experiments(logs[:1]),
                              make_priors("a1", bounds={"a1": (-1.0, 1.0)},
                                          transform={"a1": "scale"}), ("xp", "p1"))
    assert np.all(np.isfinite(lik(np.array([0.3]))))
    assert np.all(np.isinf(lik(np.array([-0.3]))))
    ss = lik.ss_batch(np.array([[0.3], [-0.3]]))
    assert np.isfinite(ss[0]).all() and np.isinf(ss[1]).all()
    assert lik.stats() == {"n_calls": 4, "n_diverged": 2}


def test_divergences_inside_a_run_are_rejected_and_counted(logs):
    # only the spool signal is observed: it does not depend on a1, so the chain roams the
    # whole prior (-1, 1) and every proposal with a1 < ~0 diverges; the run must finish
    idata = identify(logs[:1], IdentConfig(channels="us", n_chains=1, n_draws=300, n_tune=100),
                     priors=make_priors("a1", bounds={"a1": (-1.0, 1.0)},
                                        transform={"a1": "scale"}),
                     seed=2, run=RunOptions(workers=1, progress=False))
    import json

    prov = json.loads(idata.posterior.attrs["ident"])
    assert prov["n_diverged"] > 10
    a1 = idata.posterior["a1"].values
    assert a1.min() > -0.3  # diverged proposals are never accepted
    assert np.all(np.isfinite(idata.sample_stats["lp"].values))


def test_log_with_nan_is_rejected_by_the_reader(tmp_path, log_files):
    text = log_files[0].read_text().splitlines()
    i = next(k for k, line in enumerate(text) if line and not line.startswith("#")) + 5
    cells = text[i].split(",")
    cells[3] = "nan"
    text[i] = ",".join(cells)
    bad = tmp_path / "bad.csv"
    bad.write_text("\n".join(text) + "\n")
    with pytest.raises(DataError, match=r"bad.csv, line \d+, column xp"):
        identify([bad], IdentConfig(free="cs", n_chains=1, n_draws=10, n_tune=0),
                 run=RunOptions(workers=1, progress=False))


def test_bad_arguments(logs):
    with pytest.raises(ParameterError, match="channels must be"):
        _lik(logs, channels=("xp", "flow"))
    with pytest.raises(ParameterError, match="initial_state must be"):
        _lik(logs, initial_state="zero")
    with pytest.raises(TypeError, match="n_chain"):
        IdentConfig(free="cs", n_chain=2)
    with pytest.raises(ParameterError, match="config must be an IdentConfig"):
        identify(logs, {"free": "cs"})
    with pytest.raises(ParameterError, match="takes settings of type IMHSettings"):
        identify(logs, IdentConfig(free="cs"), settings=DRAMSettings())
    with pytest.raises(ParameterError, match="workers must be"):
        RunOptions(workers=0)
