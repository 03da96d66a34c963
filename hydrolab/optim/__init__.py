"""Generic optimisation engines: PSO, Passino's BFO and BF-PSO (docs/model.md §5-7).

The engines see only a batch cost ``cost(X) -> (n,)`` over a whole population and a box; they
know nothing of the plant or the controller (DESIGN.md habit 2). Use :func:`minimize`.

References
----------
.. [1] J. Kennedy, R. Eberhart, "Particle swarm optimization", Proc. IEEE ICNN, 1995.
.. [2] Y. Shi, R. Eberhart, "A modified particle swarm optimizer", Proc. IEEE CEC, 1998.
.. [3] M. Clerc, J. Kennedy, IEEE Trans. Evol. Comput. 6(1), 58-73, 2002.
.. [4] K. M. Passino, IEEE Control Systems Magazine 22(3), 52-67, 2002.
.. [5] W. M. Korani, H. T. Dorrah, H. M. Emara, Proc. GECCO 2008.
"""

from hydrolab.optim.bfo import BFOOptions
from hydrolab.optim.bfpso import BFPSOOptions
from hydrolab.optim.box import Box, as_box
from hydrolab.optim.minimize import METHODS, method_options, minimize
from hydrolab.optim.pso import PSOOptions
from hydrolab.optim.quadratic import QuadraticFit, fit_quadratic
from hydrolab.optim.result import History, OptimizeResult
from hydrolab.optim.run import Progress, StopOptions

__all__ = [
    "METHODS",
    "BFOOptions",
    "BFPSOOptions",
    "Box",
    "History",
    "OptimizeResult",
    "PSOOptions",
    "Progress",
    "QuadraticFit",
    "StopOptions",
    "as_box",
    "fit_quadratic",
    "method_options",
    "minimize",
]
