"""The report writer: from result rows to ``index.html`` and ``report.md`` with PNG figures.

It summarises the rows once (harness.report.summaries), then calls every section registered in
harness.report.sections, in order, on one ReportContext. Every section is always present; one whose inputs are
missing says which and why.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from harness.report.document import Document, to_markdown
from harness.report.html_page import to_html
from harness.report.sections import SECTIONS, ReportContext
from harness.report.sections.registry import FIGURES_DIR
from harness.report.summaries import config_summary, scene_summary
from harness.run.results_store import STATUS_OK, latest_rows, read_results

REPORT_INPUTS = "report_inputs.json"


@dataclass
class ReportPaths:
    """The files a report wrote."""

    html: Path
    markdown: Path
    figures: list


def run_commit(latest: pd.DataFrame) -> str | None:
    """The commit most of the latest rows were measured at (None when the rows record none)."""
    if "commit" not in latest or latest["commit"].dropna().empty:
        return None
    return str(latest["commit"].dropna().astype(str).value_counts().index[0])


def build_document(
    rows: pd.DataFrame, out_dir: Path, title: str | None = None, accuracy_sweep=None, stability=None
) -> tuple[Document, list]:
    """The report document of a set of rows (figures are written under out_dir/figures); returns (doc, figures).

    accuracy_sweep: a JSON file of harness.accuracy.error_sweep rows for the run-time-vs-error section; stability: the
    stress suite's stability-table JSON."""
    out_dir = Path(out_dir)
    (out_dir / FIGURES_DIR).mkdir(parents=True, exist_ok=True)
    latest = latest_rows(rows)
    configs = config_summary(latest)
    ctx = ReportContext(
        rows=rows,
        latest=latest,
        configs=configs,
        scenes=scene_summary(configs, latest[latest["status"] == STATUS_OK]),
        out_dir=out_dir,
        run_commit=run_commit(latest),
        accuracy_sweep=Path(accuracy_sweep) if accuracy_sweep else None,
        stability=Path(stability) if stability else None,
    )
    suites = ", ".join(sorted(rows["suite"].astype(str).unique()))
    doc = Document(
        title or f"bvhbench report: {suites}",
        f"Generated {time.strftime('%Y-%m-%d %H:%M:%S')} from {len(rows)} stored rows.",
    )
    for spec in SECTIONS:
        spec.write(doc.section(spec.title, spec.anchor), ctx)
    return doc, ctx.figures


def _report_inputs(out_dir: Path, accuracy_sweep, stability) -> tuple:
    """The accuracy-sweep and stability files of a report: the ones given, else the ones the previous report in
    out_dir used (recorded in report_inputs.json), so regenerating a report keeps its sections; records them."""
    record = out_dir / REPORT_INPUTS
    try:
        previous = json.loads(record.read_text())
    except (OSError, ValueError):
        previous = {}
    accuracy_sweep = accuracy_sweep or previous.get("accuracy_sweep")
    stability = stability or previous.get("stability")
    used = {
        "accuracy_sweep": str(Path(accuracy_sweep).resolve()) if accuracy_sweep else None,
        "stability": str(Path(stability).resolve()) if stability else None,
    }
    record.write_text(json.dumps(used, indent=1) + "\n")
    return (Path(accuracy_sweep) if accuracy_sweep else None), (Path(stability) if stability else None)


def _copy_artefacts(configs: pd.DataFrame, source: Path, out_dir: Path) -> None:
    """Copies the renders, difference images and saved builds the rows name from source into out_dir."""
    if source.resolve() == out_dir.resolve() or configs.empty:
        return
    for col in ("render_png", "diff_png", "tree_npz"):
        if col not in configs:
            continue
        for rel in configs[col].dropna().unique():
            src, dst = source / rel, out_dir / rel
            if src.is_file() and not dst.exists():
                dst.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(src, dst)


def write_report(results, out_dir, title: str | None = None, accuracy_sweep=None, stability=None) -> ReportPaths:
    """Writes index.html and report.md (and figures) for `results` (a DataFrame, a .parquet file or a results
    directory) into out_dir; renders and saved builds named by the rows are taken from the results directory;
    accuracy_sweep and stability optionally name the accuracy study's sweep rows and stability table (JSON); when
    not given, those the previous report in out_dir used are used again."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    if isinstance(results, pd.DataFrame):
        rows, source = results, out_dir
    else:
        rows = read_results(results)
        source = Path(results) if Path(results).is_dir() else Path(results).parent
    if rows.empty:
        raise ValueError(f"no result rows in {results if not isinstance(results, pd.DataFrame) else 'the frame'}")
    accuracy_sweep, stability = _report_inputs(out_dir, accuracy_sweep, stability)
    _copy_artefacts(latest_rows(rows), source, out_dir)
    doc, figures = build_document(rows, out_dir, title, accuracy_sweep, stability)
    html = out_dir / "index.html"
    markdown = out_dir / "report.md"
    html.write_text(to_html(doc))
    markdown.write_text(to_markdown(doc))
    return ReportPaths(html, markdown, [Path(f) for f in figures if f])
