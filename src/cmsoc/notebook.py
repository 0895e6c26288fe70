"""Notebook rendering: the results' ``_repr_html_`` (Jupyter shows a table instead of a repr).

Every result with a ``to_frame()`` renders that frame under a one-line caption; pandas is imported
only when a notebook asks.
"""

from __future__ import annotations

from html import escape

MAX_ROWS = 60           # rows shown in a notebook (the frame itself has them all)


def frame_html(frame, caption: str, notes=()) -> str:
    """``frame`` as an HTML table under ``caption`` (and the notes below it), at most MAX_ROWS rows."""
    body = frame.to_html(index=False, max_rows=MAX_ROWS, float_format=lambda v: f"{v:.4g}", na_rep="–",
                         border=0)
    extra = "".join(f"<p><small>{escape(n)}</small></p>" for n in notes if n)
    return f"<div><p><b>{escape(caption)}</b></p>{body}{extra}</div>"
