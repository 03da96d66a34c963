"""``hydrolab report``: run every notebook headless and build the HTML report."""

from __future__ import annotations

from pathlib import Path

ORDER = 90


def register(sub):
    p = sub.add_parser("report", help="run the notebooks headless and build the HTML report",
                       description="Execute notebooks/*.ipynb in order and write one HTML page "
                                   "each, an index and a manifest into --out.")
    p.add_argument("--notebooks", default="notebooks", help="folder of notebooks")
    p.add_argument("--data", default="data", help="data folder (hashed into the manifest)")
    p.add_argument("--out", default="reports", help="output folder")
    p.add_argument("--fast", action="store_true", help="fast mode (HYDROLAB_FAST=1)")
    p.set_defaults(func=run)


def run(args) -> int:
    from hydrolab.errors import ParameterError
    from hydrolab.report.build import build_report

    nbdir = Path(args.notebooks)
    if not nbdir.is_dir() or not list(nbdir.glob("*.ipynb")):
        raise ParameterError(f"--notebooks {args.notebooks!r}: no notebooks found")
    manifest = build_report(nbdir, args.out, fast=args.fast, data_dir=args.data)
    print(f"wrote {args.out}/index.html ({len(manifest['notebooks'])} notebooks)")
    return 0
