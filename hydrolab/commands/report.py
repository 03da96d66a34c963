"""``hydrolab report``: run every notebook headless and build the HTML report."""

from __future__ import annotations

from pathlib import Path

from hydrolab.commands._common import positive_int

ORDER = 90


def register(sub):
    p = sub.add_parser("report", help="run the notebooks headless and build the HTML report",
                       description="Execute notebooks/*.ipynb in order and write one HTML page "
                                   "each, an index and a manifest into --out.")
    p.add_argument("--notebooks", default="notebooks",
                   help="folder of notebooks (default notebooks)")
    p.add_argument("--data", default="data",
                   help="data folder, hashed into the manifest (default data)")
    p.add_argument("--out", default="reports", help="output folder (default reports)")
    p.add_argument("--fast", action="store_true", help="fast mode (HYDROLAB_FAST=1)")
    p.add_argument("--full", action="store_true",
                   help="thesis-scale settings where a notebook offers them (HYDROLAB_FULL=1)")
    p.add_argument("--no-cache", action="store_true",
                   help="re-execute every notebook even if its inputs are unchanged")
    p.add_argument("--readme-img", metavar="DIR",
                   help="also copy the key figures' thumbnails into DIR (docs/img)")
    p.add_argument("--jobs", type=positive_int, default=1,
                   help="notebooks executed at the same time (default 1)")
    p.add_argument("--readme", metavar="FILE",
                   help="with --readme-img: rewrite FILE's key-results block to show them")
    p.set_defaults(func=run)


def run(args) -> int:
    from hydrolab.errors import ParameterError
    from hydrolab.report.build import build_report

    nbdir = Path(args.notebooks)
    if not nbdir.is_dir() or not list(nbdir.glob("*.ipynb")):
        raise ParameterError(f"--notebooks {args.notebooks!r}: no notebooks found")
    if args.fast and args.full:
        raise ParameterError("--fast and --full exclude each other")
    manifest = build_report(nbdir, args.out, fast=args.fast, data_dir=args.data,
                            full=args.full, cache=not args.no_cache,
                            readme_images=args.readme_img, readme=args.readme,
                            jobs=args.jobs)
    missing = manifest["missing"]
    print(f"wrote {args.out}/index.html ({len(manifest['notebooks'])} notebooks; "
          f"{len(manifest['items'])} thesis figures/tables"
          + (f", missing {', '.join(missing)}" if missing else "") + ")")
    return 0
