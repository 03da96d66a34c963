"""Controllers, costs, closed-loop kernels, tuning and the intelligent switch (docs/model.md §4, §8,
§11).

Layers: imports errors, _rng, io, optim and plant only (DESIGN.md).

* :mod:`~hydrolab.control.controllers` — :class:`ControllerSpec`, :class:`Gains`,
  :class:`Controller` (P, PI, PD, PID with filtered derivative and anti-windup, lead–lag);
* :mod:`~hydrolab.control.law`, :mod:`~hydrolab.control.loop` — the compiled laws and the
  closed-loop kernels (controller + plant sample step, a swarm per call);
* :mod:`~hydrolab.control.costs` — ISE (Eq. 12), IAE, ITAE, overshoot, saturation penalty;
* :mod:`~hydrolab.control.closedloop` — :func:`closed_loop`, :class:`SwarmEvaluator`;
* :mod:`~hydrolab.control.boxes` — gain boxes and stability checks from the linearised plant;
* :mod:`~hydrolab.control.tuning` — :func:`tune` on the simulator (box widened on an edge);
* :mod:`~hydrolab.control.learning` — the simulator that learns the plant as it runs
  (streaming estimates of supply pressure, mass, viscous friction and valve coefficient, RLS);
* :mod:`~hydrolab.control.sensorcheck` — the supervisor's position-sensor check (offset steps
  the piston cannot make are found and removed);
* :mod:`~hydrolab.control.switch`, :mod:`~hydrolab.control.cosim` — the intelligent switch
  (a Simplex run-time-assurance monitor) and the co-simulation of Figs. 3-4.

References
----------
.. [1] L. Sha, "Using simplicity to control complexity", IEEE Software 18(4), 20-28, 2001.
.. [2] J. Kennedy, R. Eberhart, "Particle swarm optimization", Proc. IEEE ICNN, 1995.
.. [3] W. M. Korani, H. T. Dorrah, H. M. Emara, Proc. GECCO 2008.
"""

from hydrolab.control.closedloop import LoopResult, SwarmEvaluator, closed_loop, rest_state
from hydrolab.control.controllers import Controller, ControllerSpec, Gains
from hydrolab.control.costs import CostSettings, iae, ise, itae, windowed_ise
from hydrolab.control.limits import SafetyLimits
from hydrolab.control.reference import Reference
from hydrolab.control.tuning import TuningProblem, TuningResult, tune

__all__ = [
    "Controller", "ControllerSpec", "CostSettings", "Gains", "LoopResult", "Reference",
    "SafetyLimits", "SwarmEvaluator", "TuningProblem", "TuningResult", "closed_loop", "iae",
    "ise", "itae", "rest_state", "tune", "windowed_ise",
]
