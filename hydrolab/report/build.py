"""Build the HTML report: run every notebook headless, convert each to two offline HTML pages
(code hidden, and "with code"), and write the contents page and the manifest.

The contents page ``index.html`` lists every figure and table of the thesis's index
(:data:`hydrolab.report.catalogue.ITEMS`) by number, with a thumbnail, its caption and links to
its place on both pages, names the ones no notebook produced, shows the claims table (the
records of :func:`hydrolab.report.claim`) and the manifest: git commit, versions, seeds, data
hashes, the steps of ``make reproduce`` and the wall time of each.

A notebook whose content, data, mode and hydrolab source are unchanged since the last build is
not re-executed: its executed copy is kept in ``<out>/.cache`` under that key.
"""

from __future__ import annotations

import base64
import functools
import hashlib
import html
import io
import json
import platform
import shutil
import subprocess
import time
from importlib import metadata
from pathlib import Path

import nbformat

from hydrolab.errors import DataError
from hydrolab.io.atomic import write_bytes_atomic, write_text_atomic
from hydrolab.io.logs import read_log
from hydrolab.plant.options import ModelOptions
from hydrolab.report.catalogue import ITEMS, normalize_id
from hydrolab.report.notebooks import execute_notebook, read_notebook
from hydrolab.report.offline import render_math, strip_remote
from hydrolab.report.register import KEY
from hydrolab.report.steps import file_hash, read_ledger, source_hash

PACKAGES = ("numpy", "scipy", "numba", "emcee", "arviz", "statsmodels", "pydoe", "matplotlib",
            "nbconvert", "nbclient")
DATA_SUFFIXES = {".csv", ".cal", ".toml", ".mat", ".nc", ".json", ".sh", ".md"}
THUMB_PX = 360

#: the key results shown in the README, as (id, file name in docs/img)
README_IMAGES = (("Fig. 2", "fig2.png"), ("Table 2", "table2.png"), ("Fig. 37", "fig37.png"),
                 ("Table 9", "table9.png"), ("Fig. 44", "fig44.png"))

_CSS = """
body{font-family:system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;
max-width:1200px;margin:1.5em auto;padding:0 1em;color:#222;line-height:1.45}
h1{margin-bottom:.2em} table{border-collapse:collapse;margin:.6em 0;font-size:.92em}
td,th{border:1px solid #ccc;padding:.25em .5em;vertical-align:top;text-align:left}
th{background:#f3f3f3} .grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(270px,1fr));
gap:14px} .card{border:1px solid #ddd;border-radius:6px;padding:.6em;background:#fff}
.card img{width:100%;height:auto;border:1px solid #eee}
.card h3{margin:.1em 0 .3em;font-size:1.05em}
.card .t{font-size:.85em;color:#555} .mini{font-size:.72em} .mini td,.mini th{padding:.1em .3em}
.missing{background:#fff6f0;border-color:#e9b48f} .badge{font-size:.75em;padding:.05em .4em;
border-radius:3px;background:#eef;color:#335} .syn{background:#fdf0d5;color:#7a5200}
.v-confirmed{color:#146c2e;font-weight:600} .v-contradicted{color:#a4161a;font-weight:600}
.v-not-testable{color:#666;font-weight:600} code{font-size:.9em}
"""

_PAGE_CSS = """<style>
.hl-item{margin:1em 0;padding:.5em;border-left:3px solid #8aa} .hl-item img{max-width:100%}
.hl-item figcaption{font-size:.93em;margin:.3em 0} .hl-src,.hl-cmp{color:#444;font-size:.95em}
.hl-claim{margin:.8em 0;padding:.5em .7em;border:1px solid #ccc;border-radius:4px}
.hl-confirmed{border-color:#4a9;background:#f2fbf5} .hl-contradicted{border-color:#c55;
background:#fdf3f3} .hl-not-testable{border-color:#aaa;background:#f6f6f6}
.hl-math{vertical-align:middle} .hl-back{font-size:.9em}
</style>"""


def _sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def _git(*args, cwd=None) -> str | None:
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() if out.returncode == 0 else None


def git_state(cwd=None) -> dict:
    """``{"commit", "dirty"}`` of the repository around ``cwd`` (None outside a checkout)."""
    commit = _git("rev-parse", "HEAD", cwd=cwd)
    status = _git("status", "--porcelain", "--untracked-files=no", cwd=cwd)
    return {"commit": commit, "dirty": bool(status) if status is not None else None}


def data_hashes(data_dir) -> list[dict]:
    """``[{"file", "sha256"}]`` of the data files under ``data_dir``."""
    if data_dir is None or not Path(data_dir).is_dir():
        return []
    return [{"file": str(f.relative_to(data_dir)), "sha256": file_hash(f), **_recorded_options(f)}
            for f in sorted(Path(data_dir).rglob("*"))
            if f.is_file() and f.suffix in DATA_SUFFIXES]


def records(nb) -> list[dict]:
    """The report records (:mod:`hydrolab.report.register`) of an executed notebook, each with
    its ``png`` (base64) when the output carried one."""
    out = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        for o in cell.get("outputs", []):
            rec = o.get("metadata", {}).get(KEY)
            if isinstance(rec, dict) and "kind" in rec:
                rec = dict(rec)
                png = o.get("data", {}).get("image/png")
                if png:
                    rec["png"] = png if isinstance(png, str) else "".join(png)
                out.append(rec)
    return out


def _prepare(nb):
    """Markdown math -> embedded SVG (offline), in a copy."""
    nb = nbformat.from_dict(json.loads(json.dumps(nb)))
    for cell in nb.cells:
        if cell.cell_type == "markdown" and "$" in cell.source:
            cell.source = render_math(cell.source)
    return nb


@functools.lru_cache(maxsize=2)
def _exporter(hide_code: bool):
    """One HTML exporter per page kind, reused across notebooks (its templates compile once)."""
    from nbconvert import HTMLExporter

    return HTMLExporter(template_name="lab", exclude_input=hide_code, exclude_input_prompt=True,
                        exclude_output_prompt=True)


def export_pages(nb, stem: str, out_dir: Path) -> tuple[str, str]:
    """Write ``<stem>.html`` (code hidden) and ``<stem>-code.html``; return their names."""
    nb = _prepare(nb)
    names = (f"{stem}.html", f"{stem}-code.html")
    for name, hide in zip(names, (True, False), strict=True):
        body, _ = _exporter(hide).from_notebook_node(nb)
        other = names[1] if hide else names[0]
        nav = (f"<p class='hl-back'><a href='index.html'>← contents</a> · "
               f"<a href='{other}'>{'with code' if hide else 'without code'}</a></p>")
        body = strip_remote(body)
        body = body.replace("</head>", _PAGE_CSS + "</head>", 1)
        body = _insert_after_body(body, nav)
        write_text_atomic(out_dir / name, body)
    return names


def _insert_after_body(page: str, snippet: str) -> str:
    i = page.find("<body")
    if i < 0:
        return snippet + page
    j = page.find(">", i)
    return page[:j + 1] + snippet + page[j + 1:]


def _thumb(png_b64: str) -> bytes:
    from PIL import Image

    im = Image.open(io.BytesIO(base64.b64decode(png_b64)))
    im.thumbnail((THUMB_PX, THUMB_PX))
    buf = io.BytesIO()
    im.save(buf, format="PNG", optimize=True)
    return buf.getvalue()


def _timed_execute(path, fast, timeout, env):
    t0 = time.perf_counter()
    nb = execute_notebook(path, fast=fast, timeout=timeout, env=env)
    return nb, round(time.perf_counter() - t0, 2)


def _expected_seconds(nb_path: Path, cache_dir: Path) -> float:
    """How long ``nb_path`` ran last time (any cached copy, whatever its key), else its
    ``hydrolab_expected_seconds`` metadata, else 0."""
    for old in sorted(cache_dir.glob(f"{nb_path.stem}.*.ipynb")):
        try:
            return float(json.loads(old.read_text())["metadata"]["hydrolab_run_seconds"])
        except (OSError, ValueError, KeyError, TypeError):
            continue
    try:
        return float(json.loads(nb_path.read_text())["metadata"].get(
            "hydrolab_expected_seconds", 0.0))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return 0.0


def _longest_first(paths, cache_dir: Path) -> list:
    """``paths`` ordered longest expected run first (the longest-processing-time rule), so
    that parallel kernels finish close together; ties keep name order."""
    return sorted(paths, key=lambda p: -_expected_seconds(p, cache_dir))


def _notebook_key(nb_path: Path, fast: bool, data: list[dict], full: bool,
                  steps: dict | None = None) -> str:
    """Notebook bytes, mode, data hashes, hydrolab source and the input keys of the steps of
    ``make reproduce`` (a notebook may read a step's output, e.g. notebook 02 the posterior)."""
    step_keys = sorted((k, v.get("key")) for k, v in (steps or {}).items())
    return _sha256_bytes(json.dumps([nb_path.name, file_hash(nb_path), fast, full, data,
                                     source_hash(), step_keys]).encode())


def _recorded_options(path) -> dict:
    """``{"model_options": {...}}`` for an experiment log that records them, else ``{}``."""
    if path.suffix not in (".csv", ".mat"):
        return {}
    try:
        opts = ModelOptions.from_meta(read_log(path).meta, path)
    except DataError:  # not an experiment log (e.g. a calibration session)
        return {}
    return {} if opts is None else {"model_options": opts.to_dict()}


def build_report(notebooks_dir, out_dir, *, fast: bool = False, data_dir=None,
                 timeout: int = 1800, progress=print, cache: bool = True,
                 full: bool = False, readme_images=None, readme=None, jobs: int = 1) -> dict:
    """Execute ``notebooks_dir/*.ipynb`` in name order and write ``out_dir``.

    Parameters
    ----------
    notebooks_dir, out_dir : path
    fast : bool
        ``HYDROLAB_FAST=1`` for the notebooks (CI's size).
    data_dir : path, optional
        Hashed into the manifest and into each notebook's cache key.
    timeout : int
        Seconds allowed per cell.
    progress : callable
        Receives one line per notebook.
    cache : bool
        Reuse a notebook's executed copy when its key (notebook, data, mode, hydrolab source)
        is unchanged.
    full : bool
        ``HYDROLAB_FULL=1`` for the notebooks: thesis-scale settings where a notebook offers
        them (longer runs).
    readme_images : path, optional
        Folder (``docs/img``) where the thumbnails of :data:`README_IMAGES` are copied.
    readme : path, optional
        A README whose key-results block (:func:`update_readme`) is rewritten to show them.
    jobs : int
        Notebooks executed at the same time (separate kernels in separate processes).

    Returns
    -------
    dict
        The manifest (also written as ``manifest.json``). Every notebook is read first, so
        an unreadable one stops the build before anything is written; a notebook that fails
        while running stops the build with its error; the pages already written stay.
    """
    notebooks_dir, out_dir = Path(notebooks_dir), Path(out_dir)
    for nb_path in sorted(notebooks_dir.glob("*.ipynb")):
        read_notebook(nb_path)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "img").mkdir(exist_ok=True)
    cache_dir = out_dir / ".cache"
    cache_dir.mkdir(exist_ok=True)
    data = data_hashes(data_dir)
    entries, recs = [], []
    paths = sorted(notebooks_dir.glob("*.ipynb"))
    steps = read_ledger(out_dir / "steps.json")
    keys = {p: _notebook_key(p, fast, data, full, steps) for p in paths}
    cached = {p: cache_dir / f"{p.stem}.{keys[p][:16]}.ipynb" for p in paths}
    todo = [p for p in paths if not (cache and cached[p].exists())]
    env = {"HYDROLAB_FULL": "1"} if full else None
    executed, seconds = {}, {}
    if jobs > 1 and len(todo) > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        order = _longest_first(todo, cache_dir)
        progress(f"running {', '.join(p.name for p in order)} ({jobs} at a time) ...")
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futs = {pool.submit(_timed_execute, p, fast, timeout, env): p for p in order}
            for fut in as_completed(futs):
                p = futs[fut]
                executed[p], seconds[p] = fut.result()
                progress(f"{p.name}: executed in {seconds[p]} s")
    for nb_path in paths:
        key = keys[nb_path]
        reused = nb_path not in todo
        if reused:
            progress(f"{nb_path.name}: unchanged (key {key[:12]}), reusing the executed copy")
            nb = nbformat.read(cached[nb_path], as_version=4)
            run_s = nb.metadata.get("hydrolab_run_seconds")
        else:
            if nb_path not in executed:
                progress(f"running {nb_path.name} ...")
                executed[nb_path], seconds[nb_path] = _timed_execute(nb_path, fast, timeout,
                                                                     env)
            nb, run_s = executed.pop(nb_path), seconds[nb_path]
            nb.metadata["hydrolab_run_seconds"] = run_s
            for old in cache_dir.glob(f"{nb_path.stem}.*.ipynb"):
                old.unlink()
            write_text_atomic(cached[nb_path], nbformat.writes(nb))
        page, code_page = export_pages(nb, nb_path.stem, out_dir)
        for rec in records(nb):
            rec.update(notebook=nb_path.stem, page=page, code_page=code_page)
            recs.append(rec)
        entries.append({"notebook": nb_path.name, "html": page, "html_code": code_page,
                        "seconds": 0.0 if reused else run_s, "cached": reused, "key": key,
                        "executed_seconds": run_s})
    items = _write_images(recs, out_dir)
    versions = {}
    for pkg in ("hydrolab", *PACKAGES):
        try:
            versions[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            versions[pkg] = None
    manifest = {"built": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()), "fast": fast,
                "full": full, "git": git_state(notebooks_dir), "python": platform.python_version(),
                "versions": versions, "notebooks": entries, "data": data,
                "steps": {k: {kk: v for kk, v in s.items() if kk != "inputs"}
                          | {"inputs": len(s.get("inputs", {}))} for k, s in steps.items()},
                "seeds": sorted([i, s] for i, s in {(r["id"], r["seed"]) for r in recs
                                 if r.get("seed") is not None}),
                "items": {i: [{"notebook": r["notebook"], "page": r["page"],
                               "anchor": r["anchor"], "title": r.get("title"),
                               "ours": r.get("ours"), "thumb": r.get("thumb"),
                               "image_caption": r.get("image_caption")}
                              for r in rs] for i, rs in items.items()},
                "missing": [i for i, _t, _nb in ITEMS if i not in items],
                "claims": [{k: r[k] for k in ("id", "statement", "thesis", "measured",
                                              "verdict", "reason", "where", "notebook")}
                           for r in recs if r["kind"] == "claim"],
                "model_options": ModelOptions().to_dict()}
    write_text_atomic(out_dir / "manifest.json", json.dumps(manifest, indent=2) + "\n")
    write_text_atomic(out_dir / "index.html", _index(manifest, items, recs))
    if readme_images is not None:
        copy_readme_images(out_dir, readme_images, items)
        if readme is not None:
            update_readme(readme, readme_images, manifest)
    return manifest


def _write_images(recs, out_dir: Path) -> dict:
    """Write ``img/<anchor>.png`` and ``img/<anchor>-thumb.png`` of each figure/table record;
    return ``{id: [records]}`` in registration order."""
    items: dict[str, list] = {}
    for r in recs:
        if r["kind"] not in ("figure", "table"):
            continue
        items.setdefault(r["id"], []).append(r)
        png = r.pop("png", None)
        if png:
            suffix = "" if len(items[r["id"]]) == 1 else f"-{len(items[r['id']])}"
            name = f"{r['anchor']}{suffix}"
            write_bytes_atomic(out_dir / "img" / f"{name}.png", base64.b64decode(png))
            write_bytes_atomic(out_dir / "img" / f"{name}-thumb.png", _thumb(png))
            r["image"] = f"img/{name}.png"
            r["thumb"] = f"img/{name}-thumb.png"
    return items


def copy_readme_images(out_dir, dest, items=None) -> list[str]:
    """Copy the thumbnails of :data:`README_IMAGES` into ``dest``; return the files written."""
    out_dir, dest = Path(out_dir), Path(dest)
    if items is None:
        man = json.loads((out_dir / "manifest.json").read_text())
        items = man["items"]
    dest.mkdir(parents=True, exist_ok=True)
    written = []
    for item_id, name in README_IMAGES:
        thumb = _shown(items[item_id]).get("thumb") if items.get(item_id) else None
        if thumb and (out_dir / thumb).exists():
            shutil.copyfile(out_dir / thumb, dest / name)
            written.append(str(dest / name))
    return written


README_START = "<!-- key-results:start (rewritten by make reproduce) -->"
README_END = "<!-- key-results:end -->"


def _shown(recs) -> dict:
    """The record whose thumbnail stands for an item (the first with one)."""
    return next((r for r in recs if r.get("thumb")), recs[0])


def _md_cell(text) -> str:
    return (text or "").replace("|", "\\|").replace("\n", " ")


def update_readme(readme, img_dir, manifest) -> bool:
    """Rewrite the block between :data:`README_START` and :data:`README_END` of ``readme``:
    one small image per key result present in ``img_dir``, captioned with what that image shows
    (the notebook's caption of the figure, the same text as on the report page) and our
    figure beside it.
    Returns False (and changes nothing) when the file has no such block."""
    readme, img_dir = Path(readme), Path(img_dir)
    text = readme.read_text(encoding="utf-8")
    if README_START not in text or README_END not in text:
        return False
    rel = img_dir.resolve().relative_to(readme.resolve().parent)
    rows = []
    for item_id, name in README_IMAGES:
        if not (img_dir / name).exists() or item_id not in manifest["items"]:
            continue
        rec = _shown(manifest["items"][item_id])
        if not rec.get("thumb"):
            continue
        rows.append(f"| **{item_id}** — {_md_cell(rec.get('title'))} | "
                    f"![{item_id}]({(rel / name).as_posix()}) | "
                    f"{_md_cell(rec.get('image_caption'))} | {_md_cell(rec.get('ours'))} |")
    block = ("\n| result | image | what the image shows | ours |\n|---|---|---|---|\n"
             + "\n".join(rows) + "\n"
             if rows else "\n_No key result yet: run `make reproduce`._\n")
    a = text.index(README_START) + len(README_START)
    b = text.index(README_END)
    write_text_atomic(readme, text[:a] + block + text[b:])
    return True


def _e(x) -> str:
    return html.escape("" if x is None else str(x))


def _card(item_id, title, owner, rs) -> str:
    if not rs:
        return (f"<div class='card missing' id='c-{_e(item_id)}'><h3>{_e(item_id)}</h3>"
                f"<div class='t'>{_e(title)}</div><p><b>missing</b>: not produced by "
                f"<code>{_e(owner)}.ipynb</code> in this build.</p></div>")
    r0 = next((r for r in rs if r.get("thumb")), rs[0])
    if r0.get("thumb"):
        thumb = f"<a href='{_e(r0['page'])}#{_e(r0['anchor'])}'><img src='{_e(r0['thumb'])}' " \
                f"alt='{_e(item_id)} thumbnail'></a>"
    else:
        head = "".join(f"<th>{_e(h)}</th>" for h in r0.get("header", []))
        body = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in row) + "</tr>"
                       for row in r0.get("rows", []))
        more = r0.get("n_rows", 0) - len(r0.get("rows", []))
        thumb = (f"<table class='mini'><tr>{head}</tr>{body}</table>"
                 + (f"<div class='t'>… {more} more rows</div>" if more > 0 else ""))
    links = " · ".join(
        f"<a href='{_e(r['page'])}#{_e(r['anchor'])}'>{_e(r['notebook'])}</a> "
        f"(<a href='{_e(r['code_page'])}#{_e(r['anchor'])}'>with code</a>)" for r in rs)
    syn = ("<span class='badge syn'>synthetic</span>" if r0["synthetic"]
           else "<span class='badge'>not synthetic</span>")
    cmp_ = ""
    if r0.get("thesis") or r0.get("ours"):
        cmp_ = (f"<div class='t'>thesis: {_e(r0.get('thesis') or '—')}<br>"
                f"ours: {_e(r0.get('ours') or '—')}</div>")
    return (f"<div class='card' id='c-{_e(item_id)}'><h3>{_e(item_id)} {syn}</h3>"
            f"<div class='t'>{_e(title)}</div>{thumb}<div class='t'>{_e(r0['caption'])}</div>"
            f"{cmp_}<div class='t'>{links}</div></div>")


def _reuse(entry) -> str:
    if entry["cached"]:
        return f"reused (unchanged; executed in {entry['executed_seconds']} s)"
    return "executed"


def _index(man, items, recs) -> str:
    catalogue_ids = {i for i, _t, _nb in ITEMS}
    cards = [_card(i, t, nb, items.get(i, [])) for i, t, nb in ITEMS]
    extra = [_card(i, rs[0].get("title") or "", rs[0]["notebook"], rs)
             for i, rs in items.items() if i not in catalogue_ids]
    claims = [r for r in recs if r["kind"] == "claim"]
    crow = []
    for r in claims:
        where = ""
        if r.get("where"):
            w = normalize_id(r["where"])
            tgt = items.get(w)
            where = (f"<a href='{_e(tgt[0]['page'])}#{_e(tgt[0]['anchor'])}'>{_e(w)}</a>"
                     if tgt else _e(w))
        v = r["verdict"]
        crow.append(f"<tr><td>{_e(r['statement'])}</td><td>{_e(r.get('thesis') or '—')}</td>"
                    f"<td>{_e(r['measured'])}</td><td class='v-{v.replace(' ', '-')}'>{_e(v)}"
                    f"</td><td>{_e(r.get('reason') or '')}</td><td>{where} "
                    f"<a href='{_e(r['page'])}#{_e(r['anchor'])}'>{_e(r['notebook'])}</a>"
                    "</td></tr>")
    ctable = ("<table><tr><th>claim of the thesis</th><th>thesis</th><th>measured here</th>"
              "<th>verdict</th><th>reason</th><th>evidence</th></tr>" + "".join(crow)
              + "</table>") if crow else "<p>No claim was recorded in this build.</p>"
    nbrows = "".join(
        f"<tr><td><a href='{_e(e['html'])}'>{_e(e['notebook'])}</a> (<a href='"
        f"{_e(e['html_code'])}'>with code</a>)</td><td>{e['seconds']}</td><td>"
        f"{_reuse(e)}"
        f"</td><td><code>{_e(e['key'][:12])}</code></td></tr>" for e in man["notebooks"])
    steps = "".join(
        f"<tr><td>{_e(k)}</td><td>{_e(s.get('seconds'))}</td><td>"
        f"{'reused (inputs unchanged)' if s.get('skipped') else 'ran'}</td><td>"
        f"<code>{_e(str(s.get('key', ''))[:12])}</code></td><td>{_e(s.get('inputs'))} files"
        "</td></tr>" for k, s in man["steps"].items())
    vers = "".join(f"<tr><td>{_e(k)}</td><td>{_e(v)}</td></tr>"
                   for k, v in {"python": man["python"], **man["versions"]}.items())
    seeds = ", ".join(f"{_e(i)}: {_e(s)}" for i, s in man["seeds"]) or "—"
    dat = "".join(f"<tr><td><code>{_e(d['file'])}</code></td><td><code>{_e(d['sha256'][:16])}"
                  "</code></td></tr>" for d in man["data"])
    git = man["git"]
    dirty = " (with uncommitted changes)" if git["dirty"] else ""
    commit = (f"<code>{_e(git['commit'])}</code>{dirty}"
              if git.get("commit") else "not a git checkout")
    missing = man["missing"]
    n_cat = len(ITEMS)
    mode = "fast mode (HYDROLAB_FAST=1)" if man["fast"] else (
        "full mode (thesis-scale settings)" if man["full"] else "default mode")
    toc = ("<ul><li><a href='#claims'>Claims of the thesis</a></li><li><a href='#items'>"
           "Figures and tables</a></li><li><a href='#notebooks'>Notebooks</a></li>"
           "<li><a href='#manifest'>Manifest</a></li></ul>")
    return (
        "<!doctype html><html lang='en'><head><meta charset='utf-8'>"
        "<meta name='viewport' content='width=device-width,initial-scale=1'>"
        f"<title>hydrolab — reproduction report</title><style>{_CSS}</style></head><body>"
        "<h1>hydrolab — reproduction report</h1>"
        "<p>Figures, tables and claims of H. Roozbahani, <i>Novel control, haptic and "
        "calibration methods for teleoperated electrohydraulic servo systems</i> (LUT, 2015), "
        "recomputed by hydrolab. The data bundled in <code>data/</code> are <b>synthetic</b> "
        "(virtual test bed, recorded seed and truth; see <code>data/README.md</code>), never "
        f"measurements. Built {_e(man['built'])}, {mode}, commit {commit}.</p>{toc}"
        f"<h2 id='claims'>Claims of the thesis</h2>{ctable}"
        f"<h2 id='items'>Figures and tables</h2><p>{n_cat - len(missing)} of the {n_cat} "
        "computable figures and tables of the thesis are in this build"
        + (f"; missing: {_e(', '.join(missing))}" if missing else "") + ".</p>"
        f"<div class='grid'>{''.join(cards + extra)}</div>"
        "<h2 id='notebooks'>Notebooks</h2><table><tr><th>page</th><th>wall time (s)</th>"
        f"<th>this build</th><th>key</th></tr>{nbrows}</table>"
        "<h2 id='manifest'>Manifest</h2>"
        "<p>The full manifest is <a href='manifest.json'>manifest.json</a>.</p>"
        "<h3>Steps of <code>make reproduce</code></h3>"
        + (f"<table><tr><th>step</th><th>wall time of its last run (s)</th><th>this build</th>"
           f"<th>input key</th><th>inputs</th></tr>{steps}</table>" if steps else
           "<p>No step ledger (the report was built on its own).</p>")
        + f"<h3>Seeds</h3><p>{seeds}</p>"
        f"<h3>Versions</h3><table>{vers}</table>"
        f"<h3>Data (SHA-256)</h3><table>{dat}</table></body></html>")
