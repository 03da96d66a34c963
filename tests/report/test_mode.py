"""The run mode (fast / default / full) every notebook honours, read in one place."""

from __future__ import annotations

import re
from pathlib import Path

import nbformat
import pytest

from hydrolab.errors import ParameterError
from hydrolab.report import by_mode, mode

NOTEBOOKS = sorted((Path(__file__).resolve().parents[2] / "notebooks").glob("*.ipynb"))


@pytest.mark.parametrize("env, expected", [
    ({}, "default"), ({"HYDROLAB_FAST": "1"}, "fast"), ({"HYDROLAB_FULL": "1"}, "full"),
    ({"HYDROLAB_FAST": "0", "HYDROLAB_FULL": "0"}, "default"),
    ({"HYDROLAB_FAST": "0", "HYDROLAB_FULL": "1"}, "full"),
])
def test_mode_from_environment(env, expected):
    assert mode(env) == expected
    assert by_mode("f", "d", "F", mode_=expected) == {"fast": "f", "default": "d",
                                                       "full": "F"}[expected]


@pytest.mark.parametrize("env, match", [
    ({"HYDROLAB_FAST": "1", "HYDROLAB_FULL": "1"}, "exclude each other"),
    ({"HYDROLAB_FULL": "yes"}, "HYDROLAB_FULL='yes': expected 0 or 1"),
])
def test_bad_mode_is_named(env, match):
    with pytest.raises(ParameterError, match=re.escape(match)):
        mode(env)


def test_by_mode_reads_the_environment(monkeypatch):
    monkeypatch.setenv("HYDROLAB_FULL", "1")
    monkeypatch.delenv("HYDROLAB_FAST", raising=False)
    assert by_mode(1, 2, 3) == 3
    with pytest.raises(ParameterError, match="mode 'huge'"):
        by_mode(1, 2, 3, mode_="huge")


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_every_notebook_takes_its_sizes_from_the_shared_helper(path):
    code = "\n".join(c.source for c in nbformat.read(path, as_version=4).cells
                     if c.cell_type == "code")
    assert "report.mode()" in code and "report.by_mode(" in code
    # nobody reads the variables on their own (one definition of the modes)
    assert "HYDROLAB_FAST" not in code.replace("# fast (HYDROLAB_FAST=1)", "")
    assert "os.environ" not in code and "HYDROLAB_FULL\")" not in code


def test_kernel_gets_the_mode_it_is_asked_for(tmp_path, monkeypatch):
    from hydrolab.report.notebooks import execute_notebook

    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("from hydrolab import report\nprint(report.mode())")]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    path = tmp_path / "m.ipynb"
    nbformat.write(nb, path)
    monkeypatch.setenv("HYDROLAB_FULL", "1")      # the caller's environment does not leak in
    out = execute_notebook(path, fast=True).cells[0].outputs[0]["text"]
    assert out.strip() == "fast"
    out = execute_notebook(path, fast=False, env={"HYDROLAB_FULL": "1"}).cells[0].outputs
    assert out[0]["text"].strip() == "full"
