"""Make nbconvert's HTML open offline: no script, style or font fetched from the network.

nbconvert's ``lab`` template loads require.js, MathJax and mermaid from CDNs. The report's pages
are static (figures are embedded PNGs, tables HTML), so every ``<script>`` is dropped, any
``<link>``/``@import`` to a remote address removed, and the notebooks' TeX math (``$…$``,
``$$…$$`` in Markdown cells) is rendered beforehand by matplotlib's mathtext into embedded SVG
images — the same typesetting as the figures' labels, with no JavaScript.
"""

from __future__ import annotations

import base64
import html
import io
import re

__all__ = ["strip_remote", "render_math", "remote_references"]

_SCRIPT = re.compile(r"<script\b[^>]*>.*?</script\s*>", re.IGNORECASE | re.DOTALL)
_REMOTE_LINK = re.compile(r"<link\b[^>]*href\s*=\s*['\"](?:https?:)?//[^>]*>", re.IGNORECASE)
_REMOTE_IMPORT = re.compile(r"@import\s+(?:url\()?['\"]?(?:https?:)?//[^;]*;", re.IGNORECASE)
_REMOTE_ATTR = re.compile(r"\b(?:src|href)\s*=\s*['\"]((?:https?:)?//[^'\"]+)['\"]|"
                          r"url\(\s*['\"]?((?:https?:)?//[^)'\"]+)", re.IGNORECASE)
_LOADING_ATTR = re.compile(r"<(?:script|link|img|iframe|source|video|audio|embed|object)\b[^>]*>",
                           re.IGNORECASE)


def strip_remote(page: str) -> str:
    """Remove every ``<script>`` element, remote ``<link>`` and remote CSS ``@import``."""
    page = _SCRIPT.sub("", page)
    page = _REMOTE_LINK.sub("", page)
    return _REMOTE_IMPORT.sub("", page)


def remote_references(page: str) -> list[str]:
    """The remote addresses a browser would *load* for ``page`` (scripts, styles, images,
    frames, CSS ``url()``); plain ``<a href>`` links are not loads and are not listed."""
    found = []
    for tag in _LOADING_ATTR.findall(page):
        found += [a or b for a, b in _REMOTE_ATTR.findall(tag)]
    for style in re.findall(r"<style\b[^>]*>(.*?)</style>", page, re.IGNORECASE | re.DOTALL):
        found += [b for a, b in _REMOTE_ATTR.findall(style) if b]
        found += re.findall(r"@import\s+['\"]((?:https?:)?//[^'\"]+)", style)
    return found


_DISPLAY = re.compile(r"\$\$(.+?)\$\$", re.DOTALL)
_INLINE = re.compile(r"(?<![\\$])\$(?!\$)([^$\n]+?)(?<!\\)\$")
_CODE = re.compile(r"(```.*?```|`[^`\n]*`)", re.DOTALL)


def _svg(tex: str, size: float) -> str | None:
    from matplotlib import mathtext  # noqa: F401  (mathtext parses; the backend draws)
    from matplotlib.figure import Figure

    fig = Figure()
    text = fig.text(0, 0, f"${tex}$", fontsize=size)
    buf = io.BytesIO()
    try:
        fig.savefig(buf, format="svg", bbox_inches="tight", pad_inches=0.02, transparent=True)
    except ValueError:   # mathtext could not parse it: keep the source text
        return None
    del text
    data = base64.b64encode(buf.getvalue()).decode("ascii")
    return (f"<img class='hl-math' alt='{html.escape(tex, quote=True)}' "
            f"src='data:image/svg+xml;base64,{data}'>")


def render_math(markdown: str) -> str:
    """Replace ``$$…$$`` and ``$…$`` outside code spans by embedded mathtext SVG images."""
    parts = _CODE.split(markdown)
    for i in range(0, len(parts), 2):   # even parts are outside code
        seg = parts[i]
        seg = _DISPLAY.sub(lambda m: (f"\n\n<p style='text-align:center'>{s}</p>\n\n"
                                      if (s := _svg(m.group(1).strip(), 14)) else m.group(0)),
                           seg)
        seg = _INLINE.sub(lambda m: s if (s := _svg(m.group(1), 11)) else m.group(0), seg)
        parts[i] = seg
    return "".join(parts)
