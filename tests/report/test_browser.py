"""The report in a real headless browser (Debian's chromium + chromedriver): no console error,
every image decoded, every contents link resolves; a screenshot beside the report. Skipped
when the browser is not installed (`make browser-test` installs it)."""

from __future__ import annotations

import pytest

from hydrolab.report.browser import check_report, find_browser

pytestmark = pytest.mark.skipif(find_browser() is None,
                                reason="chromium/chromedriver not installed "
                                       "(make browser-test installs them)")

_PNG = ("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mP8z8BQDwAEhQGAhKmMIQAAAABJ"
        "RU5ErkJggg==")


def test_checker_catches_what_a_reader_would_see(tmp_path):
    (tmp_path / "index.html").write_text(
        "<!doctype html><title>i</title><a href='p.html#here'>ok</a> "
        "<a href='p.html#nowhere'>bad anchor</a> <a href='gone.html'>missing</a> "
        f"<img alt='good' src='data:image/png;base64,{_PNG}'>")
    (tmp_path / "p.html").write_text(
        "<!doctype html><title>p</title><div id='here'></div>"
        "<img alt='broken' src='nothing.png'><script>console.error('boom')</script>")
    res = check_report(tmp_path / "index.html")
    errs = "\n".join(res["errors"])
    assert "p.html: image 'broken' not decoded" in errs
    assert "console" in errs and "boom" in errs
    assert "link to p.html#nowhere: no such anchor" in errs
    assert "link to missing file gone.html" in errs
    assert "#here" not in errs and "'good'" not in errs
    assert (tmp_path / "index.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_fast_report_in_browser(fast_report):
    out, man = fast_report
    res = check_report(out / "index.html")
    assert res["errors"] == []
    assert res["pages"] == 1 + 2 * len(man["notebooks"])
    assert res["images"] > 0 and (out / "index.png").stat().st_size > 1000
