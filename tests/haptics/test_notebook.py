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
    # Figs. 41-45, wall 43, passivity, sweep, ball-contact 45, switch, calibration in the loop
    assert images >= 11
    for needle in ("Table 11", "hand force", "switch             "):
        assert needle in text
    recs = [o["metadata"]["hydrolab"] for o in outs if "hydrolab" in o.get("metadata", {})]
    ids = {r["id"] for r in recs if r["kind"] != "claim"}
    assert ids == {"Fig. 41", "Fig. 42", "Fig. 43", "Fig. 44", "Fig. 45", "Table 4", "Table 10"}
    fig45 = next(r for r in recs if r["id"] == "Fig. 45")
    assert "contact-sweep" in fig45["data"]             # drawn from the high-frequency test
    claims = {r["id"]: r["verdict"] for r in recs if r["kind"] == "claim"}
    assert set(claims) == {"exact-position-tracking", "exact-force-tracking",
                           "teleop-switch-better-stable"}
