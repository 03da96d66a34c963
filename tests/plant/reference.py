"""Independent reference integrator for the validation tests: scipy's Radau at tight tolerance
on the pure-numpy model (hydrolab.plant.model), restarted at every held input sample."""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from hydrolab.plant import model


def reference_trajectory(u, params, x0, *, dt=1e-3, opts=None, method="Radau", rtol=1e-10,
                         ps=None, f_ext=0.0):
    """States at every sample, integrating ``model.rhs`` piecewise with ``u[k]`` held.

    Absolute tolerances per state: 1e-12 m, 1e-10 m/s, 1e-3 Pa, 1e-9 V, 1e-7 V/s, 1e-12 m —
    far below the validation targets (1 µm, 1 kPa).
    """
    atol = np.array([1e-12, 1e-10, 1e-3, 1e-3, 1e-9, 1e-7, 1e-12])
    n = len(u)
    out = np.empty((n, 7))
    x = np.array(x0, dtype=float)
    out[0] = x
    for k in range(n - 1):
        psk = None if ps is None else ps[k]

        def f(_t, y, uk=u[k], psk=psk):
            return model.rhs(y, uk, params, opts, ps=psk, f_ext=f_ext)

        sol = solve_ivp(f, (0.0, dt), x, method=method, rtol=rtol, atol=atol)
        if not sol.success:
            raise RuntimeError(sol.message)
        x = sol.y[:, -1]
        out[k + 1] = x
    return out
