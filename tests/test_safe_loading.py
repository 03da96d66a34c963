"""No reader in hydrolab/ unpickles or parses XML raw (DESIGN.md: never pickle; XML via
defusedxml): walk every call in the source and fail on an unsafe one."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "hydrolab"
FILES = sorted(ROOT.rglob("*.py"))
#: Calls that parse XML with the standard library (expat with entity expansion) or unpickle.
UNSAFE = {"fromstring", "parse", "iterparse", "XML", "XMLParser", "parseString",
          "loads", "load", "Unpickler"}
STDLIB_XML = ("xml.etree", "xml.dom", "xml.sax", "lxml", "pickle", "marshal", "shelve", "dill",
              "cloudpickle", "joblib")


def _aliases(tree):
    """Local names bound to unsafe modules: ``{'_stdlib_et': 'xml.etree.ElementTree'}``."""
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith(STDLIB_XML):
                    out[a.asname or a.name.split(".")[0]] = a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(
                STDLIB_XML):
            for a in node.names:
                out[a.asname or a.name] = f"{node.module}.{a.name}"
    return out


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_no_pickle_and_no_raw_xml_parsing(path):
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    aliases = _aliases(tree)
    for node in ast.walk(tree):
        if not isinstance(node, ast.Call):
            continue
        f = node.func
        if isinstance(f, ast.Attribute) and isinstance(f.value, ast.Name):
            owner, name = f.value.id, f.attr
            if owner in aliases and name in UNSAFE:
                raise AssertionError(f"{path}:{node.lineno}: {aliases[owner]}.{name} parses "
                                     "untrusted data unsafely (use defusedxml / no pickle)")
            if owner in ("np", "numpy") and name == "load":
                kw = {k.arg: k.value for k in node.keywords}
                ok = isinstance(kw.get("allow_pickle"), ast.Constant) and \
                    kw["allow_pickle"].value is False
                assert ok, f"{path}:{node.lineno}: np.load without allow_pickle=False"
        elif isinstance(f, ast.Name) and f.id in aliases and f.id in UNSAFE:
            raise AssertionError(f"{path}:{node.lineno}: {aliases[f.id]} called on input")
