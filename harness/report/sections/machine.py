"""Machine and commit: the machines and commits the rows came from."""

from __future__ import annotations

from harness.report.columns import MACHINE_COLUMNS
from harness.report.document import Section, Table
from harness.report.formatting import fmt
from harness.report.sections.registry import ReportContext, section


@section("Machine and commit", "machine")
def machine_section(sec: Section, ctx: ReportContext) -> None:
    """The machines and commits the rows came from."""
    latest = ctx.latest
    cols = [c for c in MACHINE_COLUMNS if c in latest]
    machines = latest.groupby(cols, dropna=False).size().reset_index(name="rows")
    sec.add(
        Table(
            [*cols, "rows"], [[*(str(v) for v in r[:-1]), r[-1]] for r in machines.itertuples(index=False)], "Machines"
        )
    )
    commits = (
        latest.groupby(["commit", "dirty"], dropna=False)
        .agg(rows=("config_key", "size"), first=("measured_at", "min"), last=("measured_at", "max"))
        .reset_index()
    )
    sec.add(
        Table(
            ["commit", "dirty (uncommitted changes)", "rows", "first row", "last row"],
            [[r.commit, fmt(bool(r.dirty)), r.rows, r.first, r.last] for r in commits.itertuples()],
            "Commits",
        )
    )
