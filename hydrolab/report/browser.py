"""Open the built report in a real headless browser and check it as a reader would.

Drives Debian's ``chromium`` through ``chromedriver`` with the W3C WebDriver protocol (plain JSON
over HTTP to a local port; no client library). For the contents page and every page it links
to: no console error, every image decoded (``naturalWidth > 0``), every link target present
(the page exists and, for ``page#anchor``, the anchor is on it). Writes a screenshot of the
first page beside the report.

Command line (``make browser-test``)::

    python -m hydrolab.report.browser reports/index.html
"""

from __future__ import annotations

import base64
import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path
from urllib.parse import unquote, urlsplit

from hydrolab.io.atomic import write_bytes_atomic

__all__ = ["BROWSER_ARGS", "find_browser", "check_report"]

#: the flags of a quiet, isolated headless run (a fresh --user-data-dir is added)
BROWSER_ARGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run",
                "--disable-dev-shm-usage", "--window-size=1280,1600")

_IMAGES_JS = """
const done = arguments[arguments.length - 1];
const imgs = Array.from(document.images);
Promise.all(imgs.map(i => i.decode().then(() => [i.getAttribute('alt') || i.src.slice(0, 60),
  i.naturalWidth]).catch(() => [i.getAttribute('alt') || i.src.slice(0, 60), 0])))
  .then(r => done(r));
"""
_LINKS_JS = "return Array.from(document.querySelectorAll('a[href]')).map(a => a.href);"
_ANCHOR_JS = "return document.getElementById(arguments[0]) !== null;"


def find_browser() -> tuple[str, str] | None:
    """``(chromium, chromedriver)`` paths, or None when either is missing."""
    b = shutil.which("chromium") or shutil.which("chromium-browser")
    d = shutil.which("chromedriver")
    return (b, d) if b and d else None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class _Driver:
    def __init__(self, browser, driver, profile):
        self.port = _free_port()
        self.proc = subprocess.Popen([driver, f"--port={self.port}"], stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL)
        self.base = f"http://127.0.0.1:{self.port}"
        for _ in range(100):
            try:
                if self._call("GET", "/status")["value"].get("ready"):
                    break
            except (OSError, urllib.error.URLError, ValueError):
                pass
            time.sleep(0.1)
        caps = {"capabilities": {"alwaysMatch": {
            "browserName": "chrome", "goog:loggingPrefs": {"browser": "ALL"},
            "goog:chromeOptions": {"binary": browser,
                                   "args": [*BROWSER_ARGS, f"--user-data-dir={profile}"]}}}}
        self.sid = self._call("POST", "/session", caps)["value"]["sessionId"]

    def _call(self, method, path, body=None):
        data = None if body is None else json.dumps(body).encode()
        req = urllib.request.Request(self.base + path, data=data, method=method,
                                     headers={"Content-Type": "application/json"})
        try:
            with urllib.request.urlopen(req, timeout=120) as r:
                return json.loads(r.read() or b"{}")
        except urllib.error.HTTPError as exc:
            raise RuntimeError(f"webdriver {method} {path}: {exc.read()[:300]!r}") from None

    def s(self, method, path, body=None):
        return self._call(method, f"/session/{self.sid}{path}", body)["value"]

    def close(self):
        try:
            self._call("DELETE", f"/session/{self.sid}")
        except (OSError, RuntimeError, urllib.error.URLError):
            pass
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def _page_file(url: str) -> Path | None:
    parts = urlsplit(url)
    return Path(unquote(parts.path)) if parts.scheme == "file" else None


def _link_targets(links, errors: list):
    """The local files the contents page links to, each with the anchors asked of it, and
    the number of local links; a link to a missing file is added to ``errors``."""
    targets: dict[Path, set] = {}
    n_links = 0
    for url in links:
        f = _page_file(url)
        if f is None:
            continue   # an outside link is not a load; the pages contain none anyway
        n_links += 1
        frag = unquote(urlsplit(url).fragment)
        if not f.exists():
            errors.append(f"index.html: link to missing file {f.name}")
            continue
        targets.setdefault(f, set())
        if frag:
            targets[f].add(frag)
    return targets, n_links


def check_report(index, *, screenshot=None, follow: bool = True) -> dict:
    """Open ``index`` (the contents page) and every page it links to; check each.

    Parameters
    ----------
    index : path
        ``reports/index.html``.
    screenshot : path, optional
        Where to write the PNG of the first page (default ``index.png`` beside it).
    follow : bool
        Also open and check the linked report pages.

    Returns
    -------
    dict
        ``{"pages": n, "images": n, "links": n, "errors": [str]}`` — an empty ``errors`` is
        a pass: console errors, undecoded images, links to missing pages or anchors.

    Raises
    ------
    FileNotFoundError
        If the browser or its driver is not installed, or ``index`` does not exist.
    """
    index = Path(index).resolve()
    if not index.is_file():
        raise FileNotFoundError(f"{index}: no report to open")
    found = find_browser()
    if found is None:
        raise FileNotFoundError("chromium and chromedriver are not installed "
                                "(apt-get install -y chromium chromium-driver)")
    screenshot = index.with_suffix(".png") if screenshot is None else Path(screenshot)
    errors, n_img, pages = [], 0, {}
    with tempfile.TemporaryDirectory(prefix="hydrolab-browser-") as profile:
        drv = _Driver(*found, profile)
        try:
            def visit(path: Path) -> list[str]:
                nonlocal n_img
                drv.s("POST", "/url", {"url": path.as_uri()})
                imgs = drv.s("POST", "/execute/async", {"script": _IMAGES_JS, "args": []})
                n_img += len(imgs)
                errors.extend(f"{path.name}: image {alt!r} not decoded" for alt, w in imgs
                              if not w)
                for entry in drv.s("POST", "/se/log", {"type": "browser"}):
                    if entry.get("level") == "SEVERE":
                        errors.append(f"{path.name}: console: {entry.get('message')}")
                return drv.s("POST", "/execute/sync", {"script": _LINKS_JS, "args": []})

            links = visit(index)
            shot = base64.b64decode(drv.s("GET", "/screenshot"))
            write_bytes_atomic(screenshot, shot)
            pages[index] = True
            targets, n_links = _link_targets(links, errors)
            for f, frags in targets.items():
                if f.suffix != ".html":
                    continue
                if f != index:
                    if not follow:
                        continue
                    visit(f)
                    pages[f] = True
                else:
                    drv.s("POST", "/url", {"url": index.as_uri()})
                for frag in sorted(frags):
                    if not drv.s("POST", "/execute/sync", {"script": _ANCHOR_JS,
                                                           "args": [frag]}):
                        errors.append(f"index.html: link to {f.name}#{frag}: no such anchor")
        finally:
            drv.close()
    return {"pages": len(pages), "images": n_img, "links": n_links, "errors": errors,
            "screenshot": str(screenshot)}


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    index = Path(argv[0] if argv else "reports/index.html")
    try:
        res = check_report(index)
    except FileNotFoundError as exc:
        print(f"browser-test: {exc}", file=sys.stderr)
        return 2
    for e in res["errors"]:
        print("FAIL", e)
    print(f"browser-test: {res['pages']} pages, {res['images']} images, {res['links']} links, "
          f"{len(res['errors'])} problems; screenshot {res['screenshot']}")
    return 1 if res["errors"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
