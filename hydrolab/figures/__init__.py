"""One function per thesis figure, each returning a :class:`matplotlib.figure.Figure`.

The only package that imports matplotlib (DESIGN.md layer 4). Workflows compute; these draw.
Modules: :mod:`~hydrolab.figures.plant` (ch. 2), and one per workflow.
"""
