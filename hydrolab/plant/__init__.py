"""The physical model of the thesis test bed (servo valve + asymmetric cylinder), docs/model.md §2.

Knows nothing of MCMC, optimizers or sensors. Submodules: :mod:`~hydrolab.plant.params`
(Tables 1-2), :mod:`~hydrolab.plant.model` (pure-numpy reference equations),
:mod:`~hydrolab.plant.kernels` (numba kernels), :mod:`~hydrolab.plant.simulate` (the simulator),
:mod:`~hydrolab.plant.testbed` (the virtual test bed).
"""
