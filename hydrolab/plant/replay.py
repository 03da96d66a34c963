"""Replay an experiment log on the simulator (docs/model.md §2.5: ``validate(case)``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hydrolab.plant.model import equilibrium_state
from hydrolab.plant.params import ServoParams
from hydrolab.plant.simulate import SimResult, simulate

CHANNELS = ("xp", "p1", "p2", "us")


def initial_state_from(columns, params: ServoParams) -> np.ndarray:
    """State at the first row from ``xp, p1, p2, us`` when present, with ``vp = dus = z = 0``
    (a project decision, docs/model.md §14); the equilibrium at mid-stroke for what is absent."""
    x = equilibrium_state(params)
    if "xp" in columns:
        x[0] = float(np.clip(columns["xp"][0], 0.0, params.L))
    if "p1" in columns and "p2" in columns:
        x[2] = max(float(columns["p1"][0]), 0.0)
        x[3] = max(float(columns["p2"][0]), 0.0)
        x[6] = 0.0
    if "us" in columns:
        x[4] = float(columns["us"][0])
    return x


@dataclass(frozen=True)
class ReplayResult:
    """A log replayed on the simulator: the simulation and its error per channel.

    Attributes
    ----------
    sim : SimResult
    rms, max_abs : dict
        RMS and maximum absolute error (simulated − logged) per channel, SI units.
    """

    sim: SimResult
    rms: dict
    max_abs: dict

    def summary(self) -> str:
        """A table of the errors in readable units (mm, MPa, V)."""
        scale = {"xp": (1e3, "mm"), "p1": (1e-6, "MPa"), "p2": (1e-6, "MPa"), "us": (1.0, "V")}
        lines = [f"{'channel':<8} {'RMS error':>14} {'max error':>14}  unit"]
        for c in self.rms:
            s, unit = scale[c]
            lines.append(f"{c:<8} {self.rms[c] * s:>14.6g} {self.max_abs[c] * s:>14.6g}  {unit}")
        return "\n".join(lines)


def replay(log, params: ServoParams | None = None, *, ps_column: bool = False,
           options=None) -> ReplayResult:
    """Replay ``log``'s valve command with its mass and pressures and compare channels.

    Parameters
    ----------
    log : ExperimentLog
    params : ServoParams, optional
        Model parameters (default Table 2); mass and pressures are taken from the log.
    ps_column : bool
        Drive the model with the logged ``ps(t)`` (e.g. a supply-pressure disturbance)
        instead of the constant metadata value.
    options : ModelOptions, optional
    """
    params = (ServoParams() if params is None else params).replace(
        m=log.mass, ps=log.supply_pressure, pt=log.tank_pressure)
    sim = simulate(log.u, params, dt=log.dt, x0=initial_state_from(log.data, params),
                   ps=np.asarray(log.ps) if ps_column else None, t0=float(log.t[0]),
                   options=options)
    rms, mx = {}, {}
    for c in CHANNELS:
        e = getattr(sim, c) - log[c]
        rms[c] = float(np.sqrt(np.mean(e**2)))
        mx[c] = float(np.abs(e).max())
    return ReplayResult(sim=sim, rms=rms, max_abs=mx)
