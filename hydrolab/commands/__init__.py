"""Sub-commands of the ``hydrolab`` CLI, one module each (see :mod:`hydrolab.cli`)."""
