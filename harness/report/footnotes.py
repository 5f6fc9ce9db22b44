"""Flags of a table's rows as numbered notes below the table, so that a flagged row stays one line tall."""

from __future__ import annotations

from harness.report.document import Paragraph


class Footnotes:
    """Numbers distinct flag texts in order of first use; a cell shows '[n]', the note below the table the text."""

    def __init__(self):
        self.texts: dict[str, int] = {}

    def mark(self, text: str) -> str:
        """'[n]' for a flag text (the same text, the same n), '' for no flag."""
        if not text:
            return ""
        return f"[{self.texts.setdefault(text, len(self.texts) + 1)}]"

    def paragraph(self) -> Paragraph | None:
        """The notes as one paragraph ('[1] cap 3/3; [2] bimodal: ...'), None when no cell was flagged."""
        if not self.texts:
            return None
        return Paragraph("Flags: " + "; ".join(f"[{n}] {text}" for text, n in self.texts.items()) + ".")
