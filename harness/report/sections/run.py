"""Run: the suites and runs in the store, the timing method, why repeats stopped, the commit the rows come from
against this checkout, shared-CPU timings, failed configurations and those not available on the machine."""

from __future__ import annotations

import json

import pandas as pd

from harness.report.document import Paragraph, Section, Table
from harness.report.formatting import fmt_rotation
from harness.report.provenance import checkout_commit, commits_touching
from harness.report.sections.registry import ReportContext, section
from harness.report.summaries import shared_cpu_rows
from harness.run.results_store import STATUS_OK, STATUS_UNAVAILABLE


def commit_line(latest: pd.DataFrame, run_commit: str | None) -> str | None:
    """Whether the rows were measured at the commit this checkout is at, and if not, how many commits since
    changed measured code (None when the rows record no commit)."""
    if not run_commit:
        return None
    head = checkout_commit()
    commits = sorted(set(latest["commit"].dropna().astype(str))) if "commit" in latest else []
    several = f" (and {len(commits) - 1} other commit(s): see Machine and commit)" if len(commits) > 1 else ""
    if head is None or head == run_commit:
        return f"Rows measured at commit {run_commit[:10]}{several}" + (", this checkout's commit." if head else ".")
    changed = commits_touching(run_commit, head)
    if changed is None:
        return f"Rows measured at commit {run_commit[:10]}{several}; this checkout ({head[:10]}) does not have it."
    return f"Rows measured at commit {run_commit[:10]}{several}; this checkout is at {head[:10]}, and " + (
        f"{len(changed)} commit(s) since changed measured code (engine, builders, datasets, runner, suites): "
        "these numbers may be out of date."
        if changed
        else "no commit since changed measured code."
    )


@section("Run", "run")
def run_section(sec: Section, ctx: ReportContext) -> None:
    """Suites, runs, counts, timing policy, commit, and failed configurations."""
    rows, latest, configs = ctx.rows, ctx.latest, ctx.configs
    runs = (
        rows.groupby("run_id")
        .agg(
            suite=("suite", "first"),
            first=("measured_at", "min"),
            last=("measured_at", "max"),
            rows=("config_key", "size"),
        )
        .reset_index()
    )
    ok = latest[latest["status"] == STATUS_OK]
    unavailable = latest[latest["status"] == STATUS_UNAVAILABLE].drop_duplicates("config_key")
    failed = latest[~latest["status"].isin([STATUS_OK, STATUS_UNAVAILABLE])].drop_duplicates("config_key")
    not_here = f", {len(unavailable)} not available on this machine" if len(unavailable) else ""
    sec.add(
        Paragraph(
            f"{configs.shape[0]} configurations measured ({len(ok)} timed repeats), {len(failed)} failed{not_here}, "
            f"from {len(runs)} run(s) of suite(s) {', '.join(sorted(rows['suite'].astype(str).unique()))}. "
            "Each configuration's latest run is used. A frame is one build of the accelerator plus one "
            "render; timings are medians over repeats, averaged over views."
        )
    )
    line = commit_line(latest, ctx.run_commit)
    if line:
        sec.add(Paragraph(line, note="out of date" in line or "does not have" in line))
    sec.add(
        Table(
            ["run", "suite", "first row", "last row", "rows"],
            [[r.run_id, r.suite, r.first, r.last, r.rows] for r in runs.itertuples()],
            "Runs in the store",
        )
    )
    if "timing_policy" in rows:
        for policy in sorted(set(rows["timing_policy"].dropna().astype(str))):
            p = json.loads(policy)
            sec.add(
                Paragraph(
                    f"Timing method: {p['warmup']} warm-up frame(s), then repeats until IQR/median of {p['key']} is under "
                    f"{100 * p['target_spread']:g} % (at least {p['min_repeats']}, at most {p['max_repeats']} repeats, "
                    f"or until {p['time_cap_s']:g} s per configuration). Generation and upload are outside every "
                    "frame; GPU phases and renders are timed with device events by the engine."
                )
            )
    if not configs.empty and "stop_reason" in configs:
        reasons = configs["stop_reason"].value_counts()
        sec.add(Paragraph("Repeats stopped by: " + ", ".join(f"{k} ({v})" for k, v in reasons.items()) + "."))
    shared = shared_cpu_rows(latest)
    if len(shared):
        hosts = shared.groupby("hostname")["cpu_workers_on_host"].max()
        sec.add(
            Paragraph(
                f"Shared CPU: {shared['config_key'].nunique()} cpu-backend configurations were timed while several "
                "cluster workers of their host could time cpu configurations at once ("
                + ", ".join(f"{h}: {int(n)} workers" for h, n in hosts.items())
                + "; `bvhbench run --cluster` with --cpu-workers-per-host above 1). Their timings disturb each other; "
                "the rows carry cpu_workers_on_host."
            )
        )
    columns = ["dataset", "size", "tf", "builder", "mode", "backend", "rotation"]
    if len(failed):
        sec.add(
            Table(
                [*columns, "error"],
                [[*(r[c] for c in columns[:-1]), fmt_rotation(r), r["error"]] for _, r in failed.iterrows()],
                "Failed configurations (no timings; the reason is recorded)",
            )
        )
    if len(unavailable):
        sec.add(
            Table(
                [*columns, "reason"],
                [[*(r[c] for c in columns[:-1]), fmt_rotation(r), r["error"]] for _, r in unavailable.iterrows()],
                "Not available on this machine (an optional external reference that is not installed here: "
                "not measured, not a failure; a later run measures them where it is installed)",
            )
        )
