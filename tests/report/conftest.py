"""The fast report, built once per session from the repository's notebooks (each notebook is
executed once per session: tests/conftest.py memoizes them)."""

from __future__ import annotations

from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def fast_report(tmp_path_factory):
    from hydrolab.report.build import build_report

    out = tmp_path_factory.mktemp("report")
    manifest = build_report(ROOT / "notebooks", out, fast=True, data_dir=ROOT / "data",
                            timeout=600, progress=lambda s: None)
    return out, manifest
