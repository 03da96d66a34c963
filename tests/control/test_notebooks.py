"""Notebooks 03 (Figs. 9-14, Table 3) and 04 (Figs. 37-39) run headless in fast mode."""

from __future__ import annotations

from pathlib import Path

import nbformat
import pytest

from hydrolab.report.notebooks import execute_notebook

ROOT = Path(__file__).resolve().parents[2] / "notebooks"


@pytest.mark.parametrize("name", ["03_controller.ipynb", "04_stability.ipynb"])
def test_notebook_runs_fast_and_is_stored_without_outputs(name):
    path = ROOT / name
    stored = nbformat.read(path, as_version=4)
    assert all(not c.get("outputs") for c in stored.cells if c.cell_type == "code")
    nb = execute_notebook(path, fast=True)
    images = sum(1 for c in nb.cells if c.cell_type == "code" for o in c.outputs
                 if "image/png" in o.get("data", {}))
    assert images >= (6 if name.startswith("03") else 4)
    recs = [o["metadata"]["hydrolab"] for c in nb.cells if c.cell_type == "code"
            for o in c.outputs if "hydrolab" in o.get("metadata", {})]
    ids = {r["id"] for r in recs if r["kind"] != "claim"}
    claims = {r["id"]: r for r in recs if r["kind"] == "claim"}
    if name.startswith("03"):
        assert ids == {"Fig. 9", "Fig. 10", "Fig. 11", "Fig. 12", "Fig. 13", "Fig. 14", "Table 3"}
        assert set(claims) == {"bfpso-faster-than-pso"}
        fig9 = next(r for r in recs if r["id"] == "Fig. 9")
        assert "PSO" in fig9["caption"] and "BF-PSO" not in fig9["caption"]  # drawn from PSO
    else:
        assert ids == {"Fig. 37", "Fig. 38", "Fig. 39"}
        assert set(claims) == {"switch-better-stable", "no-unstable-set"}
    for c in claims.values():  # every verdict carries its measured figure
        assert c["verdict"] in ("confirmed", "contradicted") and c["measured"]
