"""The layering of DESIGN.md, enforced: walk every import in hydrolab/ and fail on a violation."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "hydrolab"

BASE = {"errors", "_rng", "_version", "_files", "_checks", "_atomic", "_json", "_imports",
        "_layout"}
ENGINES = {"io", "mcmc", "optim"}
WORKFLOWS = {"ident", "control", "calibration", "haptics"}

#: top-level unit -> the hydrolab units it may import (besides itself).
ALLOWED = {
    "errors": set(),
    "_rng": set(),
    "_version": set(),
    "_files": {"errors"},
    "_checks": {"errors"},
    "_atomic": set(),
    "_json": set(),
    "_imports": set(),
    "_layout": set(),
    "io": BASE,
    "mcmc": BASE,
    "optim": BASE,
    "plant": BASE | {"io"},
    "ident": BASE | ENGINES | {"plant"},
    "control": BASE | ENGINES | {"plant"},
    "calibration": BASE | ENGINES | {"plant"},
    "haptics": BASE | ENGINES | {"plant", "control", "calibration"},
    "figures": BASE | ENGINES | {"plant"} | WORKFLOWS,
    "report": BASE | ENGINES | {"plant", "figures"} | WORKFLOWS,
    "commands": BASE | ENGINES | {"plant", "figures", "report", "cli"} | WORKFLOWS,
    "cli": BASE | ENGINES | {"plant", "figures", "report", "commands"} | WORKFLOWS,
}


def _unit(path: Path) -> str:
    rel = path.relative_to(ROOT)
    return rel.parts[0].removesuffix(".py")


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                yield node.lineno, "." * node.level + (node.module or "")
            elif node.module:
                yield node.lineno, node.module


FILES = sorted(p for p in ROOT.rglob("*.py") if p.name != "__init__.py" or p.parent != ROOT)


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_layering(path):
    unit = _unit(path)
    assert unit in ALLOWED, f"{path}: unit {unit!r} is not in the layer map of DESIGN.md"
    for lineno, name in _imports(path):
        assert not name.startswith("."), f"{path}:{lineno}: relative import {name!r}"
        if name.split(".")[0] == "matplotlib":
            assert unit in {"figures", "report", "cli", "commands"}, (
                f"{path}:{lineno}: matplotlib imported outside hydrolab.figures"
            )
        if not name.startswith("hydrolab"):
            continue
        parts = name.split(".")
        if len(parts) == 1:
            target = "__init__"
            assert unit in {"cli", "commands", "report"}, (
                f"{path}:{lineno}: imports the top package"
            )
            continue
        target = parts[1]
        if target == unit:
            continue
        assert target in ALLOWED[unit], f"{path}:{lineno}: {unit} may not import hydrolab.{target}"


def test_no_pickle_loading():
    for path in ROOT.rglob("*.py"):
        text = path.read_text()
        assert "pickle.load" not in text and "allow_pickle=True" not in text, path
