"""notebooks/02_identification.ipynb runs headless in fast mode and draws its figures."""

from __future__ import annotations

from pathlib import Path

import nbformat

from hydrolab.report.notebooks import execute_notebook

NB = Path(__file__).resolve().parents[2] / "notebooks" / "02_identification.ipynb"


def test_stored_without_outputs():
    nb = nbformat.read(NB, as_version=4)
    assert all(not c.get("outputs") and c.get("execution_count") is None
               for c in nb.cells if c.cell_type == "code")


def test_executes_and_draws_figures():
    nb = execute_notebook(NB, fast=True, timeout=600)
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if "image/png" in o.get("data", {})]
    assert len(images) >= 4  # trace, pairs, correlations, Fig. 2 bands
    text = "".join(o.get("text", "") + "".join(o.get("data", {}).get("text/markdown", ""))
                   for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "| cs | 3.021e-08 |" in text  # Table 2 beside the posterior
    assert "r_hat" in text
