"""What a reader of a fresh clone reads lives in the clone: README and docs/ link nothing
outside the repository, every relative link resolves, the model page keeps its section
numbers (the code cites "docs/model.md §N")."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)\)")


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_links_stay_inside_and_resolve(page):
    text = page.read_text(encoding="utf-8")
    assert "../shared" not in text
    assert not re.search(r"SPEC\s*§", text)
    for target in LINK.findall(text):
        assert not re.match(r"[a-z]+://|//", target), f"{page.name}: outside link {target}"
        path = target.split("#")[0]
        if path:
            assert (page.parent / path).exists(), f"{page.name}: broken link {target}"


def test_model_page_keeps_the_section_numbers():
    heads = re.findall(r"^## (\d+)\. ", (ROOT / "docs" / "model.md").read_text(), re.M)
    assert [int(h) for h in heads] == list(range(16))


def test_docs_index_links_every_page():
    index = (ROOT / "docs" / "index.md").read_text()
    for page in (ROOT / "docs").glob("*.md"):
        if page.name != "index.md":
            assert f"({page.name}" in index, f"docs/index.md does not link {page.name}"
