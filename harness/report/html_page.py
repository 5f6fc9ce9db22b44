"""HTML writer of the report document: one self-contained page (inline CSS, no scripts) with relative image links."""

from __future__ import annotations

import re
from html import escape

from harness.report.document import Document, Figure, ImageGrid, Paragraph, Table

STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 0 auto; max-width: 1200px;
       padding: 1em 2em; color: #1d1d1f; line-height: 1.45; }
h1 { margin-bottom: 0.2em; } h2 { border-bottom: 1px solid #ccd; padding-bottom: 0.2em; margin-top: 2em; }
nav { background: #f4f5f8; padding: 0.6em 1em; border-radius: 6px; display: flex; flex-wrap: wrap; gap: 0.3em 1.2em; }
nav a { white-space: nowrap; }
.scroll { overflow-x: auto; max-width: 100%; }
table { border-collapse: collapse; margin: 0.2em 0 1.2em; font-size: 0.8em; max-width: 100%; }
th, td { border: 1px solid #d0d3da; padding: 0.15em 0.35em; }
th { background: #eef0f4; text-align: left; vertical-align: bottom; font-weight: 600; hyphens: auto; }
td.n { text-align: right; white-space: normal; }
td.t { text-align: left; white-space: nowrap; }
td.wrap { white-space: normal; overflow-wrap: break-word; min-width: 6em; }
td.long { min-width: 14em; }
p.caption { font-style: italic; font-size: 0.9em; margin: 0.6em 0 0.2em; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #dde; }
figcaption { font-style: italic; font-size: 0.9em; }
.grid { display: flex; flex-wrap: wrap; gap: 0.8em; }
.grid figure { margin: 0; width: 240px; } .grid img { width: 240px; image-rendering: pixelated; }
.grid figcaption { font-style: normal; font-size: 0.8em; }
.grid.wide figure { width: 560px; } .grid.wide img { width: 560px; image-rendering: auto; }
.note { background: #fff6e0; border-left: 4px solid #e0a800; padding: 0.5em 1em; }
.subtitle { color: #555; }
"""
# The page's style sheet on one line: a page is written, never edited, and its rules, kept above, are not copied
# line by line into every committed report.
PAGE_STYLE = " ".join(line.strip() for line in STYLE.splitlines() if line.strip())


NUMERIC = re.compile(
    r"^[-+]?(\d[\d,]*(\.\d+)?|\.\d+)(e[-+]?\d+)?\s*(%|x|ms|s|px)?"
    r"(\s*±\s*[\d,.]+(e[-+]?\d+)?)?$|^(n/m|inf|-|yes|no|off)$|^\d+/\d+$|^[\d.,]+ – [\d.,]+$",
    re.IGNORECASE,
)
SHORT_TEXT = 16  # text cells shorter than this (a name, a size) stay on one line
LONG_TEXT = 60  # from this length a text cell gets a wider column to wrap in
WIDE_TABLE = 10  # columns from which long text cells get no wider column (all must fit the page)


def cell_class(value, narrow: bool = False) -> str:
    """'n' for a number-like cell (right-aligned, breaks only before a '± spread'), 't' for short text
    (left-aligned, one line), 't wrap' for longer text (wraps at spaces), 't wrap long' for long text
    unless `narrow` (a table of many columns, where a wider column would push it past the page)."""
    text = str(value).strip()
    if NUMERIC.match(text):
        return "n"
    if len(text) < SHORT_TEXT:
        return "t"
    return "t wrap long" if len(text) >= LONG_TEXT and not narrow else "t wrap"


def _cell_html(value, cls: str) -> str:
    """Escaped cell text; a number cell breaks only before its '± spread' or after a range's dash."""
    text = escape(str(value))
    if cls == "n":
        text = text.replace(" ", "\u00a0").replace("\u00a0±\u00a0", " ±\u00a0").replace("\u00a0–\u00a0", "\u00a0– ")
    return text


def _table(table: Table) -> str:
    """HTML of a table block: text cells left-aligned and wrapping, numbers right-aligned."""
    head = "".join(f"<th>{escape(str(c))}</th>" for c in table.columns)
    narrow = len(table.columns) >= WIDE_TABLE
    body = "".join(
        "<tr>"
        + "".join(f'<td class="{c}">{_cell_html(v, c)}</td>' for v, c in ((v, cell_class(v, narrow)) for v in row))
        + "</tr>"
        for row in table.rows
    )
    # The caption sits above the scrolling box, not inside the table, so a table wider than the window scrolls
    # without clipping its caption.
    caption = f'<p class="caption">{escape(table.caption)}</p>' if table.caption else ""
    return f'{caption}<div class="scroll"><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'


def _block(block) -> str:
    """HTML of one block."""
    if isinstance(block, Paragraph):
        cls = ' class="note"' if block.note else ""
        return f"<p{cls}>{escape(block.text)}</p>"
    if isinstance(block, Table):
        return _table(block)
    if isinstance(block, Figure):
        return (
            f'<figure><img src="{escape(block.path)}" alt="{escape(block.caption)}">'
            f"<figcaption>{escape(block.caption)}</figcaption></figure>"
        )
    if isinstance(block, ImageGrid):
        items = "".join(
            f'<figure><img src="{escape(p)}" alt="{escape(c)}"><figcaption>{escape(c)}</figcaption></figure>'
            for p, c in block.items
        )
        caption = f"<p><em>{escape(block.caption)}</em></p>" if block.caption else ""
        cls = "grid wide" if block.wide else "grid"
        return f'{caption}<div class="{cls}">{items}</div>'
    raise TypeError(f"unknown report block {type(block).__name__}")


def to_html(doc: Document) -> str:
    """The HTML page of a document."""
    nav = "".join(f'<a href="#{escape(s.anchor)}">{escape(s.title)}</a>' for s in doc.sections)
    parts = [
        f'<section id="{escape(s.anchor)}"><h2>{escape(s.title)}</h2>'
        + "".join(_block(b) for b in s.blocks)
        + "</section>"
        for s in doc.sections
    ]
    return (
        f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{escape(doc.title)}</title>'
        f"<style>{PAGE_STYLE}</style></head><body><h1>{escape(doc.title)}</h1>"
        f'<p class="subtitle">{escape(doc.subtitle)}</p><nav>{nav}</nav>' + "".join(parts) + "</body></html>\n"
    )
