"""The report as a document of sections and blocks (paragraphs, tables, figures, image grids), and its Markdown.

Both writers (Markdown here, HTML in ``harness.report.html_page``) walk the same document, so the
two files always hold the same content. Image paths are relative to the report directory.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class Paragraph:
    """Plain text; `note` paragraphs are rendered as call-outs (missing inputs, caveats)."""

    text: str
    note: bool = False


@dataclass
class Table:
    """A table of pre-formatted cells."""

    columns: list
    rows: list
    caption: str = ""


@dataclass
class Figure:
    """One image file with a caption."""

    path: str
    caption: str


@dataclass
class ImageGrid:
    """Several images with short captions, shown as a grid."""

    items: list  # (path, caption)
    caption: str = ""
    wide: bool = False  # large tiles (3-D views) instead of thumbnails


@dataclass
class Section:
    """A titled section with an anchor and its blocks."""

    title: str
    anchor: str
    blocks: list = field(default_factory=list)

    def add(self, block) -> Section:
        """Appends a block; returns the section."""
        self.blocks.append(block)
        return self


@dataclass
class Document:
    """The whole report."""

    title: str
    subtitle: str
    sections: list = field(default_factory=list)

    def section(self, title: str, anchor: str) -> Section:
        """Appends and returns a new section."""
        sec = Section(title, anchor)
        self.sections.append(sec)
        return sec


def _md_cell(value) -> str:
    """A table cell safe for Markdown."""
    return str(value).replace("|", "\\|").replace("\n", " ")


def _md_table(table: Table) -> list[str]:
    """Markdown lines of a table."""
    lines = []
    if table.caption:
        lines += [f"*{table.caption}*", ""]
    lines.append("| " + " | ".join(_md_cell(c) for c in table.columns) + " |")
    lines.append("|" + "|".join("---" for _ in table.columns) + "|")
    for row in table.rows:
        lines.append("| " + " | ".join(_md_cell(c) for c in row) + " |")
    return lines


def to_markdown(doc: Document) -> str:
    """The Markdown text of a document."""
    lines = [
        f"# {doc.title}",
        "",
        doc.subtitle,
        "",
        "Contents: " + " · ".join(f"[{s.title}](#{s.anchor})" for s in doc.sections),
        "",
    ]
    for sec in doc.sections:
        lines += [f'<a id="{sec.anchor}"></a>', "", f"## {sec.title}", ""]
        for block in sec.blocks:
            if isinstance(block, Paragraph):
                lines += [f"> **Note.** {block.text}" if block.note else block.text, ""]
            elif isinstance(block, Table):
                lines += _md_table(block) + [""]
            elif isinstance(block, Figure):
                lines += [f"![{_md_cell(block.caption)}]({block.path})", "", f"*{block.caption}*", ""]
            elif isinstance(block, ImageGrid):
                if block.caption:
                    lines += [f"*{block.caption}*", ""]
                lines += [" ".join(f"![{_md_cell(c)}]({p})" for p, c in block.items), ""]
                lines += ["; ".join(f"{i + 1}: {c}" for i, (_, c) in enumerate(block.items)), ""]
            else:
                raise TypeError(f"unknown report block {type(block).__name__}")
    return "\n".join(lines).rstrip() + "\n"
