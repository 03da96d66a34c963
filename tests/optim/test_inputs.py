"""Bad inputs: one clear ParameterError each, naming the argument."""

from __future__ import annotations

import numpy as np
import pytest

from hydrolab.errors import ParameterError
from hydrolab.optim import BFPSOOptions, PSOOptions, minimize
from tests.optim.problems import SPHERE_BOX, shifted_sphere

BAD = [
    (dict(bounds=[(1.0, 1.0)]), "bounds\\[0\\].*low must be < high"),
    (dict(bounds=[(0.0, 1.0), (2.0, -2.0)]), "bounds\\[1\\]"),
    (dict(bounds=[(0.0, np.inf)]), "bounds\\[0\\].*finite"),
    (dict(bounds=[]), "bounds must be a non-empty"),
    (dict(bounds=[(0.0, 1.0, 2.0)]), "bounds must be"),
    (dict(bounds="abc"), "bounds must be"),
    (dict(method="ga"), "method must be one of 'bfpso', 'pso', 'bfo'"),
    (dict(method=3), "method must be a string"),
    (dict(max_evals=0), "max_evals must be an integer >= 1 or None"),
    (dict(max_evals=2.5), "max_evals"),
    (dict(seed=-1), "seed"),
    (dict(seed="x"), "seed"),
    (dict(callback=5), "callback must be callable"),
    (dict(cost=3), "cost must be callable"),
    (dict(opts=dict(swarm_size=3, foo=1)),
     "unknown option\\(s\\) for method 'bfpso': foo, swarm_size"),
    (dict(method="pso", opts=dict(S=10)),
     "unknown option\\(s\\) for method 'pso': S; accepted: n_particles"),
    (dict(opts=dict(S=1)), "S must be an integer >= 2"),
    (dict(opts=dict(Ped=1.5)), "Ped must be"),
    (dict(opts=dict(C=-0.5)), "C must be"),
    (dict(opts=dict(C=None)), "C must be"),
    (dict(opts=dict(w=np.nan)), "w must be"),
    (dict(opts=dict(normalize_delta="yes")), "normalize_delta must be True or False"),
    (dict(opts=dict(boundary="wrap")), "boundary must be one of 'clip', 'reflect', 'random'"),
    (dict(opts=dict(variant="faithful")), "variant must be one of 'clean', 'script'"),
    (dict(method="pso", opts=dict(variant="script")), "variant applies to method 'bfpso' only"),
    (dict(method="pso", opts=dict(constriction=True)), "constriction needs c1 \\+ c2 > 4"),
    (dict(method="pso", opts=dict(n_particles=0)), "n_particles must be an integer >= 1"),
    (dict(method="bfo", opts=dict(Ns=-1)), "Ns must be an integer >= 0"),
    (dict(opts=dict(stall_iter=0)), "stall_iter must be an integer >= 1 or None"),
    (dict(opts=dict(ftol=-1.0)), "ftol must be"),
    (dict(opts=dict(x0=[1.0, 2.0, 3.0])), "x0 must have shape \\(2,\\)"),
    (dict(opts=dict(x0=[11.0, 0.0])), "x0 point 0 .* outside the bounds"),
    (dict(opts=dict(x0=np.zeros((30, 2)))), "x0 has 30 points but the population holds only 24"),
]


@pytest.mark.parametrize(("kw", "match"), BAD, ids=[m for _, m in BAD])
def test_bad_input_raises_one_clear_error(kw, match):
    args = dict(cost=shifted_sphere, bounds=SPHERE_BOX, method="bfpso")
    opts = kw.pop("opts", {})
    extra = {k: kw.pop(k) for k in ("max_evals", "seed", "callback") if k in kw}
    args.update(kw)
    with pytest.raises(ParameterError, match=match):
        minimize(args["cost"], args["bounds"], args["method"], **extra, **opts)


def test_cost_returning_wrong_shape():
    with pytest.raises(ParameterError, match="cost must return an array of shape \\(10,\\)"):
        minimize(lambda X: np.zeros(3), SPHERE_BOX, "pso", n_particles=10, max_evals=10)


def test_parameter_error_is_a_value_error():
    with pytest.raises(ValueError):
        minimize(shifted_sphere, [(1, 0)])


def test_options_are_frozen_and_replaceable():
    import dataclasses

    o = PSOOptions()
    with pytest.raises(dataclasses.FrozenInstanceError):
        o.w = 0.5
    s = BFPSOOptions.script(Ned=3)
    assert (s.S, s.Nc, s.Ned, s.redraw_R, s.reevaluate) == (10, 10, 3, False, True)
