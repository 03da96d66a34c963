"""Build the HTML report: run every notebook headless, convert each to HTML, write an index and
a manifest (what ran, how long, the data files' hashes, the package versions)."""

from __future__ import annotations

import hashlib
import html
import json
import platform
import time
from importlib import metadata
from pathlib import Path

from nbconvert import HTMLExporter

from hydrolab.io.atomic import write_text_atomic
from hydrolab.report.notebooks import execute_notebook, read_notebook

PACKAGES = ("numpy", "scipy", "numba", "emcee", "arviz", "statsmodels", "pydoe", "matplotlib")


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def build_report(notebooks_dir, out_dir, *, fast: bool = False, data_dir=None,
                 timeout: int = 1800, progress=print) -> dict:
    """Execute ``notebooks_dir/*.ipynb`` in name order and write ``out_dir``.

    Returns the manifest (also written as ``manifest.json``). Every notebook is read first,
    so an unreadable one stops the build before anything is written; a notebook that fails
    while running stops the build with its error; the pages already written stay.
    """
    notebooks_dir, out_dir = Path(notebooks_dir), Path(out_dir)
    for nb_path in sorted(notebooks_dir.glob("*.ipynb")):
        read_notebook(nb_path)
    out_dir.mkdir(parents=True, exist_ok=True)
    exporter = HTMLExporter()
    entries = []
    for nb_path in sorted(notebooks_dir.glob("*.ipynb")):
        t0 = time.perf_counter()
        progress(f"running {nb_path.name} ...")
        nb = execute_notebook(nb_path, fast=fast, timeout=timeout)
        body, _ = exporter.from_notebook_node(nb)
        page = out_dir / (nb_path.stem + ".html")
        write_text_atomic(page, body)
        entries.append({"notebook": nb_path.name, "html": page.name,
                        "seconds": round(time.perf_counter() - t0, 2)})
    data = []
    if data_dir is not None and Path(data_dir).is_dir():
        for f in sorted(Path(data_dir).rglob("*")):
            if f.is_file() and f.suffix in {".csv", ".cal", ".toml", ".mat", ".nc", ".json"}:
                data.append({"file": str(f.relative_to(data_dir)), "sha256": _sha256(f)})
    versions = {}
    for pkg in ("hydrolab", *PACKAGES):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    manifest = {"built": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "fast": fast,
                "python": platform.python_version(), "versions": versions,
                "notebooks": entries, "data": data}
    write_text_atomic(out_dir / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    items = "\n".join(f'<li><a href="{html.escape(e["html"])}">{html.escape(e["notebook"])}</a>'
                      f' ({e["seconds"]} s)</li>' for e in entries)
    write_text_atomic(out_dir / "index.html", (
        "<!doctype html><meta charset='utf-8'><title>hydrolab report</title>"
        "<h1>hydrolab report</h1><p>Built from the notebooks; data in <code>data/</code> are "
        f"synthetic (see data/README.md). {'Fast mode.' if fast else ''}</p><ol>{items}</ol>"))
    return manifest
