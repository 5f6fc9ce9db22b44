"""The committed reference report (reports/reference_cpu) is measured at a commit after which no commit changed
measured code (engine, builders, datasets, runner, suites); when this fails, regenerate it (README, Reference
reports)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd
import pytest

from harness.report.provenance import MEASURED_CODE, checkout_commit, commits_touching

REFERENCE = Path(__file__).resolve().parents[2] / "reports" / "reference_cpu" / "results.parquet"


def test_the_reference_report_is_not_older_than_the_measured_code():
    commits = set(pd.read_parquet(REFERENCE, columns=["commit"])["commit"].dropna().astype(str))
    assert len(commits) == 1, f"the reference mixes rows of several commits: {sorted(commits)}"
    (measured,) = commits
    head = checkout_commit()
    if head is None:
        pytest.skip("not a git checkout")
    changed = commits_touching(measured, head, MEASURED_CODE)
    if changed is None:
        pytest.skip(f"this checkout's history lacks the reference's commit {measured[:10]} (a shallow clone)")
    assert not changed, (
        f"reports/reference_cpu was measured at {measured[:10]}; {len(changed)} later commit(s) changed "
        f"{', '.join(MEASURED_CODE)}, e.g. {changed[0]}: regenerate it with "
        "`bvhbench run --suite quick --out reports/reference_cpu --force`"
    )
