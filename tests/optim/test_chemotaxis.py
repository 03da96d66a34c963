"""The batched chemotactic step equals Passino's sequential loop for independent bacteria."""

from __future__ import annotations

import numpy as np

from hydrolab.optim.box import as_box
from hydrolab.optim.chemotaxis import chemotactic_step
from hydrolab.optim.run import Run, StopOptions
from tests.optim.problems import SPHERE_BOX, rosenbrock


def _sequential(theta, step, Ns, f, box):
    """Passino's loop (docs/model.md §6 step 1, without Jcc), bacterium after bacterium."""
    theta = theta.copy()
    n = 0
    for i in range(len(theta)):
        J_last = f(theta[i : i + 1])[0]
        n += 1
        theta[i] = np.clip(theta[i] + step[i], box.low, box.high)
        J = f(theta[i : i + 1])[0]
        n += 1
        m = 0
        while m < Ns:
            m += 1
            if J < J_last:
                J_last = J
                theta[i] = np.clip(theta[i] + step[i], box.low, box.high)
                J = f(theta[i : i + 1])[0]
                n += 1
            else:
                m = Ns
    return theta, n


def test_batched_step_matches_sequential_loop():
    rng = np.random.default_rng(0)
    box = as_box(SPHERE_BOX)
    theta0 = box.uniform(rng, 30) * 0.1
    step = rng.normal(scale=0.05, size=(30, 2))
    ref, n_ref = _sequential(theta0, step, 4, rosenbrock, box)
    run = Run(rosenbrock, box, None, StopOptions())
    theta = theta0.copy()
    J = np.full(30, np.inf)
    chemotactic_step(run, box, theta, J, step, 4, "clip", rng, reevaluate=True)
    assert np.array_equal(theta, ref)
    assert run.nfev == n_ref
    assert np.array_equal(J, rosenbrock(theta))
