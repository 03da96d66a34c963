"""Pages open offline: scripts and remote styles are removed, math is pre-rendered."""

from __future__ import annotations

from hydrolab.report.offline import remote_references, render_math, strip_remote

PAGE = """<html><head>
<script src="https://cdnjs.example/require.js"></script>
<script type="text/x-mathjax-config">MathJax.Hub.Config({});</script>
<link rel="stylesheet" href="https://fonts.example/css?family=Roboto">
<link rel="stylesheet" href="local.css">
<style>@import url("https://cdn.example/a.css"); .x{color:red}</style>
</head><body><a href="https://example.org/doc">a plain link</a>
<img src="//cdn.example/logo.png"><img src="data:image/png;base64,AAAA"></body></html>"""


def test_remote_references_found_then_stripped():
    found = remote_references(PAGE)
    assert set(found) == {"https://cdnjs.example/require.js", "https://fonts.example/css?family"
                          "=Roboto", "https://cdn.example/a.css", "//cdn.example/logo.png"}
    clean = strip_remote(PAGE)
    assert "<script" not in clean and "local.css" in clean and ".x{color:red}" in clean
    # the remote image is content, not page chrome: it stays reported (the report has none)
    assert remote_references(clean) == ["//cdn.example/logo.png"]
    assert "https://example.org/doc" in clean        # a link is not a load


def test_render_math_outside_code_only():
    md = "Eq. 1: $\\ddot u_s = \\omega_n^2 (k u - u_s)$ and `cost $x$` and $$\\int e^2 dt$$"
    out = render_math(md)
    assert out.count("data:image/svg+xml;base64,") == 2
    assert "`cost $x$`" in out                      # code span untouched
    assert render_math("price 5 $ and 6 $") .count("svg") <= 1   # tolerant of plain dollars
