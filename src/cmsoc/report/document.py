"""A small report document: headings, text, tables and figures, written as Markdown
(figures beside it as PNG) and as one self-contained HTML page (figures embedded),
both atomically.  Used by the studies; comparison tables follow one layout:
quantity, thesis value, ours, relative difference, note.
"""

from __future__ import annotations

import base64
import html
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .files import atomic_write_bytes, atomic_write_text, fixed_layout


def _fmt(v) -> str:
    if v is None:
        return "–"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (float, np.floating)):
        return "–" if not np.isfinite(v) else f"{v:.4g}"
    return str(v)


def _bold(text: str) -> str:
    """Markdown **bold** as HTML <b> (the same text serves both files)."""
    import re
    return re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", text)


def relative_difference(ours, thesis) -> float | None:
    if ours is None or thesis is None or not isinstance(thesis, (int, float)) or thesis == 0:
        return None
    return (float(ours) - float(thesis)) / abs(float(thesis))


EXTRA_STYLE = (
    "figure{margin:1em 0}.decision{border:1px solid #ddd;border-radius:6px;padding:8px 12px;margin:10px 0;"
    "display:flex;gap:16px;flex-wrap:wrap}.decision h3{margin:0 0 6px 0;font-size:16px}"
    ".decision .pic{flex:0 0 430px}.decision .facts{flex:1 1 420px;font-size:14px}"
    ".decision p{margin:4px 0}.bar{display:flex;align-items:center;gap:6px;font-size:13px;margin:2px 0}"
    ".bar span{white-space:nowrap}.bar .muted{white-space:normal}.bar .name{width:150px;flex:0 0 150px}.bar .track{position:relative;width:200px;height:12px;background:#f0f0f0;"
    "border:1px solid #ccc}.bar .fill{position:absolute;left:0;top:0;bottom:0}"
    ".bar .one{position:absolute;left:66.7%;top:-3px;bottom:-3px;border-left:2px solid #000}"
    ".over{color:#a50026;font-weight:bold}.ok{color:#1a7837;font-weight:bold}.muted{color:#666;font-size:13px}"
    ".reason{margin:0.6em 0 0 0}")


@dataclass
class Document:
    title: str
    blocks: list = field(default_factory=list)       # ("h"|"p"|"table"|"figure", payload)

    def heading(self, text: str) -> None:
        self.blocks.append(("h", text))

    def text(self, text: str) -> None:
        self.blocks.append(("p", text))

    def table(self, header: list[str], rows: list[list], id: str | None = None) -> None:
        """A table; ``id`` names it in the HTML (``<table id=...>``)."""
        self.blocks.append(("table", (header, rows, id)))

    def comparison(self, rows: list[tuple]) -> None:
        """rows: (quantity, thesis, ours, note) — the relative difference is computed."""
        out = []
        for q, thesis, ours, *note in rows:
            rd = relative_difference(ours, thesis)
            out.append([q, thesis, ours, None if rd is None else f"{100 * rd:+.2f} %", note[0] if note else ""])
        self.table(["quantity", "thesis", "ours", "rel. difference", "note"], out)

    def raw(self, html_text: str = "", md_text: str = "") -> None:
        """A block written as given: ``html_text`` into the page, ``md_text`` into report.md (either may be
        empty).  A page with interactive figures (:mod:`.interactive`) carries plotly.js once."""
        self.blocks.append(("raw", (html_text, md_text)))

    def figure(self, name: str, fig, caption: str = "", html_text: str | None = None) -> None:
        """A matplotlib figure: a PNG beside report.md; in the page the PNG embedded, or ``html_text`` in
        its place (an interactive figure; "" leaves it out of the page)."""
        buf = io.BytesIO()
        with fixed_layout(fig, 110) as crop:      # laid out once, drawn once
            fig.savefig(buf, format="png", dpi=110, bbox_inches=crop, pil_kwargs={"compress_level": 3})
        if getattr(fig.canvas, "manager", None) is not None:     # made by pyplot (a study script)
            import matplotlib.pyplot as plt
            plt.close(fig)
        # a figure made without pyplot is freed with its last reference (clearing it costs more than drawing)
        self.blocks.append(("figure", (name, buf.getvalue(), caption, html_text)))

    def write(self, folder: str | Path) -> list[Path]:
        folder = Path(folder)
        written = []
        md = [f"# {self.title}", ""]
        parts = [f"<h1>{html.escape(self.title)}</h1>"]
        for kind, payload in self.blocks:
            if kind == "h":
                md += [f"## {payload}", ""]
                parts.append(f"<h2>{html.escape(payload)}</h2>")
            elif kind == "p":
                md += [payload, ""]
                parts.append(f"<p>{_bold(html.escape(payload))}</p>")
            elif kind == "table":
                header, rows, tid = payload
                md.append("| " + " | ".join(header) + " |")
                md.append("|" + "---|" * len(header))
                for r in rows:
                    md.append("| " + " | ".join(_fmt(v).replace("|", "\\|") for v in r) + " |")
                md.append("")
                parts.append((f'<table id="{html.escape(tid)}">' if tid else "<table>") + "<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>" +
                             "".join("<tr>" + "".join(f"<td>{html.escape(_fmt(v))}</td>" for v in r) + "</tr>"
                                     for r in rows) + "</table>")
            elif kind == "raw":
                html_text, md_text = payload
                if md_text:
                    md += [md_text, ""]
                if html_text:
                    parts.append(html_text)
            else:
                name, data, caption, html_text = payload
                written.append(atomic_write_bytes(folder / f"{name}.png", data))
                md += [f"![{caption or name}]({name}.png)", "", f"*{caption}*" if caption else "", ""]
                if html_text is not None:
                    if html_text:
                        parts.append(f"<figure>{html_text}<figcaption>{html.escape(caption)}</figcaption></figure>")
                    continue
                parts.append(f'<figure><img alt="{html.escape(name)}" src="data:image/png;base64,'
                             f'{base64.b64encode(data).decode()}"><figcaption>{html.escape(caption)}</figcaption>'
                             "</figure>")
        style = ("body{font-family:sans-serif;max-width:1100px;margin:2em auto;line-height:1.4}"
                 "table{border-collapse:collapse;font-size:13px;margin:1em 0}td,th{border:1px solid #ccc;"
                 "padding:3px 8px;vertical-align:top}th{background:#f3f3f3}img{max-width:100%}" + EXTRA_STYLE)
        body = "".join(parts)
        script, tail = b"", ""
        if 'class="cmsoc-plot"' in body:
            from .interactive import DRAW, plotly_js
            script, tail = b"<script>" + plotly_js() + b"</script>", DRAW
        written.append(atomic_write_text(folder / "report.md", "\n".join(md) + "\n"))
        head = (f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(self.title)}</title>"
                f"<style>{style}</style>")
        written.append(atomic_write_bytes(folder / "report.html", head.encode() + script +
                                          f"</head><body>{body}{tail}</body></html>\n".encode()))
        return written
