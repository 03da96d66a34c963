"""The report as a reader gets it: the contents page names every figure and table of the
thesis's index, links to each, shows the claims and the manifest; pages open offline; images
decode; unchanged notebooks are not re-executed."""

from __future__ import annotations

import json
import re
from pathlib import Path

import nbformat
import pytest
from PIL import Image

from hydrolab.report import catalogue
from hydrolab.report.build import (
    README_END,
    README_START,
    build_report,
    copy_readme_images,
    update_readme,
)
from hydrolab.report.offline import remote_references

#: notebooks whose declarations the lead adds after the helpers editing them land (issue 15);
#: remove a name from here once its notebook calls hydrolab.report.figure/table/claim.
WIRED_LATER: set[str] = set()

_MINI = '''from matplotlib.figure import Figure
from hydrolab import report
fig = Figure(figsize=(3, 2)); fig.add_subplot().plot([0, 1, 2], [1, 0, 1])
report.figure("Fig. 2", fig, caption="a test figure", data="none", synthetic=True, seed=4)
report.table("Table 1", [["A1", "8.04e-4 m<sup>2</sup>"]], header=["symbol", "value"],
             caption="a test table", data="none", synthetic=False, thesis="8.04e-4")
report.claim("c1", "a claim", measured="1 µm", verdict="not testable", reason="no rig",
             where="Fig. 2")'''


def _mini_notebooks(folder: Path):
    folder.mkdir()
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# mini\n\nEq. $x^2$"),
                nbformat.v4.new_code_cell(_MINI)]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3",
                                 "language": "python"}
    nbformat.write(nb, folder / "01_mini.ipynb")


def test_mini_report_contents_and_cache(tmp_path):
    _mini_notebooks(tmp_path / "nb")
    out = tmp_path / "rep"
    lines = []
    man = build_report(tmp_path / "nb", out, fast=True, progress=lines.append)
    assert man["items"]["Fig. 2"][0]["anchor"] == "fig-2"
    assert "Fig. 2" not in man["missing"] and "Table 1" not in man["missing"]
    assert len(man["missing"]) == len(catalogue.ITEMS) - 2
    assert man["claims"][0]["verdict"] == "not testable" and man["seeds"] == [["Fig. 2", 4]]
    index = (out / "index.html").read_text()
    assert "href='01_mini.html#fig-2'" in index and "href='01_mini-code.html#fig-2'" in index
    assert "img/fig-2-thumb.png" in index and "missing</b>: not produced by" in index
    assert "a claim" in index and "not testable" in index and "no rig" in index
    page = (out / "01_mini.html").read_text()
    code = (out / "01_mini-code.html").read_text()
    assert "hl-ipython3" not in page and "hl-ipython3" in code   # code hidden / shown
    assert re.search(r"id=[\"']fig-2[\"']", page) and "data:image/svg+xml" in page  # math
    for f in ("index.html", "01_mini.html", "01_mini-code.html"):
        assert remote_references((out / f).read_text()) == [], f
    with Image.open(out / "img" / "fig-2-thumb.png") as im:
        assert max(im.size) <= 360
    # unchanged -> reused; changed notebook -> re-executed
    man2 = build_report(tmp_path / "nb", out, fast=True, progress=lines.append)
    assert man2["notebooks"][0]["cached"] and "reusing the executed copy" in lines[-1]
    nb = nbformat.read(tmp_path / "nb" / "01_mini.ipynb", as_version=4)
    nb.cells[0].source += " (changed)"
    nbformat.write(nb, tmp_path / "nb" / "01_mini.ipynb")
    man3 = build_report(tmp_path / "nb", out, fast=True, progress=lines.append)
    assert not man3["notebooks"][0]["cached"]
    # README images: Fig. 2's thumbnail is copied, absent items are skipped
    written = copy_readme_images(out, tmp_path / "img")
    assert [Path(w).name for w in written] == ["fig2.png"]
    readme = tmp_path / "README.md"
    readme.write_text(f"intro\n{README_START}\nold\n{README_END}\nrest\n")
    assert update_readme(readme, tmp_path / "img", man3)
    text = readme.read_text()
    assert "![Fig. 2](img/fig2.png)" in text and "old" not in text and text.endswith("rest\n")
    # the caption beside the image is what the image shows: the figure's own caption
    assert "| ![Fig. 2](img/fig2.png) | a test figure |" in text
    assert "Table 2" not in text                # no image, no row


def test_fast_report_has_every_notebook_and_decodable_images(fast_report):
    out, man = fast_report
    stems = {Path(e["notebook"]).stem for e in man["notebooks"]}
    assert stems == {p.stem for p in (Path(__file__).parents[2] / "notebooks").glob("*.ipynb")}
    pages = [e["html"] for e in man["notebooks"]] + [e["html_code"] for e in man["notebooks"]]
    for name in ["index.html", *pages]:
        text = (out / name).read_text()
        assert remote_references(text) == [], name
        assert "<script" not in text, name
    index = (out / "index.html").read_text()
    for src in re.findall(r"<img src='([^']+)'", index):
        with Image.open(out / src) as im:
            im.load()
            assert im.size[0] > 0, src
    assert "manifest.json" in index and man["git"] is not None
    assert json.loads((out / "manifest.json").read_text())["items"] == man["items"]


@pytest.mark.parametrize("item_id", catalogue.required_ids())
def test_fast_report_contains(fast_report, item_id):
    out, man = fast_report
    owner = catalogue.owner(item_id)
    if item_id not in man["items"] and owner in WIRED_LATER:
        pytest.xfail(f"{item_id}: {owner}.ipynb does not declare it yet (the lead wires "
                     "notebooks 02-05 into hydrolab.report after their helpers land)")
    assert item_id in man["items"], f"{item_id} missing from the report ({owner}.ipynb)"
    declared = [r["notebook"] for r in man["items"][item_id]]
    assert declared == [owner], f"{item_id} declared by {declared}, expected once by {owner}"
    rec = man["items"][item_id][0]
    page = (out / rec["page"]).read_text()
    assert re.search(f"id=[\"']{rec['anchor']}[\"']", page)
    assert f"href='{rec['page']}#{rec['anchor']}'" in (out / "index.html").read_text()


def test_notebooks_run_in_parallel_kernels(tmp_path):
    _mini_notebooks(tmp_path / "nb")
    nb = nbformat.read(tmp_path / "nb" / "01_mini.ipynb", as_version=4)
    nb.cells[1].source = nb.cells[1].source.replace('"Fig. 2"', '"Fig. 41"')
    nbformat.write(nb, tmp_path / "nb" / "02_mini.ipynb")
    man = build_report(tmp_path / "nb", tmp_path / "rep", fast=True, jobs=2,
                       progress=lambda s: None)
    assert [e["cached"] for e in man["notebooks"]] == [False, False]
    assert man["items"]["Fig. 2"][0]["notebook"] == "01_mini"
    assert man["items"]["Fig. 41"][0]["notebook"] == "02_mini"
    assert all(e["executed_seconds"] > 0 for e in man["notebooks"])
