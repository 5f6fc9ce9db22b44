"""The report's sections, each a function registered with `@section(title, anchor)` in a module of
harness.report.sections; the writer calls them in registration order (the import order of that package).

A section reads the run's rows and summaries from one `ReportContext` and adds blocks to its `Section`; it never
measures. A section whose inputs are missing says which and why.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from harness.report.document import Paragraph, Section

FIGURES_DIR = "figures"


@dataclass
class ReportContext:
    """What every section may read: all stored rows, each configuration's latest rows, the per-configuration and
    per-scene summaries, the report directory, the figures written so far, and the accuracy study's files."""

    rows: pd.DataFrame
    latest: pd.DataFrame
    configs: pd.DataFrame
    scenes: pd.DataFrame
    out_dir: Path
    run_commit: str | None = None
    accuracy_sweep: Path | None = None
    stability: Path | None = None
    figures: list = field(default_factory=list)

    def figure_path(self, name: str) -> Path:
        """Where a figure of this report is written (out_dir/figures/name)."""
        return self.out_dir / FIGURES_DIR / name

    def relative(self, path: Path) -> str:
        """A path under the report directory as the page links it."""
        return str(Path(path).relative_to(self.out_dir))


@dataclass(frozen=True)
class SectionSpec:
    """A registered section: its title, its anchor in the page, and the function that fills it."""

    title: str
    anchor: str
    write: Callable[[Section, ReportContext], None]


SECTIONS: list[SectionSpec] = []


def section(title: str, anchor: str, *, needs: str | None = None, missing: str = ""):
    """Decorator: registers fn(sec, ctx) as the report section `title` with page anchor `anchor`. With `needs`, a
    stored column the section draws from (files of a run: renders, saved builds), the section is called only when
    some configuration has that column; otherwise it holds the note `missing`."""
    if needs is not None and not missing:
        raise ValueError(f"report section {anchor!r} needs {needs!r} but says nothing when it is missing")

    def wrap(fn):
        if any(s.anchor == anchor for s in SECTIONS):
            raise ValueError(f"report section {anchor!r} is registered twice")
        SECTIONS.append(SectionSpec(title, anchor, fn if needs is None else needing(fn, needs, missing)))
        return fn

    return wrap


def needing(fn, column: str, missing: str):
    """fn(sec, ctx), called only where ctx.configs has `column`; else the section holds the note `missing`."""

    def write(sec: Section, ctx: ReportContext) -> None:
        if ctx.configs.empty or column not in ctx.configs:
            sec.add(Paragraph(missing, note=True))
            return
        fn(sec, ctx)

    return write
