"""notebooks/05_calibration.ipynb runs headless in fast mode, stored without outputs, and renders
its figures."""

from __future__ import annotations

from pathlib import Path

import nbformat

from hydrolab.report.notebooks import execute_notebook

NB = Path(__file__).resolve().parents[2] / "notebooks" / "05_calibration.ipynb"


def test_stored_without_outputs():
    nb = nbformat.read(NB, as_version=4)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert cell.outputs == [] and cell.execution_count is None


def test_executes_in_fast_mode_and_draws_figures():
    nb = execute_notebook(NB, fast=True, timeout=300)
    images = sum("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
                 for o in c.outputs)
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs)
    assert images >= 13   # Figs. 20, 28, 26, 27, 29, 30, 32-36, matrices, accuracy
    assert "Table 9 (measured)" in text and "Table 6" in text and "Table 11" in text
