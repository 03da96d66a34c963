"""What a notebook declares to the report: its thesis figures and tables, and the thesis's claims
it tests.

A notebook calls :func:`figure`, :func:`table` and :func:`claim`. Each call displays the item in
the notebook (a captioned figure or table with an HTML anchor such as ``fig-2``, or a verdict
box) and attaches a record to that output's metadata under the key ``"hydrolab"``. The report
builder (:mod:`hydrolab.report.build`) reads those records from the executed notebooks to write
the contents page: every figure and table by thesis number with a thumbnail and a link to its
place, and the claims table. Nothing is kept in module state, so a notebook run outside the
report shows the same captions and the builder needs no side channel.

Example
-------
>>> from hydrolab import report                                      # doctest: +SKIP
>>> report.figure("Fig. 2", fig, caption="Measured vs model, three cases",
...               data="data/fig2_case{1,2,3}.csv", synthetic=True,
...               thesis="cases 1-3 of §2.3 (m, ps as printed)", ours="RMS xp 0.08 mm")
>>> report.claim("exact-tracking", "asymptotically exact position tracking",
...              measured="steady error 0.7 µm", verdict="confirmed")
"""

from __future__ import annotations

import base64
import html
import io

from hydrolab.errors import ParameterError
from hydrolab.report.catalogue import VERDICTS, anchor, normalize_id, title

__all__ = ["figure", "table", "claim", "KEY"]

#: the output-metadata key of the records
KEY = "hydrolab"


def _text(name, value, *, required=True):
    if value is None and not required:
        return None
    if not isinstance(value, str) or (required and not value.strip()):
        raise ParameterError(f"{name} must be a non-empty string, got {value!r}")
    return value.strip()


def _common(item_id, caption, data, synthetic, thesis, ours, seed):
    if not isinstance(synthetic, bool):
        raise ParameterError(f"synthetic must be True or False, got {synthetic!r}")
    if seed is not None and not isinstance(seed, int):
        raise ParameterError(f"seed must be an int or None, got {seed!r}")
    item_id = normalize_id(item_id)
    return {"id": item_id, "anchor": anchor(item_id), "title": title(item_id),
            "caption": _text("caption", caption), "data": _text("data", data),
            "synthetic": synthetic, "thesis": _text("thesis", thesis, required=False),
            "ours": _text("ours", ours, required=False), "seed": seed}


def _caption_html(rec) -> str:
    head = f"<b>{html.escape(rec['id'])}</b>"
    if rec["title"]:
        head += f" — <i>{html.escape(rec['title'])}</i>"
    parts = [f"{head}. {html.escape(rec['caption'])}"]
    src = "synthetic" if rec["synthetic"] else "not synthetic"
    parts.append(f"<br><span class='hl-src'>Data: {html.escape(rec['data'])} ({src})"
                 + (f"; seed {rec['seed']}" if rec["seed"] is not None else "") + ".</span>")
    if rec["thesis"] or rec["ours"]:
        parts.append("<br><span class='hl-cmp'>Thesis: "
                     f"{html.escape(rec['thesis'] or 'gives no value')} · ours: "
                     f"{html.escape(rec['ours'] or '—')}</span>")
    return "".join(parts)


def _png(fig, dpi) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _publish(data, rec):
    from IPython.display import display

    display(data, raw=True, metadata={KEY: rec})


def figure(item_id, fig, *, caption, data, synthetic, thesis=None, ours=None, seed=None,
           dpi=96) -> None:
    """Show a thesis figure with its caption and declare it to the report.

    Parameters
    ----------
    item_id : str
        ``"Fig. N"`` (the thesis's number).
    fig : matplotlib.figure.Figure
        The figure (drawn by :mod:`hydrolab.figures`).
    caption : str
        What it shows.
    data : str
        Which data it was made from (files, experiment names, settings).
    synthetic : bool
        True if the data are synthetic (virtual test bed, simulation), False if measured.
    thesis, ours : str, optional
        The thesis's value or condition and ours beside it, where the thesis gives one.
    seed : int, optional
        The seed of the data or the run.
    dpi : int
        Resolution of the embedded PNG.

    Notes
    -----
    Returns None (so a call ending a cell shows nothing more); the record is attached to the
    output's metadata under ``"hydrolab"``.
    """
    rec = {"kind": "figure", **_common(item_id, caption, data, synthetic, thesis, ours, seed)}
    rec["image_caption"] = rec["caption"]
    png = _png(fig, dpi)
    body = (f"<figure id='{rec['anchor']}' class='hl-item'>"
            f"<img alt='{html.escape(rec['id'])}' src='data:image/png;base64,{png}'>"
            f"<figcaption>{_caption_html(rec)}</figcaption></figure>")
    _publish({"text/html": body, "image/png": png}, rec)


def table(item_id, rows, *, header, caption, data, synthetic, thesis=None, ours=None,
          seed=None, fig=None, fig_caption=None, dpi=96) -> None:
    """Show a thesis table with its caption and declare it to the report.

    Parameters
    ----------
    item_id : str
        ``"Table N"``.
    rows : sequence of sequences
        Cell values (str or numbers); strings may hold inline HTML (typeset units).
    header : sequence of str
        Column titles.
    caption, data, synthetic, thesis, ours, seed
        As in :func:`figure`.
    fig : matplotlib.figure.Figure, optional
        A figure that goes with the table (for example the posterior densities of Table 2):
        shown under it and used as its thumbnail.
    fig_caption : str, optional
        What that figure shows (the README's caption of its thumbnail); default ``caption``.

    Notes
    -----
    Returns None; the record is in the output's metadata.
    """
    header = [str(h) for h in header]
    rows = [list(r) for r in rows]
    if not header or any(len(r) != len(header) for r in rows):
        raise ParameterError(f"table {item_id!r}: every row must have {len(header)} cells")
    rec = {"kind": "table", **_common(item_id, caption, data, synthetic, thesis, ours, seed),
           "header": header, "rows": [[str(c) for c in r] for r in rows[:4]],
           "n_rows": len(rows)}
    if fig is not None:
        rec["image_caption"] = (rec["caption"] if fig_caption is None
                                else _text("fig_caption", fig_caption))
    cells = "".join("<tr>" + "".join(f"<td>{c}</td>" for c in r) + "</tr>" for r in
                    ([str(c) for c in r] for r in rows))
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = (f"<figure id='{rec['anchor']}' class='hl-item hl-table'>"
            f"<figcaption>{_caption_html(rec)}</figcaption>"
            f"<table><thead><tr>{head}</tr></thead><tbody>{cells}</tbody></table>")
    out = {}
    if fig is not None:
        png = _png(fig, dpi)
        body += f"<img alt='{html.escape(rec['id'])}' src='data:image/png;base64,{png}'>"
        if fig_caption is not None:
            body += f"<p class='hl-src'>{html.escape(rec['image_caption'])}</p>"
        out["image/png"] = png
    out["text/html"] = body + "</figure>"
    _publish(out, rec)


def claim(claim_id, statement, *, measured, verdict, reason=None, thesis=None,
          where=None) -> None:
    """State one of the thesis's claims, what we measured and the verdict.

    Parameters
    ----------
    claim_id : str
        A short stable key (``"loadings-2-6"``).
    statement : str
        The claim, in the thesis's words where possible.
    measured : str
        Our measured figure, with units.
    verdict : {"confirmed", "contradicted", "not testable"}
    reason : str, optional
        Required for "contradicted" and "not testable": the measured reason, or why it
        cannot be tested here.
    thesis : str, optional
        The thesis's number, if it gives one.
    where : str, optional
        The figure or table the evidence is in (``"Fig. 45"``).

    Notes
    -----
    Returns None; the record is in the output's metadata.
    """
    if verdict not in VERDICTS:
        raise ParameterError(f"verdict must be one of {', '.join(VERDICTS)}, got {verdict!r}")
    if verdict != "confirmed" and not (isinstance(reason, str) and reason.strip()):
        raise ParameterError(f"claim {claim_id!r}: a {verdict!r} verdict needs a reason")
    key = _text("claim_id", claim_id)
    rec = {"kind": "claim", "id": key, "anchor": "claim-" + "".join(
        c if c.isalnum() else "-" for c in key.lower()),
        "statement": _text("statement", statement), "measured": _text("measured", measured),
        "verdict": verdict, "reason": _text("reason", reason, required=False),
        "thesis": _text("thesis", thesis, required=False),
        "where": normalize_id(where) if where else None}
    body = (f"<div id='{rec['anchor']}' class='hl-claim hl-{verdict.replace(' ', '-')}'>"
            f"<b>Claim</b>: {html.escape(rec['statement'])}"
            + (f" (thesis: {html.escape(rec['thesis'])})" if rec["thesis"] else "")
            + f"<br><b>Measured</b>: {html.escape(rec['measured'])}"
            + f"<br><b>Verdict</b>: {html.escape(verdict)}"
            + (f" — {html.escape(rec['reason'])}" if rec["reason"] else "") + "</div>")
    _publish({"text/html": body,
              "text/plain": f"claim {key}: {verdict} ({rec['measured']})"}, rec)
