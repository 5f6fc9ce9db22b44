"""Numerical stability: the accuracy study's stress-case table, which the run does not measure; it says which
commit it comes from and which of the code's stress cases it lacks or no longer has."""

from __future__ import annotations

import json
from pathlib import Path

from harness.accuracy.stress import registry as stress_registry
from harness.report.document import Paragraph, Section, Table
from harness.report.formatting import fmt
from harness.report.provenance import age_against_run, origin_of
from harness.report.sections.registry import ReportContext, section
from harness.report.sections.runtime_error import REGENERATE_STUDY


def case_drift(table: list[dict]) -> str | None:
    """Which registered stress cases the stored table lacks and which stored cases the code no longer has
    (None when they are the same set)."""
    stored = [str(r.get("case")) for r in table]
    code = stress_registry.case_names(include_slow=True)
    slow = set(code) - set(stress_registry.case_names())
    gone = [c for c in stored if c not in code]
    new = [f"{c} (slow: --slow)" if c in slow else c for c in code if c not in stored]
    if not gone and not new:
        return None
    parts = [f"{len(stored)} stored cases against {len(code)} in the code"]
    if new:
        parts.append("Not in the table: " + "; ".join(new))
    if gone:
        parts.append("No longer in the code: " + "; ".join(gone))
    return ". ".join(parts) + f". Regenerate it with `{REGENERATE_STUDY}` (`--slow` adds the slow cases)."


@section("Numerical stability", "stability")
def stability_section(sec: Section, ctx: ReportContext) -> None:
    """The stress suite's stability table (harness.accuracy.stress.write_stability_table JSON)."""
    stability_path = ctx.stability
    if stability_path is None:
        sec.add(
            Paragraph(
                "No stability table was given (harness.accuracy.stress.write_stability_table JSON): set "
                "stability in the suite's [report] table or pass --stability to bvhbench report.",
                note=True,
            )
        )
        return
    stability_path = Path(stability_path)
    try:
        table = json.loads(stability_path.read_text())["rows"]
    except FileNotFoundError:
        sec.add(Paragraph(f"The stability table {stability_path} does not exist, so it is not shown.", note=True))
        return
    except (OSError, ValueError, KeyError, TypeError) as err:
        sec.add(
            Paragraph(f"The stability table {stability_path} could not be read: {type(err).__name__}: {err}", note=True)
        )
        return
    passed = sum(1 for r in table if r.get("passed"))
    age = age_against_run(stability_path, ctx.run_commit, REGENERATE_STUDY)
    sec.add(
        Paragraph(
            f"Adversarial stress cases of the accuracy study ({stability_path}): {passed} of {len(table)} "
            f"passed; {origin_of(stability_path)} {age}",
            note=age.startswith("Not from this run"),
        )
    )
    drift = case_drift(table)
    if drift:
        sec.add(Paragraph(drift, note=True))
    sec.add(
        Table(
            ["case", "expectation", "result", "passed"],
            [[r.get("case"), r.get("expectation"), r.get("result"), fmt(bool(r.get("passed")))] for r in table],
            "Case, expectation and result",
        )
    )
