"""notebooks/06_haptics.ipynb: stored without outputs, runs headless in fast mode, draws its
figures and prints its tables."""

from __future__ import annotations

from pathlib import Path

import nbformat

from hydrolab.report.notebooks import execute_notebook

NB = Path(__file__).resolve().parents[2] / "notebooks" / "06_haptics.ipynb"


def test_stored_without_outputs():
    nb = nbformat.read(NB, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None


def test_executes_in_fast_mode_and_draws_figures():
    nb = execute_notebook(NB, fast=True, timeout=300)
    outs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    images = sum("image/png" in o.get("data", {}) for o in outs)
    text = "".join(o.get("text", "") for o in outs)
    assert images >= 9    # Figs. 41, 42, 43, 44, 45, wall 43, passivity, sweep, calibration
    for needle in ("Table 4", "Ball table", "Table 11", "hand force"):
        assert needle in text
