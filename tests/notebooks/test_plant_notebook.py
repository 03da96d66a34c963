"""notebooks/01_plant_model.ipynb runs headless in fast mode and draws its figures."""

from __future__ import annotations

from pathlib import Path

import nbformat

from hydrolab.report.notebooks import execute_notebook

NB = Path(__file__).resolve().parents[2] / "notebooks" / "01_plant_model.ipynb"


def test_stored_without_outputs():
    nb = nbformat.read(NB, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code")


def test_executes_and_draws_figures():
    nb = execute_notebook(NB, fast=True, timeout=300)
    images = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs
              if "image/png" in o.get("data", {})]
    assert len(images) >= 3  # valve step, friction curve, Fig. 2
    text = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code"
                   for o in c.outputs)
    assert "case 3: m = 238 kg, ps = 12 MPa" in text
